// The live volume as sectioning goes on (issue 18): what one more slice costs at 100, 1,000 and
// 5,000 sections of 1280×1024 (8-bit, 0.5 µm pixels, 5 µm sections), through the daemon's own
// LiveStack (daemon/session/live_stack.h) — the part of a new slice that depends on the depth —
// within a volume memory budget of 2 GiB (the default of an 8 GiB station: a quarter of its
// memory), so that 5,000 sections (6.5 GB at full resolution) are held at level 1.
// A new slice replaces the last 8 slices (the stack solve re-places its window) and appends one,
// then:
//   BM_PublishSlice: the new volume version made (planes shared, histogram, renderer made from
//     the previous version's), manual time = that step alone;
//   BM_FirstRenderAfterSlice: the first 512×512 render of the new version with the daemon's
//     default (the density classifier fitted to the volume), preparation included (block
//     ranges and skip field for the changed slabs); whole_ms: the stack's first version
//     prepared whole and rendered, for comparison.
// The registration and 2D chain of a slice come before and do not depend on the depth
// (bench/README.md, microvol_bench_daemon). The stack's slices cycle through the 44 planes of a
// synthetic series (tests/tools/synthetic_volume.h: tissue ellipsoids with nuclei), each a copy of
// its own, as a real series' are: resident memory (rss_mb, the process after the stack was
// built, published and rendered) means what it says. Counters: level (the stack's resolution
// level), volume_mb (what its planes take), rss_mb, budget_mb.

#include <benchmark/benchmark.h>

#include <malloc.h>

#include <chrono>
#include <fstream>
#include <string>

#include "daemon/session/live_stack.h"
#include "tests/tools/synthetic_volume.h"

namespace microvol {
namespace {

using daemon::LiveStack;
using daemon::VolumeSnapshot;

constexpr int kWindow = 8;  // slices the stack solve re-places per new slice (its default)
constexpr std::uint64_t kBudget = 2ull << 30;

// This process's resident memory, MiB.
double residentMb() {
    std::ifstream status("/proc/self/status");
    for (std::string line; std::getline(status, line);) {
        if (line.rfind("VmRSS:", 0) == 0) {
            return std::stod(line.substr(6)) / 1024.0;
        }
    }
    return 0;
}

struct Series {
    pipeline::Volume first;   // the planes the stack is built of
    pipeline::Volume second;  // re-placed slices (another seed: other samples)
};

const Series& series() {
    static const Series s = [] {
        testing::SyntheticVolumeOptions o;
        o.width = 1280;
        o.height = 1024;
        o.depth = 44;
        o.pixelSizeUm = 0.5;
        o.thicknessUm = 5.0;
        o.nuclei = o.width * o.height / 3000;
        pipeline::Volume first = testing::makeSyntheticVolume(o);
        o.seed = 2;
        return Series{std::move(first), testing::makeSyntheticVolume(o)};
    }();
    return s;
}

daemon::PlacedSlice placed(const pipeline::Volume& v, std::size_t z) {
    return {v.slice(static_cast<int>(z % static_cast<std::size_t>(v.depth()))).clone(), {}, {}};
}

// A stack of `depth` slices, published and rendered once (its renderer prepared with a skip
// field, as a viewer leaves it).
struct LiveSeries {
    explicit LiveSeries(std::size_t depth) {
        ::malloc_trim(0);  // what the benchmark before freed, given back: rss_mb is this series'
        for (std::size_t z = 0; z < depth; ++z) {
            (void)stack.append(placed(series().first, z), 5.0, 1);
        }
        const auto start = std::chrono::steady_clock::now();
        current = *stack.snapshot(version, 0, 0.5, nullptr);
        (void)current->renderer->render(params(*current));
        wholeSeconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }

    // The daemon's default render of a snapshot: the density classifier fitted to it.
    static pipeline::RenderParams params(const VolumeSnapshot& s) {
        pipeline::RenderParams p;
        p.camera.azimuthDeg = 30;
        p.camera.elevationDeg = 20;
        if (s.tissue) {
            p.classifier = pipeline::fittedClassifier(pipeline::ClassifierKind::Density, *s.tissue);
        }
        return p;
    }

    // One more slice: the window re-placed, one appended; returns the seconds the new version
    // took to publish.
    double addSlice() {
        ++version;
        const std::size_t n = stack.size();
        for (std::size_t i = n - kWindow; i < n; ++i) {
            stack.replace(i, placed(series().second, i + version), version);
        }
        (void)stack.append(placed(series().first, n), 5.0, version);
        const auto start = std::chrono::steady_clock::now();
        current = *stack.snapshot(version, 0, 0.5, current.get());
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }

    void count(benchmark::State& state) const {
        state.counters["level"] = stack.level();
        state.counters["volume_mb"] = static_cast<double>(stack.bytes()) / 1048576.0;
        state.counters["rss_mb"] = residentMb();
        state.counters["budget_mb"] = static_cast<double>(kBudget >> 20);
    }

    daemon::VolumeMemory memory{kBudget};
    LiveStack stack{&memory};
    double wholeSeconds = 0;  // the first version prepared whole, and its first render
    std::uint64_t version = 1;
    std::shared_ptr<const VolumeSnapshot> current;
};

void BM_PublishSlice(benchmark::State& state) {
    LiveSeries live(static_cast<std::size_t>(state.range(0)));
    double prepare = 0;
    for (auto _ : state) {
        state.SetIterationTime(live.addSlice());
        // The previous version's renderer prepared, as the daemon's worker does after publishing,
        // so that every iteration starts from a prepared one.
        const auto start = std::chrono::steady_clock::now();
        live.current->renderer->prepare();
        prepare += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    state.counters["prepare_ms"] = 1e3 * prepare / static_cast<double>(state.iterations());
    live.count(state);
}
BENCHMARK(BM_PublishSlice)
    ->ArgName("sections")
    ->Arg(100)
    ->Arg(1000)
    ->Arg(5000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(30)
    ->UseManualTime();

void BM_FirstRenderAfterSlice(benchmark::State& state) {
    LiveSeries live(static_cast<std::size_t>(state.range(0)));
    for (auto _ : state) {
        state.PauseTiming();
        live.addSlice();
        state.ResumeTiming();
        benchmark::DoNotOptimize(live.current->renderer->render(LiveSeries::params(*live.current)));
    }
    // For comparison: the same stack prepared whole (as every version was before issue 18).
    state.counters["whole_ms"] = 1e3 * live.wholeSeconds;
    live.count(state);
}
BENCHMARK(BM_FirstRenderAfterSlice)
    ->ArgName("sections")
    ->Arg(100)
    ->Arg(1000)
    ->Arg(5000)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(10)
    ->UseRealTime();

}  // namespace
}  // namespace microvol

BENCHMARK_MAIN();
