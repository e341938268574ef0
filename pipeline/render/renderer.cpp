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
#include "pipeline/render/phong.h"
#include "pipeline/render/sample_batch.h"
#include "pipeline/render/sampler.h"

namespace microvol::pipeline {

namespace {

using render_detail::BatchProbe;
using render_detail::FloatN;
using render_detail::IntN;
using render_detail::kLanes;
using render_detail::laneWise;
using render_detail::makeSampler;
using render_detail::Phong;
using render_detail::SampleBatch;
using render_detail::Sampler;
using render_detail::splat;
using render_detail::Vec3f;

constexpr EnumNames kColourSourceNames{std::array<std::pair<ColourSource, std::string_view>, 3>{{
    {ColourSource::Classifier, "classifier"},
    {ColourSource::Slices, "slices"},
    {ColourSource::Labels, "labels"},
}}};

constexpr int kBlockShift = 3;  // 8³-voxel blocks for empty-space skipping
constexpr int kBlockSize = 1 << kBlockShift;
// Macro blocks of 4³ blocks: a ray crosses empty glass in one jump per 32 voxels, not per 8.
constexpr int kMacroShift = 2;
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
    std::optional<ClassTable> table;         // density, Drebin
    std::vector<std::uint8_t> blockVisible;  // per block: 1 if the classifier can show it
    std::optional<Phong> phong;              // with shading
    bool colourFromSlices = false;
    bool colourFromLabels = false;
    std::vector<std::uint8_t> macroVisible{};  // per macro block: 1 if any of its blocks is
    std::array<int, 3> macroBlocks{};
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

// Where a ray meets the volume's box [-0.5, n - 0.5]³ (index space): tNear > tFar if it misses.
void clipToBox(const glm::dvec3& o, const glm::dvec3& d, const glm::dvec3& boxMax, double& tNear,
               double& tFar) {
    tNear = -1e300;
    tFar = 1e300;
    for (int a = 0; a < 3; ++a) {
        if (std::abs(d[a]) < 1e-15) {
            if (o[a] < -0.5 || o[a] > boxMax[a]) {
                tNear = 1;
                tFar = 0;
            }
            continue;
        }
        double t0 = (-0.5 - o[a]) / d[a];
        double t1 = (boxMax[a] - o[a]) / d[a];
        if (t0 > t1) {
            std::swap(t0, t1);
        }
        tNear = std::max(tNear, t0);
        tFar = std::min(tFar, t1);
    }
}

// Colour of a sample from the sections or the label palette, where the frame asks for it.
void colourFromVolume(const Frame& f, const Volume& volume, std::size_t voxel, Rgba& c) {
    if (f.colourFromSlices) {
        const std::uint8_t* rgb = volume.colourData() + 3 * voxel;
        c.r = rgb[0] / 255.0f;
        c.g = rgb[1] / 255.0f;
        c.b = rgb[2] / 255.0f;
    } else if (f.colourFromLabels) {
        const std::uint8_t label = volume.labelData()[voxel];
        if (label != 0) {
            const auto& colour = kLabelPalette[label % kLabelPalette.size()];
            c.r = colour[0];
            c.g = colour[1];
            c.b = colour[2];
        }
    }
}

// Whether any of the first `count` lanes is set.
bool laneAny(const IntN& mask, int count) {
    for (int l = 0; l < count; ++l) {
        if (mask[l] != 0) {
            return true;
        }
    }
    return false;
}

// How many of a window's samples, from its first, lie in blocks that can be visible, and the
// invisible (macro) block of the first that does not: its coordinates in units of `size` voxels.
struct VisiblePrefix {
    int count;
    std::array<int, 3> invisibleBlock;
    int size;
};

// `window` (<= kLanes) consecutive lattice samples in `probe`'s lanes (the rest repeat the last).
template <typename T>
VisiblePrefix visiblePrefix(const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s,
                            const SampleBatch& probe, int window) {
    // Each sample's cell as BatchProbe finds it (clamped, truncated), then its block.
    const auto blockOf = [&](int axis, int n) {
        FloatN v = probe.positions(axis);
        v = v < 0.0f ? splat(0.0f) : v;
        v = v > static_cast<float>(n - 1) ? splat(static_cast<float>(n - 1)) : v;
        return __builtin_convertvector(v, IntN) >> kBlockShift;
    };
    const IntN bx = blockOf(0, s.nx);
    const IntN by = blockOf(1, s.ny);
    const IntN bz = blockOf(2, s.nz);
    const auto& blocks = prepared.blocks();
    const IntN index = bx + blocks[0] * (by + blocks[1] * bz);
    const IntN mx = bx >> kMacroShift;
    const IntN my = by >> kMacroShift;
    const IntN mz = bz >> kMacroShift;
    const IntN macro = mx + f.macroBlocks[0] * (my + f.macroBlocks[1] * mz);
    for (int l = 0; l < window; ++l) {
        if (f.macroVisible[static_cast<std::size_t>(macro[l])] == 0) {
            return {l, {mx[l], my[l], mz[l]}, kBlockSize << kMacroShift};
        }
        if (f.blockVisible[static_cast<std::size_t>(index[l])] == 0) {
            return {l, {bx[l], by[l], bz[l]}, kBlockSize};
        }
    }
    return {window, {}, 0};
}

// One ray's colour so far, composited front to back (eq. 8).
struct RayColour {
    float r = 0;
    float g = 0;
    float b = 0;
    float transmittance = 1;
};

// Classifies, lights and composites one batch of samples in ray order; false once the ray is
// opaque enough to stop.
template <typename T>
bool compositeBatch(const Frame& f, const Volume& volume, const Sampler<T>& s,
                    const SampleBatch& batch, const glm::vec3& viewer, RayColour& ray) {
    const RenderParams& p = *f.params;
    const bool levoy = p.classifier.kind == ClassifierKind::Levoy;
    const BatchProbe<T> probe(s, batch);
    const FloatN& value = probe.value();
    FloatN gx{};
    FloatN gy{};
    FloatN gz{};
    if (levoy) {
        probe.gradient(gx, gy, gz);
    }
    FloatN r;
    FloatN g;
    FloatN b;
    FloatN a;
    if (levoy) {
        std::array<Rgba, render_detail::kLanes> c;
        for (int l = 0; l < batch.count; ++l) {
            const double magnitude = std::sqrt(gx[l] * gx[l] + gy[l] * gy[l] + gz[l] * gz[l]);
            c[l] = classifyLevoy(p.classifier.levoy, value[l], magnitude);
            c[l].a = static_cast<float>(correctOpacity(c[l].a, f.stepVoxels));
        }
        r = laneWise<FloatN>([&](int l) { return c[l].r; });
        g = laneWise<FloatN>([&](int l) { return c[l].g; });
        b = laneWise<FloatN>([&](int l) { return c[l].b; });
        a = laneWise<FloatN>([&](int l) { return c[l].a; });
        if (!laneAny(a > 0.0f, batch.count)) {
            return true;
        }
    } else {
        // ClassTable::lookup for every lane.
        const FloatN x = (value < 0.0f ? splat(0.0f) : (value > 255.0f ? splat(255.0f) : value)) *
                         static_cast<float>(ClassTable::kLevelSteps);
        IntN i = __builtin_convertvector(x, IntN);
        i = i > ClassTable::kEntries - 2 ? IntN{} + (ClassTable::kEntries - 2) : i;
        const FloatN w = x - __builtin_convertvector(i, FloatN);
        const ClassTable& table = *f.table;
        const auto channel = [&](float Rgba::*member) {
            const FloatN lo = laneWise<FloatN>([&](int l) { return table.entry(i[l]).*member; });
            const FloatN hi =
                laneWise<FloatN>([&](int l) { return table.entry(i[l] + 1).*member; });
            return lo + w * (hi - lo);
        };
        a = channel(&Rgba::a);
        if (!laneAny(a > 0.0f, batch.count)) {
            return true;
        }
        r = channel(&Rgba::r);
        g = channel(&Rgba::g);
        b = channel(&Rgba::b);
    }
    if (f.colourFromSlices || f.colourFromLabels) {
        std::array<Rgba, render_detail::kLanes> c;
        for (int l = 0; l < kLanes; ++l) {
            c[l] = {r[l], g[l], b[l], a[l]};
            if (l < batch.count && c[l].a > 0.0f) {
                colourFromVolume(
                    f, volume,
                    s.nearest(batch.position(0, l), batch.position(1, l), batch.position(2, l)),
                    c[l]);
            }
        }
        r = laneWise<FloatN>([&](int l) { return c[l].r; });
        g = laneWise<FloatN>([&](int l) { return c[l].g; });
        b = laneWise<FloatN>([&](int l) { return c[l].b; });
    }
    if (p.shading.enabled) {
        const float intensity = static_cast<float>(p.shading.lightIntensity);
        FloatN incident = splat(intensity);
        if (p.attenuation.enabled) {
            incident = laneWise<FloatN>([&](int l) {
                const double t = static_cast<double>(batch.k[static_cast<std::size_t>(l)]) *
                                 static_cast<double>(f.stepUm);
                const double distance = f.camera.observerDistance(t) / f.smallestSpacing;
                return intensity *
                       static_cast<float>(std::exp(-distance * distance / p.attenuation.constant));
            });
        }
        if (!levoy) {
            probe.gradient(gx, gy, gz);
        }
        f.phong->apply(r, g, b, gx, gy, gz, viewer, incident);
    }
    const float termination = static_cast<float>(p.terminationTransmittance);
    for (int l = 0; l < batch.count; ++l) {
        if (a[l] <= 0.0f) {
            continue;
        }
        const float w = ray.transmittance * a[l];
        ray.r += w * r[l];
        ray.g += w * g[l];
        ray.b += w * b[l];
        ray.transmittance *= 1.0f - a[l];
        if (ray.transmittance < termination) {
            return false;
        }
    }
    return true;
}

template <typename T>
std::uint64_t renderTile(const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s,
                         cv::Rect tile, cv::Mat& out) {
    const RenderParams& p = *f.params;
    const Volume& volume = prepared.volume();
    const glm::dvec3 boxMax(volume.width() - 0.5, volume.height() - 0.5, volume.depth() - 0.5);
    const bool skipping = !f.blockVisible.empty();
    std::uint64_t samples = 0;

    for (int py = tile.y; py < tile.y + tile.height; ++py) {
        auto* row = out.ptr<cv::Vec4b>(py);
        for (int px = tile.x; px < tile.x + tile.width; ++px) {
            const Ray ray = f.camera.ray(px + 0.5, py + 0.5);
            // Index space: voxel centres at integers.
            const glm::dvec3 o = ray.origin / f.spacing - 0.5;
            const glm::dvec3 d = ray.direction / f.spacing;
            double tNear = 0;
            double tFar = 0;
            clipToBox(o, d, boxMax, tNear, tFar);
            RayColour colour;
            if (tNear <= tFar && tFar > 0) {
                // Samples on the lattice t = k · step, the same with or without skipping; each
                // position computed from k alone, so skipping cannot shift later samples.
                const double dt = f.stepUm;
                const long kBegin = static_cast<long>(std::ceil(std::max(tNear, 0.0) / dt));
                const long kEnd = static_cast<long>(std::floor(tFar / dt));
                const glm::vec3 viewer(-ray.direction);
                const glm::vec3 of(o);
                const glm::vec3 step(d * dt);
                SampleBatch batch{{of.x, of.y, of.z}, {step.x, step.y, step.z}};
                bool going = true;
                long k = kBegin;
                while (k <= kEnd && going) {
                    // The next window of lattice samples: its visible prefix goes to the batch;
                    // a sample in an invisible block jumps past that block.
                    const int window = static_cast<int>(std::min<long>(kLanes, kEnd - k + 1));
                    SampleBatch probe{{of.x, of.y, of.z}, {step.x, step.y, step.z}};
                    probe.append(k, window);
                    probe.pad();
                    const VisiblePrefix prefix = skipping
                                                     ? visiblePrefix(f, prepared, s, probe, window)
                                                     : VisiblePrefix{window, {}, 0};
                    for (int done = 0; done < prefix.count && going;) {
                        const int n = std::min(prefix.count - done, kLanes - batch.count);
                        batch.append(k + done, n);
                        done += n;
                        if (batch.full()) {
                            samples += static_cast<std::uint64_t>(batch.count);
                            going = compositeBatch(f, volume, s, batch, viewer, colour);
                            batch.clear();
                        }
                    }
                    k += prefix.count;
                    if (prefix.count < window) {
                        // Past the last lattice sample still inside the invisible block.
                        double exit = tFar;
                        const int size = prefix.size;
                        for (int a = 0; a < 3; ++a) {
                            const int cell = prefix.invisibleBlock[static_cast<std::size_t>(a)];
                            if (d[a] > 1e-15) {
                                exit = std::min(exit, ((cell + 1) * size - o[a]) / d[a]);
                            } else if (d[a] < -1e-15) {
                                exit = std::min(exit, (cell * size - o[a]) / d[a]);
                            }
                        }
                        k = std::max(k, static_cast<long>(std::floor(exit / dt)) - 1) + 1;
                    }
                }
                if (going && batch.count > 0) {
                    samples += static_cast<std::uint64_t>(batch.count);
                    batch.pad();
                    compositeBatch(f, volume, s, batch, viewer, colour);
                }
            }
            const auto& bg = p.background;
            const float bgWeight = colour.transmittance * static_cast<float>(bg[3]);
            const auto toByte = [](float v) {
                return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f));
            };
            row[px] = cv::Vec4b(toByte(colour.r + bgWeight * static_cast<float>(bg[0])),
                                toByte(colour.g + bgWeight * static_cast<float>(bg[1])),
                                toByte(colour.b + bgWeight * static_cast<float>(bg[2])),
                                toByte(1.0f - colour.transmittance + bgWeight));
        }
    }
    return samples;
}

