#pragma once

// Resampling a moving slice into the reference canvas, and the blink-comparator images an expert
// judges an alignment with. All take a Transform2D that maps moving -> reference (transform.h).

#include <string_view>
#include <utility>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

enum class Interpolation { Nearest, Linear, Cubic, Lanczos };
std::string_view interpolationName(Interpolation interpolation);
Result<Interpolation> parseInterpolation(std::string_view name);

struct WarpParams {
    Interpolation interpolation = Interpolation::Linear;
    // Value for canvas pixels the moving slice does not cover; negative = the image's maximum
    // (white: empty glass in brightfield, so uncovered areas read as "no tissue").
    double fill = -1.0;
};

// The moving slice resampled onto a canvas of `canvas` size in reference coordinates, its
// displacement field included. Keeps the pixel format (16-bit stays 16-bit).
Result<cv::Mat> warpToReference(const cv::Mat& moving, const Transform2D& transform,
                                cv::Size canvas, const WarpParams& params = {});

// The label image of one slice carried into the frame of another (an expert's zone outlines
// propagated to the next section): both transforms map their slice into a common frame (the
// stack's reference); the labels go previous -> common -> this through the affine parts (a
// displacement field is a correction of the pixels, not of the outline), by nearest neighbour,
// 0 where the previous slice does not reach. Errors: those of Transform2D::inverse when
// `sliceToCommon` is singular.
Result<cv::Mat> carryLabels(const cv::Mat& labels, const Transform2D& previousToCommon,
                            const Transform2D& sliceToCommon, cv::Size size);

// Where a warp with `transform` samples the moving image for every pixel of a canvas of `canvas`
// px, as a CV_32FC2 map for cv::remap: with pixel centres at x_l = scale * x + (scale − 1) / 2 on
// both sides (scale 1: full resolution), canvas pixel p_l samples the moving image at
// scale * A⁻¹(p + d(p)) + (scale − 1) / 2, p its full-resolution position. The affine part must
// be invertible.
cv::Mat sourceMap(const Transform2D& transform, cv::Size canvas, double scale = 1.0);

// Blink comparator, on the reference canvas, as RGB8 (16-bit scaled to 8-bit):
enum class BlinkMode {
    Blend,         // moving over reference with the given opacity
    Checkerboard,  // alternating tiles of reference and moving
    Difference,    // |reference - moving| of their gray levels, stretched to full range
};
std::string_view blinkModeName(BlinkMode mode);
Result<BlinkMode> parseBlinkMode(std::string_view name);

struct BlinkParams {
    double opacity = 0.5;  // Blend: weight of the moving slice, [0, 1]
    int tileSize = 32;     // Checkerboard: tile side in px, >= 1
};

Result<cv::Mat> blinkImage(const cv::Mat& reference, const cv::Mat& moving,
                           const Transform2D& transform, BlinkMode mode,
                           const BlinkParams& params = {});

// The flicker pair: reference and warped moving as RGB8 on the same canvas, to alternate.
Result<std::pair<cv::Mat, cv::Mat>> flickerPair(const cv::Mat& reference, const cv::Mat& moving,
                                                const Transform2D& transform);

}  // namespace microvol::pipeline
