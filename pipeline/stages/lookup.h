#pragma once

// Per-sample lookup tables shared by the intensity stages (contrast, zones) and the gray-level
// histogram they are built from. Helpers, not stages: callers have validated their images.

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace microvol::pipeline {

// One entry per input level: 256 for 8-bit images, 65536 for 16-bit ones; values must fit the
// image's depth.
using LookupTable = std::vector<std::uint16_t>;

// Counts of each gray level of a 1-channel 8- or 16-bit image (256 or 65536 bins).
std::vector<std::uint32_t> histogramOf(const cv::Mat& gray);

// Applies `lut` to every sample (every channel) of an 8-bit or 16-bit image; same type out.
cv::Mat applyLookup(const cv::Mat& image, const LookupTable& lut);

}  // namespace microvol::pipeline
