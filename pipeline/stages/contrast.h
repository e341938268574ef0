#pragma once

// Stage 1b: contrast enhancement by histogram modification (METHOD.md stage 1).
// Gray images are modified directly. RGB images keep their hue: the linear stretch applies one
// map (from the luma histogram) to all three channels; equalisation and CLAHE modify the luma
// channel Y of YCrCb and convert back.

#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

enum class ContrastMethod {
    None,      // pass through
    Stretch,   // linear: [low percentile, high percentile] -> [0, max], saturating outside
    Equalize,  // global histogram equalisation (CDF mapping)
    Clahe,     // contrast-limited adaptive histogram equalisation (OpenCV's CLAHE)
};

std::string_view contrastMethodName(ContrastMethod method);
// Parses "none", "stretch", "equalize" or "clahe".
Result<ContrastMethod> parseContrastMethod(std::string_view name);

struct ContrastParams {
    ContrastMethod method = ContrastMethod::Stretch;
    double lowPercentile = 1.0;    // Stretch: in [0, 100), below highPercentile
    double highPercentile = 99.0;  // Stretch: in (0, 100]
    double claheClipLimit = 2.0;   // Clahe: > 0 (OpenCV's unit: multiples of the mean bin)
    int claheTiles = 8;            // Clahe: tiles per side, 1..64
};

Status validate(const ContrastParams& params, const cv::Mat& image);

Result<cv::Mat> contrast(const cv::Mat& image, const ContrastParams& params);

// The gray levels at the two percentiles of the image's gray (luma) histogram: the smallest
// level whose cumulative count reaches p% of the pixels. Exposed for tests and previews.
struct StretchRange {
    int low = 0;
    int high = 0;
};
StretchRange percentileRange(const cv::Mat& gray, double lowPercentile, double highPercentile);

}  // namespace microvol::pipeline
