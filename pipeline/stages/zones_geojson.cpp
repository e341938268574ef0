#include "pipeline/stages/zones_geojson.h"
#include "pipeline/core/json_nesting.h"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

namespace microvol::pipeline {

namespace {

using nlohmann::json;

// cv::fillPoly's sub-pixel precision: vertices in 1/256 px.
constexpr int kShiftBits = 8;
constexpr double kFixedOne = 1 << kShiftBits;
// Vertices further than this outside the image are refused (a wrong scale, not an outline).
constexpr double kMaxOutside = 1.0e6;

using Ring = std::vector<cv::Point>;

Result<Ring> parseRing(const json& ring, double scale, const std::string& where) {
    if (!ring.is_array()) {
        return fail(ErrorCode::InvalidArgument, "{}: ring must be an array of [x, y] positions",
                    where);
    }
    Ring points;
    for (const auto& position : ring) {
        if (!position.is_array() || position.size() < 2 || !position[0].is_number() ||
            !position[1].is_number()) {
            return fail(ErrorCode::InvalidArgument, "{}: position must be [x, y] numbers, got {}",
                        where, position.dump());
        }
        const double x = position[0].get<double>() * scale - 0.5;  // to pixel-centre coordinates
        const double y = position[1].get<double>() * scale - 0.5;
        if (!std::isfinite(x) || !std::isfinite(y) || std::abs(x) > kMaxOutside ||
            std::abs(y) > kMaxOutside) {
            return fail(ErrorCode::InvalidArgument,
                        "{}: position {} is not a plausible pixel "
                        "coordinate",
                        where, position.dump());
        }
        points.emplace_back(static_cast<int>(std::lround(x * kFixedOne)),
                            static_cast<int>(std::lround(y * kFixedOne)));
    }
    // GeoJSON closes rings by repeating the first position; a triangle needs 4 positions then.
    if (points.size() > 1 && points.front() == points.back()) {
        points.pop_back();
    }
    if (points.size() < 3) {
        return fail(ErrorCode::InvalidArgument, "{}: ring needs >= 3 distinct points, got {}",
                    where, points.size());
    }
    return points;
}

// Parses one Polygon's rings (outer first, then holes).
Result<std::vector<Ring>> parsePolygon(const json& rings, double scale, const std::string& where) {
    if (!rings.is_array() || rings.empty()) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: Polygon coordinates must be a non-empty "
                    "array of rings",
                    where);
    }
    std::vector<Ring> out;
    for (std::size_t r = 0; r < rings.size(); ++r) {
        auto ring = parseRing(rings[r], scale, fmt::format("{} ring {}", where, r));
        if (!ring) {
            return tl::unexpected(ring.error());
        }
        out.push_back(std::move(*ring));
    }
    return out;
}

Result<std::vector<json>> featuresOf(const json& document) {
    if (document.is_array()) {
        return std::vector<json>(document.begin(), document.end());
    }
    if (!document.is_object() || !document.contains("type") || !document["type"].is_string()) {
        return fail(ErrorCode::InvalidArgument,
                    "GeoJSON: expected a FeatureCollection, a Feature or an array of Features");
    }
    const auto type = document["type"].get<std::string>();
    if (type == "Feature") {
        return std::vector<json>{document};
    }
    if (type == "FeatureCollection") {
        if (!document.contains("features") || !document["features"].is_array()) {
            return fail(ErrorCode::InvalidArgument,
                        "GeoJSON: FeatureCollection has no \"features\" array");
        }
        const auto& features = document["features"];
        return std::vector<json>(features.begin(), features.end());
    }
    return fail(ErrorCode::InvalidArgument,
                "GeoJSON: top-level type '{}' is not a FeatureCollection or Feature", type);
}

