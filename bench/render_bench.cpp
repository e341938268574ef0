// Render time of 512×512 images of synthetic 8-bit section stacks in the paper's series shapes
// (1280×1024×44 and 640×480×44: fine pixels, thick slices), shading on, step 1 voxel, 2 threads —
// the settings bench/peers/vtk_render_peer.py uses for VTK's vtkFixedPointVolumeRayCastMapper.
// The renderer is prepared once per volume (as VTK caches its gradients on the first render).
// With MICROVOL_BENCH_VOLUMES, OME-TIFF files as well (BM_RenderFile, below).

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <sstream>
#include <string>

#include <benchmark/benchmark.h>

#include "pipeline/export/ome_tiff.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"
#include "tests/tools/synthetic_volume.h"

namespace {

using namespace microvol;
using namespace microvol::pipeline;

// The classifier settings both sides use: the density classifier with a gentler eq. 2 constant
// (200) and half opacity, so rays cross semi-transparent tissue (the expensive case).
// Two threads on both sides of the comparison (the peer's SetNumberOfThreads(2)).
RenderSchedule twoThreads() {
    RenderSchedule s;
    s.threads = 2;
    return s;
}

RenderParams benchParams() {
    RenderParams p;
    p.width = 512;
    p.height = 512;
    p.camera.azimuthDeg = 30;
    p.camera.elevationDeg = 20;
    p.classifier.density.expConstant = 200;
    p.classifier.density.opacityScale = 0.5;
    p.stepVoxels = 1.0;
    p.shading.enabled = true;
    // VTK's fixed-point mapper ends a ray once its remaining opacity drops below 0xff in its
    // 15-bit fixed point (VTKKWRCHelper_CompositeColorAndCheckEarlyTermination): the same cutoff.
    p.terminationTransmittance = 255.0 / 32768.0;
    return p;
}

// The defaults' classifier: the density classifier fitted to the volume's gray levels, as the
// daemon and `microvol render` fit it when no classifier is given.
ClassifierParams fittedTo(const Volume& volume) {
    ClassifierParams c;
    if (auto levels = tissueLevels(grayHistogram(volume))) {
        c = fittedClassifier(c.kind, *levels);
    }
    return c;
}

// Renders the benchmark's first view once before the timed loop: the renderer prepares itself
// for the volume there (as VTK's peer leaves its first, gradient-caching render untimed), and the
// view's sample count becomes the Msamples counter (the loop orbits 1° a render, so the last
// render's count would depend on how many iterations ran).
void renderFirstView(benchmark::State& state, const VolumeRenderer& renderer, const RenderParams& p,
                     const RenderSchedule& schedule) {
    RenderStats stats;
    benchmark::DoNotOptimize(renderer.render(p, &stats, {}, schedule));
    state.counters["Msamples"] = static_cast<double>(stats.samples) / 1e6;
}

Volume benchVolume(const benchmark::State& state) {
    testing::SyntheticVolumeOptions o;
    o.width = static_cast<int>(state.range(0));
    o.height = static_cast<int>(state.range(1));
    o.depth = 44;
    o.pixelSizeUm = 0.5;
    o.thicknessUm = 5.0;
    o.nuclei = o.width * o.height / 3000;
    return testing::makeSyntheticVolume(o);
}

void BM_Render(benchmark::State& state) {
    const Volume volume = benchVolume(state);
    const VolumeRenderer renderer(volume);
    RenderParams p = benchParams();
    renderFirstView(state, renderer, p, twoThreads());
    for (auto _ : state) {
        benchmark::DoNotOptimize(renderer.render(p, nullptr, {}, twoThreads()));
        p.camera.azimuthDeg += 1.0;
    }
}
BENCHMARK(BM_Render)
    ->Args({1280, 1024})
    ->Args({640, 480})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// What a user gets (the daemon's Render with no classifier parameter, the browser's 3D view):
// 512×512, the density classifier fitted to the volume, shading on, step 1, the default ray
// termination, all cores; range(2) = 1: the preview the view shows while it is dragged (half
// resolution, double step, scaled up). Frames per second are the interactive figure.
void BM_RenderAsUsers(benchmark::State& state) {
    const Volume volume = benchVolume(state);
    const VolumeRenderer renderer(volume);
    RenderParams p;
    p.camera.azimuthDeg = 30;
    p.camera.elevationDeg = 20;
    p.classifier = fittedTo(volume);
    p.preview = state.range(2) != 0;
    renderFirstView(state, renderer, p, {});
    for (auto _ : state) {
        benchmark::DoNotOptimize(renderer.render(p));
        p.camera.azimuthDeg += 1.0;
    }
    state.counters["frames/s"] =
        benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderAsUsers)
    ->Args({1280, 1024, 0})
    ->Args({1280, 1024, 1})
    ->Args({640, 480, 0})
    ->Args({640, 480, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// Volumes the renderer was not tuned on (bench/run.sh's carry-over comparison): the OME-TIFF
// files named in MICROVOL_BENCH_VOLUMES (separated by ':'), each rendered at BM_Render's settings
// ("favourable") and at BM_RenderAsUsers' full-resolution defaults with two threads
// ("defaults"), the view and image size of both. Named BM_RenderFile/<file stem>/<settings>.
void renderFile(benchmark::State& state, const std::shared_ptr<const Volume>& volume,
                bool defaults) {
    const VolumeRenderer renderer(*volume);
    RenderParams p = benchParams();
    if (defaults) {
        p = RenderParams{};
        p.width = 512;
        p.height = 512;
        p.camera.azimuthDeg = 30;
        p.camera.elevationDeg = 20;
        p.classifier = fittedTo(*volume);
    }
    renderFirstView(state, renderer, p, twoThreads());
    for (auto _ : state) {
        benchmark::DoNotOptimize(renderer.render(p, nullptr, {}, twoThreads()));
        p.camera.azimuthDeg += 1.0;
    }
}

// Registers renderFile for every file in MICROVOL_BENCH_VOLUMES; false when one cannot be read.
bool registerFileVolumes() {
    const char* list = std::getenv("MICROVOL_BENCH_VOLUMES");
    std::istringstream paths(list != nullptr ? list : "");
    std::string path;
    while (std::getline(paths, path, ':')) {
        if (path.empty()) {
            continue;
        }
        auto volume = readOmeTiff(path);
        if (!volume) {
            std::fprintf(stderr, "microvol_bench_render: %s: %s\n", path.c_str(),
                         volume.error().message().c_str());
            return false;
        }
        auto shared = std::make_shared<const Volume>(std::move(*volume));
        // The file's stem without ".ome".
        const std::string name = std::filesystem::path(path).stem().stem().string();
        for (const bool defaults : {false, true}) {
            benchmark::RegisterBenchmark(
                ("BM_RenderFile/" + name + (defaults ? "/defaults" : "/favourable")).c_str(),
                renderFile, shared, defaults)
                ->Unit(benchmark::kMillisecond)
                ->UseRealTime();
        }
    }
    return true;
}

}  // namespace

int main(int argc, char** argv) {
    benchmark::Initialize(&argc, argv);
    if (!registerFileVolumes()) {
        return 1;
    }
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
