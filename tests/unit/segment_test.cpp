#include "pipeline/stages/segment.h"

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono16;
using microvol::testing::mono8;
using microvol::testing::sameImage;

TEST(Threshold, DarkObjectsAreAtOrBelowT) {
    EXPECT_TRUE(
        sameImage(thresholdMask(mono8({{99, 100, 101}}), 100, false), mono8({{255, 255, 0}})));
    EXPECT_TRUE(
        sameImage(thresholdMask(mono8({{99, 100, 101}}), 100, true), mono8({{0, 255, 255}})));
    EXPECT_TRUE(
        sameImage(thresholdMask(mono16({{20000, 20001}}), 20000, false), mono8({{255, 0}})));
    cv::Mat rgb(1, 2, CV_8UC3);
    rgb.at<cv::Vec3b>(0, 0) = cv::Vec3b(50, 50, 50);
    rgb.at<cv::Vec3b>(0, 1) = cv::Vec3b(250, 250, 250);
    EXPECT_TRUE(sameImage(thresholdMask(*grayForThreshold(rgb, GrayChannel::Luma), 128, false),
                          mono8({{255, 0}})));
    EXPECT_TRUE(sameImage(*segmentNuclei(rgb, {128, false, 0, 0}), mono8({{255, 0}})));
}

TEST(Disk, DigitalDisksHaveTheDocumentedShapes) {
    EXPECT_EQ(cv::countNonZero(diskElement(1)), 1);
    EXPECT_EQ(cv::countNonZero(diskElement(2)), 4);  // full 2x2 block
    EXPECT_TRUE(sameImage(diskElement(3), mono8({{0, 1, 0}, {1, 1, 1}, {0, 1, 0}})));
    EXPECT_EQ(cv::countNonZero(diskElement(4)), 12);  // 4x4 without corners
    EXPECT_EQ(cv::countNonZero(diskElement(5)), 13);  // skimage.morphology.disk(2)
    EXPECT_EQ(cv::countNonZero(diskElement(7)), 29);  // skimage.morphology.disk(3)
}

TEST(OpenClose, OpeningRemovesSpursAndClosingFillsPinholes) {
    // A 3x3 block of object pixels with a one-pixel spur to the right and a pinhole nowhere:
    // opening with the cross keeps the block's cross-reachable part and drops the spur.
    const cv::Mat spur = mono8({{0, 0, 0, 0, 0, 0, 0},
                                {0, 255, 255, 255, 0, 0, 0},
                                {0, 255, 255, 255, 255, 255, 0},
                                {0, 255, 255, 255, 0, 0, 0},
                                {0, 0, 0, 0, 0, 0, 0}});
    const cv::Mat opened = openClose(spur, 3);
    EXPECT_EQ(opened.at<std::uint8_t>(2, 5), 0);    // spur gone
    EXPECT_EQ(opened.at<std::uint8_t>(2, 2), 255);  // body kept

    cv::Mat holed(9, 9, CV_8U, cv::Scalar(255));
    holed.at<std::uint8_t>(4, 4) = 0;
    EXPECT_EQ(openClose(holed, 3).at<std::uint8_t>(4, 4), 255);
    EXPECT_TRUE(sameImage(openClose(spur, 0), spur));
}

TEST(SmallComponents, EightConnectedComponentsBelowMinSizeAreRemoved) {
    // Left: 3 pixels connected only diagonally (one 8-connected component of size 3).
    // Right: a single pixel. With n = 3 the diagonal chain survives and the single pixel goes.
    const cv::Mat mask = mono8({{255, 0, 0, 0, 0}, {0, 255, 0, 0, 0}, {0, 0, 255, 0, 255}});
    EXPECT_TRUE(sameImage(removeSmallComponents(mask, 3),
                          mono8({{255, 0, 0, 0, 0}, {0, 255, 0, 0, 0}, {0, 0, 255, 0, 0}})));
    EXPECT_EQ(cv::countNonZero(removeSmallComponents(mask, 4)), 0);
    EXPECT_TRUE(sameImage(removeSmallComponents(mask, 0), mask));
}

TEST(SuggestThreshold, OtsuLandsBetweenTheModes) {
    for (int type : {CV_8UC1, CV_16UC1}) {
        const double scale = type == CV_16UC1 ? 257.0 : 1.0;
        cv::Mat image(40, 40, type, cv::Scalar(200 * scale));
        image(cv::Rect(0, 0, 15, 40)).setTo(cv::Scalar(60 * scale));
        auto t = suggestThreshold(image);
        ASSERT_TRUE(t);
        EXPECT_GE(*t, 60 * scale);
        EXPECT_LT(*t, 200 * scale);
        // ... and segmenting with it picks exactly the dark block.
        auto mask = segmentNuclei(image, {*t, false, 0, 0});
        ASSERT_TRUE(mask);
        EXPECT_EQ(cv::countNonZero(*mask), 15 * 40);
    }
}

TEST(Segment, ValidatesParametersAgainstTheImage) {
    const cv::Mat gray8 = mono8({{1, 2}});
    auto high = segmentNuclei(gray8, {256, false, 3, 0});
    ASSERT_FALSE(high);
    EXPECT_EQ(high.error().message(),
              "segment: threshold must be within 0..255 for this image, got 256");
    EXPECT_TRUE(segmentNuclei(mono16({{1, 2}}), {256, false, 3, 0}));
    EXPECT_FALSE(segmentNuclei(gray8, {10, false, -1, 0}));
    EXPECT_FALSE(segmentNuclei(gray8, {10, false, 500, 0}));
    auto channel = segmentNuclei(gray8, {10, false, 3, 0, GrayChannel::Hematoxylin});
    ASSERT_FALSE(channel);
    EXPECT_EQ(channel.error().message(),
              "segment: channel 'hematoxylin' needs an RGB slice; gray slices take 'luma'");
    auto size = segmentNuclei(gray8, {10, false, 3, -5});
    ASSERT_FALSE(size);
    EXPECT_EQ(size.error().message(), "segment: minimum size must be >= 0 px, got -5");
}

}  // namespace
}  // namespace microvol::pipeline
