#pragma once

// Tissue zones over a series offline (`build`, `process`): an expert outlines a few slices (the
// options read here), and every slice takes its zones by the series builder's one rule, the live
// volume's too (pipeline/build/series_builder.h): its own outlines, else its predecessor's zones
// carried through their registration, else none.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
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

// The options checked without reading the series (a batch's plan): each outline INDEX=FILE with
// INDEX in 0..slices-1 and given once, and every file named (outlines, table) a file that is
// there. Errors name the option or the file.
Status checkZoneOptions(const ZoneOptions& options, std::size_t slices);

// The outlines of a series as the options give them: the zone table, and which slices have
// outlines of their own (the builder carries them on: pipeline/build/series_builder.h).
struct SeriesOutlines {
    std::string tableJson;             // the --zone-table file's text; empty: the paper's Table 1
    pipeline::ZoneTable table;         // the table the outlines are read with
    std::map<int, std::string> files;  // slice index -> its outlines file
};

// `slices`: the series' length (an outline's index must be within it); `first`: the first slice
// as processed (the default table takes its depth). Errors name the option.
Result<SeriesOutlines> seriesOutlines(const ZoneOptions& options, std::size_t slices,
                                      const cv::Mat& first);

// Slice `index`'s own outlines as zones for `image` (the slice as processed), if it has any.
// Errors name the file and the slice.
Result<std::optional<pipeline::ZoneInput>> outlinesOf(const SeriesOutlines& outlines, int index,
                                                      const cv::Mat& image);

}  // namespace microvol::cli
