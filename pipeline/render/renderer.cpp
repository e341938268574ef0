#include "pipeline/render/renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <optional>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <glm/geometric.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kColourSourceNames{std::array<std::pair<ColourSource, std::string_view>, 3>{{
    {ColourSource::Classifier, "classifier"},
    {ColourSource::Slices, "slices"},
    {ColourSource::Labels, "labels"},
}}};

constexpr int kBlockShift = 3;  // 8³-voxel blocks for empty-space skipping
constexpr int kBlockSize = 1 << kBlockShift;
// A sample at floor(p) reads voxels up to 2 away (trilinear + central differences): blocks'
// ranges include that apron so a skipped block can hold no visible sample.
constexpr int kApron = 2;
constexpr int kTile = 16;

// Palette for ColourSource::Labels (label k uses entry k % size).
constexpr std::array<std::array<float, 3>, 8> kLabelPalette{{
    {0.90f, 0.20f, 0.20f},
    {0.95f, 0.85f, 0.20f},
    {0.25f, 0.55f, 0.95f},
    {0.30f, 0.80f, 0.35f},
    {0.80f, 0.40f, 0.85f},
    {0.95f, 0.55f, 0.15f},
    {0.30f, 0.85f, 0.85f},
    {0.60f, 0.60f, 0.60f},
}};

struct Vec3f {
    float x;
    float y;
    float z;
};

// Voxel access with clamp-to-edge, sample values on the 0-255 scale.
template <typename T>
struct Sampler {
    const T* data;
    int nx;
    int ny;
    int nz;
    std::size_t strideY;
    std::size_t strideZ;
    float scale;  // 1 for 8-bit, 1/257 for 16-bit
    // Gradient scaling per axis: 1 / (2 · spacing_axis / smallest spacing).
    float gradientScale[3];

    // The grid cell around (x, y, z), clamped to the grid: its lower corner and the fractions.
    struct Cell {
        int x0;
        int y0;
        int z0;
        float fx;
        float fy;
        float fz;
    };
    Cell cellAt(float x, float y, float z) const {
        x = std::clamp(x, 0.0f, static_cast<float>(nx - 1));
        y = std::clamp(y, 0.0f, static_cast<float>(ny - 1));
        z = std::clamp(z, 0.0f, static_cast<float>(nz - 1));
        const int x0 = static_cast<int>(x);  // >= 0 after clamping: truncation is floor
        const int y0 = static_cast<int>(y);
        const int z0 = static_cast<int>(z);
        return {x0,
                y0,
                z0,
                x - static_cast<float>(x0),
                y - static_cast<float>(y0),
                z - static_cast<float>(z0)};
    }

