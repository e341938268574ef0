// Registration timings: one pair of real consecutive sections at the series shapes of the issue
// (1024x670, the DeepSlice sections' full size, and 1280x1024), and all 20 ordered ANHIR
// lung-lesion-3 pairs with their target registration error (TRE) as counters, affine and elastic
// — the same pairs bench/peers/elastix_peer.py registers with elastix (affine and B-spline).

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>

#include <benchmark/benchmark.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/register/elastic.h"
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

// range(2) = 1: `--model elastic` (the affine, then the displacement field).
void BM_RegisterPair(benchmark::State& state) {
    const cv::Size size(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
    const cv::Mat reference = sampleSection("064", size);
    const cv::Mat moving = sampleSection("069", size);
    RegistrationParams params;
    params.elastic = state.range(2) != 0;
    for (auto _ : state) {
        benchmark::DoNotOptimize(registerSlices(reference, moving, params));
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RegisterPair)
    ->Args({1024, 670, 0})
    ->Args({1280, 1024, 0})
    ->Args({1280, 1024, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The elastic refinement alone (from the pair's affine registration), at 1280x1024.
void BM_RefineElastic(benchmark::State& state) {
    const cv::Size size(1280, 1024);
    const cv::Mat reference = sampleSection("064", size);
    const cv::Mat moving = sampleSection("069", size);
    const Transform2D affine = *registerSlices(reference, moving);
    bool kept = false;
    for (auto _ : state) {
        auto t = refineElastic(reference, moving, affine);
        kept = t && t->elastic;
        benchmark::DoNotOptimize(t);
    }
    state.counters["field_kept"] = kept ? 1 : 0;
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RefineElastic)->Unit(benchmark::kMillisecond)->UseRealTime();

// Every ordered ANHIR pair (20: each stain to every other), affine (range(0) = 0) or elastic (1).
// Counters: mean and worst TRE in px and as % of the reference image's diagonal (ANHIR's
// relative TRE), the mean over pairs of each pair's median rTRE (ANHIR's ranking statistic),
// before and after; and the least-squares affine of the landmarks themselves (no registration
// can do better with an affine).
void BM_RegisterAnhir(benchmark::State& state) {
    const auto pairs = testing::anhirAllPairs();
    std::vector<std::pair<cv::Mat, cv::Mat>> images;
    for (const auto& p : pairs) {
        images.emplace_back(*readImage(p.referenceImage), *readImage(p.movingImage));
    }
    RegistrationParams params;
    params.elastic = state.range(0) != 0;
    double before = 0;
    double tre = 0;
    double worst = 0;
    double rtre = 0;
    double worstR = 0;
    double medianR = 0;
    double bestAffine = 0;
    for (auto _ : state) {
        before = tre = worst = rtre = worstR = medianR = bestAffine = 0;
        for (std::size_t i = 0; i < pairs.size(); ++i) {
            const auto t = registerSlices(images[i].first, images[i].second, params);
            const double diagonal = std::hypot(images[i].first.cols, images[i].first.rows);
            const auto errors = testing::landmarkErrors(pairs[i], *t);
            const double e = testing::meanOf(errors);
            before += testing::meanOf(testing::landmarkErrors(pairs[i], Transform2D()));
            bestAffine += testing::meanOf(
                testing::landmarkErrors(pairs[i], testing::bestAffineOfLandmarks(pairs[i])));
            tre += e;
            rtre += 100.0 * e / diagonal;
            medianR += 100.0 * testing::medianOf(errors) / diagonal;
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
    state.counters["rTRE_median_pct"] = medianR / n;
    state.counters["TRE_before_px"] = before / n;
    state.counters["TRE_best_affine_px"] = bestAffine / n;
    state.counters["ms_per_pair"] = benchmark::Counter(
        static_cast<double>(state.iterations() * static_cast<std::int64_t>(pairs.size())) / 1000.0,
        benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
// What needs_review means (issue 14): every pair registered with the defaults (the 20 ANHIR
// pairs, whose results are all within 1.5x of the best affine of their landmarks; and the 33
// consecutive DeepSlice pairs), then the same pairs at four wrong alignments made from each
// result — shifted by 3 % of the diagonal, turned 8° about the centre, mirrored, turned 180° —
// each re-scored with alignmentScore. Counters: how many results are flagged (ANHIR: all are
// right, so each flag is a false alarm) and how many wrong alignments would pass unflagged.
void BM_ScoreCalibration(benchmark::State& state) {
    std::vector<std::pair<cv::Mat, cv::Mat>> anhir;
    for (const auto& p : testing::anhirAllPairs()) {
        anhir.emplace_back(*readImage(p.referenceImage), *readImage(p.movingImage));
    }
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(testing::sampleSeriesDir())) {
        if (entry.path().filename().string().find("_2568_") != std::string::npos) {
            files.push_back(entry.path());
        }
    }
    std::sort(files.begin(), files.end());
    std::vector<std::pair<cv::Mat, cv::Mat>> series;
    for (std::size_t i = 1; i < files.size(); ++i) {
        series.emplace_back(*readImage(files[i - 1]), *readImage(files[i]));
    }
    const RegistrationParams params;
    const auto wrongVersions = [](const Transform2D& t, cv::Size size) {
        const cv::Point2d c((size.width - 1) / 2.0, (size.height - 1) / 2.0);
        const double shift = 0.03 * std::hypot(size.width, size.height);
        const auto about = [&](double degrees, double sy) {
            TransformParams p;
            p.rotationDeg = degrees;
            p.scaleY = sy;
            const Transform2D linear = Transform2D::fromParams(p);
            const cv::Point2d moved = linear.apply(c);
            p.tx = c.x - moved.x;
            p.ty = c.y - moved.y;
            return Transform2D::fromParams(p);
        };
        return std::vector<Transform2D>{
            Transform2D::translation(shift * 0.6, shift * 0.8).compose(t),
            about(8.0, 1.0).compose(t), about(0.0, -1.0).compose(t), about(180.0, 1.0).compose(t)};
    };
    struct Tally {
        int pairs = 0;
        int flagged = 0;
        int wrong = 0;
        int wrongUnflagged = 0;
        std::array<int, 4> unflaggedByKind{};  // shift, turn 8°, mirror, turn 180°
        double lowestCorrect = 1;
        double highestWrong = -1;
    };
    const auto tally = [&](const std::vector<std::pair<cv::Mat, cv::Mat>>& pairs) {
        Tally out;
        for (const auto& [reference, moving] : pairs) {
            const auto t = registerSlices(reference, moving, params);
            ++out.pairs;
            out.flagged += t->needsReview ? 1 : 0;
            out.lowestCorrect = std::min(out.lowestCorrect, t->score);
            const auto wrong = wrongVersions(*t, reference.size());
            for (std::size_t k = 0; k < wrong.size(); ++k) {
                const double score = *alignmentScore(reference, moving, wrong[k]);
                const bool passes = score >= params.acceptScore;
                ++out.wrong;
                out.wrongUnflagged += passes ? 1 : 0;
                out.unflaggedByKind[k] += passes ? 1 : 0;
                out.highestWrong = std::max(out.highestWrong, score);
            }
        }
        return out;
    };
    Tally a;
    Tally d;
    for (auto _ : state) {
        a = tally(anhir);
        d = tally(series);
    }
    for (const auto& [prefix, t] : {std::pair{"anhir", a}, std::pair{"deepslice", d}}) {
        const std::string p = prefix;
        state.counters[p + "_pairs"] = t.pairs;
        state.counters[p + "_flagged"] = t.flagged;
        state.counters[p + "_lowest_score"] = t.lowestCorrect;
        state.counters[p + "_wrong"] = t.wrong;
        state.counters[p + "_wrong_unflagged"] = t.wrongUnflagged;
        state.counters[p + "_highest_wrong_score"] = t.highestWrong;
        const char* kinds[] = {"shift", "turn8", "mirror", "turn180"};
        for (std::size_t k = 0; k < 4; ++k) {
            state.counters[p + "_unflagged_" + kinds[k]] = t.unflaggedByKind[k];
        }
    }
}
BENCHMARK(BM_ScoreCalibration)->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();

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

BENCHMARK(BM_RegisterAnhir)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
