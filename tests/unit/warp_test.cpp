#include "pipeline/register/warp.h"

#include <gtest/gtest.h>

#include "pipeline/io/image.h"
#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::sameImage;

cv::Mat ramp16() {
    cv::Mat m(6, 8, CV_16U);
    for (int y = 0; y < m.rows; ++y) {
        for (int x = 0; x < m.cols; ++x) {
            m.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(1000 * x + 7 * y);
        }
    }
    return m;
}

TEST(Warp, IntegerTranslationMovesPixelsExactlyAndKeeps16Bit) {
    const cv::Mat moving = ramp16();
    // Moving point (x, y) lands on reference (x + 2, y + 1).
    auto out = warpToReference(moving, Transform2D::translation(2, 1), moving.size(),
                               {Interpolation::Nearest, 0.0});
    ASSERT_TRUE(out);
    ASSERT_EQ(out->type(), CV_16UC1);
    EXPECT_EQ(out->at<std::uint16_t>(1, 2), moving.at<std::uint16_t>(0, 0));
    EXPECT_EQ(out->at<std::uint16_t>(5, 7), moving.at<std::uint16_t>(4, 5));
    EXPECT_EQ(out->at<std::uint16_t>(0, 0), 0);  // uncovered: the given fill
    auto white = warpToReference(moving, Transform2D::translation(2, 1), moving.size());
    ASSERT_TRUE(white);
    EXPECT_EQ(white->at<std::uint16_t>(0, 0), 65535);  // default fill: the image's maximum
    auto linear = warpToReference(moving, Transform2D::translation(0.5, 0), moving.size(),
                                  {Interpolation::Linear, 0.0});
    ASSERT_TRUE(linear);
    EXPECT_EQ(linear->at<std::uint16_t>(2, 3),
              (moving.at<std::uint16_t>(2, 2) + moving.at<std::uint16_t>(2, 3)) / 2);
}

TEST(Warp, RejectsBadInput) {
    EXPECT_FALSE(warpToReference(ramp16(), Transform2D(cv::Matx23d(0, 0, 0, 0, 0, 0)), {8, 6}));
    EXPECT_FALSE(warpToReference(ramp16(), Transform2D(), {0, 6}));
    EXPECT_FALSE(parseInterpolation("bilinear"));
    EXPECT_EQ(*parseInterpolation("lanczos"), Interpolation::Lanczos);
}

TEST(Blink, ModesOnTheReferenceCanvas) {
    const cv::Mat reference(4, 4, CV_8U, cv::Scalar(200));
    const cv::Mat moving(3, 3, CV_8U, cv::Scalar(100));
    const Transform2D identity;
    auto blend = blinkImage(reference, moving, identity, BlinkMode::Blend, {0.25, 2});
    ASSERT_TRUE(blend);
    EXPECT_EQ(blend->type(), CV_8UC3);
    EXPECT_EQ(blend->size(), reference.size());
    EXPECT_EQ(blend->at<cv::Vec3b>(0, 0), cv::Vec3b(175, 175, 175));  // 0.75*200 + 0.25*100
    EXPECT_EQ(blend->at<cv::Vec3b>(3, 3), cv::Vec3b(214, 214, 214));  // moving's fill is 255

    auto checker = blinkImage(reference, moving, identity, BlinkMode::Checkerboard, {0.5, 2});
    ASSERT_TRUE(checker);
    EXPECT_EQ(checker->at<cv::Vec3b>(0, 0), cv::Vec3b(200, 200, 200));  // tile (0, 0): reference
    EXPECT_EQ(checker->at<cv::Vec3b>(0, 2), cv::Vec3b(100, 100, 100));  // tile (1, 0): moving

    auto same = blinkImage(reference, reference, identity, BlinkMode::Difference);
    ASSERT_TRUE(same);
    EXPECT_EQ(cv::countNonZero(microvol::pipeline::grayOf(*same)), 0);

    auto pair = flickerPair(reference, moving, identity);
    ASSERT_TRUE(pair);
    EXPECT_EQ(pair->first.size(), pair->second.size());
    EXPECT_EQ(pair->second.at<cv::Vec3b>(1, 1), cv::Vec3b(100, 100, 100));

    EXPECT_FALSE(blinkImage(reference, moving, identity, BlinkMode::Blend, {1.5, 2}));
    EXPECT_FALSE(blinkImage(reference, moving, identity, BlinkMode::Checkerboard, {0.5, 0}));
    EXPECT_FALSE(parseBlinkMode("flicker"));
}

}  // namespace
}  // namespace microvol::pipeline
