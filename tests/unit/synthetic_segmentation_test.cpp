// Segmentation against ground truth: synthetic sections with known nuclei masks and the
// artifacts real sections carry (noise, uneven illumination, a fold, a blade line).

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"
#include "pipeline/stages/slice_chain.h"
#include "tests/support/mat_helpers.h"
#include "tests/tools/synthetic_section.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::dice;
using microvol::testing::makeSyntheticSection;
using microvol::testing::SyntheticOptions;

constexpr int kMinSize = 30;  // smaller than the smallest nucleus (pi * 5 * 5 ~ 78 px)

struct Case {
    PixelFormat format;
    std::uint64_t seed;
};
// The case as test output names it, not its bytes.
void PrintTo(const Case& c, std::ostream* out) {
    *out << pixelFormatName(c.format) << " seed " << c.seed;
}

class SyntheticSegmentation : public ::testing::TestWithParam<Case> {
  protected:
    SyntheticOptions options() const {
        SyntheticOptions o;
        o.format = GetParam().format;
        o.seed = GetParam().seed;
        return o;
    }
    SliceChainParams params(const SyntheticOptions& o) const {
        SliceChainParams p;
        p.median.size = 3;
        p.contrast.method = ContrastMethod::None;  // the threshold is in raw gray levels
        p.segment = SegmentParams{microvol::testing::separatingThreshold(o), false, 3, kMinSize};
        return p;
    }
};

TEST_P(SyntheticSegmentation, DiceAgainstGroundTruthIsAtLeast095) {
    const auto o = options();
    const auto section = makeSyntheticSection(o);
    auto out = processSlice(section.image, params(o), 1);
    ASSERT_TRUE(out) << out.error().message();
    const double score = dice(out->mask, section.nucleiMask);
    EXPECT_GE(score, 0.95) << pixelFormatName(o.format) << " seed " << o.seed;
}

TEST_P(SyntheticSegmentation, NoComponentSmallerThanMinSizeSurvives) {
    const auto o = options();
    auto out = processSlice(makeSyntheticSection(o).image, params(o), 0);
    ASSERT_TRUE(out);
    cv::Mat labels;
    cv::Mat stats;
    cv::Mat centroids;
    const int n = cv::connectedComponentsWithStats(out->mask, labels, stats, centroids, 8);
    ASSERT_GT(n, 1);
    for (int i = 1; i < n; ++i) {
        EXPECT_GE(stats.at<int>(i, cv::CC_STAT_AREA), kMinSize) << "component " << i;
    }
}

TEST_P(SyntheticSegmentation, ArtifactsDoNotBecomeNuclei) {
    const auto o = options();
    const auto section = makeSyntheticSection(o);
    auto out = processSlice(section.image, params(o), 0);
    ASSERT_TRUE(out);
    // Away from true nuclei (a 2 px margin for blurred edges), fold and blade line stay unmarked,
    // but for the odd pixel where the line grazes a nucleus and its stub stays attached.
    cv::Mat nearNuclei;
    cv::dilate(section.nucleiMask, nearNuclei, cv::Mat::ones(5, 5, CV_8U));
    const cv::Mat falseOnArtifacts = out->mask & section.artifactMask & ~nearNuclei;
    EXPECT_LE(cv::countNonZero(falseOnArtifacts), cv::countNonZero(section.artifactMask) / 500);
    // The threshold alone does pick up the blade line: the median and the morphology are what
    // remove it.
    const cv::Mat raw = thresholdMask(grayOf(section.image), params(o).segment->threshold, false);
    EXPECT_GT(cv::countNonZero(raw & section.artifactMask & ~nearNuclei), 100);
}

INSTANTIATE_TEST_SUITE_P(Formats, SyntheticSegmentation,
                         ::testing::Values(Case{PixelFormat::Mono8, 1}, Case{PixelFormat::Mono8, 2},
                                           Case{PixelFormat::Mono16, 3},
                                           Case{PixelFormat::Mono16, 4}, Case{PixelFormat::RGB8, 5},
                                           Case{PixelFormat::RGB8, 6}),
                         [](const auto& instance) {
                             return std::string(pixelFormatName(instance.param.format)) + "_seed" +
                                    std::to_string(instance.param.seed);
                         });

TEST(SyntheticSections, GeneratorIsDeterministicAndSeedsDiffer) {
    SyntheticOptions o;
    const auto a = makeSyntheticSection(o);
    const auto b = makeSyntheticSection(o);
    EXPECT_EQ(microvol::testing::countDifferences(a.image, b.image), 0);
    o.seed = 2;
    EXPECT_GT(microvol::testing::countDifferences(a.image, makeSyntheticSection(o).image), 0);
    EXPECT_GT(cv::countNonZero(a.nucleiMask), 50 * 78);  // most of the 80 nuclei were placed
}

}  // namespace
}  // namespace microvol::pipeline
