#pragma once

// Classification: gray level (and, for Levoy, gradient magnitude) -> colour and opacity
// (METHOD.md stage 5). Every parameter is on the 0-255 gray scale whatever the volume's depth
// (16-bit samples are divided by 257), so the paper's values apply as they are. Opacities are per
// unit step (one voxel of the smallest spacing); the renderer corrects them for its step size.

#include <string>
#include <string_view>
#include <vector>

#include <glm/vec3.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

enum class ClassifierKind { Density, Levoy, Drebin };
std::string_view classifierName(ClassifierKind kind);
// Parses "density", "levoy" or "drebin".
Result<ClassifierKind> parseClassifier(std::string_view name);

// The paper's density-based function (eq. 1 and 2), our reading of the garbled eq. 2:
//   d(f) = 1 if f < L_inf; (L_sup − f) / |L_sup − L_inf| if L_inf <= f < L_sup; 0 if f >= L_sup
//   α(f) = 1 if f <= 1 (segmented nuclei, marked 0 or 1); else exp(−f² / (expConstant · L / 2))
//   opacity = opacityScale · d(f) · α(f); colour = d·denseColour + (1 − d)·lightColour.
// With nuclei at 0-20 and L = 120, α(21) ≈ 0.48: the text's "starting with opacity 0.5".
struct DensityParams {
    double lInf = 20.0;
    double lSup = 200.0;
    double l = 120.0;
    double expConstant = 10.0;
    double opacityScale = 1.0;
    glm::dvec3 denseColour{0.25, 0.25, 0.25};  // nuclei dark gray
    glm::dvec3 lightColour{0.85, 0.85, 0.85};  // cytoplasm light gray
};

// Levoy 1988 iso-value contour surfaces: for each surface (f_v, α_v, width r),
//   α = α_v (1 − |f_v − f| / (r |∇f|)) where |∇f| > 0 and |f_v − f| <= r |∇f|;
//   α = α_v where |∇f| = 0 and f = f_v; else 0. Surfaces combine as α = 1 − Π(1 − α_n),
//   colour = Σ α_n c_n / Σ α_n. Samples with |∇f| below gradientThreshold are transparent
//   (noise must not form small surfaces; paper: 0.5). |∇f| is in gray levels per voxel.
struct IsoSurface {
    double value = 60.0;
    double opacity = 0.8;
    double width = 2.0;  // r, voxels
    glm::dvec3 colour{0.9, 0.85, 0.75};
};
struct LevoyParams {
    std::vector<IsoSurface> surfaces{IsoSurface{}};
    double gradientThreshold = 0.5;
};

// Drebin et al. 1988 probabilistic materials: each material has a trapezoidal membership over
// the gray level (0 at a, rising to 1 at b, 1 until c, 0 again at d); memberships are normalised
// when they sum above 1. opacity = Σ m_i α_i, colour = Σ m_i α_i c_i / opacity.
struct Material {
    std::string name;
    double a = 0;
    double b = 0;
    double c = 0;
    double d = 0;
    double opacity = 0;
    glm::dvec3 colour{1, 1, 1};
};
struct DrebinParams {
    std::vector<Material> materials;  // empty = the paper's four materials (drebinPaperMaterials)
};
// Nucleus (dark, opaque), cytoplasm (light gray, faint), cell membrane/wall (cream, half
// transparent) and air (clear), along the gray scale from dark to light.
std::vector<Material> drebinPaperMaterials();

struct ClassifierParams {
    ClassifierKind kind = ClassifierKind::Density;
    DensityParams density;
    LevoyParams levoy;
    DrebinParams drebin;
};

Status validate(const ClassifierParams& params);

struct Rgba {
    float r = 0;
    float g = 0;
    float b = 0;
    float a = 0;
};

// Gray-level-only classification (density, Drebin) as a table: entry i is the class of gray
// level i / kLevelSteps, opacity already corrected for the step; lookups interpolate linearly.
class ClassTable {
  public:
    static constexpr int kLevelSteps = 16;  // entries per gray level (exact at integer levels)
    static constexpr int kEntries = 255 * kLevelSteps + 1;

    ClassTable(const ClassifierParams& params, double stepVoxels);

    Rgba lookup(float level) const {
        const float x = std::min(std::max(level, 0.0f), 255.0f) * kLevelSteps;
        const int i = std::min(static_cast<int>(x), kEntries - 2);
        const float w = x - static_cast<float>(i);
        const Rgba& p = table_[static_cast<std::size_t>(i)];
        const Rgba& q = table_[static_cast<std::size_t>(i) + 1];
        return {p.r + w * (q.r - p.r), p.g + w * (q.g - p.g), p.b + w * (q.b - p.b),
                p.a + w * (q.a - p.a)};
    }
    // Entry i, for callers that interpolate several levels at once as lookup() does.
    const Rgba& entry(int i) const { return table_[static_cast<std::size_t>(i)]; }
    // Largest opacity over the gray-level range [lo, hi] (for empty-space skipping).
    float maxOpacity(float lo, float hi) const;

  private:
    std::vector<Rgba> table_;
    std::vector<std::vector<float>> sparseMax_;  // sparse table over table_[i].a for range maxima
};

// The classifiers as functions (uncorrected opacity), the reference the tables are built from
// and tests check against.
Rgba classifyDensity(const DensityParams& params, double level);
Rgba classifyDrebin(const std::vector<Material>& materials, double level);
Rgba classifyLevoy(const LevoyParams& params, double level, double gradientMagnitude);

// Opacity α per unit step corrected for a step of `stepVoxels`: 1 − (1 − α)^step.
double correctOpacity(double alpha, double stepVoxels);

}  // namespace microvol::pipeline
