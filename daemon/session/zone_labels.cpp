#include "daemon/session/zone_labels.h"

#include "pipeline/io/image_file.h"
#include "pipeline/stages/zones_geojson.h"

namespace microvol::daemon {

Result<pipeline::ZoneTable> zoneTableFor(const std::string& tableJson, const cv::Mat& image) {
    auto table = pipeline::zoneTableOrTable1(tableJson, image.depth() == CV_16U ? 16 : 8);
    if (!table) {
        return tl::unexpected(table.error().withContext("zones: table"));
    }
    return table;
}

Result<ZoneLabels> zoneLabelsOf(const ZoneRecord& record, const cv::Mat& image,
                                const std::string& tableJson) {
    auto table = zoneTableFor(tableJson.empty() ? record.tableJson : tableJson, image);
    if (!table) {
        return tl::unexpected(table.error());
    }
    ZoneLabels out{{}, *table};
    if (record.kind == "geojson") {
        auto raster = pipeline::rasterizeGeoJson(record.regions, *table, image.size());
        if (!raster) {
            return tl::unexpected(raster.error().withContext("zones"));
        }
        out.labels = raster->labels;
        return out;
    }
    auto decoded = pipeline::decodeImage(record.regions, "zones: the label image");
    if (!decoded) {
        return tl::unexpected(decoded.error());
    }
    if (decoded->channels() != 1) {
        return fail(ErrorCode::InvalidArgument, "zones: the label image must be one channel");
    }
    out.labels = *decoded;
    if (out.labels.size() != image.size()) {
        return fail(ErrorCode::InvalidArgument, "zones: the label image is {}x{}, the slice {}x{}",
                    out.labels.cols, out.labels.rows, image.cols, image.rows);
    }
    return out;
}

}  // namespace microvol::daemon
