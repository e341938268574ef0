// Y'CbCr to full-range RGB and luma (drivers/v4l2/ycbcr.h), against the closed-form values of
// BT.601 and BT.709 in studio and full range; MJPG frames through libv4lconvert and the decoder
// (ycbcr_decoder.h) against OpenCV's independent JPEG decoder.

#include "drivers/v4l2/ycbcr.h"

#include <linux/videodev2.h>

#include <libv4l-plugin.h>
#include <libv4lconvert.h>

#include <cerrno>

#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "drivers/v4l2/ycbcr_decoder.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "tests/support/test_data.h"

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

// libv4lconvert asks its device what it is before converting anything; decoding itself needs no
// device. This stand-in (named as such: not a camera) says "a capture device with no formats".
int describeNoDevice(void* /*private*/, int /*fd*/, unsigned long request, void* argument) {
    if (request == VIDIOC_QUERYCAP) {
        auto* capability = static_cast<v4l2_capability*>(argument);
        *capability = {};
        capability->capabilities = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
        capability->device_caps = capability->capabilities;
        return 0;
    }
    errno = EINVAL;
    return -1;
}

// Purpose: the MJPG path a USB webcam takes: a real section JPEG-encoded as a camera would,
// decoded by libv4lconvert into 4:2:0 and converted as full-range JFIF, equals OpenCV's own
// decoding of the same bytes within rounding. Example failure: MJPG taken as studio range
// (contrast stretched by 255/219).
TEST(YCbCrDecoder, MjpegFramesMatchAnIndependentDecoder) {
    auto section =
        pipeline::readImage(pipeline::expandSliceInputs({testing::sampleSeriesDir()})->front());
    ASSERT_TRUE(section);
    const cv::Mat rgb = (*section)(cv::Rect(0, 0, 512, 320));  // MJPG sizes are whole 16x16 blocks
    cv::Mat bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    std::vector<std::uint8_t> jpeg;
    ASSERT_TRUE(cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 92}));
    libv4l_dev_ops noDevice{};
    noDevice.ioctl = &describeNoDevice;
    v4lconvert_data* converter = v4lconvert_create_with_dev_ops(-1, nullptr, &noDevice);
    ASSERT_NE(converter, nullptr);
    v4l2_format wire{};
    wire.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    wire.fmt.pix.pixelformat = V4L2_PIX_FMT_MJPEG;
    wire.fmt.pix.width = 512;
    wire.fmt.pix.height = 320;
    wire.fmt.pix.colorspace = V4L2_COLORSPACE_SRGB;  // what UVC drivers report for MJPG
    YCbCrDecoder decoder(converter, wire);
    auto colour = *Frame::create(PixelFormat::RGB8, 512, 320);
    auto luma = *Frame::create(PixelFormat::Mono8, 512, 320);
    const auto decoded = decoder.decode(jpeg, colour);
    ASSERT_TRUE(decoded) << decoded.error().message();
    ASSERT_TRUE(decoder.decode(jpeg, luma));
    cv::Mat reference;
    cv::cvtColor(cv::imdecode(jpeg, cv::IMREAD_COLOR), reference, cv::COLOR_BGR2RGB);
    const cv::Mat referenceLuma = cv::imdecode(jpeg, cv::IMREAD_GRAYSCALE);
    // Bounds: the two decoders upsample chroma differently (libv4lconvert's 4:2:0 output is
    // replicated here, libjpeg's is interpolated), so bar-sharp edges differ by a few levels.
    EXPECT_LT(
        cv::norm(pipeline::viewOf(colour), reference, cv::NORM_L1) / double(reference.total() * 3),
        2.0);
    EXPECT_LT(cv::norm(pipeline::viewOf(luma), referenceLuma, cv::NORM_L1) /
                  double(referenceLuma.total()),
              0.5);
    // A truncated frame is DataLoss, not a frame (libjpeg alone would fill the rest with gray).
    const std::vector<std::uint8_t> truncated(jpeg.begin(), jpeg.begin() + jpeg.size() / 3);
    const auto broken = decoder.decode(truncated, colour);
    ASSERT_FALSE(broken);
    EXPECT_EQ(broken.error().code(), ErrorCode::DataLoss);
    // Zero padding after the end marker, as some UVC cameras send, is fine.
    std::vector<std::uint8_t> padded = jpeg;
    padded.resize(jpeg.size() + 100, 0);
    EXPECT_TRUE(decoder.decode(padded, colour));
    v4lconvert_destroy(converter);
}

}  // namespace
}  // namespace microvol::drivers::v4l2
