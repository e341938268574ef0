#include "pipeline/render/renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <glm/geometric.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/render/empty_space.h"
#include "pipeline/render/phong.h"
#include "pipeline/render/sample_batch.h"
#include "pipeline/render/sampler.h"
#include "pipeline/volume/label_colours.h"

namespace microvol::pipeline {

namespace {

using render_detail::BatchProbe;
using render_detail::BlockGrid;
using render_detail::BlockRanges;
using render_detail::BlockWalk;
using render_detail::Float4;
using render_detail::FloatN;
using render_detail::Footprint;
using render_detail::IntN;
using render_detail::kLanes;
using render_detail::laneWise;
using render_detail::makeSampler;
using render_detail::Phong;
using render_detail::RangeVisibility;
using render_detail::SampleBatch;
using render_detail::Sampler;
using render_detail::SkipField;
using render_detail::splat;
using render_detail::Vec3f;

constexpr EnumNames kColourSourceNames{std::array<std::pair<ColourSource, std::string_view>, 4>{{
    {ColourSource::Classifier, "classifier"},
    {ColourSource::Slices, "slices"},
    {ColourSource::Labels, "labels"},
    {ColourSource::Zones, "zones"},
}}};

constexpr int kTile = 16;

}  // namespace

// A skip field and the classifier setting it was made for.
struct SkipCache {
    Footprint footprint = Footprint::Value;
    RangeVisibility visibility;
    std::shared_ptr<const SkipField> field;
};

// What every render of one volume shares: the uniform-z voxels, their block ranges and the skip
// field of the classifier used last (an orbit of renders reuses it).
class PreparedVolume {
  public:
    // Keeps a reference to `source`, which must outlive this object. With `base` (the block
    // ranges of an earlier version of the stack, unchanged[z] saying which slices it shares, and
    // that version's skip field): only what differs is computed (empty_space.h).
    PreparedVolume(const Volume& source, std::shared_ptr<const BlockRanges> base,
                   const std::vector<bool>& unchanged, SkipCache baseSkip)
        : source_(&source),
          resampled_(source.uniformZ() ? std::nullopt
                                       : std::optional<Volume>(resampledToUniformZ(source))),
          ranges_(base && !resampled_ && base->reusableFor(volume())
                      ? std::make_shared<const BlockRanges>(volume(), *base, unchanged)
                      : std::make_shared<const BlockRanges>(volume())),
          planes8_(volume().bits() == 8
                       ? render_detail::samplerPlanes<std::uint8_t>(volume().planes().density)
                       : std::vector<const std::uint8_t*>{}),
          planes16_(volume().bits() == 16
                        ? render_detail::samplerPlanes<std::uint16_t>(volume().planes().density)
                        : std::vector<const std::uint16_t*>{}) {
        if (base && ranges_->firstRecomputedLayer() > 0) {
            baseSkip_ = std::move(baseSkip);  // its lower layers still hold
        }
    }

    const Volume& volume() const { return resampled_ ? *resampled_ : *source_; }
    const BlockGrid& grid() const { return ranges_->grid(); }
    const std::shared_ptr<const BlockRanges>& ranges() const { return ranges_; }
    // The density samplers' plane tables (the one of the volume's sample size).
    Sampler<std::uint8_t> sampler8() const { return makeSampler(volume(), planes8_); }
    Sampler<std::uint16_t> sampler16() const { return makeSampler(volume(), planes16_); }

