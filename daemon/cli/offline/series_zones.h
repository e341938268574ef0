#pragma once

// Tissue zones over a series offline (`build`, `process`): an expert outlines a few slices, and
// every slice takes its zones by the rule the live volume follows (session_processor.h): its own
// outlines, else its predecessor's zones carried through their registration, else none.

#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"
#include "pipeline/stages/slice_chain.h"

namespace microvol::cli {

struct ZoneOptions {
    // "INDEX=FILE": slice INDEX's outlines, a QuPath GeoJSON export or a label image (.png,
    // .tif: 0 = outside, k = zone k), in the slice's pixels.
    std::vector<std::string> outlines;
    std::string table;  // a JSON zone table file (zones.h); empty: the paper's Table 1
    bool enabled() const { return !outlines.empty(); }
};

void addZoneOptions(CLI::App& command, ZoneOptions& options);

struct SeriesZones {
    std::vector<pipeline::ZoneInput> inputs;  // [k] slice k's zones (labels all 0 when none)
    std::vector<cv::Mat> channels;            // [k] the same labels as the zones channel (8-bit)
    std::vector<std::string> sources;         // [k] "own", "slice J" (carried from J) or ""
};

// `images`: the slices as registered (the labels take their sizes and depth); `toCommon`: each
// slice into one common frame (the series' registration). Errors name the option or the slice.
Result<SeriesZones> seriesZones(const ZoneOptions& options, const std::vector<cv::Mat>& images,
                                const std::vector<pipeline::Transform2D>& toCommon);

}  // namespace microvol::cli
