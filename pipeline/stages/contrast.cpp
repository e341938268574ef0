#include "pipeline/stages/contrast.h"

#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/io/image.h"
#include "pipeline/stages/lookup.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kMethodNames{std::array<std::pair<ContrastMethod, std::string_view>, 4>{{
    {ContrastMethod::None, "none"},
    {ContrastMethod::Stretch, "stretch"},
    {ContrastMethod::Equalize, "equalize"},
    {ContrastMethod::Clahe, "clahe"},
}}};

// Smallest level whose cumulative count reaches `fraction` of `total`.
int levelAtFraction(const std::vector<std::uint32_t>& bins, std::uint64_t total, double fraction) {
    const double target = fraction * static_cast<double>(total);
    std::uint64_t cumulative = 0;
    for (std::size_t level = 0; level < bins.size(); ++level) {
        cumulative += bins[level];
        if (static_cast<double>(cumulative) >= target && cumulative > 0) {
            return static_cast<int>(level);
        }
    }
    return static_cast<int>(bins.size()) - 1;
}

LookupTable stretchTable(int low, int high, int maxLevel) {
    LookupTable lut(static_cast<std::size_t>(maxLevel) + 1);
    const double scale = static_cast<double>(maxLevel) / static_cast<double>(high - low);
    for (int v = 0; v <= maxLevel; ++v) {
        const double mapped = std::round((v - low) * scale);
        lut[static_cast<std::size_t>(v)] =
            static_cast<std::uint16_t>(std::clamp(mapped, 0.0, static_cast<double>(maxLevel)));
    }
    return lut;
}

// Global equalisation: level v -> round((cdf(v) - cdf_min) / (N - cdf_min) * max), the mapping
// cv::equalizeHist uses for 8-bit images, here for either depth.
LookupTable equalizeTable(const cv::Mat& gray) {
    const auto bins = histogramOf(gray);
    const std::uint64_t total = gray.total();
    const int maxLevel = static_cast<int>(bins.size()) - 1;
    std::size_t first = 0;
    while (first < bins.size() && bins[first] == 0) {
        ++first;
    }
    LookupTable lut(bins.size(), 0);
    const std::uint64_t firstCount = bins[first];
    if (total == firstCount) {  // one level only: nothing to spread
        for (std::size_t v = 0; v < lut.size(); ++v) {
            lut[v] = static_cast<std::uint16_t>(v);
        }
        return lut;
    }
    const double scale = maxLevel / static_cast<double>(total - firstCount);
    std::uint64_t cumulative = 0;
    for (std::size_t v = first + 1; v < bins.size(); ++v) {
        cumulative += bins[v];
        lut[v] = static_cast<std::uint16_t>(
            std::clamp(std::round(static_cast<double>(cumulative) * scale), 0.0,
                       static_cast<double>(maxLevel)));
    }
    return lut;
}

cv::Mat equalizeGray(const cv::Mat& gray, const ContrastParams& params) {
    if (params.method == ContrastMethod::Clahe) {
        auto clahe =
            cv::createCLAHE(params.claheClipLimit, cv::Size(params.claheTiles, params.claheTiles));
        cv::Mat out;
        clahe->apply(gray, out);
        return out;
    }
    return applyLookup(gray, equalizeTable(gray));
}

}  // namespace

std::string_view contrastMethodName(ContrastMethod method) {
    return kMethodNames.name(method);
}

Result<ContrastMethod> parseContrastMethod(std::string_view name) {
    return kMethodNames.parse(name, "contrast: method");
}

StretchRange percentileRange(const cv::Mat& gray, double lowPercentile, double highPercentile) {
    const auto bins = histogramOf(gray);
    return StretchRange{levelAtFraction(bins, gray.total(), lowPercentile / 100.0),
                        levelAtFraction(bins, gray.total(), highPercentile / 100.0)};
}

Status validate(const ContrastParams& p, const cv::Mat& image) {
    if (auto ok = checkImage(image, "contrast"); !ok) {
        return ok;
    }
    if (p.method == ContrastMethod::Stretch) {
        if (!(p.lowPercentile >= 0.0 && p.lowPercentile < 100.0)) {
            return fail(ErrorCode::InvalidArgument,
                        "contrast: low percentile must be in [0, 100), got {}", p.lowPercentile);
        }
        if (!(p.highPercentile > p.lowPercentile && p.highPercentile <= 100.0)) {
            return fail(ErrorCode::InvalidArgument,
                        "contrast: high percentile must be in ({}, 100], got {}", p.lowPercentile,
                        p.highPercentile);
        }
    }
    if (p.method == ContrastMethod::Clahe) {
        if (!(p.claheClipLimit > 0.0) || !std::isfinite(p.claheClipLimit)) {
            return fail(ErrorCode::InvalidArgument,
                        "contrast: CLAHE clip limit must be > 0, got {}", p.claheClipLimit);
        }
        if (p.claheTiles < 1 || p.claheTiles > 64) {
            return fail(ErrorCode::InvalidArgument,
                        "contrast: CLAHE tiles per side must be within 1..64, got {}",
                        p.claheTiles);
        }
    }
    return {};
}

Result<cv::Mat> contrast(const cv::Mat& image, const ContrastParams& params) {
    if (auto ok = validate(params, image); !ok) {
        return tl::unexpected(ok.error());
    }
    switch (params.method) {
        case ContrastMethod::None:
            return image;
        case ContrastMethod::Stretch: {
            const auto range =
                percentileRange(grayOf(image), params.lowPercentile, params.highPercentile);
            if (range.high <= range.low) {
                return image.clone();  // flat image: no spread to stretch
            }
            return applyLookup(
                image, stretchTable(range.low, range.high, static_cast<int>(maxValueOf(image))));
        }
        case ContrastMethod::Equalize:
        case ContrastMethod::Clahe: {
            if (image.channels() == 1) {
                return equalizeGray(image, params);
            }
            cv::Mat ycrcb;
            cv::cvtColor(image, ycrcb, cv::COLOR_RGB2YCrCb);
            std::vector<cv::Mat> planes;
            cv::split(ycrcb, planes);
            planes[0] = equalizeGray(planes[0], params);
            cv::merge(planes, ycrcb);
            cv::Mat out;
            cv::cvtColor(ycrcb, out, cv::COLOR_YCrCb2RGB);
            return out;
        }
    }
    return image;
}

}  // namespace microvol::pipeline
