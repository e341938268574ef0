#include "pipeline/stages/stain.h"

#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kChannelNames{std::array<std::pair<GrayChannel, std::string_view>, 6>{{
    {GrayChannel::Luma, "luma"},
    {GrayChannel::Red, "red"},
    {GrayChannel::Green, "green"},
    {GrayChannel::Blue, "blue"},
    {GrayChannel::Hematoxylin, "hematoxylin"},
    {GrayChannel::Dab, "dab"},
}}};

// Optical-density vectors (R, G, B) of the stains, from Ruifrok & Johnston (2001), Table 1.
constexpr std::array<double, 3> kHematoxylin{0.650, 0.704, 0.286};
constexpr std::array<double, 3> kDab{0.268, 0.570, 0.776};

cv::Vec3d normalized(const std::array<double, 3>& v) {
    const cv::Vec3d u(v[0], v[1], v[2]);
    return u / cv::norm(u);
}

// Amount of one stain per pixel, rendered as transmitted light: 255 * 10^(-concentration).
cv::Mat deconvolve(const cv::Mat& rgb, int stainRow) {
    // Optical density per channel, through a 256-entry table: OD = -log10(max(I, 1) / 255).
    cv::Mat odTable(1, 256, CV_32FC1);
    for (int i = 0; i < 256; ++i) {
        odTable.at<float>(i) = static_cast<float>(-std::log10(std::max(i, 1) / 255.0));
    }
    cv::Mat od(rgb.size(), CV_32FC3);
    for (int y = 0; y < rgb.rows; ++y) {
        const auto* in = rgb.ptr<cv::Vec3b>(y);
        auto* out = od.ptr<cv::Vec3f>(y);
        for (int x = 0; x < rgb.cols; ++x) {
            for (int c = 0; c < 3; ++c) {
                out[x][c] = odTable.at<float>(in[x][c]);
            }
        }
    }
    // Columns of the stain matrix: H, DAB and the residual (their cross product); its inverse
    // maps optical densities to stain amounts.
    const cv::Vec3d h = normalized(kHematoxylin);
    const cv::Vec3d d = normalized(kDab);
    const cv::Vec3d r = h.cross(d) / cv::norm(h.cross(d));
    const cv::Matx33d stains(h[0], d[0], r[0], h[1], d[1], r[1], h[2], d[2], r[2]);
    const cv::Matx33d unmix = stains.inv();
    const cv::Matx13d row(unmix(stainRow, 0), unmix(stainRow, 1), unmix(stainRow, 2));
    cv::Mat amount;
    cv::transform(od, amount, cv::Mat(row));
    cv::Mat transmitted;
    cv::exp(amount * -std::log(10.0), transmitted);
    cv::Mat gray;
    transmitted.convertTo(gray, CV_8U, 255.0);  // saturating; negative amounts give 255
    return gray;
}

}  // namespace

std::string_view grayChannelName(GrayChannel channel) {
    return kChannelNames.name(channel);
}

Result<GrayChannel> parseGrayChannel(std::string_view name) {
    return kChannelNames.parse(name, "channel");
}

Result<cv::Mat> grayForThreshold(const cv::Mat& image, GrayChannel channel) {
    if (auto ok = checkImage(image, "channel"); !ok) {
        return tl::unexpected(ok.error());
    }
    if (image.channels() == 1) {
        if (channel != GrayChannel::Luma) {
            return fail(ErrorCode::InvalidArgument,
                        "channel: '{}' needs an RGB slice; gray slices take 'luma'",
                        grayChannelName(channel));
        }
        return image;
    }
    switch (channel) {
        case GrayChannel::Luma:
            return grayOf(image);
        case GrayChannel::Red:
        case GrayChannel::Green:
        case GrayChannel::Blue: {
            cv::Mat plane;
            cv::extractChannel(image, plane,
                               static_cast<int>(channel) - static_cast<int>(GrayChannel::Red));
            return plane;
        }
        case GrayChannel::Hematoxylin:
            return deconvolve(image, 0);
        case GrayChannel::Dab:
            return deconvolve(image, 1);
    }
    return grayOf(image);
}

}  // namespace microvol::pipeline
