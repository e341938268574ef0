#include "pipeline/stages/segment.h"

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

// Largest disk accepted: beyond this the "nuclei" are bigger than any at light-microscope scale.
constexpr int kMaxDiskDiameter = 101;

}  // namespace

Status validate(const SegmentParams& p, const cv::Mat& image) {
    if (auto ok = checkImage(image, "segment"); !ok) {
        return ok;
    }
    const int maxValue = static_cast<int>(maxValueOf(image));
    if (p.threshold < 0 || p.threshold > maxValue) {
        return fail(ErrorCode::InvalidArgument,
                    "segment: threshold must be within 0..{} for this image, got {}", maxValue,
                    p.threshold);
    }
    if (p.diskDiameter < 0 || p.diskDiameter > kMaxDiskDiameter) {
        return fail(ErrorCode::InvalidArgument,
                    "segment: disk diameter must be within 0..{} px, got {}", kMaxDiskDiameter,
                    p.diskDiameter);
    }
    if (image.channels() == 1 && p.channel != GrayChannel::Luma) {
        return fail(ErrorCode::InvalidArgument,
                    "segment: channel '{}' needs an RGB slice; gray slices take 'luma'",
                    grayChannelName(p.channel));
    }
    if (p.minSize < 0) {
        return fail(ErrorCode::InvalidArgument, "segment: minimum size must be >= 0 px, got {}",
                    p.minSize);
    }
    return {};
}

Result<int> suggestThreshold(const cv::Mat& image, GrayChannel channel) {
    auto gray = grayForThreshold(image, channel);
    if (!gray) {
        return tl::unexpected(gray.error().withContext("threshold suggestion"));
    }
    cv::Mat ignored;
    // OpenCV's Otsu returns the last level of the lower class: objects are gray <= T.
    const double t =
        cv::threshold(*gray, ignored, 0, maxValueOf(*gray), cv::THRESH_BINARY | cv::THRESH_OTSU);
    return static_cast<int>(t);
}

cv::Mat thresholdMask(const cv::Mat& gray, int threshold, bool invert) {
    CV_Assert(gray.channels() == 1);
    cv::Mat mask;
    cv::compare(gray, cv::Scalar(threshold), mask, invert ? cv::CMP_GE : cv::CMP_LE);
    return mask;
}

cv::Mat diskElement(int diameter) {
    cv::Mat element = cv::Mat::zeros(diameter, diameter, CV_8U);
    const double centre = (diameter - 1) / 2.0;
    const double radius = diameter / 2;  // floor(D / 2), integer division on purpose
    for (int y = 0; y < diameter; ++y) {
        for (int x = 0; x < diameter; ++x) {
            const double dx = x - centre;
            const double dy = y - centre;
            if (dx * dx + dy * dy <= radius * radius) {
                element.at<std::uint8_t>(y, x) = 1;
            }
        }
    }
    return element;
}

cv::Mat openClose(const cv::Mat& mask, int diskDiameter) {
    if (diskDiameter <= 1) {
        return mask;
    }
    const cv::Mat element = diskElement(diskDiameter);
    cv::Mat opened;
    cv::Mat closed;
    cv::morphologyEx(mask, opened, cv::MORPH_OPEN, element);
    cv::morphologyEx(opened, closed, cv::MORPH_CLOSE, element);
    return closed;
}

cv::Mat removeSmallComponents(const cv::Mat& mask, int minSize) {
    if (minSize <= 1) {
        return mask;
    }
    cv::Mat labels;
    cv::Mat stats;
    cv::Mat centroids;
    const int count = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
    std::vector<std::uint8_t> keep(static_cast<std::size_t>(count), 0);
    for (int label = 1; label < count; ++label) {
        keep[static_cast<std::size_t>(label)] =
            stats.at<int>(label, cv::CC_STAT_AREA) >= minSize ? 255 : 0;
    }
    cv::Mat out(mask.size(), CV_8U);
    for (int y = 0; y < mask.rows; ++y) {
        const int* in = labels.ptr<int>(y);
        std::uint8_t* dst = out.ptr<std::uint8_t>(y);
        for (int x = 0; x < mask.cols; ++x) {
            dst[x] = keep[static_cast<std::size_t>(in[x])];
        }
    }
    return out;
}

Result<cv::Mat> segmentNuclei(const cv::Mat& image, const SegmentParams& params) {
    if (auto ok = validate(params, image); !ok) {
        return tl::unexpected(ok.error());
    }
    auto gray = grayForThreshold(image, params.channel);
    if (!gray) {
        return tl::unexpected(gray.error());
    }
    const cv::Mat raw = thresholdMask(*gray, params.threshold, params.invert);
    return removeSmallComponents(openClose(raw, params.diskDiameter), params.minSize);
}

}  // namespace microvol::pipeline
