#pragma once

// Stage 1a: median filter against camera noise (METHOD.md stage 1; the paper uses 3x3).

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

struct MedianParams {
    // Window side in px: 0 or 1 = off, otherwise odd. OpenCV's 16-bit median supports 3 and 5
    // only; 8-bit gray and RGB (per channel) allow odd sizes up to 255.
    int size = 3;
};

Status validate(const MedianParams& params, const cv::Mat& image);

// Returns the filtered image (same type and size; borders replicate the edge pixels). When the
// filter is off the result shares the input's pixels; like every stage, it never writes to its
// input.
Result<cv::Mat> median(const cv::Mat& image, const MedianParams& params);

}  // namespace microvol::pipeline
