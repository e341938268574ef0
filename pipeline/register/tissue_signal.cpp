#include "pipeline/register/tissue_signal.h"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"
#include "pipeline/register/warp.h"

namespace microvol::pipeline::detail {

cv::Mat signalOf(const cv::Mat& gray) {
    cv::Mat signal;
    gray.convertTo(signal, CV_32F, -1.0 / maxValueOf(gray), 1.0);
    cv::Mat bytes;
    signal.convertTo(bytes, CV_8U, 255.0);
    const int channels[] = {0};
    const int bins[] = {256};
    const float range[] = {0, 256};
    const float* ranges[] = {range};
    cv::Mat histogram;
    cv::calcHist(&bytes, 1, channels, cv::Mat(), histogram, 1, bins, ranges);
    const double total = static_cast<double>(bytes.total());
    double below = 0;
    int lo = 0;
    int hi = 255;
    bool loFound = false;
    for (int b = 0; b < 256; ++b) {
        below += histogram.at<float>(b);
        if (!loFound && below > 0.005 * total) {
            lo = b;
            loFound = true;
        }
        if (below >= 0.995 * total) {
            hi = b;
            break;
        }
    }
    if (hi <= lo) {
        return cv::Mat::zeros(signal.size(), CV_32F);
    }
    const double low = lo / 255.0;
    const double high = (hi + 1) / 255.0;
    signal.convertTo(signal, CV_32F, 1.0 / (high - low), -low / (high - low));
    cv::threshold(signal, signal, 1.0, 1.0, cv::THRESH_TRUNC);
    cv::threshold(signal, signal, 0.0, 0.0, cv::THRESH_TOZERO);
    return signal;
}

cv::Mat tissueMaskOf(const cv::Mat& signal) {
    cv::Mat eight;
    signal.convertTo(eight, CV_8U, 255.0);
    cv::GaussianBlur(eight, eight, cv::Size(5, 5), 0);
    cv::Mat mask;
    cv::threshold(eight, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    return mask;
}

cv::Matx33d scaling(double s) {
    const double o = 0.5 * (s - 1.0);
    return cv::Matx33d(s, 0, o, 0, s, o, 0, 0, 1);
}

cv::Matx33d toHomogeneous(const cv::Matx23d& m) {
    return cv::Matx33d(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), 0, 0, 1);
}

cv::Matx23d fromHomogeneous(const cv::Matx33d& h) {
    return cv::Matx23d(h(0, 0), h(0, 1), h(0, 2), h(1, 0), h(1, 1), h(1, 2));
}

cv::Matx23d atScale(const cv::Matx23d& full, double s) {
    return fromHomogeneous(scaling(s) * toHomogeneous(full) * scaling(s).inv());
}

cv::Matx23d fromScale(const cv::Matx23d& level, double s) {
    return fromHomogeneous(scaling(s).inv() * toHomogeneous(level) * scaling(s));
}

Level levelOf(const cv::Mat& reducedGray, double scale) {
    Level level;
    level.scale = scale;
    level.signal = signalOf(reducedGray);
    level.mask = tissueMaskOf(level.signal);
    return level;
}

double correlationOverTissue(const Level& ref, const cv::Mat& warped, const cv::Mat& warpedMask) {
    const int margin = std::max(3, std::max(ref.signal.cols, ref.signal.rows) / 40);
    cv::Mat region;
    cv::dilate(
        ref.mask | warpedMask, region,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * margin + 1, 2 * margin + 1)));
    if (cv::countNonZero(region) < 16) {
        return 0.0;
    }
    cv::Mat a;
    cv::Mat b;
    const double sigma = std::max(1.0, std::max(ref.signal.cols, ref.signal.rows) / 256.0);
    cv::GaussianBlur(ref.signal, a, cv::Size(), sigma);
    cv::GaussianBlur(warped, b, cv::Size(), sigma);
    cv::Scalar meanA;
    cv::Scalar stdA;
    cv::Scalar meanB;
    cv::Scalar stdB;
    cv::meanStdDev(a, meanA, stdA, region);
    cv::meanStdDev(b, meanB, stdB, region);
    if (stdA[0] <= 1e-9 || stdB[0] <= 1e-9) {
        return 0.0;
    }
    a -= meanA[0];
    b -= meanB[0];
    const double covariance = cv::mean(a.mul(b), region)[0];
    return covariance / (stdA[0] * stdB[0]);
}

double scoreAt(const Level& ref, const Level& mov, const cv::Matx23d& movingToRef) {
    cv::Mat warped;
    cv::Mat warpedMask;
    cv::warpAffine(mov.signal, warped, cv::Mat(movingToRef), ref.signal.size(), cv::INTER_LINEAR,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::warpAffine(mov.mask, warpedMask, cv::Mat(movingToRef), ref.signal.size(), cv::INTER_NEAREST,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
    return correlationOverTissue(ref, warped, warpedMask);
}

double scoreAt(const Level& ref, const Level& mov, const Transform2D& movingToRef) {
    if (!movingToRef.elastic) {
        return scoreAt(ref, mov, atScale(movingToRef.matrix(), ref.scale));
    }
    const cv::Mat map = sourceMap(movingToRef, ref.signal.size(), ref.scale);
    cv::Mat warped;
    cv::Mat warpedMask;
    cv::remap(mov.signal, warped, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_CONSTANT,
              cv::Scalar(0));
    cv::remap(mov.mask, warpedMask, map, cv::noArray(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
              cv::Scalar(0));
    return correlationOverTissue(ref, warped, warpedMask);
}

}  // namespace microvol::pipeline::detail
