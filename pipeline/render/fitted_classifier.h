#pragma once

// Classifier parameters fitted to a volume's gray levels (issue 15), for renders that do not set
// them: the paper's defaults (and Levoy's iso 60) suit the paper's data, and on other stains and
// exposures they render almost nothing. From the volume's gray-level histogram:
//   glass  = Otsu's split between tissue (dark) and glass (bright, usually the most voxels);
//   tissue = the levels below it: its 1st percentile (the darkest: nuclei) and its median.
// Then, on the 0–255 scale:
//   density: L_inf = tissue 1 %, L_sup = glass, L = tissue median, the exp constant chosen so
//            that α(median) = 0.5 (eq. 2), opacity scale 0.5: the bulk of the tissue translucent,
//            the darkest opaque, glass clear;
//   levoy:   one surface half-way between the tissue median and glass (the tissue's outline);
//   drebin:  the paper's four materials mapped linearly from the paper's gray range (nuclei at 0,
//            air from 215) onto [tissue 1 %, glass].
// A volume without tissue distinct from glass (< 0.1 % of voxels below the split, or the two
// sides' means less than 16 levels apart: one population split in two) has no fit; callers keep
// the defaults.

#include <array>
#include <optional>

#include <opencv2/core.hpp>

#include "pipeline/render/classifier.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// Voxel counts per gray level on the 0–255 scale (16-bit samples divided by 257, rounded down).
using GrayHistogram = std::array<double, 256>;

GrayHistogram grayHistogram(const cv::Mat& slice);  // CV_8UC1 or CV_16UC1
GrayHistogram grayHistogram(const Volume& volume);
// a + b and a − b, bin by bin (histograms of slices add up to the volume's; counts stay exact
// integers in double far beyond any volume's voxel count, so a running sum can drop a slice).
GrayHistogram operator+(const GrayHistogram& a, const GrayHistogram& b);
GrayHistogram operator-(const GrayHistogram& a, const GrayHistogram& b);

struct TissueLevels {
    double darkest = 0;  // 1st percentile of the tissue's levels
    double median = 0;   // median of the tissue's levels
    double glass = 0;    // the split: levels at or above it are glass
    double tissueFraction = 0;
};

std::optional<TissueLevels> tissueLevels(const GrayHistogram& histogram);

// The parameters of `kind` fitted to `levels` (the other kinds keep their defaults).
ClassifierParams fittedClassifier(ClassifierKind kind, const TissueLevels& levels);

}  // namespace microvol::pipeline
