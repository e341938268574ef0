#include "pipeline/io/image.h"

#include <cstring>

#include <opencv2/imgproc.hpp>

namespace microvol::pipeline {

Status checkImage(const cv::Mat& image, std::string_view what) {
    if (image.empty()) {
        return fail(ErrorCode::InvalidArgument, "{}: image is empty", what);
    }
    if (image.dims != 2 || image.cols > kMaxImageSide || image.rows > kMaxImageSide) {
        return fail(ErrorCode::InvalidArgument, "{}: image must be 2-D and at most {} px per side",
                    what, kMaxImageSide);
    }
    const int type = image.type();
    if (type != CV_8UC1 && type != CV_16UC1 && type != CV_8UC3) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: image must be 8-bit gray, 16-bit gray or 8-bit RGB, got {} channel(s) of "
                    "depth {}",
                    what, image.channels(), cv::depthToString(image.depth()));
    }
    return {};
}

PixelFormat pixelFormatOf(const cv::Mat& image) {
    return pixelFormatOfType(image.type());
}

PixelFormat pixelFormatOfType(int type) {
    switch (type) {
        case CV_16UC1:
            return PixelFormat::Mono16;
        case CV_8UC3:
            return PixelFormat::RGB8;
        default:
            return PixelFormat::Mono8;
    }
}

int matTypeOf(PixelFormat format) {
    switch (format) {
        case PixelFormat::Mono16:
            return CV_16UC1;
        case PixelFormat::RGB8:
            return CV_8UC3;
        case PixelFormat::Mono8:
            break;
    }
    return CV_8UC1;
}

double maxValueOf(const cv::Mat& image) {
    return image.depth() == CV_16U ? 65535.0 : 255.0;
}

cv::Mat viewOf(Frame& frame) {
    return cv::Mat(frame.height(), frame.width(), matTypeOf(frame.format()), frame.bytes().data(),
                   frame.stride());
}

cv::Mat viewOf(const Frame& frame) {
    // cv::Mat has no const view type; callers promise not to write through it.
    return cv::Mat(frame.height(), frame.width(), matTypeOf(frame.format()),
                   const_cast<std::uint8_t*>(frame.bytes().data()), frame.stride());
}

Result<Frame> toFrame(const cv::Mat& image) {
    if (auto ok = checkImage(image, "frame"); !ok) {
        return tl::unexpected(ok.error());
    }
    auto frame = Frame::create(pixelFormatOf(image), image.cols, image.rows);
    if (!frame) {
        return frame;
    }
    image.copyTo(viewOf(*frame));
    return frame;
}

cv::Mat grayOf(const cv::Mat& image) {
    if (image.channels() == 1) {
        return image;
    }
    cv::Mat gray;
    cv::cvtColor(image, gray, cv::COLOR_RGB2GRAY);
    return gray;
}

}  // namespace microvol::pipeline
