#pragma once

// The pipeline's image type is cv::Mat restricted to the three layouts a Frame can hold:
// CV_8UC1 (Mono8), CV_16UC1 (Mono16) and CV_8UC3 (RGB8, channels in R, G, B order). These helpers
// check that contract at stage boundaries and convert between Mat and Frame.

#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"

namespace microvol::pipeline {

// Fails unless `image` is non-empty, within kMaxImageSide and of a supported type. `what` names
// the image in the message ("median: input image must be ...").
Status checkImage(const cv::Mat& image, std::string_view what);

// The PixelFormat of a Mat that passed checkImage (of its OpenCV type).
PixelFormat pixelFormatOf(const cv::Mat& image);
PixelFormat pixelFormatOfType(int type);
int matTypeOf(PixelFormat format);

// Largest sample value of the image's depth: 255 or 65535.
double maxValueOf(const cv::Mat& image);

// A Mat that shares the frame's pixels (no copy); valid while the frame lives and is not moved.
cv::Mat viewOf(Frame& frame);
cv::Mat viewOf(const Frame& frame);  // the Mat must not be written to

// Copies a Mat into a new Frame (the Mat need not be continuous).
Result<Frame> toFrame(const cv::Mat& image);

// Gray version of an image: Mono8/Mono16 are returned as-is (shared), RGB8 becomes Mono8 luma
// (ITU-R BT.601 weights, as cv::COLOR_RGB2GRAY).
cv::Mat grayOf(const cv::Mat& image);

}  // namespace microvol::pipeline
