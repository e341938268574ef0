#pragma once

// Stage 2: tissue zones (METHOD.md stage 2). An expert outlines regions; each region's gray
// levels are compressed linearly into its own zone [lo, hi], zones ordered by the opacity the
// expert wants (dark = opaque). Following the paper ("every region is compressed in a zone of
// gray level values"), the whole gray scale [0, max] of a region maps onto [lo, hi]:
//     v' = lo + round(v * (hi - lo) / max).
// Regions come as a label image: 0 = outside every region (pixels kept as they are), k > 0 =
// region k. RGB images are reduced to luma first, so the result is always gray.

#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

struct Zone {
    int label = 0;     // region id in the label image, 1..65535
    std::string name;  // tissue name; matches QuPath classification names in GeoJSON
    int low = 0;       // gray range of the zone, in the image's own scale: 0 <= low <= high <= max
    int high = 0;
};

struct ZoneTable {
    std::vector<Zone> zones;

    const Zone* findLabel(int label) const;
    const Zone* findName(std::string_view name) const;
};

// The paper's tables as named presets, scaled to the container depth (8 or 16 bits; 16-bit
// ranges are the 8-bit ones times 257, so 255 maps to 65535):
//   "table1": region 2 -> 0-63 (most opaque), 1 -> 64-127, 4 -> 128-191, 3 -> 192-255.
//   "table3": region 1 -> 0-50, 2 -> 51-100, 3 -> 101-150, 4 -> 151-200.
// Region names are "region1".."region4".
Result<ZoneTable> zonePreset(std::string_view name, int containerBits);

// Reads a zone table from JSON: {"zones": [{"label": 1, "name": "epithelium", "low": 64,
// "high": 127}, ...]} (values in the scale of the images it will be applied to).
Result<ZoneTable> parseZoneTable(std::string_view json);

// The zone table a series uses: `json` (parseZoneTable) when given, else the paper's Table 1 at
// `containerBits` (8 or 16: the images' depth). One rule for the daemon and the CLI.
Result<ZoneTable> zoneTableOrTable1(std::string_view json, int containerBits);

// Labels unique and > 0, names unique and non-empty, 0 <= low <= high <= maxValue.
Status validate(const ZoneTable& table, int maxValue);

// Applies the table. `labels` must be CV_8UC1 or CV_16UC1 of the image's size; every non-zero
// label must have a zone. Output: Mono8 for 8-bit gray and RGB input, Mono16 for 16-bit input.
Result<cv::Mat> mapZones(const cv::Mat& image, const cv::Mat& labels, const ZoneTable& table);

// Zone labels as a volume's zones channel (volume.h: CV_8UC1). Errors: InvalidArgument when a
// label exceeds 255 ("zone label 300: a volume's zones channel holds labels 1..255").
Result<cv::Mat> zoneChannel(const cv::Mat& labels);

}  // namespace microvol::pipeline
