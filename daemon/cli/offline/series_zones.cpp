#include "daemon/cli/offline/series_zones.h"

#include <map>

#include <fmt/core.h>

#include "daemon/cli/common/input_file.h"
#include "pipeline/io/image_file.h"
#include "pipeline/stages/zones.h"
#include "pipeline/stages/zones_geojson.h"

namespace microvol::cli {

namespace {

// The outlines option as slice index -> file.
Result<std::map<int, std::string>> outlineFiles(const ZoneOptions& o, std::size_t slices) {
    std::map<int, std::string> files;
    for (const auto& item : o.outlines) {
        const auto equals = item.find('=');
        int index = -1;
        try {
            std::size_t used = 0;
            index = equals == std::string::npos ? -1 : std::stoi(item.substr(0, equals), &used);
            if (used != equals) {
                index = -1;
            }
        } catch (const std::exception&) {
            index = -1;
        }
        if (index < 0 || equals + 1 >= item.size()) {
            return fail(ErrorCode::InvalidArgument,
                        "--outlines '{}' must be INDEX=FILE (a slice index >= 0 and a file)", item);
        }
        if (static_cast<std::size_t>(index) >= slices) {
            return fail(ErrorCode::InvalidArgument,
                        "--outlines '{}': slice {} is not in the series (0..{})", item, index,
                        slices - 1);
        }
        if (!files.emplace(index, item.substr(equals + 1)).second) {
            return fail(ErrorCode::InvalidArgument, "--outlines: slice {} is given twice", index);
        }
    }
    return files;
}

Result<cv::Mat> loadOutlines(const std::string& file, const cv::Mat& image,
                             const pipeline::ZoneTable& table) {
    const std::string extension = std::filesystem::path(file).extension().string();
    if (extension == ".png" || extension == ".tif" || extension == ".tiff") {
        auto labels = pipeline::readImage(file);
        if (!labels) {
            return labels;
        }
        if (labels->size() != image.size() || labels->channels() != 1) {
            return fail(
                ErrorCode::InvalidArgument,
                "{}: the label image must be one channel of the slice's {}x{}, got {}x{}x{}", file,
                image.cols, image.rows, labels->cols, labels->rows, labels->channels());
        }
        return labels;
    }
    auto text = readInputFile(file);
    if (!text) {
        return tl::unexpected(text.error());
    }
    auto raster = pipeline::rasterizeGeoJson(*text, table, image.size());
    if (!raster) {
        return tl::unexpected(raster.error().withContext(file));
    }
    return raster->labels;
}

}  // namespace

void addZoneOptions(CLI::App& command, ZoneOptions& o) {
    command.add_option("--outlines", o.outlines,
                       "Zone outlines of one slice, INDEX=FILE (QuPath GeoJSON, or a label PNG); "
                       "repeatable; later slices take them through the registration");
    command.add_option("--zone-table", o.table,
                       "JSON zone table for the outlines (default: the paper's Table 1)");
}

Status checkZoneOptions(const ZoneOptions& o, std::size_t slices) {
    auto files = outlineFiles(o, slices);
    if (!files) {
        return tl::unexpected(files.error());
    }
    std::vector<std::string> named;
    for (const auto& [index, file] : *files) {
        named.push_back(file);
    }
    if (!o.table.empty()) {
        named.push_back(o.table);
    }
    for (const auto& file : named) {
        std::error_code ec;
        if (!std::filesystem::is_regular_file(file, ec)) {
            return fail(ErrorCode::NotFound, "{}: no such zones file", file);
        }
    }
    return {};
}

Result<SeriesOutlines> seriesOutlines(const ZoneOptions& o, std::size_t slices,
                                      const cv::Mat& first) {
    auto files = outlineFiles(o, slices);
    if (!files) {
        return tl::unexpected(files.error());
    }
    SeriesOutlines out;
    out.files = std::move(*files);
    if (!o.table.empty()) {
        auto text = readInputFile(o.table);
        if (!text) {
            return tl::unexpected(text.error());
        }
        if (text->empty()) {  // a file given is a table, never "use the default"
            return fail(ErrorCode::InvalidArgument, "{}: the zone table file is empty", o.table);
        }
        out.tableJson = *text;
    }
    auto table = pipeline::zoneTableOrTable1(out.tableJson, first.depth() == CV_16U ? 16 : 8);
    if (!table) {
        return tl::unexpected(o.table.empty() ? table.error() : table.error().withContext(o.table));
    }
    out.table = std::move(*table);
    return out;
}

Result<std::optional<pipeline::ZoneInput>> outlinesOf(const SeriesOutlines& outlines, int index,
                                                      const cv::Mat& image) {
    const auto file = outlines.files.find(index);
    if (file == outlines.files.end()) {
        return std::nullopt;
    }
    auto own = loadOutlines(file->second, image, outlines.table);
    if (!own) {
        return tl::unexpected(own.error().withContext(fmt::format("slice {}", index)));
    }
    return pipeline::ZoneInput{std::move(*own), outlines.table};
}

}  // namespace microvol::cli
