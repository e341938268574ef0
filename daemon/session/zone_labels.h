#pragma once

// An expert's tissue-zone outlines as a label image (zones.h): what MapZones shows and what the
// live chain maps a slice's gray levels with. One implementation for both.

#include <string>

#include <opencv2/core.hpp>

#include "daemon/store/slice_store.h"
#include "pipeline/core/error.h"
#include "pipeline/stages/zones.h"

namespace microvol::daemon {

struct ZoneLabels {
    cv::Mat labels;  // CV_8UC1/CV_16UC1 of the image's size; 0 = outside every zone
    pipeline::ZoneTable table;
};

// The zone table `tableJson` (zones.h JSON), or the paper's Table 1 at the image's depth when
// empty.
Result<pipeline::ZoneTable> zoneTableFor(const std::string& tableJson, const cv::Mat& image);

// The outlines of `record` (GeoJSON rasterized, or the label PNG decoded) for an image like
// `image`, with `tableJson` when given, else the record's own table, else the paper's Table 1 at
// the image's depth. Errors name the part: "zones: table: ...", "zones: GeoJSON feature 2: ...".
Result<ZoneLabels> zoneLabelsOf(const ZoneRecord& record, const cv::Mat& image,
                                const std::string& tableJson = "");

}  // namespace microvol::daemon
