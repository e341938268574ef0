#include "pipeline/stages/zones_geojson.h"

#include <gtest/gtest.h>

namespace microvol::pipeline {
namespace {

ZoneTable tissueTable() {
    return ZoneTable{{{1, "Tumor", 0, 63}, {2, "Stroma", 64, 127}, {3, "Immune cells", 128, 191}}};
}

std::string feature(const std::string& geometry, const std::string& className) {
    const std::string properties =
        className.empty() ? R"({"objectType": "annotation"})"
                          : R"({"objectType": "annotation", "classification": {"name": ")" +
                                className + R"(", "color": [200, 0, 0]}})";
    return R"({"type": "Feature", "id": "x", "geometry": )" + geometry + R"(, "properties": )" +
           properties + "}";
}

std::string collection(const std::string& features) {
    return R"({"type": "FeatureCollection", "features": [)" + features + "]}";
}

// A QuPath square from corner (2, 2) to (6, 6) covers pixel centres 2..5: 4 x 4 pixels.
const std::string kSquare =
    R"({"type": "Polygon", "coordinates": [[[2, 2], [6, 2], [6, 6], [2, 6], [2, 2]]]})";

TEST(GeoJsonZones, SquareCoversTheExpectedPixels) {
    auto r = rasterizeGeoJson(collection(feature(kSquare, "Stroma")), tissueTable(), {10, 10});
    ASSERT_TRUE(r) << r.error().message();
    EXPECT_EQ(r->drawnFeatures, 1);
    EXPECT_EQ(r->labels.type(), CV_16UC1);
    const cv::Mat region = r->labels == 2;
    EXPECT_GE(cv::countNonZero(region), 16);
    EXPECT_LE(cv::countNonZero(region), 25);  // fillPoly includes boundary pixels
    for (int y = 2; y <= 5; ++y) {
        for (int x = 2; x <= 5; ++x) {
            EXPECT_EQ(r->labels.at<std::uint16_t>(y, x), 2) << x << "," << y;
        }
    }
    EXPECT_EQ(r->labels.at<std::uint16_t>(0, 0), 0);
    EXPECT_EQ(r->labels.at<std::uint16_t>(8, 8), 0);
}

TEST(GeoJsonZones, HolesStayUnfilledAndLaterFeaturesPaintOver) {
    const std::string donut =
        R"({"type": "Polygon", "coordinates": [[[0, 0], [20, 0], [20, 20], [0, 20], [0, 0]],)"
        R"( [[6, 6], [14, 6], [14, 14], [6, 14], [6, 6]]]})";
    const std::string later =
        R"({"type": "Polygon", "coordinates": [[[0, 0], [3, 0], [3, 3], [0, 3]]]})";
    auto r =
        rasterizeGeoJson(collection(feature(donut, "Tumor") + "," + feature(later, "Immune cells")),
                         tissueTable(), {20, 20});
    ASSERT_TRUE(r) << r.error().message();
    EXPECT_EQ(r->labels.at<std::uint16_t>(10, 10), 0);  // inside the hole
    EXPECT_EQ(r->labels.at<std::uint16_t>(3, 10), 1);   // in the ring
    EXPECT_EQ(r->labels.at<std::uint16_t>(1, 1), 3);    // painted over by the later feature
}

TEST(GeoJsonZones, MultiPolygonSingleFeatureAndBareArrayForms) {
    const std::string multi =
        R"({"type": "MultiPolygon", "coordinates": [[[[0, 0], [4, 0], [4, 4], [0, 4]]],)"
        R"( [[[10, 10], [14, 10], [14, 14], [10, 14]]]]})";
    auto single = rasterizeGeoJson(feature(multi, "Tumor"), tissueTable(), {16, 16});
    ASSERT_TRUE(single) << single.error().message();
    EXPECT_EQ(single->labels.at<std::uint16_t>(2, 2), 1);
    EXPECT_EQ(single->labels.at<std::uint16_t>(12, 12), 1);
    EXPECT_EQ(single->labels.at<std::uint16_t>(7, 7), 0);
    auto array = rasterizeGeoJson("[" + feature(kSquare, "Tumor") + "]", tissueTable(), {10, 10});
    ASSERT_TRUE(array);
    EXPECT_EQ(array->labels.at<std::uint16_t>(3, 3), 1);
}