    // The skip field for ranges that `visible` marks; computed once per classifier setting
    // (from the earlier version's field where it was made for the same setting).
    std::shared_ptr<const SkipField> skipField(Footprint footprint,
                                               const RangeVisibility& visible) const {
        const std::lock_guard lock(skipMutex_);
        if (!skip_.field || skip_.footprint != footprint || skip_.visibility != visible) {
            const bool incremental = baseSkip_.field && baseSkip_.footprint == footprint &&
                                     baseSkip_.visibility == visible;
            skip_.field = incremental
                              ? std::make_shared<const SkipField>(*ranges_, footprint, visible,
                                                                  *baseSkip_.field)
                              : std::make_shared<const SkipField>(*ranges_, footprint, visible);
            skip_.footprint = footprint;
            skip_.visibility = visible;
            baseSkip_ = {};
        }
        return skip_.field;
    }
    // The skip field made last, for a later version's preparation.
    SkipCache lastSkip() const {
        const std::lock_guard lock(skipMutex_);
        return skip_;
    }

  private:
    const Volume* source_ = nullptr;
    std::optional<Volume> resampled_;
    std::shared_ptr<const BlockRanges> ranges_;
    std::vector<const std::uint8_t*> planes8_;
    std::vector<const std::uint16_t*> planes16_;
    mutable std::mutex skipMutex_;
    mutable SkipCache skip_;
    mutable SkipCache baseSkip_;  // the earlier version's, until a field is made here
};

// A renderer's volume and, until it is prepared, what its preparation starts from.
struct VolumeRenderer::State {
    const Volume* volume = nullptr;
    mutable std::mutex mutex;
    std::unique_ptr<PreparedVolume> prepared;  // set once, under `mutex`
    // The last prepared earlier version's block ranges and skip field, and which slices this
    // volume shares with that version.
    std::shared_ptr<const BlockRanges> baseRanges;
    SkipCache baseSkip;
    std::vector<bool> unchanged;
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
    std::optional<Phong> phong;       // with shading
    // Colour from the sections: their RGB planes, by z; empty otherwise.
    std::vector<const std::uint8_t*> colours{};
    // Colour by a label channel: its planes, by z (empty otherwise), and each label's colour
    // (label_colours.h).
    std::vector<const std::uint8_t*> labels{};
    std::array<std::array<float, 3>, 256> labelColours{};
    std::shared_ptr<const SkipField> skip{};  // with empty-space skipping
};

// Whether the classifier can give a sample whose voxels lie in [lo, hi] any opacity (Levoy: by
// the gradient bound). Monotone: a wider range is never less visible.
bool rangeCanBeVisible(const ClassifierParams& c, const ClassTable* table, float lo, float hi) {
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

// Every gray range's visibility (empty_space.h), from the monotone test above.
RangeVisibility rangeVisibility(const ClassifierParams& c, const ClassTable* table) {
    RangeVisibility visible(256 * 256, 0);
    for (int lo = 0; lo < 256; ++lo) {
        for (int hi = lo; hi < 256; ++hi) {
            if (rangeCanBeVisible(c, table, static_cast<float>(lo), static_cast<float>(hi))) {
                std::fill(visible.begin() + lo * 256 + hi, visible.begin() + lo * 256 + 256, 1);
                break;
            }
        }
    }
    return visible;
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
void colourFromVolume(const Frame& f, render_detail::VoxelIndex voxel, Rgba& c) {
    const auto z = static_cast<std::size_t>(voxel.z);
    if (!f.colours.empty()) {
        const std::uint8_t* rgb = f.colours[z] + 3 * voxel.offset;
        c.r = rgb[0] / 255.0f;
        c.g = rgb[1] / 255.0f;
        c.b = rgb[2] / 255.0f;
    } else if (!f.labels.empty()) {
        const std::uint8_t label = f.labels[z][voxel.offset];
        if (label != 0) {
            const auto& colour = f.labelColours[label];
            c.r = colour[0];
            c.g = colour[1];
            c.b = colour[2];
        }
    }
}

// One ray's colour so far, composited front to back (eq. 8). The colour is kept per lane (the
// sum of each lane's contributions over the batches so far) and summed once the ray ends.
struct RayColour {
    FloatN r{};
    FloatN g{};
    FloatN b{};
    float transmittance = 1;

    float red() const { return render_detail::laneSum(r); }
    float green() const { return render_detail::laneSum(g); }
    float blue() const { return render_detail::laneSum(b); }
};

// Classifies, lights and composites one batch of samples in ray order; false once the ray is
// opaque enough to stop.
template <typename T>
bool compositeBatch(const Frame& f, const Sampler<T>& s, const SampleBatch& batch,
                    const glm::vec3& viewer, RayColour& ray) {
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
        // Every lane (padding lanes repeat the last sample), so no lane is left undefined.
        std::array<Rgba, render_detail::kLanes> c;
        for (int l = 0; l < kLanes; ++l) {
            const double magnitude = std::sqrt(gx[l] * gx[l] + gy[l] * gy[l] + gz[l] * gz[l]);
            c[l] = classifyLevoy(p.classifier.levoy, value[l], magnitude);
            c[l].a = static_cast<float>(correctOpacity(c[l].a, f.stepVoxels));
        }
        r = laneWise<FloatN>([&](int l) { return c[l].r; });
        g = laneWise<FloatN>([&](int l) { return c[l].g; });
        b = laneWise<FloatN>([&](int l) { return c[l].b; });
        a = laneWise<FloatN>([&](int l) { return c[l].a; });
        if (!render_detail::anyLane(a > 0.0f)) {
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
        static_assert(sizeof(Rgba) == sizeof(Float4));
        Float4 below[kLanes];
        Float4 above[kLanes];
        for (int l = 0; l < kLanes; ++l) {
            std::memcpy(&below[l], &table.entry(i[l]), sizeof(Float4));
            std::memcpy(&above[l], &table.entry(i[l] + 1), sizeof(Float4));
        }
        FloatN lo[4];
        FloatN hi[4];
        render_detail::transposeQuads(below, lo);
        render_detail::transposeQuads(above, hi);
        a = render_detail::lerpN(lo[3], hi[3], w);
        // Padding lanes repeat the last sample, so they change nothing here.
        if (!render_detail::anyLane(a > 0.0f)) {
            return true;
        }
        r = render_detail::lerpN(lo[0], hi[0], w);
        g = render_detail::lerpN(lo[1], hi[1], w);
        b = render_detail::lerpN(lo[2], hi[2], w);
    }
    if (!f.colours.empty() || !f.labels.empty()) {
        std::array<Rgba, render_detail::kLanes> c;
        for (int l = 0; l < kLanes; ++l) {
            c[l] = {r[l], g[l], b[l], a[l]};
            if (l < batch.count && c[l].a > 0.0f) {
                colourFromVolume(
                    f, s.nearest(batch.position(0, l), batch.position(1, l), batch.position(2, l)),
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
    // Eq. 8 for the lanes in order, vectorised: the transmittance in front of lane l is the
    // ray's times the product of (1 − a) over the lanes before it. The ray stops after the first
    // sample that takes it below the termination transmittance, so a lane counts only while the
    // transmittance in front of it is still above (it never rises along the ray). A transparent
    // sample adds exactly nothing and keeps the transmittance: no branch at tissue borders.
    const float termination = static_cast<float>(p.terminationTransmittance);
    const FloatN through = splat(1.0f) - a;
    const FloatN before = ray.transmittance * render_detail::exclusiveProduct(through);
    const FloatN lane{0, 1, 2, 3, 4, 5, 6, 7};
    const IntN counts = (before >= termination) & (lane < static_cast<float>(batch.count));
    const FloatN w = counts != 0 ? before * a : splat(0.0f);
    ray.r += w * r;
    ray.g += w * g;
    ray.b += w * b;
    // The transmittance behind the last lane counted: the smallest of those lanes'.
    ray.transmittance =
        render_detail::laneMin(counts != 0 ? before * through : splat(ray.transmittance));
    return ray.transmittance >= termination;
}

template <typename T>
std::uint64_t renderTile(const Frame& f, const PreparedVolume& prepared, const Sampler<T>& s,
                         cv::Rect tile, cv::Mat& out) {
    const RenderParams& p = *f.params;
    const Volume& volume = prepared.volume();
    const glm::dvec3 boxMax(volume.width() - 0.5, volume.height() - 0.5, volume.depth() - 0.5);
    const std::array<int, 3> size{volume.width(), volume.height(), volume.depth()};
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
                const glm::dvec3 stepExact = d * dt;
                const BlockWalk walk(prepared.grid(), size, batch.origin, batch.step,
                                     {o.x, o.y, o.z}, {stepExact.x, stepExact.y, stepExact.z});
                bool going = true;
                long k = kBegin;
                while (k <= kEnd && going) {
                    // A run of samples to evaluate: to the end of the ray or, with skipping,
                    // through the cube of visible blocks around the next sample; a cube of
                    // transparent blocks is jumped instead.
                    long last = kEnd;
                    if (f.skip) {
                        const auto b = walk.blockOf(k);
                        const long inside =
                            walk.lastInside(b, f.skip->distance(b[0], b[1], b[2]) - 1, kEnd);
                        if (!f.skip->visible(b[0], b[1], b[2])) {
                            k = std::max(k, inside) + 1;
                            continue;
                        }
                        last = std::max(k, inside);
                    }
                    while (k <= last && going) {
                        const int n =
                            static_cast<int>(std::min<long>(last - k + 1, kLanes - batch.count));
                        batch.append(k, n);
                        k += n;
                        if (batch.full()) {
                            samples += static_cast<std::uint64_t>(batch.count);
                            going = compositeBatch(f, s, batch, viewer, colour);
                            batch.clear();
                        }
                    }
                }
                if (going && batch.count > 0) {
                    samples += static_cast<std::uint64_t>(batch.count);
                    batch.pad();
                    compositeBatch(f, s, batch, viewer, colour);
                }
            }
            const auto& bg = p.background;
            const float bgWeight = colour.transmittance * static_cast<float>(bg[3]);
            const auto toByte = [](float v) {
                // std::lround of a value in [0, 255] (half away from zero), without the libm call:
                // the float plus 0.5 is exact in double, and truncation is the floor here.
                const float scaled = std::clamp(v, 0.0f, 1.0f) * 255.0f;
                return static_cast<std::uint8_t>(static_cast<double>(scaled) + 0.5);
            };
            row[px] = cv::Vec4b(toByte(colour.red() + bgWeight * static_cast<float>(bg[0])),
                                toByte(colour.green() + bgWeight * static_cast<float>(bg[1])),
                                toByte(colour.blue() + bgWeight * static_cast<float>(bg[2])),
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
    return {};
}

Status validate(const RenderSchedule& s) {
    if (s.threads < 0 || s.threads > 256) {
        return fail(ErrorCode::InvalidArgument, "render: threads must be within 0..256, got {}",
                    s.threads);
    }
    return {};
}

VolumeRenderer::VolumeRenderer(const Volume& volume) : state_(std::make_unique<State>()) {
    state_->volume = &volume;
    prepare();
}

VolumeRenderer::VolumeRenderer(const Volume& volume, const VolumeRenderer& previous,
                               std::vector<bool> unchanged)
    : state_(std::make_unique<State>()) {
    state_->volume = &volume;
    const State& before = *previous.state_;
    const std::lock_guard lock(before.mutex);
    if (before.prepared) {
        state_->baseRanges = before.prepared->ranges();
        state_->baseSkip = before.prepared->lastSkip();
        state_->unchanged = std::move(unchanged);
        return;
    }
    // Not prepared (nothing rendered it): start from what it would have started from; a slice
    // is unchanged since then only if unchanged in both steps.
    state_->baseRanges = before.baseRanges;
    state_->baseSkip = before.baseSkip;
    state_->unchanged.assign(std::min(unchanged.size(), before.unchanged.size()), false);
    for (std::size_t z = 0; z < state_->unchanged.size(); ++z) {
        state_->unchanged[z] = unchanged[z] && before.unchanged[z];
    }
}

VolumeRenderer::~VolumeRenderer() = default;
VolumeRenderer::VolumeRenderer(VolumeRenderer&&) noexcept = default;
VolumeRenderer& VolumeRenderer::operator=(VolumeRenderer&&) noexcept = default;

namespace {

// A preview renders half the resolution with twice the step (scaled up afterwards).
RenderParams asRendered(const RenderParams& requested) {
    RenderParams p = requested;
    if (p.preview) {
        p.width = std::max(1, p.width / 2);
        p.height = std::max(1, p.height / 2);
        p.stepVoxels = std::min(16.0, p.stepVoxels * 2);
    }
    return p;
}

}  // namespace

void VolumeRenderer::prepare() const {
    (void)prepared();
}

const PreparedVolume& VolumeRenderer::prepared() const {
    State& s = *state_;
    const std::lock_guard lock(s.mutex);
    if (!s.prepared) {
        s.prepared = std::make_unique<PreparedVolume>(*s.volume, std::move(s.baseRanges),
                                                      s.unchanged, std::move(s.baseSkip));
        s.baseRanges.reset();
        s.baseSkip = {};
        s.unchanged = {};
    }
    return *s.prepared;
}

std::uint64_t VolumeRenderer::sampleBound(const RenderParams& requested) const {
    const RenderParams p = asRendered(requested);
    // The source volume: its resampled copy has the same extent.
    const Volume& v = *state_->volume;
    const glm::dvec3 spacing(v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm());
    const double diagonalUm = glm::length(spacing * glm::dvec3(v.width(), v.height(), v.depth()));
    const double stepUm =
        std::max(p.stepVoxels, 0.05) * std::min({spacing.x, spacing.y, spacing.z});
    const double perRay = std::ceil(diagonalUm / stepUm) + 1.0;
    return static_cast<std::uint64_t>(std::max(1, p.width)) *
           static_cast<std::uint64_t>(std::max(1, p.height)) * static_cast<std::uint64_t>(perRay);
}

Result<cv::Mat> VolumeRenderer::render(const RenderParams& requested, RenderStats* stats,
                                       const CancelCheck& cancelled,
                                       const RenderSchedule& schedule) const {
    if (auto ok = validate(requested); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = validate(schedule); !ok) {
        return tl::unexpected(ok.error());
    }
    const auto start = std::chrono::steady_clock::now();
    const RenderParams p = asRendered(requested);
    const PreparedVolume& prepared = this->prepared();
    const Volume& v = prepared.volume();
    const glm::dvec3 spacing(v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm());
    const glm::dvec3 extent = spacing * glm::dvec3(v.width(), v.height(), v.depth());
    Frame f{&p,      Camera(p.camera, extent, p.width, p.height), p.stepVoxels, 0.0f,
            spacing, std::min({spacing.x, spacing.y, spacing.z}), std::nullopt, std::nullopt};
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
    if (p.colourSource == ColourSource::Slices && !v.hasColour()) {
        return fail(ErrorCode::FailedPrecondition,
                    "render: colour 'slices' needs a volume of RGB sections (this one is gray)");
    }
    if (p.colourSource == ColourSource::Slices) {
        f.colours = render_detail::planePointers<std::uint8_t>(v.planes().colour);
    }
    if (p.colourSource == ColourSource::Labels || p.colourSource == ColourSource::Zones) {
        const LabelChannel channel =
            p.colourSource == ColourSource::Labels ? LabelChannel::Nuclei : LabelChannel::Zones;
        if (!v.hasLabels(channel)) {
            return fail(ErrorCode::FailedPrecondition,
                        "render: colour '{}' needs the volume's {} channel, which it does not have "
                        "(process the slices with {})",
                        colourSourceName(p.colourSource), labelChannelName(channel),
                        channel == LabelChannel::Nuclei ? "segmentation" : "zones");
        }
        f.labels = render_detail::planePointers<std::uint8_t>(
            v.planes().labels[static_cast<std::size_t>(channel)]);
        for (int label = 1; label < 256; ++label) {
            const auto rgb = labelColour(channel, label);
            for (int i = 0; i < 3; ++i) {
                f.labelColours[static_cast<std::size_t>(label)][static_cast<std::size_t>(i)] =
                    rgb[static_cast<std::size_t>(i)] / 255.0f;
            }
        }
    }
    if (schedule.emptySpaceSkipping) {
        // Levoy's opacity depends on the gradient too, so its blocks cover the gradient's voxels.
        const bool levoy = p.classifier.kind == ClassifierKind::Levoy;
        f.skip = prepared.skipField(levoy ? Footprint::Gradient : Footprint::Value,
                                    rangeVisibility(p.classifier, f.table ? &*f.table : nullptr));
    }

    cv::Mat image(p.height, p.width, CV_8UC4);
    const int tilesX = (p.width + kTile - 1) / kTile;
    const int tilesY = (p.height + kTile - 1) / kTile;
    std::vector<std::uint64_t> tileSamples(static_cast<std::size_t>(tilesX * tilesY), 0);
    const bool avx2 = schedule.wideVectors && cpuHasAvx2();
    // Cancellation is looked at per tile (a tile takes well under a millisecond to tens of
    // milliseconds): once it is seen, the remaining tiles are skipped.
    std::atomic<bool> stopped{false};
    const auto renderTiles = [&] {
        tbb::parallel_for(0, tilesX * tilesY, [&](int i) {
            if (stopped.load(std::memory_order_relaxed)) {
                return;
            }
            if (cancelled && cancelled()) {
                stopped = true;
                return;
            }
            const cv::Rect tile =
                cv::Rect((i % tilesX) * kTile, (i / tilesX) * kTile, kTile, kTile) &
                cv::Rect(0, 0, p.width, p.height);
            tileSamples[static_cast<std::size_t>(i)] =
                v.bits() == 16 ? renderTileOn(avx2, f, prepared, prepared.sampler16(), tile, image)
                               : renderTileOn(avx2, f, prepared, prepared.sampler8(), tile, image);
        });
    };
    if (schedule.threads == 0) {
        renderTiles();
    } else {
        tbb::task_arena arena(schedule.threads);
        arena.execute(renderTiles);
    }
    if (stopped) {
        return fail(ErrorCode::Cancelled, "render: cancelled");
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

namespace {
// `use(probe)` with the renderer's probe of one sample at index position (x, y, z).
template <typename Use>
auto probeOne(const Volume& volume, double x, double y, double z, const Use& use) {
    SampleBatch batch{{static_cast<float>(x), static_cast<float>(y), static_cast<float>(z)},
                      {0.0f, 0.0f, 0.0f}};
    batch.add(0);
    batch.pad();
    const auto& planes = volume.planes().density;
    if (volume.bits() == 16) {
        const auto pointers = render_detail::samplerPlanes<std::uint16_t>(planes);
        return use(BatchProbe<std::uint16_t>(makeSampler(volume, pointers), batch));
    }
    const auto pointers = render_detail::samplerPlanes<std::uint8_t>(planes);
    return use(BatchProbe<std::uint8_t>(makeSampler(volume, pointers), batch));
}
}  // namespace

std::array<double, 3> volumeGradient(const Volume& volume, double x, double y, double z) {
    return probeOne(volume, x, y, z, [](const auto& probe) {
        FloatN gx{};
        FloatN gy{};
        FloatN gz{};
        probe.gradient(gx, gy, gz);
        return std::array<double, 3>{gx[0], gy[0], gz[0]};
    });
}

double volumeValue(const Volume& volume, double x, double y, double z) {
    return probeOne(volume, x, y, z,
                    [](const auto& probe) { return static_cast<double>(probe.value()[0]); });
}

}  // namespace microvol::pipeline