    float trilinear(float x, float y, float z) const {
        const auto [x0, y0, z0, fx, fy, fz] = cellAt(x, y, z);
        const int x1 = std::min(x0 + 1, nx - 1);
        const int y1 = std::min(y0 + 1, ny - 1);
        const int z1 = std::min(z0 + 1, nz - 1);
        const std::size_t r00 =
            static_cast<std::size_t>(y0) * strideY + static_cast<std::size_t>(z0) * strideZ;
        const std::size_t r10 =
            static_cast<std::size_t>(y1) * strideY + static_cast<std::size_t>(z0) * strideZ;
        const std::size_t r01 =
            static_cast<std::size_t>(y0) * strideY + static_cast<std::size_t>(z1) * strideZ;
        const std::size_t r11 =
            static_cast<std::size_t>(y1) * strideY + static_cast<std::size_t>(z1) * strideZ;
        const auto lerp = [](float a, float b, float w) { return a + w * (b - a); };
        const float c00 = lerp(static_cast<float>(data[r00 + static_cast<std::size_t>(x0)]),
                               static_cast<float>(data[r00 + static_cast<std::size_t>(x1)]), fx);
        const float c10 = lerp(static_cast<float>(data[r10 + static_cast<std::size_t>(x0)]),
                               static_cast<float>(data[r10 + static_cast<std::size_t>(x1)]), fx);
        const float c01 = lerp(static_cast<float>(data[r01 + static_cast<std::size_t>(x0)]),
                               static_cast<float>(data[r01 + static_cast<std::size_t>(x1)]), fx);
        const float c11 = lerp(static_cast<float>(data[r11 + static_cast<std::size_t>(x0)]),
                               static_cast<float>(data[r11 + static_cast<std::size_t>(x1)]), fx);
        return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz) * scale;
    }

    // Index of the voxel nearest to (x, y, z), clamped to the grid.
    std::size_t nearest(float x, float y, float z) const {
        const auto clampRound = [](float v, int n) {
            return static_cast<std::size_t>(std::clamp(static_cast<int>(std::lround(v)), 0, n - 1));
        };
        return clampRound(x, nx) + clampRound(y, ny) * strideY + clampRound(z, nz) * strideZ;
    }

    // Central differences of the trilinear field, f(p + e_a) − f(p − e_a) per axis, from the
    // 2×2×2 cell around p and its 24 face neighbours (32 loads instead of six full trilinear
    // samples); identical to the six samples wherever p ± e_a stays inside the grid.
    Vec3f gradient(float x, float y, float z) const {
        const auto [x0, y0, z0, fx, fy, fz] = cellAt(x, y, z);
        const int xs[4] = {std::max(x0 - 1, 0), x0, std::min(x0 + 1, nx - 1),
                           std::min(x0 + 2, nx - 1)};
        const int ys[4] = {std::max(y0 - 1, 0), y0, std::min(y0 + 1, ny - 1),
                           std::min(y0 + 2, ny - 1)};
        const int zs[4] = {std::max(z0 - 1, 0), z0, std::min(z0 + 1, nz - 1),
                           std::min(z0 + 2, nz - 1)};
        const auto at = [&](int i, int j, int k) {
            return static_cast<float>(
                data[static_cast<std::size_t>(xs[i]) + static_cast<std::size_t>(ys[j]) * strideY +
                     static_cast<std::size_t>(zs[k]) * strideZ]);
        };
        const auto lerp = [](float a, float b, float w) { return a + w * (b - a); };
        // Difference along x in each of the four (y, z) rows of the cell, then blended in y, z.
        const auto dx = [&](int j, int k) {
            return lerp(at(2, j, k), at(3, j, k), fx) - lerp(at(0, j, k), at(1, j, k), fx);
        };
        const auto dy = [&](int i, int k) {
            return lerp(at(i, 2, k), at(i, 3, k), fy) - lerp(at(i, 0, k), at(i, 1, k), fy);
        };
        const auto dz = [&](int i, int j) {
            return lerp(at(i, j, 2), at(i, j, 3), fz) - lerp(at(i, j, 0), at(i, j, 1), fz);
        };
        const float gx = lerp(lerp(dx(1, 1), dx(2, 1), fy), lerp(dx(1, 2), dx(2, 2), fy), fz);
        const float gy = lerp(lerp(dy(1, 1), dy(2, 1), fx), lerp(dy(1, 2), dy(2, 2), fx), fz);
        const float gz = lerp(lerp(dz(1, 1), dz(2, 1), fx), lerp(dz(1, 2), dz(2, 2), fx), fy);
        return {gx * scale * gradientScale[0], gy * scale * gradientScale[1],
                gz * scale * gradientScale[2]};
    }
};

template <typename T>
Sampler<T> makeSampler(const Volume& v) {
    Sampler<T> s{reinterpret_cast<const T*>(v.data()),
                 v.width(),
                 v.height(),
                 v.depth(),
                 static_cast<std::size_t>(v.width()),
                 static_cast<std::size_t>(v.width()) * static_cast<std::size_t>(v.height()),
                 v.bits() == 16 ? 1.0f / 257.0f : 1.0f,
                 {}};
    const double smallest = std::min({v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm()});
    const double spacing[3] = {v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm()};
    for (int a = 0; a < 3; ++a) {
        s.gradientScale[a] = static_cast<float>(1.0 / (2.0 * spacing[a] / smallest));
    }
    return s;
}

}  // namespace

