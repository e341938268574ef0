// Per-stage and whole-chain timings of the 2D slice pipeline on synthetic sections of the paper's
// series shapes: 1280x1024 16-bit gray (series 2 and 3) and 640x480 RGB (series 1).
// Single-slice timings run with OpenCV on one thread, so they compare 1:1 with the peer script;
// BM_ChainThroughput runs slices in parallel on all cores, the way the daemon's workers do.

#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <opencv2/core.hpp>

#include "pipeline/stages/slice_chain.h"
#include "tests/tools/synthetic_section.h"

namespace {

using namespace microvol;
using namespace microvol::pipeline;

struct Shape {
    const char* name;
    PixelFormat format;
    int width;
    int height;
};

constexpr Shape kShapes[] = {
    {"Mono16_1280x1024", PixelFormat::Mono16, 1280, 1024},
    {"RGB8_640x480", PixelFormat::RGB8, 640, 480},
};

testing::SyntheticOptions optionsFor(const Shape& shape, std::uint64_t seed = 1) {
    testing::SyntheticOptions o;
    o.width = shape.width;
    o.height = shape.height;
    o.format = shape.format;
    o.seed = seed;
    o.nucleusCount = shape.width * shape.height / 3000;
    return o;
}

// The chain parameters bench/peers/opencv_peer.py mirrors: median 3, contrast stretch 1-99 %,
// threshold at the synthetic separating level, disk 3, min size 30, mark 0.
SliceChainParams chainParams(const Shape& shape) {
    SliceChainParams p;
    p.median.size = 3;
    p.contrast.method = ContrastMethod::Stretch;
    p.contrast.lowPercentile = 1.0;
    p.contrast.highPercentile = 99.0;
    p.segment = SegmentParams{testing::separatingThreshold(optionsFor(shape)), false, 3, 30};
    return p;
}

const cv::Mat& sectionFor(const Shape& shape) {
    static std::map<std::string, cv::Mat> cache;
    auto& image = cache[shape.name];
    if (image.empty()) {
        image = testing::makeSyntheticSection(optionsFor(shape)).image;
    }
    return image;
}

double megapixels(const Shape& shape) {
    return shape.width * shape.height / 1.0e6;
}

template <typename Fn>
void runStage(benchmark::State& state, const Shape& shape, Fn&& fn) {
    cv::setNumThreads(1);
    const cv::Mat& image = sectionFor(shape);
    for (auto _ : state) {
        benchmark::DoNotOptimize(fn(image));
    }
    state.SetItemsProcessed(state.iterations());
    state.counters["MPix/s"] = benchmark::Counter(
        megapixels(shape) * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}

void BM_Median(benchmark::State& state, Shape shape) {
    runStage(state, shape, [](const cv::Mat& im) { return *median(im, {3}); });
}

void BM_ContrastStretch(benchmark::State& state, Shape shape) {
    ContrastParams p;
    runStage(state, shape, [&](const cv::Mat& im) { return *contrast(im, p); });
}

void BM_Clahe(benchmark::State& state, Shape shape) {
    ContrastParams p;
    p.method = ContrastMethod::Clahe;
    runStage(state, shape, [&](const cv::Mat& im) { return *contrast(im, p); });
}

// Four horizontal bands as zone labels 1-4 (the paper's Table 1 has four regions).
cv::Mat bandLabels(cv::Size size) {
    cv::Mat labels(size, CV_8U);
    for (int y = 0; y < labels.rows; ++y) {
        labels.row(y).setTo(cv::Scalar(1 + 4 * y / labels.rows));
    }
    return labels;
}

void BM_Zones(benchmark::State& state, Shape shape) {
    const cv::Mat& image = sectionFor(shape);
    const cv::Mat labels = bandLabels(image.size());
    const auto table = *zonePreset("table1", image.depth() == CV_16U ? 16 : 8);
    runStage(state, shape, [&](const cv::Mat& im) { return *mapZones(im, labels, table); });
}

void BM_Segment(benchmark::State& state, Shape shape) {
    const SegmentParams p = *chainParams(shape).segment;
    runStage(state, shape, [&](const cv::Mat& im) { return *segmentNuclei(im, p); });
}

void BM_SuggestThreshold(benchmark::State& state, Shape shape) {
    runStage(state, shape, [](const cv::Mat& im) { return *suggestThreshold(im); });
}

void BM_Merge(benchmark::State& state, Shape shape) {
    const cv::Mat mask = *segmentNuclei(sectionFor(shape), *chainParams(shape).segment);
    runStage(state, shape, [&](const cv::Mat& im) { return *mergeMask(im, mask, {0, 1}); });
}

void BM_Chain(benchmark::State& state, Shape shape) {
    const SliceChainParams p = chainParams(shape);
    runStage(state, shape, [&](const cv::Mat& im) { return processSlice(im, p, 1)->image; });
}

// Slices per second with one slice per task on all cores (state.range(0) threads); with
// state.range(1) = 1 the whole chain of the paper, tissue zones (four bands, Table 1) included.
void BM_ChainThroughput(benchmark::State& state, Shape shape) {
    const int threads = static_cast<int>(state.range(0));
    const bool zoned = state.range(1) != 0;
    cv::setNumThreads(1);
    constexpr int kBatch = 16;
    std::vector<cv::Mat> slices;
    for (int i = 0; i < kBatch; ++i) {
        slices.push_back(
            testing::makeSyntheticSection(optionsFor(shape, static_cast<std::uint64_t>(i + 1)))
                .image);
    }
    const SliceChainParams p = chainParams(shape);
    const ZoneInput zones{bandLabels(slices.front().size()),
                          *zonePreset("table1", slices.front().depth() == CV_16U ? 16 : 8)};
    tbb::task_arena arena(threads);
    for (auto _ : state) {
        arena.execute([&] {
            tbb::parallel_for(0, kBatch, [&](int i) {
                benchmark::DoNotOptimize(processSlice(slices[static_cast<std::size_t>(i)], p, i,
                                                      zoned ? &zones : nullptr));
            });
        });
    }
    state.SetItemsProcessed(state.iterations() * kBatch);
    state.counters["slices/s"] = benchmark::Counter(
        static_cast<double>(state.iterations() * kBatch), benchmark::Counter::kIsRate);
}

void registerAll() {
    for (const Shape& shape : kShapes) {
        const std::string suffix = std::string("/") + shape.name;
        benchmark::RegisterBenchmark(("BM_Median" + suffix).c_str(), BM_Median, shape);
        benchmark::RegisterBenchmark(("BM_ContrastStretch" + suffix).c_str(), BM_ContrastStretch,
                                     shape);
        benchmark::RegisterBenchmark(("BM_Clahe" + suffix).c_str(), BM_Clahe, shape);
        benchmark::RegisterBenchmark(("BM_Zones" + suffix).c_str(), BM_Zones, shape);
        benchmark::RegisterBenchmark(("BM_SuggestThreshold" + suffix).c_str(), BM_SuggestThreshold,
                                     shape);
        benchmark::RegisterBenchmark(("BM_Segment" + suffix).c_str(), BM_Segment, shape);
        benchmark::RegisterBenchmark(("BM_Merge" + suffix).c_str(), BM_Merge, shape);
        benchmark::RegisterBenchmark(("BM_Chain" + suffix).c_str(), BM_Chain, shape);
        benchmark::RegisterBenchmark(("BM_ChainThroughput" + suffix).c_str(), BM_ChainThroughput,
                                     shape)
            ->ArgsProduct({{1, 2}, {0, 1}})
            ->ArgNames({"threads", "zones"})
            ->UseRealTime();
    }
}

}  // namespace

int main(int argc, char** argv) {
    registerAll();
    benchmark::Initialize(&argc, argv);
    if (benchmark::ReportUnrecognizedArguments(argc, argv)) {
        return 1;
    }
    benchmark::RunSpecifiedBenchmarks();
    benchmark::Shutdown();
    return 0;
}
