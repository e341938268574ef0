// Y'CbCr to full-range RGB and luma (drivers/v4l2/ycbcr.h), against the closed-form values of
// BT.601 and BT.709 in studio and full range.

#include "drivers/v4l2/ycbcr.h"

#include <linux/videodev2.h>

#include <vector>

#include <gtest/gtest.h>

namespace microvol::drivers::v4l2 {
namespace {

// A 2x2 frame of one Y'CbCr colour, converted.
Frame convertOne(int y, int cb, int cr, const YCbCrEncoding& encoding, PixelFormat format) {
    // 4:2:0 planes of a 2x2 image: four Y', one Cb, one Cr.
    std::vector<std::uint8_t> planes{std::uint8_t(y), std::uint8_t(y),  std::uint8_t(y),
                                     std::uint8_t(y), std::uint8_t(cb), std::uint8_t(cr)};
    auto frame = *Frame::create(format, 2, 2);
    convertYuv420(planes.data(), 2, 1, encoding, frame);
    return frame;
}

TEST(YCbCr, StudioRangeBt601ReachesFullRangeExtremes) {
    const YCbCrEncoding bt601{};
    const Frame black = convertOne(16, 128, 128, bt601, PixelFormat::RGB8);
    const Frame white = convertOne(235, 128, 128, bt601, PixelFormat::RGB8);
    for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(black.row(1)[3 + c], 0);
        EXPECT_EQ(white.row(1)[3 + c], 255);
    }
    // Pure red in BT.601 studio range: Y' = 16 + 219 * 0.299, Cr = 128 + 112 (the maximum).
    const Frame red = convertOne(81, 90, 240, bt601, PixelFormat::RGB8);
    EXPECT_NEAR(red.row(0)[0], 255, 1);
    EXPECT_NEAR(red.row(0)[1], 0, 1);
    EXPECT_NEAR(red.row(0)[2], 0, 1);
    EXPECT_EQ(convertOne(235, 90, 240, bt601, PixelFormat::Mono8).row(0)[0], 255);
    EXPECT_EQ(convertOne(16, 90, 240, bt601, PixelFormat::Mono8).row(0)[0], 0);
}

TEST(YCbCr, FullRangeBt709Blue) {
    YCbCrEncoding bt709{0.2126, 0.0722, true};
    // Pure blue, full range BT.709: Y' = 255 * 0.0722 = 18.4, Cb = 128 + 127.5, Cr = 128 -
    // 127.5 * Kb / (1 - Kr).
    const double kb = 0.0722;
    const double kr = 0.2126;
    const int y = 18;
    const int cb = 255;
    const int cr = static_cast<int>(std::lround(128 - 127.5 * kb / (1 - kr)));
    const Frame blue = convertOne(y, cb, cr, bt709, PixelFormat::RGB8);
    EXPECT_NEAR(blue.row(0)[0], 0, 2);
    EXPECT_NEAR(blue.row(0)[1], 0, 2);
    EXPECT_NEAR(blue.row(0)[2], 255, 2);
}

TEST(YCbCr, DeclaredColorimetryIsHonoured) {
    const auto yuyv = encodingOf(V4L2_PIX_FMT_YUYV, V4L2_COLORSPACE_SRGB, V4L2_YCBCR_ENC_DEFAULT,
                                 V4L2_QUANTIZATION_DEFAULT);
    EXPECT_FALSE(yuyv.fullRange);
    EXPECT_DOUBLE_EQ(yuyv.kr, 0.299);
    const auto hd = encodingOf(V4L2_PIX_FMT_YUYV, V4L2_COLORSPACE_REC709, V4L2_YCBCR_ENC_DEFAULT,
                               V4L2_QUANTIZATION_DEFAULT);
    EXPECT_DOUBLE_EQ(hd.kr, 0.2126);
    // UVC drivers call MJPEG frames sRGB; JFIF data is full range regardless.
    EXPECT_TRUE(encodingOf(V4L2_PIX_FMT_MJPEG, V4L2_COLORSPACE_SRGB, V4L2_YCBCR_ENC_DEFAULT,
                           V4L2_QUANTIZATION_DEFAULT)
                    .fullRange);
    EXPECT_TRUE(encodingOf(V4L2_PIX_FMT_YUYV, V4L2_COLORSPACE_SRGB, V4L2_YCBCR_ENC_601,
                           V4L2_QUANTIZATION_FULL_RANGE)
                    .fullRange);
}

}  // namespace
}  // namespace microvol::drivers::v4l2
