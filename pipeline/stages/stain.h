#pragma once

// Which gray image the nuclei threshold sees. Gray slices are used as they are. RGB slices can be
// reduced to luma, to one colour channel, or — for brightfield stains — to one stain by colour
// deconvolution (Ruifrok & Johnston 2001, the H-DAB stain vectors of their paper): the result is
// the slice as if only that stain were on it (transmitted light, 0 = fully absorbed), so stained
// objects stay dark and the threshold convention (objects are gray <= T) holds.

#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

enum class GrayChannel {
    Luma,  // ITU-R BT.601 luma
    Red,
    Green,
    Blue,
    Hematoxylin,  // H of H-DAB: nuclei in IHC and H&E-like stains
    Dab,          // DAB (brown) of H-DAB
};

std::string_view grayChannelName(GrayChannel channel);
// Parses "luma", "red", "green", "blue", "hematoxylin" or "dab".
Result<GrayChannel> parseGrayChannel(std::string_view name);

// Gray image of the slice for `channel`: same depth as gray input; CV_8UC1 for RGB input. Gray
// input accepts only Luma (there is nothing to separate).
Result<cv::Mat> grayForThreshold(const cv::Mat& image, GrayChannel channel);

}  // namespace microvol::pipeline