// What every render of one volume shares.
class PreparedVolume {
  public:
    // Keeps a reference to `source`, which must outlive this object.
    explicit PreparedVolume(const Volume& source) : source_(&source) {
        if (!source.uniformZ()) {
            resampled_.emplace(resampledToUniformZ(source));
        }
        const Volume& v = volume();
        blocks_[0] = (v.width() + kBlockSize - 1) >> kBlockShift;
        blocks_[1] = (v.height() + kBlockSize - 1) >> kBlockShift;
        blocks_[2] = (v.depth() + kBlockSize - 1) >> kBlockShift;
        const std::size_t count = static_cast<std::size_t>(blocks_[0]) * blocks_[1] * blocks_[2];
        blockMin_.assign(count, 255.0f);
        blockMax_.assign(count, 0.0f);
        if (v.bits() == 16) {
            computeBlockRanges(makeSampler<std::uint16_t>(v));
        } else {
            computeBlockRanges(makeSampler<std::uint8_t>(v));
        }
    }

    const Volume& volume() const { return resampled_ ? *resampled_ : *source_; }
    const std::array<int, 3>& blocks() const { return blocks_; }
    float blockMin(std::size_t i) const { return blockMin_[i]; }
    float blockMax(std::size_t i) const { return blockMax_[i]; }

  private:
    template <typename T>
    void computeBlockRanges(const Sampler<T>& s) {
        // Each voxel widens the range of every block whose apron covers it.
        for (int z = 0; z < s.nz; ++z) {
            for (int y = 0; y < s.ny; ++y) {
                const T* row = s.data + static_cast<std::size_t>(y) * s.strideY +
                               static_cast<std::size_t>(z) * s.strideZ;
                const int bz0 = std::max(0, (z - kApron) >> kBlockShift);
                const int bz1 = std::min(blocks_[2] - 1, (z + kApron) >> kBlockShift);
                const int by0 = std::max(0, (y - kApron) >> kBlockShift);
                const int by1 = std::min(blocks_[1] - 1, (y + kApron) >> kBlockShift);
                for (int bx = 0; bx < blocks_[0]; ++bx) {
                    const int x0 = std::max(0, bx * kBlockSize - kApron);
                    const int x1 = std::min(s.nx - 1, bx * kBlockSize + kBlockSize - 1 + kApron);
                    T lo = row[x0];
                    T hi = row[x0];
                    for (int x = x0 + 1; x <= x1; ++x) {
                        lo = std::min(lo, row[x]);
                        hi = std::max(hi, row[x]);
                    }
                    const float flo = static_cast<float>(lo) * s.scale;
                    const float fhi = static_cast<float>(hi) * s.scale;
                    for (int bz = bz0; bz <= bz1; ++bz) {
                        for (int by = by0; by <= by1; ++by) {
                            const std::size_t i = static_cast<std::size_t>(bx) +
                                                  static_cast<std::size_t>(blocks_[0]) *
                                                      (static_cast<std::size_t>(by) +
                                                       static_cast<std::size_t>(blocks_[1]) * bz);
                            blockMin_[i] = std::min(blockMin_[i], flo);
                            blockMax_[i] = std::max(blockMax_[i], fhi);
                        }
                    }
                }
            }
        }
    }

    const Volume* source_ = nullptr;
    std::optional<Volume> resampled_;
    std::array<int, 3> blocks_{};
    std::vector<float> blockMin_;
    std::vector<float> blockMax_;
};

