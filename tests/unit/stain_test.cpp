#include "pipeline/stages/stain.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

// Transmitted colour of `amount` of a stain with optical-density vector `od` (Beer-Lambert):
// I_c = 255 * 10^(-amount * od_c / |od|).
cv::Vec3b stainColour(const cv::Vec3d& od, double amount) {
    const cv::Vec3d unit = od / cv::norm(od);
    cv::Vec3b rgb;
    for (int c = 0; c < 3; ++c) {
        rgb[c] = cv::saturate_cast<std::uint8_t>(255.0 * std::pow(10.0, -amount * unit[c]));
    }
    return rgb;
}

TEST(Stain, DeconvolutionRecoversAPureStainAmount) {
    const cv::Vec3d hematoxylin(0.650, 0.704, 0.286);
    const cv::Vec3d dab(0.268, 0.570, 0.776);
    cv::Mat rgb(1, 3, CV_8UC3);
    rgb.at<cv::Vec3b>(0, 0) = stainColour(hematoxylin, 0.5);
    rgb.at<cv::Vec3b>(0, 1) = stainColour(dab, 0.5);
    rgb.at<cv::Vec3b>(0, 2) = cv::Vec3b(255, 255, 255);  // glass: no stain
    auto h = grayForThreshold(rgb, GrayChannel::Hematoxylin);
    auto d = grayForThreshold(rgb, GrayChannel::Dab);
    ASSERT_TRUE(h && d);
    const double expected = 255.0 * std::pow(10.0, -0.5);   // ~80.6
    EXPECT_NEAR(h->at<std::uint8_t>(0, 0), expected, 3.0);  // 8-bit quantisation of the colour
    EXPECT_GE(h->at<std::uint8_t>(0, 1), 250);              // DAB pixel holds no hematoxylin
    EXPECT_NEAR(d->at<std::uint8_t>(0, 1), expected, 3.0);
    EXPECT_GE(d->at<std::uint8_t>(0, 0), 250);
    EXPECT_EQ(h->at<std::uint8_t>(0, 2), 255);
}

TEST(Stain, ColourChannelsAndLuma) {
    cv::Mat rgb(1, 1, CV_8UC3, cv::Scalar(10, 20, 30));
    EXPECT_EQ(grayForThreshold(rgb, GrayChannel::Red)->at<std::uint8_t>(0, 0), 10);
    EXPECT_EQ(grayForThreshold(rgb, GrayChannel::Green)->at<std::uint8_t>(0, 0), 20);
    EXPECT_EQ(grayForThreshold(rgb, GrayChannel::Blue)->at<std::uint8_t>(0, 0), 30);
    // BT.601: 0.299 * 10 + 0.587 * 20 + 0.114 * 30 = 18.2
    EXPECT_EQ(grayForThreshold(rgb, GrayChannel::Luma)->at<std::uint8_t>(0, 0), 18);
}

TEST(Stain, GraySlicesTakeLumaOnlyAndNamesParse) {
    const cv::Mat gray = microvol::testing::mono16({{1000}});
    EXPECT_EQ(grayForThreshold(gray, GrayChannel::Luma)->at<std::uint16_t>(0, 0), 1000);
    EXPECT_FALSE(grayForThreshold(gray, GrayChannel::Dab));
    EXPECT_EQ(*parseGrayChannel("hematoxylin"), GrayChannel::Hematoxylin);
    auto bad = parseGrayChannel("eosin");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message().find("valid: luma"), std::string::npos);
}

}  // namespace
}  // namespace microvol::pipeline
