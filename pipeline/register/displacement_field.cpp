#include "pipeline/register/displacement_field.h"

#include <cmath>

#include <opencv2/imgproc.hpp>

namespace microvol::pipeline {

DisplacementField::DisplacementField(cv::Size canvas, int spacing, cv::Mat grid)
    : canvas_(canvas), spacing_(spacing), grid_(std::move(grid)) {}

cv::Size DisplacementField::gridSize(cv::Size canvas, int spacing) {
    return {(canvas.width - 1 + spacing - 1) / spacing + 1,
            (canvas.height - 1 + spacing - 1) / spacing + 1};
}

Result<DisplacementField> DisplacementField::create(cv::Size canvas, int spacing,
                                                    const cv::Mat& grid) {
    if (canvas.width < 1 || canvas.height < 1) {
        return fail(ErrorCode::InvalidArgument, "elastic field: canvas must be >= 1 px, got {}x{}",
                    canvas.width, canvas.height);
    }
    if (spacing < 1) {
        return fail(ErrorCode::InvalidArgument, "elastic field: spacing must be >= 1 px, got {}",
                    spacing);
    }
    const cv::Size expected = gridSize(canvas, spacing);
    if (grid.type() != CV_32FC2 || grid.size() != expected) {
        return fail(ErrorCode::InvalidArgument,
                    "elastic field: a {}x{} canvas at spacing {} needs {}x{} nodes of (dx, dy), "
                    "got {}x{}",
                    canvas.width, canvas.height, spacing, expected.width, expected.height,
                    grid.cols, grid.rows);
    }
    cv::Mat rounded = grid.clone();
    for (int r = 0; r < rounded.rows; ++r) {
        auto* row = rounded.ptr<cv::Vec2f>(r);
        for (int c = 0; c < rounded.cols; ++c) {
            for (int k = 0; k < 2; ++k) {
                if (!std::isfinite(row[c][k])) {
                    return fail(ErrorCode::InvalidArgument,
                                "elastic field: node ({}, {}) is not a finite displacement", c, r);
                }
                row[c][k] = static_cast<float>(std::round(row[c][k] * 1000.0) / 1000.0);
            }
        }
    }
    return DisplacementField(canvas, spacing, std::move(rounded));
}

cv::Point2d DisplacementField::at(const cv::Point2d& p) const {
    const double gx = std::clamp(p.x / spacing_, 0.0, grid_.cols - 1.0);
    const double gy = std::clamp(p.y / spacing_, 0.0, grid_.rows - 1.0);
    const int c0 = std::min(static_cast<int>(gx), grid_.cols - 1);
    const int r0 = std::min(static_cast<int>(gy), grid_.rows - 1);
    const int c1 = std::min(c0 + 1, grid_.cols - 1);
    const int r1 = std::min(r0 + 1, grid_.rows - 1);
    const double fx = gx - c0;
    const double fy = gy - r0;
    const auto node = [&](int r, int c) { return grid_.at<cv::Vec2f>(r, c); };
    cv::Point2d d;
    for (int k = 0; k < 2; ++k) {
        const double top = (1 - fx) * node(r0, c0)[k] + fx * node(r0, c1)[k];
        const double bottom = (1 - fx) * node(r1, c0)[k] + fx * node(r1, c1)[k];
        (k == 0 ? d.x : d.y) = (1 - fy) * top + fy * bottom;
    }
    return d;
}

cv::Mat DisplacementField::dense(cv::Size size, double scale) const {
    // Canvas pixel x_l is full-resolution x = (x_l − o) / scale, grid coordinate x / spacing.
    const double o = 0.5 * (scale - 1.0);
    cv::Mat xs(1, size.width, CV_32F);
    cv::Mat ys(size.height, 1, CV_32F);
    for (int x = 0; x < size.width; ++x) {
        xs.at<float>(0, x) = static_cast<float>((x - o) / scale / spacing_);
    }
    for (int y = 0; y < size.height; ++y) {
        ys.at<float>(y, 0) = static_cast<float>((y - o) / scale / spacing_);
    }
    cv::Mat mapX;
    cv::Mat mapY;
    cv::repeat(xs, size.height, 1, mapX);
    cv::repeat(ys, 1, size.width, mapY);
    cv::Mat out;
    cv::remap(grid_, out, mapX, mapY, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    return out;
}

double DisplacementField::maxMagnitude() const {
    double most = 0;
    for (int r = 0; r < grid_.rows; ++r) {
        const auto* row = grid_.ptr<cv::Vec2f>(r);
        for (int c = 0; c < grid_.cols; ++c) {
            most = std::max(most, std::hypot(double(row[c][0]), double(row[c][1])));
        }
    }
    return most;
}

}  // namespace microvol::pipeline