namespace {

// Everything one render needs, resolved from the parameters.
struct Frame {
    const RenderParams* params;
    Camera camera;
    double stepVoxels;
    float stepUm;
    glm::dvec3 spacing;
    double smallestSpacing;
    std::optional<ClassTable> table;  // density, Drebin
    std::vector<std::uint8_t> blockVisible;
    glm::dvec3 lightWorld;
};

// Opacity the classifier can give anywhere in a block (Levoy: by the gradient bound).
bool blockCanBeVisible(const ClassifierParams& c, const ClassTable* table, float lo, float hi) {
    if (table != nullptr) {
        return table->maxOpacity(lo, hi) > 0.0f;
    }
    // Levoy: |∇f| <= sqrt(3) (hi - lo) / 2 inside the block, so a surface can only show where
    // |f_v − f| <= r |∇f| for some f in [lo, hi].
    const float gradientBound = 0.8660254f * (hi - lo);
    if (gradientBound < c.levoy.gradientThreshold) {
        return false;
    }
    for (const auto& s : c.levoy.surfaces) {
        const float reach = static_cast<float>(s.width) * gradientBound;
        if (s.opacity > 0 && s.value >= lo - reach && s.value <= hi + reach) {
            return true;
        }
    }
    return false;
}

template <typename T>
std::uint64_t renderTile(const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s,
                         cv::Rect tile, cv::Mat& out) {
    const RenderParams& p = *f.params;
    const Volume& volume = prepared.volume();
    const auto& blocks = prepared.blocks();
    const glm::dvec3 boxMin(-0.5);
    const glm::dvec3 boxMax(volume.width() - 0.5, volume.height() - 0.5, volume.depth() - 0.5);
    const bool levoy = p.classifier.kind == ClassifierKind::Levoy;
    const bool shade = p.shading.enabled;
    const float ka = static_cast<float>(p.shading.ambient);
    const float kd = static_cast<float>(p.shading.diffuse);
    const float ks = static_cast<float>(p.shading.specular);
    const float exponent = static_cast<float>(p.shading.exponent);
    const float specularCutoff = p.shading.exponent > 0
                                     ? static_cast<float>(std::pow(1e-4, 1.0 / p.shading.exponent))
                                     : 0.0f;
    const float shadeThreshold = static_cast<float>(p.shading.gradientThreshold);
    const float termination = static_cast<float>(p.terminationTransmittance);
    const glm::vec3 light(f.lightWorld);
    const bool colourFromSlices = p.colourSource == ColourSource::Slices && volume.hasColour();
    const bool colourFromLabels = p.colourSource == ColourSource::Labels && volume.hasLabels();
    std::uint64_t samples = 0;

    for (int py = tile.y; py < tile.y + tile.height; ++py) {
        auto* row = out.ptr<cv::Vec4b>(py);
        for (int px = tile.x; px < tile.x + tile.width; ++px) {
            const Ray ray = f.camera.ray(px + 0.5, py + 0.5);
            // Index space: voxel centres at integers; the box spans [-0.5, n - 0.5].
            const glm::dvec3 o = ray.origin / f.spacing - 0.5;
            const glm::dvec3 d = ray.direction / f.spacing;
            double tNear = -1e300;
            double tFar = 1e300;
            for (int a = 0; a < 3; ++a) {
                if (std::abs(d[a]) < 1e-15) {
                    if (o[a] < boxMin[a] || o[a] > boxMax[a]) {
                        tNear = 1;
                        tFar = 0;
                    }
                    continue;
                }
                double t0 = (boxMin[a] - o[a]) / d[a];
                double t1 = (boxMax[a] - o[a]) / d[a];
                if (t0 > t1) {
                    std::swap(t0, t1);
                }
                tNear = std::max(tNear, t0);
                tFar = std::min(tFar, t1);
            }
            float cr = 0;
            float cg = 0;
            float cb = 0;
            float transmittance = 1;
            if (tNear <= tFar && tFar > 0) {
                // Samples on the lattice t = k · step, the same with or without skipping.
                const double dt = f.stepUm;
                const long kBegin = static_cast<long>(std::ceil(std::max(tNear, 0.0) / dt));
                const long kEnd = static_cast<long>(std::floor(tFar / dt));
                const glm::vec3 viewer(-ray.direction);
                for (long k = kBegin; k <= kEnd; ++k) {
                    const double t = static_cast<double>(k) * dt;
                    const float x = static_cast<float>(o.x + t * d.x);
                    const float y = static_cast<float>(o.y + t * d.y);
                    const float z = static_cast<float>(o.z + t * d.z);
                    const int bx =
                        std::clamp(static_cast<int>(std::floor(x)), 0, volume.width() - 1) >>
                        kBlockShift;
                    const int by =
                        std::clamp(static_cast<int>(std::floor(y)), 0, volume.height() - 1) >>
                        kBlockShift;
                    const int bz =
                        std::clamp(static_cast<int>(std::floor(z)), 0, volume.depth() - 1) >>
                        kBlockShift;
                    const std::size_t block = static_cast<std::size_t>(bx) +
                                              static_cast<std::size_t>(blocks[0]) *
                                                  (static_cast<std::size_t>(by) +
                                                   static_cast<std::size_t>(blocks[1]) * bz);
                    if (!f.blockVisible.empty() && f.blockVisible[block] == 0) {
                        // Jump to the last lattice sample still inside this block.
                        double exit = tFar;
                        const int cell[3] = {bx, by, bz};
                        for (int a = 0; a < 3; ++a) {
                            if (d[a] > 1e-15) {
                                exit = std::min(exit, ((cell[a] + 1) * kBlockSize - o[a]) / d[a]);
                            } else if (d[a] < -1e-15) {
                                exit = std::min(exit, (cell[a] * kBlockSize - o[a]) / d[a]);
                            }
                        }
                        const long last = static_cast<long>(std::floor(exit / dt)) - 1;
                        k = std::max(k, last);
                        continue;
                    }
                    ++samples;
                    const float value = s.trilinear(x, y, z);
                    Rgba c;
                    Vec3f g{0, 0, 0};
                    bool haveGradient = false;
                    if (levoy) {
                        g = s.gradient(x, y, z);
                        haveGradient = true;
                        const double magnitude = std::sqrt(g.x * g.x + g.y * g.y + g.z * g.z);
                        c = classifyLevoy(p.classifier.levoy, value, magnitude);
                        c.a = static_cast<float>(correctOpacity(c.a, f.stepVoxels));
                    } else {
                        c = f.table->lookup(value);
                    }
                    if (c.a <= 0.0f) {
                        continue;
                    }
                    if (colourFromSlices) {
                        const std::size_t i = s.nearest(x, y, z);
                        const std::uint8_t* rgb = volume.colourData() + 3 * i;
                        c.r = rgb[0] / 255.0f;
                        c.g = rgb[1] / 255.0f;
                        c.b = rgb[2] / 255.0f;
                    } else if (colourFromLabels) {
                        const std::size_t i = s.nearest(x, y, z);
                        const std::uint8_t label = volume.labelData()[i];
                        if (label != 0) {
                            const auto& colour = kLabelPalette[label % kLabelPalette.size()];
                            c.r = colour[0];
                            c.g = colour[1];
                            c.b = colour[2];
                        }
                    }
                    if (shade) {
                        float incident = static_cast<float>(p.shading.lightIntensity);
                        if (p.attenuation.enabled) {
                            const double distance =
                                f.camera.observerDistance(t) / f.smallestSpacing;
                            incident *= static_cast<float>(
                                std::exp(-distance * distance / p.attenuation.constant));
                        }
                        if (!haveGradient) {
                            g = s.gradient(x, y, z);
                        }
                        const float magnitude = std::sqrt(g.x * g.x + g.y * g.y + g.z * g.z);
                        float lit = ka + kd * incident;
                        float highlight = 0.0f;
                        if (magnitude >= shadeThreshold && magnitude > 0.0f) {
                            glm::vec3 n(-g.x / magnitude, -g.y / magnitude, -g.z / magnitude);
                            if (glm::dot(n, viewer) < 0.0f) {
                                n = -n;  // two-sided: boundaries shade the same from both sides
                            }
                            const float nl = glm::dot(n, light);
                            lit = ka + kd * incident * std::max(0.0f, nl);
                            const glm::vec3 reflected = 2.0f * nl * n - light;
                            const float rv = glm::dot(reflected, viewer);
                            // Below the cutoff (R·V)^n < 1e-4: not worth a pow.
                            highlight =
                                rv > specularCutoff ? ks * incident * std::pow(rv, exponent) : 0.0f;
                        }
                        c.r = c.r * lit + highlight;
                        c.g = c.g * lit + highlight;
                        c.b = c.b * lit + highlight;
                    }
                    const float w = transmittance * c.a;
                    cr += w * c.r;
                    cg += w * c.g;
                    cb += w * c.b;
                    transmittance *= 1.0f - c.a;
                    if (transmittance < termination) {
                        break;
                    }
                }
            }
            const auto& bg = p.background;
            const float bgWeight = transmittance * static_cast<float>(bg[3]);
            const auto toByte = [](float v) {
                return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
            };
            row[px] = cv::Vec4b(toByte(cr + bgWeight * static_cast<float>(bg[0])),
                                toByte(cg + bgWeight * static_cast<float>(bg[1])),
                                toByte(cb + bgWeight * static_cast<float>(bg[2])),
                                toByte(1.0f - transmittance + bgWeight));
        }
    }
    return samples;
}

}  // namespace

