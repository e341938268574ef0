#pragma once

// The elastic part of a transform between sections (issue 14): a smooth in-plane deformation
// defined on the REFERENCE canvas, applied after the transform's affine matrix A.
//
// Convention: at a reference pixel p the refined slice shows what the affine alone shows at
// p + d(p), i.e. the moving slice is sampled at A⁻¹(p + d(p)). So a landmark at p in the
// reference corresponds to A⁻¹(p + d(p)) in the moving slice.
//
// Stored as a coarse grid of displacements (full-resolution reference px): node (c, r) sits at
// reference pixel (c * spacing, r * spacing); between nodes the displacement is bilinear, beyond
// the last nodes it is the nearest node's. The grid covers the canvas: ceil((w − 1) / spacing) + 1
// columns, ceil((h − 1) / spacing) + 1 rows. Immutable once made.

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

class DisplacementField {
  public:
    // `grid`: CV_32FC2 (dx, dy) of the size the canvas and spacing imply, every value finite and
    // rounded to 0.001 px (so that the JSON form reads back to the same bytes: rounded here).
    static Result<DisplacementField> create(cv::Size canvas, int spacing, const cv::Mat& grid);

    // The grid size a canvas and spacing imply (canvas >= 1 px, spacing >= 1).
    static cv::Size gridSize(cv::Size canvas, int spacing);

    cv::Size canvas() const { return canvas_; }
    int spacing() const { return spacing_; }
    const cv::Mat& grid() const { return grid_; }

    // The displacement at reference point p (full-resolution px).
    cv::Point2d at(const cv::Point2d& p) const;
    // The displacement (full-resolution px, CV_32FC2) at every pixel of a canvas of `size` px
    // whose pixel centres sit at x_l = scale * x + (scale − 1) / 2 (scale 1: the reference canvas).
    cv::Mat dense(cv::Size size, double scale = 1.0) const;
    // The largest |d| over the nodes, px.
    double maxMagnitude() const;

  private:
    DisplacementField(cv::Size canvas, int spacing, cv::Mat grid);
    cv::Size canvas_;
    int spacing_ = 1;
    cv::Mat grid_;
};

}  // namespace microvol::pipeline
