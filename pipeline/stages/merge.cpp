#include "pipeline/stages/merge.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

Status checkMask(const cv::Mat& mask, const cv::Mat& image, std::string_view what) {
    if (mask.type() != CV_8UC1) {
        return fail(ErrorCode::InvalidArgument, "{}: mask must be 8-bit single-channel", what);
    }
    if (mask.size() != image.size()) {
        return fail(ErrorCode::InvalidArgument, "{}: mask is {}x{} but the slice is {}x{}", what,
                    mask.cols, mask.rows, image.cols, image.rows);
    }
    return {};
}

}  // namespace

Status validate(const MergeParams& params, const cv::Mat& image) {
    if (auto ok = checkImage(image, "merge"); !ok) {
        return ok;
    }
    const int maxValue = static_cast<int>(maxValueOf(image));
    if (image.channels() == 1 && (params.markValue < 0 || params.markValue > maxValue)) {
        return fail(ErrorCode::InvalidArgument,
                    "merge: mark value must be within 0..{} for this image, got {}", maxValue,
                    params.markValue);
    }
    if (params.sliceIndex < 0) {
        return fail(ErrorCode::InvalidArgument, "merge: slice index must be >= 0, got {}",
                    params.sliceIndex);
    }
    return {};
}

Result<cv::Mat> mergeMask(const cv::Mat& image, const cv::Mat& mask, const MergeParams& params) {
    if (auto ok = validate(params, image); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkMask(mask, image, "merge"); !ok) {
        return tl::unexpected(ok.error());
    }
    cv::Mat out = image.clone();
    if (image.channels() == 1) {
        out.setTo(cv::Scalar(params.markValue), mask);
    } else {
        const auto& mark = params.sliceIndex % 2 == 1 ? kMarkRed : kMarkYellow;
        out.setTo(cv::Scalar(mark[0], mark[1], mark[2]), mask);
    }
    return out;
}

Result<cv::Mat> segmentationPreview(const cv::Mat& image, const cv::Mat& mask,
                                    const PreviewParams& params) {
    if (auto ok = checkImage(image, "preview"); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkMask(mask, image, "preview"); !ok) {
        return tl::unexpected(ok.error());
    }
    if (!(params.opacity >= 0.0 && params.opacity <= 1.0)) {
        return fail(ErrorCode::InvalidArgument, "preview: opacity must be within [0, 1], got {}",
                    params.opacity);
    }
    cv::Mat base8 = image;
    if (image.depth() == CV_16U) {
        image.convertTo(base8, CV_8U, 255.0 / 65535.0);
    }
    cv::Mat base;
    if (base8.channels() == 1) {
        cv::cvtColor(base8, base, cv::COLOR_GRAY2RGB);
    } else {
        base = base8.clone();
    }
    cv::Mat tinted;
    const cv::Mat colour(base.size(), CV_8UC3,
                         cv::Scalar(params.colour[0], params.colour[1], params.colour[2]));
    cv::addWeighted(base, 1.0 - params.opacity, colour, params.opacity, 0.0, tinted);
    tinted.copyTo(base, mask);
    return base;
}

}  // namespace microvol::pipeline
