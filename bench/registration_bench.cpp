// Registration timings: one pair of real consecutive sections at the series shapes of the issue
// (1024x670, the DeepSlice sections' full size, and 1280x1024), and the four ANHIR
// lung-lesion-3 pairs with their mean target registration error (TRE) as a counter — the same
// pairs bench/peers/elastix_peer.py registers with elastix.

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/register/register.h"
#include "tests/support/anhir.h"
#include "tests/support/test_data.h"

namespace {

using namespace microvol;
using namespace microvol::pipeline;

cv::Mat sampleSection(const std::string& number, cv::Size size) {
    auto image = readImage(testing::sampleSeriesDir() / ("641_2002_2568_NM01_s" + number + ".png"));
    cv::Mat resized;
    cv::resize(*image, resized, size, 0, 0, cv::INTER_CUBIC);
    return resized;
}

void BM_RegisterPair(benchmark::State& state) {
    const cv::Size size(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    const cv::Mat reference = sampleSection("064", size);
    const cv::Mat moving = sampleSection("069", size);
    for (auto _ : state) {
        benchmark::DoNotOptimize(registerSlices(reference, moving));
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RegisterPair)
    ->Args({1024, 670})
    ->Args({1280, 1024})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_RegisterAnhir(benchmark::State& state) {
    const auto pairs = testing::anhirConsecutivePairs();
    std::vector<std::pair<cv::Mat, cv::Mat>> images;
    for (const auto& p : pairs) {
        images.emplace_back(*readImage(p.referenceImage), *readImage(p.movingImage));
    }
    double before = 0;
    for (const auto& p : pairs) {
        double sum = 0;
        for (std::size_t k = 0; k < p.movingPoints.size(); ++k) {
            sum += cv::norm(p.movingPoints[k] - p.referencePoints[k]);
        }
        before +=
            sum / static_cast<double>(p.movingPoints.size()) / static_cast<double>(pairs.size());
    }
    double tre = 0;
    for (auto _ : state) {
        tre = 0;
        for (std::size_t i = 0; i < pairs.size(); ++i) {
            const auto t = registerSlices(images[i].first, images[i].second);
            double sum = 0;
            for (std::size_t k = 0; k < pairs[i].movingPoints.size(); ++k) {
                sum += cv::norm(t->apply(pairs[i].movingPoints[k]) - pairs[i].referencePoints[k]);
            }
            tre += sum / static_cast<double>(pairs[i].movingPoints.size());
        }
        tre /= static_cast<double>(pairs.size());
    }
    state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(pairs.size()));
    state.counters["TRE_px"] = tre;
    state.counters["TRE_before_px"] = before;
    state.counters["ms_per_pair"] = benchmark::Counter(
        static_cast<double>(state.iterations() * static_cast<std::int64_t>(pairs.size())) / 1000.0,
        benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RegisterAnhir)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
