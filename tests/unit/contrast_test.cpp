#include "pipeline/stages/contrast.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono16;
using microvol::testing::mono8;
using microvol::testing::sameImage;

ContrastParams stretch(double low, double high) {
    ContrastParams p;
    p.method = ContrastMethod::Stretch;
    p.lowPercentile = low;
    p.highPercentile = high;
    return p;
}

TEST(Contrast, FullRangeStretch8BitHandComputed) {
    // [10, 40] -> [0, 255]: v' = round((v - 10) * 255 / 30) = 0, 85, 170, 255.
    auto out = contrast(mono8({{10, 20, 30, 40}}), stretch(0, 100));
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, mono8({{0, 85, 170, 255}})));
}

TEST(Contrast, PercentilesClipTheTails8Bit) {
    // 10 pixels: levels 0, 50 x8, 250. 10 % -> the smallest level reaching 1 pixel = 0;
    // to reach 20 % (2 px) the level is 50; 90 % (9 px) is 50; 100 % is 250.
    const cv::Mat in = mono8({{0, 50, 50, 50, 50, 50, 50, 50, 50, 250}});
    const auto range = percentileRange(in, 20, 95);
    EXPECT_EQ(range.low, 50);
    EXPECT_EQ(range.high, 250);
    auto out = contrast(in, stretch(20, 95));
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, mono8({{0, 0, 0, 0, 0, 0, 0, 0, 0, 255}})));
}

TEST(Contrast, Stretch16BitHandComputed) {
    // [1000, 3000] -> [0, 65535]: 2000 -> round(1000 * 65535 / 2000) = round(32767.5) = 32768.
    auto out = contrast(mono16({{1000, 2000, 3000}}), stretch(0, 100));
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, mono16({{0, 32768, 65535}})));
}

TEST(Contrast, StretchRgbAppliesTheLumaMapToEveryChannel) {
    cv::Mat in(1, 2, CV_8UC3);
    in.at<cv::Vec3b>(0, 0) = cv::Vec3b(100, 100, 100);  // luma 100
    in.at<cv::Vec3b>(0, 1) = cv::Vec3b(200, 200, 200);  // luma 200
    auto out = contrast(in, stretch(0, 100));
    ASSERT_TRUE(out);
    EXPECT_EQ(out->at<cv::Vec3b>(0, 0), cv::Vec3b(0, 0, 0));
    EXPECT_EQ(out->at<cv::Vec3b>(0, 1), cv::Vec3b(255, 255, 255));
}

TEST(Contrast, FlatImageIsLeftUnchanged) {
    auto out = contrast(mono16({{700, 700}, {700, 700}}), stretch(1, 99));
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, mono16({{700, 700}, {700, 700}})));
}

// Independent reference: OpenCV's own equalizeHist on 8-bit images.
TEST(Contrast, Equalize8BitMatchesOpenCv) {
    cv::Mat in(64, 64, CV_8U);
    cv::RNG rng(11);
    rng.fill(in, cv::RNG::NORMAL, 90, 20);
    cv::Mat reference;
    cv::equalizeHist(in, reference);
    ContrastParams p;
    p.method = ContrastMethod::Equalize;
    auto out = contrast(in, p);
    ASSERT_TRUE(out);
    cv::Mat diff;
    cv::absdiff(*out, reference, diff);
    double maxDiff = 0;
    cv::minMaxLoc(diff, nullptr, &maxDiff);
    EXPECT_LE(maxDiff, 1.0);  // float vs double rounding at .5 ties only
}

TEST(Contrast, Equalize16BitSpreadsToFullRangeMonotonically) {
    const cv::Mat in = mono16({{100, 100, 200, 300}});
    ContrastParams p;
    p.method = ContrastMethod::Equalize;
    auto out = contrast(in, p);
    ASSERT_TRUE(out);
    // cdf: 100 -> 2 (the minimum, maps to 0), 200 -> 3, 300 -> 4; scale 65535 / (4 - 2).
    EXPECT_TRUE(sameImage(*out, mono16({{0, 0, 32768, 65535}})));
}

TEST(Contrast, ClaheKeepsTypeAndSizeForEveryDepth) {
    ContrastParams p;
    p.method = ContrastMethod::Clahe;
    for (int type : {CV_8UC1, CV_16UC1, CV_8UC3}) {
        cv::Mat in(40, 50, type);
        cv::RNG rng(5);
        rng.fill(in, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 30000 : 120);
        auto out = contrast(in, p);
        ASSERT_TRUE(out) << out.error().message();
        EXPECT_EQ(out->type(), type);
        EXPECT_EQ(out->size(), in.size());
        EXPECT_GT(microvol::testing::countDifferences(*out, in), 0);
    }
}

TEST(Contrast, ValidatesParameters) {
    const cv::Mat in = mono8({{1, 2}});
    auto bad = contrast(in, stretch(50, 40));
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().message(), "contrast: high percentile must be in (50, 100], got 40");
    EXPECT_FALSE(contrast(in, stretch(-1, 99)));
    ContrastParams clahe;
    clahe.method = ContrastMethod::Clahe;
    clahe.claheTiles = 0;
    EXPECT_FALSE(contrast(in, clahe));
    clahe.claheTiles = 8;
    clahe.claheClipLimit = 0;
    EXPECT_FALSE(contrast(in, clahe));
    EXPECT_FALSE(parseContrastMethod("gamma"));
    EXPECT_EQ(*parseContrastMethod("clahe"), ContrastMethod::Clahe);
    EXPECT_EQ(contrastMethodName(ContrastMethod::Equalize), "equalize");
}

}  // namespace
}  // namespace microvol::pipeline
