#pragma once

// Stage 3, last step: merging the nuclei mask back into the slice (METHOD.md stage 3.4), and the
// preview image an expert tunes the threshold with.

#include <array>
#include <cstdint>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

struct MergeParams {
    // Gray slices: value written into segmented pixels (paper: 0, or 1 in series 2), in the
    // image's scale.
    int markValue = 0;
    // RGB slices: segmented pixels are painted red on odd and yellow on even slice indices, so
    // neighbours are easy to tell apart when registering.
    int sliceIndex = 0;
};

inline constexpr std::array<std::uint8_t, 3> kMarkRed{255, 0, 0};
inline constexpr std::array<std::uint8_t, 3> kMarkYellow{255, 255, 0};

Status validate(const MergeParams& params, const cv::Mat& image);

// Copy of `image` with mask pixels (non-zero) marked. `mask` must be CV_8UC1 of the image's size.
Result<cv::Mat> mergeMask(const cv::Mat& image, const cv::Mat& mask, const MergeParams& params);

struct PreviewParams {
    std::array<std::uint8_t, 3> colour{255, 0, 0};  // overlay colour, RGB
    double opacity = 0.5;                           // in [0, 1]
};

// RGB8 image for interactive tuning: the slice (16-bit scaled to 8-bit, gray as gray) with the
// mask blended over it in `colour` at `opacity`.
Result<cv::Mat> segmentationPreview(const cv::Mat& image, const cv::Mat& mask,
                                    const PreviewParams& params);

}  // namespace microvol::pipeline
