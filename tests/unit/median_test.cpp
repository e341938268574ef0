#include "pipeline/stages/median.h"

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono16;
using microvol::testing::mono8;
using microvol::testing::sameImage;

// An impulse on a flat field vanishes; an edge survives (hand-computed: borders replicate).
TEST(Median, RemovesImpulseAndKeepsEdge8Bit) {
    const cv::Mat in =
        mono8({{10, 10, 10, 90}, {10, 250, 10, 90}, {10, 10, 10, 90}, {10, 10, 10, 90}});
    auto out = median(in, {3});
    ASSERT_TRUE(out);
    const cv::Mat expected =
        mono8({{10, 10, 10, 90}, {10, 10, 10, 90}, {10, 10, 10, 90}, {10, 10, 10, 90}});
    EXPECT_TRUE(sameImage(*out, expected));
}

TEST(Median, Works16Bit) {
    const cv::Mat in = mono16({{1000, 1000, 1000}, {1000, 60000, 1000}, {1000, 1000, 5}});
    auto out = median(in, {3});
    ASSERT_TRUE(out);
    EXPECT_TRUE(
        sameImage(*out, mono16({{1000, 1000, 1000}, {1000, 1000, 1000}, {1000, 1000, 1000}})));
}

TEST(Median, FiltersRgbPerChannel) {
    cv::Mat in(3, 3, CV_8UC3, cv::Scalar(10, 20, 30));
    in.at<cv::Vec3b>(1, 1) = cv::Vec3b(255, 0, 255);
    auto out = median(in, {3});
    ASSERT_TRUE(out);
    EXPECT_EQ(out->at<cv::Vec3b>(1, 1), cv::Vec3b(10, 20, 30));
}

TEST(Median, SizeZeroIsOffAndReturnsTheSamePixels) {
    const cv::Mat in = mono8({{1, 200}, {3, 4}});
    auto out = median(in, {0});
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, in));
}

TEST(Median, ValidatesSize) {
    const cv::Mat gray8 = mono8({{1, 2}, {3, 4}});
    const cv::Mat gray16 = mono16({{1, 2}, {3, 4}});
    EXPECT_FALSE(median(gray8, {4}));
    EXPECT_FALSE(median(gray8, {-3}));
    EXPECT_TRUE(median(gray8, {7}));
    auto r = median(gray16, {7});
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message(), "median: size must be 3 or 5 for 16-bit images, got 7");
    EXPECT_TRUE(median(gray16, {5}));
    EXPECT_FALSE(median(cv::Mat(2, 2, CV_32F, cv::Scalar(0)), {3}));
}

}  // namespace
}  // namespace microvol::pipeline
