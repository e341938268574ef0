#pragma once

// The ray caster (METHOD.md stage 5): for every pixel a ray through the volume, samples every
// `stepVoxels` voxels (of the smallest spacing) by trilinear interpolation, classification,
// central-difference gradients in physical units, Phong shading, distance attenuation of the
// incident light, and front-to-back compositing with early ray termination; empty space (blocks
// the classifier makes fully transparent, see empty_space.h) is skipped without changing any
// sample. A ray's samples are evaluated 8 at a time in SIMD lanes
// (sample_batch.h), each lane on its own. Parallel over 16×16-pixel tiles with TBB; each pixel
// depends only on its own ray, so the output is bit-identical for any thread count.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/cancellation.h"
#include "pipeline/core/error.h"
#include "pipeline/render/camera.h"
#include "pipeline/render/classifier.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// Phong illumination (eq. 5-6): I = C (Ka Ia + Kd Ii max(0, N·L)) + Ks Ii max(0, R·V)^n, with
// N = −∇f / |∇f| (two-sided), L toward the light, V toward the viewer. Samples whose gradient
// magnitude is below gradientThreshold (gray levels per voxel) are lit as if facing the light
// (no highlight): homogeneous tissue has no surface to shade.
struct ShadingParams {
    bool enabled = true;
    double ambient = 0.35;   // Ka (Ia = 1)
    double diffuse = 0.65;   // Kd
    double specular = 0.3;   // Ks
    double exponent = 20.0;  // n
    double gradientThreshold = 0.5;
    // Direction toward the light in camera coordinates (x right, y down, z along the view);
    // (0, 0, -1): a headlight from the viewer.
    std::array<double, 3> lightDirection{0.0, 0.0, -1.0};
    double lightIntensity = 1.0;  // Ii
};

// Distance attenuation of the incident light (eq. 7): Ii · exp(−d² / constant), d the distance
// from the sample to the observer in voxels (see Camera::observerDistance). It dims the light of
// the Phong model, so it acts only with shading enabled.
struct AttenuationParams {
    bool enabled = false;
    double constant = 10000.0;
};

enum class ColourSource {
    Classifier,  // the classifier's colours
    Slices,      // the RGB colours of the sections (volumes built from RGB slices)
    Labels,      // the nuclei channel's colour (label_colours.h) where a nucleus is
    Zones,       // each zone's colour (label_colours.h) inside the expert's zones
};  // a voxel without a label keeps the classifier's colour. Slices, Labels and Zones need the
    // volume's channel (else render() fails with FailedPrecondition).
std::string_view colourSourceName(ColourSource source);
Result<ColourSource> parseColourSource(std::string_view name);

struct RenderParams {
    int width = 512;  // 1..8192
    int height = 512;
    CameraParams camera;
    ClassifierParams classifier;
    ColourSource colourSource = ColourSource::Classifier;
    double stepVoxels = 1.0;  // sample distance in voxels of the smallest spacing, [0.05, 16]
    ShadingParams shading;
    AttenuationParams attenuation;
    std::array<double, 4> background{0.0, 0.0, 0.0, 1.0};  // RGBA in [0, 1]
    // Preview: half the resolution and twice the step, scaled up to the requested size.
    bool preview = false;
    double terminationTransmittance = 1.0 / 512.0;  // stop a ray once less light gets through
};

Status validate(const RenderParams& params);

// How a render is computed, apart from what it shows (RenderParams): none of these changes the
// image — the thread count and skipping not by a bit, the vector build up to floating-point
// contraction — so what a caller asks for never depends on where it runs.
struct RenderSchedule {
    int threads = 0;                 // 0 = all cores, else 1..256
    bool emptySpaceSkipping = true;  // off only to check that it changes nothing
    // The AVX2/FMA build of the ray loop where the CPU has one; off only to check the baseline.
    bool wideVectors = true;
};

Status validate(const RenderSchedule& schedule);

struct RenderStats {
    std::uint64_t samples = 0;  // samples classified (skipped empty space not counted)
    double milliseconds = 0;
};

class PreparedVolume;

// Renders one volume many times: preparation computes what every render shares (a uniform-z
// copy when slice thicknesses differ, per-block gray ranges for empty-space skipping; see
// empty_space.h), and the first render with a classifier setting computes its skip field, kept
// for the renders after it; render() may be called from several threads at once. Memory beyond
// the volume: 6 bytes per block of 8×8×(1 to 8) voxels (at most 1/10 of the voxel bytes), plus,
// only for non-uniform thickness, a copy resampled at the thinnest slice's thickness
// (resampledToUniformZ: at most kUniformZOversampling times the voxels).
//
// A growing stack (the live volume: each version shares most slices with the one before) is
// prepared incrementally: a renderer made from the previous version's renderer computes block
// ranges and the skip field again only for the slices that changed and the blocks near them
// (empty_space.h); the rest is copied. Its preparation waits for the first render (or
// prepare()), so publishing a version costs nothing here; it keeps only the block ranges and
// the skip field of the last prepared version, never an older volume.
class VolumeRenderer {
  public:
    // Prepares at once. `volume` must outlive the renderer.
    explicit VolumeRenderer(const Volume& volume);
    // A renderer of a later version of the stack that `previous` renders: unchanged[z] says
    // slice z holds the same samples in both (slices past its size: changed or new). Prepared at
    // the first render or prepare(). `volume` must outlive the renderer; `previous` need not.
    VolumeRenderer(const Volume& volume, const VolumeRenderer& previous,
                   std::vector<bool> unchanged);
    ~VolumeRenderer();
    VolumeRenderer(VolumeRenderer&&) noexcept;
    VolumeRenderer& operator=(VolumeRenderer&&) noexcept;

    // Prepares now, if not yet done (thread-safe; renders wait for it).
    void prepare() const;

    // RGBA8 image (CV_8UC4, R G B A): colour composited over the background. `cancelled`, when
    // given, is asked before each 16×16 tile (from the render's threads); once it answers true
    // the render stops and fails with Cancelled (a client that gave up frees the cores).
    Result<cv::Mat> render(const RenderParams& params, RenderStats* stats = nullptr,
                           const CancelCheck& cancelled = {},
                           const RenderSchedule& schedule = {}) const;

    // At most how many samples render(params) takes: pixels rendered × the volume's diagonal in
    // steps (before empty-space skipping, which only lowers it). The daemon's render-cost limit
    // is checked against it.
    std::uint64_t sampleBound(const RenderParams& params) const;

  private:
    struct State;
    const PreparedVolume& prepared() const;
    std::unique_ptr<State> state_;
};

// Central-difference gradient of the trilinearly interpolated volume at index position (x, y, z),
// in gray levels (0-255 scale) per voxel of the smallest spacing: each axis' difference of the
// samples one voxel either side, divided by twice that axis' spacing in smallest-spacing units.
// Exposed for tests; the renderer uses the same code.
std::array<double, 3> volumeGradient(const Volume& volume, double x, double y, double z);
// The trilinear value there as the renderer samples it (gray levels, 0-255 scale), likewise.
double volumeValue(const Volume& volume, double x, double y, double z);

}  // namespace microvol::pipeline
