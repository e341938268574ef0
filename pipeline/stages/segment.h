#pragma once

// Stage 3: nuclei segmentation (METHOD.md stage 3). A global threshold picks object pixels (dense
// tissue is dark: gray <= T; `invert` picks bright objects: gray >= T), a morphological opening
// then closing with a disk removes spikes and thin bridges, and 8-connected components smaller
// than a minimum size are removed. RGB slices are thresholded on the gray image of a chosen
// channel (luma by default; see stain.h). Masks are CV_8UC1 with 255 = object, 0 = background,
// the size of the slice.

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/stages/stain.h"

namespace microvol::pipeline {

struct SegmentParams {
    int threshold = 128;   // in the image's scale: 0..255 (8-bit, RGB luma) or 0..65535
    bool invert = false;   // false: objects are gray <= threshold; true: gray >= threshold
    int diskDiameter = 3;  // structuring element for open/close, px; 0 or 1 = no morphology
    int minSize = 0;       // components with fewer pixels are removed; 0 = keep all
    GrayChannel channel = GrayChannel::Luma;  // what RGB slices are thresholded on
};

Status validate(const SegmentParams& params, const cv::Mat& image);

// Otsu's threshold of the histogram of the image's gray for `channel`, in the image's scale: a
// starting suggestion for the interactive threshold.
Result<int> suggestThreshold(const cv::Mat& image, GrayChannel channel = GrayChannel::Luma);

// The full segmentation: threshold -> open -> close -> remove small components.
Result<cv::Mat> segmentNuclei(const cv::Mat& image, const SegmentParams& params);

// The steps, for previews and tests. Each takes and returns a 0/255 CV_8UC1 mask, except
// thresholdMask, which takes a 1-channel gray image (see grayForThreshold).
cv::Mat thresholdMask(const cv::Mat& gray, int threshold, bool invert);
// Digital disk of the given diameter: the pixels of a D x D grid whose centres lie within
// floor(D/2) of the grid centre. Matches skimage.morphology.disk(r) for D = 2r + 1 (D = 3 is the
// 4-connected cross); D = 2 is the full 2 x 2 block.
cv::Mat diskElement(int diameter);
cv::Mat openClose(const cv::Mat& mask, int diskDiameter);
cv::Mat removeSmallComponents(const cv::Mat& mask, int minSize);

}  // namespace microvol::pipeline
