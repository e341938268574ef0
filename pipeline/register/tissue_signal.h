#pragma once

// What registration compares (internal to pipeline/register): each slice as a "tissue signal"
// image at some scale of the full-resolution slice, and the score of an alignment between two.
// Shared by the affine registration (register.cpp) and the elastic refinement (elastic.cpp), so
// that both report the same score for the same alignment.

#include <opencv2/core.hpp>

#include "pipeline/register/transform.h"

namespace microvol::pipeline::detail {

// A slice prepared for registration at one scale of the full-resolution image.
struct Level {
    cv::Mat signal;  // CV_32F, 1 − gray in [0, 1]: tissue bright, glass ~0
    cv::Mat mask;    // CV_8U tissue mask
    double scale;    // level px per full-resolution px
};

// 1 − gray scaled to [0, 1] between its 0.5 % and 99.5 % percentiles, so that a few black marks
// (printed annotations, dust, folds) or a bright corner do not set the contrast. A flat image
// gives all zeros.
cv::Mat signalOf(const cv::Mat& gray);
// Otsu's threshold of the smoothed signal, opened to drop specks.
cv::Mat tissueMaskOf(const cv::Mat& signal);
// The level of a gray image already reduced to `scale` level px per full-resolution px.
Level levelOf(const cv::Mat& reducedGray, double scale);

// Full-resolution -> level coordinates with pixel centres at integers: x_l = s x + (s − 1) / 2.
cv::Matx33d scaling(double s);
cv::Matx33d toHomogeneous(const cv::Matx23d& m);
cv::Matx23d fromHomogeneous(const cv::Matx33d& h);
// A full-resolution moving->reference matrix expressed in level coordinates of both images.
cv::Matx23d atScale(const cv::Matx23d& full, double s);
cv::Matx23d fromScale(const cv::Matx23d& level, double s);

// Normalised cross-correlation of the reference and the warped moving signal, both smoothed
// (fine texture differs between sections anyway), over the union of both tissue masks widened
// by a margin of glass, so that outlines count as much as the inner structure. `warped` and
// `warpedMask` are the moving level's signal and mask on the reference level's grid.
double correlationOverTissue(const Level& ref, const cv::Mat& warped, const cv::Mat& warpedMask);
// The score of an affine alignment given in level coordinates (both levels at one scale).
double scoreAt(const Level& ref, const Level& mov, const cv::Matx23d& movingToRef);
// The score of any full-resolution transform, its displacement field included.
double scoreAt(const Level& ref, const Level& mov, const Transform2D& movingToRef);

}  // namespace microvol::pipeline::detail