// The tile loop built twice: for the baseline ISA and, on x86-64, for AVX2/FMA (x86-64-v3,
// where the 8-lane vectors are one register each); `flatten` pulls every helper into each build.
// render() picks one per call, so tests can compare them on any machine that has AVX2.
template <typename T>
[[gnu::flatten]] std::uint64_t renderTileBaseline(const Frame& f, const PreparedVolume& prepared,
                                                  const Sampler<T>& s, cv::Rect tile,
                                                  cv::Mat& out) {
    return renderTile(f, prepared, s, tile, out);
}
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
template <typename T>
[[gnu::flatten, gnu::target("arch=x86-64-v3")]] std::uint64_t renderTileAvx2(
    const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s, cv::Rect tile,
    cv::Mat& out) {
    return renderTile(f, prepared, s, tile, out);
}
bool cpuHasAvx2() {
    static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    return has;
}
#else
template <typename T>
std::uint64_t renderTileAvx2(const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s,
                             cv::Rect tile, cv::Mat& out) {
    return renderTile(f, prepared, s, tile, out);
}
bool cpuHasAvx2() {
    return false;
}
#endif

template <typename T>
std::uint64_t renderTileOn(bool avx2, const Frame& f, const PreparedVolume& prepared,
                           const Sampler<T>& s, cv::Rect tile, cv::Mat& out) {
    return avx2 ? renderTileAvx2(f, prepared, s, tile, out)
                : renderTileBaseline(f, prepared, s, tile, out);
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
    Frame f{&p,          Camera(p.camera, extent, p.width, p.height), p.stepVoxels, 0.0f,
            spacing,     std::min({spacing.x, spacing.y, spacing.z}), std::nullopt, {},
            std::nullopt};
    f.stepUm = static_cast<float>(p.stepVoxels * f.smallestSpacing);
    if (p.classifier.kind != ClassifierKind::Levoy) {
        f.table.emplace(p.classifier, p.stepVoxels);
    }
    const glm::dvec3 lightCamera = glm::normalize(glm::dvec3(
        p.shading.lightDirection[0], p.shading.lightDirection[1], p.shading.lightDirection[2]));
    if (p.shading.enabled) {
        f.phong.emplace(p.shading, glm::vec3(glm::normalize(lightCamera.x * f.camera.right() +
                                                            lightCamera.y * f.camera.down() +
                                                            lightCamera.z * f.camera.forward())));
    }
    f.colourFromSlices = p.colourSource == ColourSource::Slices && v.hasColour();
    f.colourFromLabels = p.colourSource == ColourSource::Labels && v.hasLabels();
    if (p.emptySpaceSkipping) {
        const auto& b = prepared_->blocks();
        f.blockVisible.resize(static_cast<std::size_t>(b[0]) * b[1] * b[2]);
        for (std::size_t i = 0; i < f.blockVisible.size(); ++i) {
            f.blockVisible[i] = blockCanBeVisible(p.classifier, f.table ? &*f.table : nullptr,
                                                  prepared_->blockMin(i), prepared_->blockMax(i))
                                    ? 1
                                    : 0;
        }
        for (int a = 0; a < 3; ++a) {
            f.macroBlocks[static_cast<std::size_t>(a)] =
                (b[static_cast<std::size_t>(a)] + (1 << kMacroShift) - 1) >> kMacroShift;
        }
        f.macroVisible.assign(
            static_cast<std::size_t>(f.macroBlocks[0]) * f.macroBlocks[1] * f.macroBlocks[2], 0);
        for (int z = 0; z < b[2]; ++z) {
            for (int y = 0; y < b[1]; ++y) {
                for (int x = 0; x < b[0]; ++x) {
                    const std::size_t block =
                        static_cast<std::size_t>(x) +
                        static_cast<std::size_t>(b[0]) *
                            (static_cast<std::size_t>(y) + static_cast<std::size_t>(b[1]) * z);
                    const std::size_t macro =
                        static_cast<std::size_t>(x >> kMacroShift) +
                        static_cast<std::size_t>(f.macroBlocks[0]) *
                            (static_cast<std::size_t>(y >> kMacroShift) +
                             static_cast<std::size_t>(f.macroBlocks[1]) * (z >> kMacroShift));
                    f.macroVisible[macro] |= f.blockVisible[block];
                }
            }
        }
    }

    cv::Mat image(p.height, p.width, CV_8UC4);
    const int tilesX = (p.width + kTile - 1) / kTile;
    const int tilesY = (p.height + kTile - 1) / kTile;
    std::vector<std::uint64_t> tileSamples(static_cast<std::size_t>(tilesX * tilesY), 0);
    const bool avx2 = p.wideVectors && cpuHasAvx2();
    const auto renderTiles = [&] {
        tbb::parallel_for(0, tilesX * tilesY, [&](int i) {
            const cv::Rect tile =
                cv::Rect((i % tilesX) * kTile, (i / tilesX) * kTile, kTile, kTile) &
                cv::Rect(0, 0, p.width, p.height);
            tileSamples[static_cast<std::size_t>(i)] =
                v.bits() == 16
                    ? renderTileOn(avx2, f, *prepared_, makeSampler<std::uint16_t>(v), tile, image)
                    : renderTileOn(avx2, f, *prepared_, makeSampler<std::uint8_t>(v), tile, image);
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
    SampleBatch batch{{static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)},
                      {0.0f, 0.0f, 0.0f}};
    batch.add(0);
    batch.pad();
    FloatN gx{};
    FloatN gy{};
    FloatN gz{};
    if (volume.bits() == 16) {
        BatchProbe<std::uint16_t>(makeSampler<std::uint16_t>(volume), batch).gradient(gx, gy, gz);
    } else {
        BatchProbe<std::uint8_t>(makeSampler<std::uint8_t>(volume), batch).gradient(gx, gy, gz);
    }
    return {gx[0], gy[0], gz[0]};
}

}  // namespace microvol::pipeline
