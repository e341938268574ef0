// Segmentation of a real section (tests/data/ihc-colon/ihc.png): properties that could fail, and
// exact agreement with an independent brute-force implementation of open/close and 8-connected
// small-component removal.

#include <deque>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/stages/merge.h"
#include "pipeline/stages/segment.h"
#include "tests/support/mat_helpers.h"
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::sameImage;

constexpr int kThreshold = 170;
constexpr int kDisk = 3;
constexpr int kMinSize = 20;
// Hematoxylin by colour deconvolution: the nuclei, not the (darker) brown DAB.
constexpr GrayChannel kChannel = GrayChannel::Hematoxylin;

// --- brute-force reference (no OpenCV morphology or labelling) ---

std::vector<cv::Point> offsetsOf(const cv::Mat& element) {
    std::vector<cv::Point> offsets;
    const int c = element.rows / 2;
    for (int y = 0; y < element.rows; ++y) {
        for (int x = 0; x < element.cols; ++x) {
            if (element.at<std::uint8_t>(y, x) != 0) {
                offsets.emplace_back(x - c, y - c);
            }
        }
    }
    return offsets;
}

// Erosion treats pixels outside the image as object, dilation as background (so neither grows
// nor shrinks objects at the border).
cv::Mat naiveMorph(const cv::Mat& mask, const std::vector<cv::Point>& offsets, bool erode) {
    cv::Mat out(mask.size(), CV_8U);
    for (int y = 0; y < mask.rows; ++y) {
        for (int x = 0; x < mask.cols; ++x) {
            bool all = true;
            bool any = false;
            for (const auto& d : offsets) {
                const int yy = y + d.y;
                const int xx = x + d.x;
                if (yy < 0 || yy >= mask.rows || xx < 0 || xx >= mask.cols) {
                    continue;
                }
                const bool on = mask.at<std::uint8_t>(yy, xx) != 0;
                all = all && on;
                any = any || on;
            }
            out.at<std::uint8_t>(y, x) = (erode ? all : any) ? 255 : 0;
        }
    }
    return out;
}

cv::Mat naiveRemoveSmall(const cv::Mat& mask, int minSize) {
    cv::Mat out = cv::Mat::zeros(mask.size(), CV_8U);
    cv::Mat seen = cv::Mat::zeros(mask.size(), CV_8U);
    for (int y = 0; y < mask.rows; ++y) {
        for (int x = 0; x < mask.cols; ++x) {
            if (mask.at<std::uint8_t>(y, x) == 0 || seen.at<std::uint8_t>(y, x) != 0) {
                continue;
            }
            std::vector<cv::Point> component;
            std::deque<cv::Point> frontier{{x, y}};
            seen.at<std::uint8_t>(y, x) = 1;
            while (!frontier.empty()) {
                const cv::Point p = frontier.front();
                frontier.pop_front();
                component.push_back(p);
                for (int dy = -1; dy <= 1; ++dy) {
                    for (int dx = -1; dx <= 1; ++dx) {
                        const cv::Point q(p.x + dx, p.y + dy);
                        if (q.x < 0 || q.y < 0 || q.x >= mask.cols || q.y >= mask.rows ||
                            mask.at<std::uint8_t>(q) == 0 || seen.at<std::uint8_t>(q) != 0) {
                            continue;
                        }
                        seen.at<std::uint8_t>(q) = 1;
                        frontier.push_back(q);
                    }
                }
            }
            if (static_cast<int>(component.size()) >= minSize) {
                for (const auto& p : component) {
                    out.at<std::uint8_t>(p) = 255;
                }
            }
        }
    }
    return out;
}

class IhcSegmentation : public ::testing::Test {
  protected:
    void SetUp() override {
        auto image = readImage(microvol::testing::ihcImagePath());
        ASSERT_TRUE(image) << image.error().message();
        image_ = *image;
        auto mask = segmentNuclei(image_, {kThreshold, false, kDisk, kMinSize, kChannel});
        ASSERT_TRUE(mask) << mask.error().message();
        mask_ = *mask;
        gray_ = *grayForThreshold(image_, kChannel);
    }
    cv::Mat image_;
    cv::Mat gray_;
    cv::Mat mask_;
};

TEST_F(IhcSegmentation, MatchesTheBruteForceReferenceExactly) {
    const auto disk = offsetsOf(diskElement(kDisk));
    const cv::Mat raw = thresholdMask(gray_, kThreshold, false);
    const cv::Mat opened = naiveMorph(naiveMorph(raw, disk, true), disk, false);
    const cv::Mat closed = naiveMorph(naiveMorph(opened, disk, false), disk, true);
    const cv::Mat reference = naiveRemoveSmall(closed, kMinSize);
    EXPECT_TRUE(sameImage(mask_, reference));
    EXPECT_GT(cv::countNonZero(mask_), 1000);  // real tissue has nuclei
    EXPECT_LT(cv::countNonZero(mask_), static_cast<int>(mask_.total() / 2));
}

TEST_F(IhcSegmentation, EveryComponentHasAtLeastMinSizePixels) {
    cv::Mat labels;
    cv::Mat stats;
    cv::Mat centroids;
    const int n = cv::connectedComponentsWithStats(mask_, labels, stats, centroids, 8);
    ASSERT_GT(n, 10);
    for (int i = 1; i < n; ++i) {
        EXPECT_GE(stats.at<int>(i, cv::CC_STAT_AREA), kMinSize);
    }
}

TEST_F(IhcSegmentation, OpeningIsIdempotentOnTheThresholdedSlice) {
    const cv::Mat element = diskElement(kDisk);
    cv::Mat once;
    cv::Mat twice;
    cv::morphologyEx(thresholdMask(gray_, kThreshold, false), once, cv::MORPH_OPEN, element);
    cv::morphologyEx(once, twice, cv::MORPH_OPEN, element);
    EXPECT_TRUE(sameImage(twice, once));
    // And the final mask is closed: closing it again changes nothing.
    cv::Mat reclosed;
    cv::morphologyEx(openClose(thresholdMask(gray_, kThreshold, false), kDisk), reclosed,
                     cv::MORPH_CLOSE, element);
    EXPECT_TRUE(sameImage(reclosed, openClose(thresholdMask(gray_, kThreshold, false), kDisk)));
}

TEST_F(IhcSegmentation, MergePaintsExactlyTheMaskedPixels) {
    auto merged = mergeMask(image_, mask_, {0, 3});
    ASSERT_TRUE(merged);
    cv::Mat red;
    cv::inRange(*merged, cv::Scalar(255, 0, 0), cv::Scalar(255, 0, 0), red);
    EXPECT_EQ(cv::countNonZero(red & mask_), cv::countNonZero(mask_));
    cv::Mat changed;
    cv::compare(grayOf(*merged), grayOf(image_), changed, cv::CMP_NE);
    EXPECT_EQ(cv::countNonZero(changed & ~mask_), 0);
}

}  // namespace
}  // namespace microvol::pipeline
