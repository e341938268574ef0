#include "pipeline/stages/lookup.h"

namespace microvol::pipeline {

namespace {

template <typename T>
void countLevels(const cv::Mat& gray, std::vector<std::uint32_t>& bins) {
    for (int y = 0; y < gray.rows; ++y) {
        const T* row = gray.ptr<T>(y);
        for (int x = 0; x < gray.cols; ++x) {
            ++bins[row[x]];
        }
    }
}

}  // namespace

std::vector<std::uint32_t> histogramOf(const cv::Mat& gray) {
    CV_Assert(gray.channels() == 1);
    if (gray.depth() == CV_16U) {
        std::vector<std::uint32_t> bins(65536, 0);
        countLevels<std::uint16_t>(gray, bins);
        return bins;
    }
    std::vector<std::uint32_t> bins(256, 0);
    countLevels<std::uint8_t>(gray, bins);
    return bins;
}

cv::Mat applyLookup(const cv::Mat& image, const LookupTable& lut) {
    if (image.depth() == CV_8U) {
        CV_Assert(lut.size() == 256);
        cv::Mat table(1, 256, CV_8U);
        for (int i = 0; i < 256; ++i) {
            table.at<std::uint8_t>(i) = static_cast<std::uint8_t>(lut[static_cast<std::size_t>(i)]);
        }
        cv::Mat out;
        cv::LUT(image, table, out);  // OpenCV's LUT handles 8-bit input only
        return out;
    }
    CV_Assert(image.depth() == CV_16U && lut.size() == 65536);
    cv::Mat out(image.size(), image.type());
    const int samplesPerRow = image.cols * image.channels();
    for (int y = 0; y < image.rows; ++y) {
        const auto* in = image.ptr<std::uint16_t>(y);
        auto* dst = out.ptr<std::uint16_t>(y);
        for (int x = 0; x < samplesPerRow; ++x) {
            dst[x] = lut[in[x]];
        }
    }
    return out;
}

}  // namespace microvol::pipeline
