#include "pipeline/register/elastic.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/io/image.h"
#include "pipeline/register/tissue_signal.h"

namespace microvol::pipeline {

namespace {

using namespace detail;

// Dense-flow settings, in working px. Chosen on 6 of the 20 ANHIR pairs (3 of the 5 stains) and
// checked on the other 14 (bench/README.md): the window spans a few nuclei, the local
// normalisation about one.
constexpr double kLocalContrastSigma = 6.0;
constexpr double kDeviationFloor = 0.05;  // keeps flat glass from being amplified to noise
constexpr int kFlowLevels = 4;
constexpr int kFlowWindow = 11;
constexpr int kFlowIterations = 5;
constexpr double kTissueSignal = 0.25;  // signal above which a pixel carries flow evidence

// (x − local mean) / local deviation, mapped to 8 bits around mid-gray.
cv::Mat locallyNormalised(const cv::Mat& signal) {
    cv::Mat mean;
    cv::Mat meanOfSquares;
    cv::GaussianBlur(signal, mean, cv::Size(), kLocalContrastSigma);
    cv::GaussianBlur(signal.mul(signal), meanOfSquares, cv::Size(), kLocalContrastSigma);
    cv::Mat variance = meanOfSquares - mean.mul(mean);
    cv::max(variance, 1e-6, variance);
    cv::Mat deviation;
    cv::sqrt(variance, deviation);
    cv::Mat normalised = (signal - mean) / (deviation + kDeviationFloor);
    cv::Mat out;
    normalised.convertTo(out, CV_8U, 0.25 * 255.0, 0.5 * 255.0);  // saturates outside ±2 σ
    return out;
}

// Gaussian of σ over the flow, each pixel weighted by `weight` (normalised convolution).
cv::Mat smoothedWhere(const cv::Mat& flow, const cv::Mat& weight, double sigma) {
    cv::Mat weightSum;
    cv::GaussianBlur(weight, weightSum, cv::Size(), sigma);
    cv::max(weightSum, 1e-3, weightSum);
    cv::Mat channels[2];
    cv::split(flow, channels);
    for (auto& c : channels) {
        cv::GaussianBlur(c.mul(weight), c, cv::Size(), sigma);
        c /= weightSum;
    }
    cv::Mat out;
    cv::merge(channels, 2, out);
    return out;
}

Level levelAt(const cv::Mat& image, double scale) {
    cv::Mat gray = grayOf(image);
    const cv::Size size(std::max(8, static_cast<int>(std::lround(gray.cols * scale))),
                        std::max(8, static_cast<int>(std::lround(gray.rows * scale))));
    if (gray.size() != size) {
        cv::resize(gray, gray, size, 0, 0, cv::INTER_AREA);
    }
    return levelOf(gray, scale);
}

}  // namespace

Status validate(const ElasticParams& p) {
    if (p.workingPixels < 16'384 || p.workingPixels > 4'194'304) {
        return fail(ErrorCode::InvalidArgument,
                    "elastic: working pixels must be within 16384..4194304, got {}",
                    p.workingPixels);
    }
    if (!(p.smoothing >= 1.0 && p.smoothing <= 64.0)) {
        return fail(ErrorCode::InvalidArgument,
                    "elastic: smoothing must be within 1..64 working px, got {}", p.smoothing);
    }
    if (p.gridSpacing < 1 || p.gridSpacing > 64) {
        return fail(ErrorCode::InvalidArgument,
                    "elastic: grid spacing must be within 1..64 working px, got {}", p.gridSpacing);
    }
    if (!(p.maxDisplacement > 0.0 && p.maxDisplacement <= 0.5)) {
        return fail(ErrorCode::InvalidArgument,
                    "elastic: max displacement must be within (0, 0.5] of the diagonal, got {}",
                    p.maxDisplacement);
    }
    if (!(p.minGain >= 0.0 && p.minGain <= 1.0)) {
        return fail(ErrorCode::InvalidArgument, "elastic: min gain must be within 0..1, got {}",
                    p.minGain);
    }
    return {};
}

Result<Transform2D> refineElastic(const cv::Mat& reference, const cv::Mat& moving,
                                  const Transform2D& affine, const ElasticParams& params) {
    if (auto ok = validate(params); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkImage(reference, "elastic: reference"); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkImage(moving, "elastic: moving"); !ok) {
        return tl::unexpected(ok.error());
    }
    const Transform2D start = affine.affine();
    if (auto inverse = start.inverse(); !inverse) {
        return tl::unexpected(inverse.error().withContext("elastic"));
    }
    const cv::Size canvas = reference.size();
    const double scale =
        std::min(1.0, std::sqrt(static_cast<double>(params.workingPixels) / canvas.area()));
    const Level ref = levelAt(reference, scale);
    const Level mov = levelAt(moving, scale);

    cv::Mat warped;
    cv::warpAffine(mov.signal, warped, cv::Mat(atScale(start.matrix(), scale)), ref.signal.size(),
                   cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
    // flow(p): where the warped moving signal shows what the reference shows at p.
    cv::Mat flow;
    cv::calcOpticalFlowFarneback(locallyNormalised(ref.signal), locallyNormalised(warped), flow,
                                 0.5, kFlowLevels, kFlowWindow, kFlowIterations, 7, 1.5, 0);
    cv::Mat evidence = (ref.signal > kTissueSignal) | (warped > kTissueSignal);
    evidence.convertTo(evidence, CV_32F, 1.0 / 255.0);
    flow = smoothedWhere(flow, evidence, params.smoothing);

    // Sampled at the grid nodes, in full-resolution px.
    const int spacing = std::max(1, static_cast<int>(std::lround(params.gridSpacing / scale)));
    const cv::Size gridSize = DisplacementField::gridSize(canvas, spacing);
    const double o = 0.5 * (scale - 1.0);
    cv::Mat nodeX(gridSize, CV_32F);
    cv::Mat nodeY(gridSize, CV_32F);
    for (int r = 0; r < gridSize.height; ++r) {
        for (int c = 0; c < gridSize.width; ++c) {
            nodeX.at<float>(r, c) = static_cast<float>(scale * c * spacing + o);
            nodeY.at<float>(r, c) = static_cast<float>(scale * r * spacing + o);
        }
    }
    cv::Mat grid;
    cv::remap(flow, grid, nodeX, nodeY, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    grid /= scale;
    const double most = params.maxDisplacement * std::hypot(canvas.width, canvas.height);
    for (int r = 0; r < grid.rows; ++r) {
        for (auto* node = grid.ptr<cv::Vec2f>(r); node != grid.ptr<cv::Vec2f>(r) + grid.cols;
             ++node) {
            const double length = std::hypot((*node)[0], (*node)[1]);
            if (length > most) {
                *node *= static_cast<float>(most / length);
            }
        }
    }
    auto field = DisplacementField::create(canvas, spacing, grid);
    if (!field) {
        return tl::unexpected(field.error().withContext("elastic"));
    }

    Transform2D refined = affine;
    refined.elastic = std::make_shared<const DisplacementField>(std::move(*field));
    const double before = scoreAt(ref, mov, start);
    const double after = scoreAt(ref, mov, refined);
    if (!(after >= before + params.minGain)) {
        return start;  // the affine as it came, without a field
    }
    refined.score = after;
    return refined;
}

}  // namespace microvol::pipeline
