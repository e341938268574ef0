#pragma once

// Small helpers for writing hand-computed image expectations in tests.

#include <cstdint>
#include <initializer_list>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace microvol::testing {

// Builds a 1-channel Mat of element type T from rows of values.
template <typename T>
cv::Mat matOf(std::initializer_list<std::initializer_list<int>> rows) {
    const int height = static_cast<int>(rows.size());
    const int width = static_cast<int>(rows.begin()->size());
    cv::Mat m(height, width, cv::DataType<T>::type);
    int y = 0;
    for (const auto& row : rows) {
        int x = 0;
        for (int v : row) {
            m.at<T>(y, x++) = static_cast<T>(v);
        }
        ++y;
    }
    return m;
}

inline cv::Mat mono8(std::initializer_list<std::initializer_list<int>> rows) {
    return matOf<std::uint8_t>(rows);
}
inline cv::Mat mono16(std::initializer_list<std::initializer_list<int>> rows) {
    return matOf<std::uint16_t>(rows);
}

// Number of positions where two same-size, same-type images differ.
inline int countDifferences(const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type()) {
        return -1;
    }
    cv::Mat diff;
    cv::compare(a.reshape(1), b.reshape(1), diff, cv::CMP_NE);
    return cv::countNonZero(diff);
}

// gtest assertion: identical size, type and values.
inline ::testing::AssertionResult sameImage(const cv::Mat& actual, const cv::Mat& expected) {
    if (actual.size() != expected.size() || actual.type() != expected.type()) {
        return ::testing::AssertionFailure()
               << "shape/type differ: " << actual.cols << "x" << actual.rows << " type "
               << actual.type() << " vs " << expected.cols << "x" << expected.rows << " type "
               << expected.type();
    }
    const int differences = countDifferences(actual, expected);
    if (differences != 0) {
        return ::testing::AssertionFailure() << differences << " samples differ\nactual:\n"
                                             << actual << "\nexpected:\n"
                                             << expected;
    }
    return ::testing::AssertionSuccess();
}

// Dice coefficient of two 0/255 masks.
inline double dice(const cv::Mat& a, const cv::Mat& b) {
    const double both = cv::countNonZero(a & b);
    const double total = cv::countNonZero(a) + cv::countNonZero(b);
    return total == 0 ? 1.0 : 2.0 * both / total;
}

}  // namespace microvol::testing
