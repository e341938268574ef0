#include "pipeline/register/warp.h"

#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kInterpolationNames{std::array<std::pair<Interpolation, std::string_view>, 4>{{
    {Interpolation::Nearest, "nearest"},
    {Interpolation::Linear, "linear"},
    {Interpolation::Cubic, "cubic"},
    {Interpolation::Lanczos, "lanczos"},
}}};

constexpr EnumNames kBlinkNames{std::array<std::pair<BlinkMode, std::string_view>, 3>{{
    {BlinkMode::Blend, "blend"},
    {BlinkMode::Checkerboard, "checkerboard"},
    {BlinkMode::Difference, "difference"},
}}};

int cvInterpolation(Interpolation i) {
    switch (i) {
        case Interpolation::Nearest:
            return cv::INTER_NEAREST;
        case Interpolation::Cubic:
            return cv::INTER_CUBIC;
        case Interpolation::Lanczos:
            return cv::INTER_LANCZOS4;
        case Interpolation::Linear:
            break;
    }
    return cv::INTER_LINEAR;
}

cv::Mat toRgb8(const cv::Mat& image) {
    cv::Mat eight = image;
    if (image.depth() == CV_16U) {
        image.convertTo(eight, CV_8U, 255.0 / 65535.0);
    }
    if (eight.channels() == 3) {
        return eight;
    }
    cv::Mat rgb;
    cv::cvtColor(eight, rgb, cv::COLOR_GRAY2RGB);
    return rgb;
}

// Reference and warped moving slice, both RGB8 on the reference canvas.
Result<std::pair<cv::Mat, cv::Mat>> commonCanvas(const cv::Mat& reference, const cv::Mat& moving,
                                                 const Transform2D& transform) {
    if (auto ok = checkImage(reference, "blink: reference"); !ok) {
        return tl::unexpected(ok.error());
    }
    auto warped = warpToReference(moving, transform, reference.size());
    if (!warped) {
        return tl::unexpected(warped.error());
    }
    return std::pair{toRgb8(reference), toRgb8(*warped)};
}

}  // namespace

std::string_view interpolationName(Interpolation i) {
    return kInterpolationNames.name(i);
}
Result<Interpolation> parseInterpolation(std::string_view name) {
    return kInterpolationNames.parse(name, "warp: interpolation");
}
std::string_view blinkModeName(BlinkMode mode) {
    return kBlinkNames.name(mode);
}
Result<BlinkMode> parseBlinkMode(std::string_view name) {
    return kBlinkNames.parse(name, "blink: mode");
}

Result<cv::Mat> warpToReference(const cv::Mat& moving, const Transform2D& transform,
                                cv::Size canvas, const WarpParams& params) {
    if (auto ok = checkImage(moving, "warp"); !ok) {
        return tl::unexpected(ok.error());
    }
    if (canvas.width < 1 || canvas.height < 1 || canvas.width > kMaxImageSide ||
        canvas.height > kMaxImageSide) {
        return fail(ErrorCode::InvalidArgument, "warp: canvas must be 1..{} px per side, got {}x{}",
                    kMaxImageSide, canvas.width, canvas.height);
    }
    if (auto inverse = transform.affine().inverse(); !inverse) {
        return tl::unexpected(inverse.error().withContext("warp"));
    }
    const double fill = params.fill < 0 ? maxValueOf(moving) : params.fill;
    cv::Mat out;
    if (transform.elastic) {
        cv::remap(moving, out, sourceMap(transform, canvas), cv::noArray(),
                  cvInterpolation(params.interpolation), cv::BORDER_CONSTANT,
                  cv::Scalar::all(fill));
        return out;
    }
    // The matrix maps moving (source) to reference (destination), as warpAffine expects.
    cv::warpAffine(moving, out, cv::Mat(transform.matrix()), canvas,
                   cvInterpolation(params.interpolation), cv::BORDER_CONSTANT,
                   cv::Scalar::all(fill));
    return out;
}

Result<cv::Mat> carryLabels(const cv::Mat& labels, const Transform2D& previousToCommon,
                            const Transform2D& sliceToCommon, cv::Size size) {
    auto commonToSlice = sliceToCommon.affine().inverse();
    if (!commonToSlice) {
        return tl::unexpected(commonToSlice.error());
    }
    return warpToReference(labels, commonToSlice->compose(previousToCommon.affine()), size,
                           {Interpolation::Nearest, 0.0});
}

cv::Mat sourceMap(const Transform2D& transform, cv::Size canvas, double scale) {
    const double o = 0.5 * (scale - 1.0);
    const cv::Matx33d inverse = transform.homogeneous().inv();
    const cv::Mat displacement = transform.elastic ? transform.elastic->dense(canvas, scale)
                                                   : cv::Mat::zeros(canvas, CV_32FC2);
    cv::Mat map(canvas, CV_32FC2);
    for (int y = 0; y < canvas.height; ++y) {
        const auto* d = displacement.ptr<cv::Vec2f>(y);
        auto* out = map.ptr<cv::Vec2f>(y);
        const double py = (y - o) / scale;
        for (int x = 0; x < canvas.width; ++x) {
            const double qx = (x - o) / scale + d[x][0];
            const double qy = py + d[x][1];
            const double mx = inverse(0, 0) * qx + inverse(0, 1) * qy + inverse(0, 2);
            const double my = inverse(1, 0) * qx + inverse(1, 1) * qy + inverse(1, 2);
            out[x] =
                cv::Vec2f(static_cast<float>(scale * mx + o), static_cast<float>(scale * my + o));
        }
    }
    return map;
}

Result<cv::Mat> blinkImage(const cv::Mat& reference, const cv::Mat& moving,
                           const Transform2D& transform, BlinkMode mode,
                           const BlinkParams& params) {
    if (!(params.opacity >= 0.0 && params.opacity <= 1.0)) {
        return fail(ErrorCode::InvalidArgument, "blink: opacity must be within [0, 1], got {}",
                    params.opacity);
    }
    if (params.tileSize < 1) {
        return fail(ErrorCode::InvalidArgument, "blink: tile size must be >= 1 px, got {}",
                    params.tileSize);
    }
    auto pair = commonCanvas(reference, moving, transform);
    if (!pair) {
        return tl::unexpected(pair.error());
    }
    const auto& [ref, mov] = *pair;
    cv::Mat out;
    switch (mode) {
        case BlinkMode::Blend:
            cv::addWeighted(ref, 1.0 - params.opacity, mov, params.opacity, 0.0, out);
            break;
        case BlinkMode::Checkerboard: {
            out = ref.clone();
            for (int y = 0; y < out.rows; y += params.tileSize) {
                for (int x = 0; x < out.cols; x += params.tileSize) {
                    if (((x / params.tileSize) + (y / params.tileSize)) % 2 == 1) {
                        const cv::Rect tile = cv::Rect(x, y, params.tileSize, params.tileSize) &
                                              cv::Rect(0, 0, out.cols, out.rows);
                        mov(tile).copyTo(out(tile));
                    }
                }
            }
            break;
        }
        case BlinkMode::Difference: {
            cv::Mat diff;
            cv::absdiff(grayOf(ref), grayOf(mov), diff);
            cv::normalize(diff, diff, 0, 255, cv::NORM_MINMAX);
            cv::cvtColor(diff, out, cv::COLOR_GRAY2RGB);
            break;
        }
    }
    return out;
}

Result<std::pair<cv::Mat, cv::Mat>> flickerPair(const cv::Mat& reference, const cv::Mat& moving,
                                                const Transform2D& transform) {
    return commonCanvas(reference, moving, transform);
}

}  // namespace microvol::pipeline
