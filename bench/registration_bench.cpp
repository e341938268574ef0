// Registration timings: one pair of real consecutive sections at the series shapes of the issue
// (1024x670, the DeepSlice sections' full size, and 1280x1024), and all 20 ordered ANHIR
// lung-lesion-3 pairs with their target registration error (TRE) as counters — the same pairs
// bench/peers/elastix_peer.py registers with elastix.

#include <algorithm>
#include <cmath>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/register/register.h"
#include "pipeline/register/stack_alignment.h"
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

// Every ordered ANHIR pair (20: each stain to every other). Counters: mean and worst TRE in px
// and as % of the reference image's diagonal (ANHIR's relative TRE), before and after.
void BM_RegisterAnhir(benchmark::State& state) {
    const auto pairs = testing::anhirAllPairs();
    std::vector<std::pair<cv::Mat, cv::Mat>> images;
    for (const auto& p : pairs) {
        images.emplace_back(*readImage(p.referenceImage), *readImage(p.movingImage));
    }
    const auto meanDistance = [](const testing::AnhirPair& p, const Transform2D& t) {
        double sum = 0;
        for (std::size_t k = 0; k < p.movingPoints.size(); ++k) {
            sum += cv::norm(t.apply(p.movingPoints[k]) - p.referencePoints[k]);
        }
        return sum / static_cast<double>(p.movingPoints.size());
    };
    double before = 0;
    double tre = 0;
    double worst = 0;
    double rtre = 0;
    double worstR = 0;
    for (auto _ : state) {
        before = tre = worst = rtre = worstR = 0;
        for (std::size_t i = 0; i < pairs.size(); ++i) {
            const auto t = registerSlices(images[i].first, images[i].second);
            const double diagonal = std::hypot(images[i].first.cols, images[i].first.rows);
            const double e = meanDistance(pairs[i], *t);
            before += meanDistance(pairs[i], Transform2D());
            tre += e;
            rtre += 100.0 * e / diagonal;
            worst = std::max(worst, e);
            worstR = std::max(worstR, 100.0 * e / diagonal);
        }
    }
    const double n = static_cast<double>(pairs.size());
    state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(pairs.size()));
    state.counters["TRE_px"] = tre / n;
    state.counters["TRE_worst_px"] = worst;
    state.counters["rTRE_pct"] = rtre / n;
    state.counters["rTRE_worst_pct"] = worstR;
    state.counters["TRE_before_px"] = before / n;
    state.counters["ms_per_pair"] = benchmark::Counter(
        static_cast<double>(state.iterations() * static_cast<std::int64_t>(pairs.size())) / 1000.0,
        benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
// The stack solve alone for a series of `range(0)` slices, each linked to its two predecessors by
// transforms with a little noise (what registerSeries feeds it once the pairs are registered).
void BM_StackSolve(benchmark::State& state) {
    const int n = static_cast<int>(state.range(0));
    cv::RNG rng(7);
    std::vector<std::vector<StackLink>> links(static_cast<std::size_t>(n));
    for (int i = 1; i < n; ++i) {
        for (int k = 1; k <= 2 && k <= i; ++k) {
            TransformParams p;
            p.rotationDeg = rng.gaussian(0.2);
            p.tx = rng.gaussian(2.0);
            p.ty = rng.gaussian(2.0);
            Transform2D t = Transform2D::fromParams(p);
            t.score = 0.9;
            links[static_cast<std::size_t>(i)].push_back({i, i - k, t});
        }
    }
    for (auto _ : state) {
        StackAligner aligner(cv::Size(1280, 1024), {});
        for (const auto& l : links) {
            benchmark::DoNotOptimize(aligner.add(l));
        }
    }
    state.SetItemsProcessed(state.iterations() * n);
}
BENCHMARK(BM_StackSolve)->Arg(1000)->Unit(benchmark::kMillisecond)->UseRealTime();

BENCHMARK(BM_RegisterAnhir)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