std::string classificationOf(const json& feature) {
    if (!feature.contains("properties") || !feature["properties"].is_object()) {
        return {};
    }
    const auto& properties = feature["properties"];
    if (!properties.contains("classification") || !properties["classification"].is_object()) {
        return {};
    }
    const auto& classification = properties["classification"];
    if (!classification.contains("name") || !classification["name"].is_string()) {
        return {};
    }
    return classification["name"].get<std::string>();
}

}  // namespace

Result<ZoneRaster> rasterizeGeoJson(std::string_view geojson, const ZoneTable& table, cv::Size size,
                                    double scale) {
    if (size.width < 1 || size.height < 1) {
        return fail(ErrorCode::InvalidArgument, "GeoJSON: target size must be positive, got {}x{}",
                    size.width, size.height);
    }
    if (!std::isfinite(scale) || scale <= 0.0) {
        return fail(ErrorCode::InvalidArgument, "GeoJSON: scale must be > 0, got {}", scale);
    }
    if (auto ok = checkJsonNesting(geojson, "GeoJSON"); !ok) {
        return tl::unexpected(ok.error());
    }
    json document;
    try {
        document = json::parse(geojson);
    } catch (const json::exception& e) {
        return fail(ErrorCode::InvalidArgument, "GeoJSON: malformed JSON: {}", e.what());
    }
    auto features = featuresOf(document);
    if (!features) {
        return tl::unexpected(features.error());
    }
    ZoneRaster raster;
    raster.labels = cv::Mat::zeros(size, CV_16UC1);
    for (std::size_t i = 0; i < features->size(); ++i) {
        const json& feature = (*features)[i];
        const std::string where = fmt::format("GeoJSON feature {}", i);
        if (!feature.is_object() || !feature.contains("type") || !feature["type"].is_string() ||
            feature["type"].get<std::string>() != "Feature") {
            return fail(ErrorCode::InvalidArgument, "{}: not an object of type \"Feature\"", where);
        }
        const std::string name = classificationOf(feature);
        if (name.empty()) {
            raster.skipped.push_back(fmt::format("{}: no classification name", where));
            continue;
        }
        const Zone* zone = table.findName(name);
        if (zone == nullptr) {
            std::string known;
            for (const auto& z : table.zones) {
                known += (known.empty() ? "" : ", ") + z.name;
            }
            return fail(ErrorCode::InvalidArgument,
                        "{}: classification '{}' is not in the zone table (known: {})", where, name,
                        known);
        }
        if (!feature.contains("geometry") || !feature["geometry"].is_object() ||
            !feature["geometry"].contains("type") || !feature["geometry"]["type"].is_string()) {
            return fail(ErrorCode::InvalidArgument, "{}: missing geometry", where);
        }
        const auto& geometry = feature["geometry"];
        const auto type = geometry["type"].get<std::string>();
        if (type != "Polygon" && type != "MultiPolygon") {
            raster.skipped.push_back(
                fmt::format("{} ('{}'): geometry {} has no area", where, name, type));
            continue;
        }
        if (!geometry.contains("coordinates") || !geometry["coordinates"].is_array()) {
            return fail(ErrorCode::InvalidArgument, "{}: {} has no coordinates array", where, type);
        }
        const auto& coordinates = geometry["coordinates"];
        std::vector<json> polygons;
        if (type == "Polygon") {
            polygons.push_back(coordinates);
        } else {
            polygons.assign(coordinates.begin(), coordinates.end());
        }
        for (std::size_t p = 0; p < polygons.size(); ++p) {
            auto rings =
                parsePolygon(polygons[p], scale,
                             type == "Polygon" ? where : fmt::format("{} polygon {}", where, p));
            if (!rings) {
                return tl::unexpected(rings.error());
            }
            // One fillPoly call with outer ring and holes fills the outer area minus the holes.
            cv::fillPoly(raster.labels, *rings, cv::Scalar(zone->label), cv::LINE_8, kShiftBits);
        }
        ++raster.drawnFeatures;
    }
    return raster;
}

}  // namespace microvol::pipeline
