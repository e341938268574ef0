#include "pipeline/stages/merge.h"

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono16;
using microvol::testing::mono8;
using microvol::testing::sameImage;

const cv::Mat kMask = mono8({{255, 0}, {0, 255}});

TEST(Merge, GraySlicesGetTheMarkValue) {
    auto out = mergeMask(mono8({{10, 20}, {30, 40}}), kMask, {0, 0});
    ASSERT_TRUE(out);
    EXPECT_TRUE(sameImage(*out, mono8({{0, 20}, {30, 0}})));
    auto out16 = mergeMask(mono16({{1000, 2000}, {3000, 4000}}), kMask, {1, 0});
    ASSERT_TRUE(out16);
    EXPECT_TRUE(sameImage(*out16, mono16({{1, 2000}, {3000, 1}})));
}

TEST(Merge, RgbSlicesAreRedOnOddAndYellowOnEvenIndices) {
    const cv::Mat rgb(2, 2, CV_8UC3, cv::Scalar(100, 110, 120));
    auto odd = mergeMask(rgb, kMask, {0, 7});
    auto even = mergeMask(rgb, kMask, {0, 8});
    ASSERT_TRUE(odd && even);
    EXPECT_EQ(odd->at<cv::Vec3b>(0, 0), cv::Vec3b(255, 0, 0));
    EXPECT_EQ(even->at<cv::Vec3b>(1, 1), cv::Vec3b(255, 255, 0));
    EXPECT_EQ(odd->at<cv::Vec3b>(0, 1), cv::Vec3b(100, 110, 120));
    EXPECT_EQ(rgb.at<cv::Vec3b>(0, 0), cv::Vec3b(100, 110, 120));  // input untouched
}

TEST(Merge, ValidatesMarkAndMask) {
    auto mark = mergeMask(mono8({{1, 2}, {3, 4}}), kMask, {300, 0});
    ASSERT_FALSE(mark);
    EXPECT_EQ(mark.error().message(),
              "merge: mark value must be within 0..255 for this image, got 300");
    EXPECT_TRUE(mergeMask(mono16({{1, 2}, {3, 4}}), kMask, {300, 0}));
    auto size = mergeMask(mono8({{1, 2, 3}}), kMask, {0, 0});
    ASSERT_FALSE(size);
    EXPECT_NE(size.error().message().find("mask is 2x2 but the slice is 3x1"), std::string::npos);
    EXPECT_FALSE(mergeMask(mono8({{1, 2}, {3, 4}}), mono16({{1, 2}, {3, 4}}), {0, 0}));
    EXPECT_FALSE(mergeMask(mono8({{1, 2}, {3, 4}}), kMask, {0, -1}));
}

TEST(Preview, BlendsTheMaskColourOverTheSlice) {
    auto preview = segmentationPreview(mono16({{65535, 0}, {0, 65535}}), kMask, {{255, 0, 0}, 0.5});
    ASSERT_TRUE(preview);
    ASSERT_EQ(preview->type(), CV_8UC3);
    // Masked white pixel: half white, half red = (255, 128, 128) (rounded); unmasked stay gray.
    const auto masked = preview->at<cv::Vec3b>(0, 0);
    EXPECT_EQ(masked[0], 255);
    EXPECT_NEAR(masked[1], 128, 1);
    EXPECT_NEAR(masked[2], 128, 1);
    EXPECT_EQ(preview->at<cv::Vec3b>(0, 1), cv::Vec3b(0, 0, 0));
    EXPECT_FALSE(segmentationPreview(mono8({{1, 2}, {3, 4}}), kMask, {{0, 0, 0}, 1.5}));
}

}  // namespace
}  // namespace microvol::pipeline