std::string_view colourSourceName(ColourSource source) {
    return kColourSourceNames.name(source);
}
Result<ColourSource> parseColourSource(std::string_view name) {
    return kColourSourceNames.parse(name, "render: colour source");
}

Status validate(const RenderParams& p) {
    if (p.width < 1 || p.width > 8192 || p.height < 1 || p.height > 8192) {
        return fail(ErrorCode::InvalidArgument,
                    "render: image size must be within 1..8192 px, got {}x{}", p.width, p.height);
    }
    if (!(p.stepVoxels >= 0.05 && p.stepVoxels <= 16)) {
        return fail(ErrorCode::InvalidArgument,
                    "render: step must be within [0.05, 16] voxels, got {}", p.stepVoxels);
    }
    if (auto ok = validate(p.camera); !ok) {
        return ok;
    }
    if (auto ok = validate(p.classifier); !ok) {
        return ok;
    }
    const auto& s = p.shading;
    for (double k : {s.ambient, s.diffuse, s.specular}) {
        if (!(k >= 0 && k <= 10)) {
            return fail(ErrorCode::InvalidArgument,
                        "render: ambient, diffuse and specular must be within [0, 10]");
        }
    }
    if (!(s.exponent >= 0 && s.exponent <= 1000) ||
        !(s.lightIntensity >= 0 && s.lightIntensity <= 100) || !(s.gradientThreshold >= 0)) {
        return fail(
            ErrorCode::InvalidArgument,
            "render: specular exponent within [0, 1000], light intensity within [0, 100] and "
            "gradient threshold >= 0 required");
    }
    const glm::dvec3 light(s.lightDirection[0], s.lightDirection[1], s.lightDirection[2]);
    if (!(glm::length(light) > 1e-9) || !std::isfinite(glm::length(light))) {
        return fail(ErrorCode::InvalidArgument,
                    "render: light direction must be a non-zero vector");
    }
    if (!(p.attenuation.constant > 0) || !std::isfinite(p.attenuation.constant)) {
        return fail(ErrorCode::InvalidArgument, "render: attenuation constant must be > 0, got {}",
                    p.attenuation.constant);
    }
    for (double c : p.background) {
        if (!(c >= 0 && c <= 1)) {
            return fail(ErrorCode::InvalidArgument,
                        "render: background components must be within [0, 1]");
        }
    }
    if (!(p.terminationTransmittance >= 0 && p.terminationTransmittance < 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "render: termination transmittance must be within [0, 1)");
    }
    if (p.threads < 0 || p.threads > 256) {
        return fail(ErrorCode::InvalidArgument, "render: threads must be within 0..256, got {}",
                    p.threads);
    }
    return {};
}

