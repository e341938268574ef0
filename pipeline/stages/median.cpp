#include "pipeline/stages/median.h"

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

Status validate(const MedianParams& params, const cv::Mat& image) {
    if (auto ok = checkImage(image, "median"); !ok) {
        return ok;
    }
    const int k = params.size;
    if (k == 0 || k == 1) {
        return {};
    }
    if (k < 0 || k % 2 == 0) {
        return fail(ErrorCode::InvalidArgument, "median: size must be 0 (off) or odd, got {}", k);
    }
    if (image.depth() == CV_16U && k > 5) {
        return fail(ErrorCode::InvalidArgument,
                    "median: size must be 3 or 5 for 16-bit images, got {}", k);
    }
    if (k > 255) {
        return fail(ErrorCode::InvalidArgument, "median: size must be <= 255, got {}", k);
    }
    return {};
}

Result<cv::Mat> median(const cv::Mat& image, const MedianParams& params) {
    if (auto ok = validate(params, image); !ok) {
        return tl::unexpected(ok.error());
    }
    if (params.size <= 1) {
        return image;
    }
    cv::Mat out;
    cv::medianBlur(image, out, params.size);
    return out;
}

}  // namespace microvol::pipeline
