#include "pipeline/stages/zones.h"

#include <gtest/gtest.h>

#include "tests/support/mat_helpers.h"

namespace microvol::pipeline {
namespace {

using microvol::testing::mono16;
using microvol::testing::mono8;
using microvol::testing::sameImage;

TEST(ZonePresets, Table1AsInThePaper) {
    auto table = zonePreset("table1", 8);
    ASSERT_TRUE(table);
    ASSERT_EQ(table->zones.size(), 4u);
    const auto range = [&](int label) {
        const Zone* z = table->findLabel(label);
        return z ? std::pair{z->low, z->high} : std::pair{-1, -1};
    };
    EXPECT_EQ(range(2), (std::pair{0, 63}));     // most opaque
    EXPECT_EQ(range(1), (std::pair{64, 127}));   // relatively opaque
    EXPECT_EQ(range(4), (std::pair{128, 191}));  // relatively transparent
    EXPECT_EQ(range(3), (std::pair{192, 255}));  // most transparent
    EXPECT_EQ(table->findLabel(2)->name, "region2");
}

TEST(ZonePresets, Table3And16BitScaling) {
    auto t3 = zonePreset("table3", 8);
    ASSERT_TRUE(t3);
    EXPECT_EQ(t3->findLabel(1)->high, 50);
    EXPECT_EQ(t3->findLabel(4)->low, 151);
    EXPECT_EQ(t3->findLabel(4)->high, 200);
    auto t1 = zonePreset("table1", 16);
    ASSERT_TRUE(t1);
    EXPECT_EQ(t1->findLabel(3)->high, 65535);
    EXPECT_EQ(t1->findLabel(1)->low, 64 * 257);
    auto unknown = zonePreset("table2", 8);
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("table1, table3"), std::string::npos);
}

// Each region's full gray scale compresses into its zone: v' = lo + round(v * (hi - lo) / 255).
TEST(MapZones, Table1HandComputed) {
    const cv::Mat image = mono8({{0, 255, 128, 0, 255, 77}});
    const cv::Mat labels = mono8({{2, 2, 3, 1, 4, 0}});
    auto out = mapZones(image, labels, *zonePreset("table1", 8));
    ASSERT_TRUE(out) << out.error().message();
    // region 2: 0 -> 0, 255 -> 63; region 3: 192 + round(128 * 63 / 255) = 192 + 32;
    // region 1: 0 -> 64; region 4: 255 -> 191; label 0 keeps its value.
    EXPECT_TRUE(sameImage(*out, mono8({{0, 63, 224, 64, 191, 77}})));
}

TEST(MapZones, ZonesOrderTheRegionsByOpacity) {
    // Whatever the gray levels, every pixel of region 2 ends darker than every pixel of region 1,
    // which ends darker than region 4, then 3.
    cv::Mat image(4, 64, CV_8U);
    cv::RNG(2).fill(image, cv::RNG::UNIFORM, 0, 256);
    cv::Mat labels(4, 64, CV_8U);
    const int order[] = {2, 1, 4, 3};
    for (int y = 0; y < 4; ++y) {
        labels.row(y).setTo(cv::Scalar(order[y]));
    }
    auto out = mapZones(image, labels, *zonePreset("table1", 8));
    ASSERT_TRUE(out);
    for (int y = 0; y + 1 < 4; ++y) {
        double maxDarker = 0;
        double minLighter = 0;
        cv::minMaxLoc(out->row(y), nullptr, &maxDarker);
        cv::minMaxLoc(out->row(y + 1), &minLighter, nullptr);
        EXPECT_LT(maxDarker, minLighter) << "row " << y;
    }
}

TEST(MapZones, SixteenBitAndRgbInputs) {
    auto out16 = mapZones(mono16({{65535, 0}}), mono16({{3, 3}}), *zonePreset("table1", 16));
    ASSERT_TRUE(out16);
    EXPECT_TRUE(sameImage(*out16, mono16({{65535, 192 * 257}})));

    cv::Mat rgb(1, 1, CV_8UC3, cv::Scalar(255, 255, 255));  // luma 255
    auto outRgb = mapZones(rgb, mono8({{2}}), *zonePreset("table1", 8));
    ASSERT_TRUE(outRgb);
    EXPECT_EQ(outRgb->type(), CV_8UC1);
    EXPECT_EQ(outRgb->at<std::uint8_t>(0, 0), 63);
}

TEST(MapZones, RejectsBadLabelImages) {
    const auto table = *zonePreset("table1", 8);
    auto missing = mapZones(mono8({{1, 2}}), mono8({{1, 9}}), table);
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.error().message(),
              "zones: region 9 of the label image has no zone in the table");
    auto size = mapZones(mono8({{1, 2}}), mono8({{1}}), table);
    ASSERT_FALSE(size);
    EXPECT_NE(size.error().message().find("label image is 1x1 but the slice is 2x1"),
              std::string::npos);
    EXPECT_FALSE(mapZones(mono8({{1}}), cv::Mat(1, 1, CV_8UC3, cv::Scalar(1, 1, 1)), table));
    // An 8-bit table on a 16-bit image is fine (ranges are in image units) but a 16-bit table on
    // an 8-bit image exceeds its scale.
    EXPECT_FALSE(mapZones(mono8({{1}}), mono8({{1}}), *zonePreset("table1", 16)));
}

TEST(ZoneTables, ValidateAndParse) {
    ZoneTable dup{{{1, "a", 0, 10}, {1, "b", 11, 20}}};
    EXPECT_FALSE(validate(dup, 255));
    ZoneTable inverted{{{1, "a", 30, 10}}};
    auto r = validate(inverted, 255);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message(),
              "zone 1 ('a'): range must satisfy 0 <= low <= high <= 255, got 30-10");
    EXPECT_FALSE(validate(ZoneTable{}, 255));

    auto parsed =
        parseZoneTable(R"({"zones": [{"label": 5, "name": "stroma", "low": 10, "high": 90}]})");
    ASSERT_TRUE(parsed) << parsed.error().message();
    EXPECT_EQ(parsed->findName("stroma")->label, 5);
    EXPECT_FALSE(parseZoneTable("{\"zones\": [{\"label\": \"one\"}]}"));
    EXPECT_FALSE(parseZoneTable("{not json"));
    EXPECT_FALSE(parseZoneTable("[]"));
}

}  // namespace
}  // namespace microvol::pipeline