VolumeRenderer::VolumeRenderer(const Volume& volume)
    : prepared_(std::make_unique<PreparedVolume>(volume)) {}
VolumeRenderer::~VolumeRenderer() = default;
VolumeRenderer::VolumeRenderer(VolumeRenderer&&) noexcept = default;
VolumeRenderer& VolumeRenderer::operator=(VolumeRenderer&&) noexcept = default;

Result<cv::Mat> VolumeRenderer::render(const RenderParams& requested, RenderStats* stats) const {
    if (auto ok = validate(requested); !ok) {
        return tl::unexpected(ok.error());
    }
    const auto start = std::chrono::steady_clock::now();
    RenderParams p = requested;
    if (p.preview) {
        p.width = std::max(1, p.width / 2);
        p.height = std::max(1, p.height / 2);
        p.stepVoxels = std::min(16.0, p.stepVoxels * 2);
    }
    const Volume& v = prepared_->volume();
    const glm::dvec3 spacing(v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm());
    const glm::dvec3 extent = spacing * glm::dvec3(v.width(), v.height(), v.depth());
    Frame f{&p,      Camera(p.camera, extent, p.width, p.height), p.stepVoxels, 0.0f,
            spacing, std::min({spacing.x, spacing.y, spacing.z}), std::nullopt, {},
            {}};
    f.stepUm = static_cast<float>(p.stepVoxels * f.smallestSpacing);
    if (p.classifier.kind != ClassifierKind::Levoy) {
        f.table.emplace(p.classifier, p.stepVoxels);
    }
    const glm::dvec3 lightCamera = glm::normalize(glm::dvec3(
        p.shading.lightDirection[0], p.shading.lightDirection[1], p.shading.lightDirection[2]));
    f.lightWorld =
        glm::normalize(lightCamera.x * f.camera.right() + lightCamera.y * f.camera.down() +
                       lightCamera.z * f.camera.forward());
    if (p.emptySpaceSkipping) {
        const auto& b = prepared_->blocks();
        f.blockVisible.resize(static_cast<std::size_t>(b[0]) * b[1] * b[2]);
        for (std::size_t i = 0; i < f.blockVisible.size(); ++i) {
            f.blockVisible[i] = blockCanBeVisible(p.classifier, f.table ? &*f.table : nullptr,
                                                  prepared_->blockMin(i), prepared_->blockMax(i))
                                    ? 1
                                    : 0;
        }
    }

    cv::Mat image(p.height, p.width, CV_8UC4);
    const int tilesX = (p.width + kTile - 1) / kTile;
    const int tilesY = (p.height + kTile - 1) / kTile;
    std::vector<std::uint64_t> tileSamples(static_cast<std::size_t>(tilesX * tilesY), 0);
    const auto renderTiles = [&] {
        tbb::parallel_for(0, tilesX * tilesY, [&](int i) {
            const cv::Rect tile =
                cv::Rect((i % tilesX) * kTile, (i / tilesX) * kTile, kTile, kTile) &
                cv::Rect(0, 0, p.width, p.height);
            tileSamples[static_cast<std::size_t>(i)] =
                v.bits() == 16
                    ? renderTile(f, *prepared_, makeSampler<std::uint16_t>(v), tile, image)
                    : renderTile(f, *prepared_, makeSampler<std::uint8_t>(v), tile, image);
        });
    };
    if (p.threads == 0) {
        renderTiles();
    } else {
        tbb::task_arena arena(p.threads);
        arena.execute(renderTiles);
    }
    if (requested.preview) {
        cv::Mat full;
        cv::resize(image, full, cv::Size(requested.width, requested.height), 0, 0,
                   cv::INTER_LINEAR);
        image = full;
    }
    if (stats != nullptr) {
        stats->samples = std::accumulate(tileSamples.begin(), tileSamples.end(), std::uint64_t{0});
        stats->milliseconds =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                .count();
    }
    return image;
}

std::array<double, 3> volumeGradient(const Volume& volume, double x, double y, double z) {
    Vec3f g{};
    if (volume.bits() == 16) {
        g = makeSampler<std::uint16_t>(volume).gradient(
            static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    } else {
        g = makeSampler<std::uint8_t>(volume).gradient(static_cast<float>(x), static_cast<float>(y),
                                                       static_cast<float>(z));
    }
    return {g.x, g.y, g.z};
}

}  // namespace microvol::pipeline
