#pragma once

// Region outlines from QuPath's GeoJSON export, rasterised into the label image that mapZones
// takes. Accepted: a FeatureCollection, a single Feature, or a bare array of Features (QuPath has
// written all three). Each Feature with a Polygon or MultiPolygon geometry and a
// properties.classification.name found in the zone table is filled with that zone's label; holes
// (inner rings) stay unfilled; later features paint over earlier ones. Features without a
// classification or with a geometry that has no area (points, lines) are skipped and reported.
//
// Coordinates follow QuPath: pixel units of the image the expert annotated, (0, 0) at the
// top-left corner of the top-left pixel. `scale` converts them to the slice's pixels (0.05 for
// a 5 % downscaled slice).

#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/stages/zones.h"

namespace microvol::pipeline {

struct ZoneRaster {
    cv::Mat labels;  // CV_16UC1, 0 outside every drawn region
    int drawnFeatures = 0;
    std::vector<std::string> skipped;  // one line per skipped feature, naming it and why
};

// Errors name the feature: "GeoJSON feature 3: Polygon ring 0 needs >= 3 points, got 2".
Result<ZoneRaster> rasterizeGeoJson(std::string_view geojson, const ZoneTable& table, cv::Size size,
                                    double scale = 1.0);

}  // namespace microvol::pipeline