TEST(GeoJsonZones, ScaleMapsFullResolutionOutlinesOntoADownscaledSlice) {
    // Outline drawn on a 20x larger image: corner (40, 40)-(120, 120) -> (2, 2)-(6, 6).
    const std::string big =
        R"({"type": "Polygon", "coordinates": [[[40, 40], [120, 40], [120, 120], [40, 120]]]})";
    auto r = rasterizeGeoJson(collection(feature(big, "Tumor")), tissueTable(), {10, 10}, 0.05);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->labels.at<std::uint16_t>(4, 4), 1);
    EXPECT_EQ(r->labels.at<std::uint16_t>(8, 8), 0);
}

TEST(GeoJsonZones, UnclassifiedAndAreaLessFeaturesAreSkippedAndReported) {
    const std::string point = R"({"type": "Point", "coordinates": [3, 3]})";
    auto r = rasterizeGeoJson(collection(feature(kSquare, "") + "," + feature(point, "Tumor")),
                              tissueTable(), {10, 10});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->drawnFeatures, 0);
    ASSERT_EQ(r->skipped.size(), 2u);
    EXPECT_NE(r->skipped[0].find("feature 0: no classification"), std::string::npos);
    EXPECT_NE(r->skipped[1].find("Point has no area"), std::string::npos);
    EXPECT_EQ(cv::countNonZero(r->labels), 0);
}

TEST(GeoJsonZones, MalformedInputGetsErrorsNamingTheFeature) {
    const auto errorOf = [](const std::string& text) {
        auto r = rasterizeGeoJson(text, tissueTable(), {10, 10});
        return r ? std::string("accepted") : r.error().message();
    };
    EXPECT_NE(errorOf("{\"type\": \"FeatureCollection\", ").find("malformed JSON"),
              std::string::npos);
    EXPECT_NE(errorOf("42").find("expected a FeatureCollection"), std::string::npos);
    EXPECT_NE(errorOf(R"({"type": "FeatureCollection"})").find("no \"features\" array"),
              std::string::npos);
    EXPECT_NE(errorOf(R"({"type": "Topology"})").find("'Topology'"), std::string::npos);
    EXPECT_NE(
        errorOf(collection(feature(kSquare, "Fat")))
            .find("feature 0: classification 'Fat' is not in the zone table (known: Tumor, Stroma, "
                  "Immune cells)"),
        std::string::npos);
    EXPECT_NE(
        errorOf(
            collection(feature(kSquare, "Tumor") + "," +
                       feature(R"({"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [0, 0]]]})",
                               "Tumor")))
            .find("feature 1 ring 0: ring needs >= 3 distinct points, got 2"),
        std::string::npos);
    EXPECT_NE(errorOf(collection(feature(
                          R"({"type": "Polygon", "coordinates": [[[0, "a"], [1, 1], [2, 0]]]})",
                          "Tumor")))
                  .find("position must be [x, y] numbers"),
              std::string::npos);
    EXPECT_NE(
        errorOf(collection(feature(R"({"type": "Polygon"})", "Tumor"))).find("no coordinates"),
        std::string::npos);
    EXPECT_NE(
        errorOf(collection(
                    R"({"type": "Feature", "properties": {"classification": {"name": "Tumor"}}})"))
            .find("missing geometry"),
        std::string::npos);
    EXPECT_NE(errorOf(collection("3")).find("feature 0: not an object"), std::string::npos);
    EXPECT_NE(errorOf(collection(feature(
                          R"({"type": "Polygon", "coordinates": [[[0, 0], [1e300, 0], [0, 5]]]})",
                          "Tumor")))
                  .find("not a plausible pixel coordinate"),
              std::string::npos);
    EXPECT_FALSE(rasterizeGeoJson(collection(""), tissueTable(), {10, 10}, 0.0));
    EXPECT_FALSE(rasterizeGeoJson(collection(""), tissueTable(), {0, 10}));
}

}  // namespace
}  // namespace microvol::pipeline
