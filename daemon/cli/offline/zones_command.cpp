// microvol zones IN -o OUT: tissue-zone mapping of one slice from a label image or a QuPath
// GeoJSON export, with a preset or a JSON zone table.

#include <memory>
#include <string>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/stages/zones.h"
#include "pipeline/stages/zones_geojson.h"

namespace microvol::cli {

namespace {

struct ZonesOptions {
    std::string input;
    std::string output;
    std::string labels;
    std::string geojson;
    double geojsonScale = 1.0;
    std::string preset;
    std::string table;
    std::string labelsOut;
};

Result<pipeline::ZoneTable> loadTable(const ZonesOptions& o, const cv::Mat& image) {
    if (!o.table.empty()) {
        auto text = readInputFile(o.table);
        if (!text) {
            return tl::unexpected(text.error());
        }
        auto table = pipeline::parseZoneTable(*text);
        if (!table) {
            return tl::unexpected(table.error().withContext(o.table));
        }
        return table;
    }
    return pipeline::zonePreset(o.preset.empty() ? "table1" : o.preset,
                                image.depth() == CV_16U ? 16 : 8);
}

Result<cv::Mat> loadLabels(const ZonesOptions& o, const cv::Mat& image,
                           const pipeline::ZoneTable& table) {
    if (!o.labels.empty()) {
        return pipeline::readImage(o.labels);
    }
    auto text = readInputFile(o.geojson);
    if (!text) {
        return tl::unexpected(text.error());
    }
    auto raster = pipeline::rasterizeGeoJson(*text, table, image.size(), o.geojsonScale);
    if (!raster) {
        return tl::unexpected(raster.error().withContext(o.geojson));
    }
    for (const auto& note : raster->skipped) {
        fmt::print(stderr, "microvol zones: skipped {}\n", note);
    }
    return raster->labels;
}

int runZones(const ZonesOptions& o) {
    constexpr std::string_view kName = "zones";
    if (o.labels.empty() == o.geojson.empty()) {
        return reportError(
            kName, Error(ErrorCode::InvalidArgument, "give exactly one of --labels and --geojson"));
    }
    if (!o.preset.empty() && !o.table.empty()) {
        return reportError(
            kName, Error(ErrorCode::InvalidArgument, "give at most one of --preset and --table"));
    }
    auto image = pipeline::readImage(o.input);
    if (!image) {
        return reportError(kName, image.error());
    }
    auto table = loadTable(o, *image);
    if (!table) {
        return reportError(kName, table.error());
    }
    auto labels = loadLabels(o, *image, *table);
    if (!labels) {
        return reportError(kName, labels.error());
    }
    auto zoned = pipeline::mapZones(*image, *labels, *table);
    if (!zoned) {
        return reportError(kName, zoned.error());
    }
    if (auto ok = pipeline::writeImage(o.output, *zoned); !ok) {
        return reportError(kName, ok.error());
    }
    if (!o.labelsOut.empty()) {
        if (auto ok = pipeline::writeImage(o.labelsOut, *labels); !ok) {
            return reportError(kName, ok.error());
        }
    }
    return kExitOk;
}

}  // namespace

Command addZonesCommand(CLI::App& app) {
    auto options = std::make_shared<ZonesOptions>();
    CLI::App* sub = app.add_subcommand(
        "zones", "Map expert-outlined tissue regions of a slice into their gray-level zones");
    sub->add_option("IN", options->input, "Input slice image")->required();
    sub->add_option("-o,--output", options->output, "Zone-mapped output image")
        ->check(outputPath())
        ->required();
    sub->add_option("--labels", options->labels, "Label image: 0 = no region, k = region k");
    sub->add_option("--geojson", options->geojson, "QuPath GeoJSON export of the outlines");
    sub->add_option("--geojson-scale", options->geojsonScale,
                    "Slice pixels per GeoJSON unit (e.g. 0.05 for a 5 % image)")
        ->capture_default_str();
    sub->add_option("--preset", options->preset, "table1 (default) or table3 (the paper's)");
    sub->add_option("--table", options->table, "JSON zone table instead of a preset");
    sub->add_option("--labels-out", options->labelsOut, "Also write the label image used")
        ->check(outputPath());
    return Command{sub, [options] { return runZones(*options); }};
}

}  // namespace microvol::cli
