#include "pipeline/stages/slice_chain.h"

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono8;
using microvol::testing::sameImage;

SliceChainParams simpleParams() {
    SliceChainParams p;
    p.median.size = 0;
    p.contrast.method = ContrastMethod::None;
    p.segment = SegmentParams{50, false, 0, 0};
    p.merge.markValue = 0;
    return p;
}

TEST(SliceChain, SegmentsThenMergesIntoTheZonedSlice) {
    const cv::Mat raw = mono8({{10, 200}, {200, 255}});
    ZoneInput zones{mono8({{2, 2}, {3, 3}}), *zonePreset("table1", 8)};
    auto out = processSlice(raw, simpleParams(), 5, &zones);
    ASSERT_TRUE(out) << out.error().message();
    EXPECT_TRUE(sameImage(out->mask, mono8({{255, 0}, {0, 0}})));
    // Zones first: 200 in region 2 -> round(200 * 63 / 255) = 49; 200 in region 3 -> 192 + 49;
    // 255 in region 3 -> 255; then the nucleus (the 10) is marked 0.
    EXPECT_TRUE(sameImage(out->image, mono8({{0, 49}, {241, 255}})));
}

TEST(SliceChain, WithoutSegmentationReturnsThePreprocessedSlice) {
    auto p = simpleParams();
    p.segment.reset();
    p.contrast.method = ContrastMethod::Stretch;
    p.contrast.lowPercentile = 0;
    p.contrast.highPercentile = 100;
    auto out = processSlice(mono8({{10, 20}, {30, 40}}), p, 0);
    ASSERT_TRUE(out);
    EXPECT_TRUE(out->mask.empty());
    EXPECT_TRUE(sameImage(out->image, mono8({{0, 85}, {170, 255}})));
}

TEST(SliceChain, ErrorsNameTheSlice) {
    auto p = simpleParams();
    p.segment->threshold = 999;
    auto out = processSlice(mono8({{1}}), p, 4);
    ASSERT_FALSE(out);
    EXPECT_EQ(out.error().message(),
              "slice 4: segment: threshold must be within 0..255 for this image, got 999");
    p.segment->threshold = 10;
    p.median.size = 2;
    EXPECT_EQ(processSlice(mono8({{1}}), p, 9).error().message().rfind("slice 9: median:", 0), 0u);
}

// Otsu's suggestion is made on the slice as the threshold sees it — after the chain's contrast —
// and a segmentation already in the parameters (a session's own threshold) does not change it.
TEST(SliceChain, SuggestsTheThresholdOnTheEnhancedSlice) {
    auto p = simpleParams();
    p.contrast.method = ContrastMethod::Stretch;
    p.contrast.lowPercentile = 0;
    p.contrast.highPercentile = 100;
    const cv::Mat raw = mono8({{10, 20}, {10, 20}});
    const cv::Mat stretched = mono8({{0, 255}, {0, 255}});  // what the stretch makes of it
    auto expected = suggestThreshold(stretched);
    ASSERT_TRUE(expected);
    ASSERT_NE(*expected, *suggestThreshold(raw));  // the contrast matters here
    auto suggested = suggestSliceThreshold(raw, p, GrayChannel::Luma, 3);
    ASSERT_TRUE(suggested) << suggested.error().message();
    EXPECT_EQ(*suggested, *expected);
    p.segment->threshold = 250;
    p.merge.markValue = 255;
    EXPECT_EQ(*suggestSliceThreshold(raw, p, GrayChannel::Luma, 3), *expected);
    p.median.size = 2;
    EXPECT_EQ(suggestSliceThreshold(raw, p, GrayChannel::Luma, 3)
                  .error()
                  .message()
                  .rfind("slice 3: median:", 0),
              0u);
}

}  // namespace
}  // namespace microvol::pipeline
