#include "daemon/cli/offline/series_volume.h"

#include <fmt/core.h>

#include "daemon/cli/offline/build_options.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/image.h"

namespace microvol::cli {

namespace {

// Slice z of the series placed on the canvas: its planes, and 0 labels where it has none of a
// channel the volume holds.
Result<pipeline::PlacedPlanes> placed(
    const SeriesVolumeShape& shape, int z,
    const std::function<Result<pipeline::StackSlice>(int)>& slice) {
    auto unplaced = slice(z);
    if (!unplaced) {
        return tl::unexpected(unplaced.error());
    }
    if (unplaced->image.type() != shape.type) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: pixel format differs from the series' (one series, one format)", z);
    }
    auto planes = pipeline::placeOnCanvas(*unplaced, {shape.canvas, shape.pixelSizeUm});
    if (!planes) {
        return tl::unexpected(planes.error().withContext(fmt::format("slice {}", z)));
    }
    for (const auto channel : shape.labels) {
        cv::Mat& labels =
            channel == pipeline::LabelChannel::Nuclei ? planes->nuclei : planes->zones;
        if (labels.empty()) {
            labels = cv::Mat::zeros(shape.canvas, CV_8UC1);
        }
    }
    return planes;
}

pipeline::LabelPlanes labelPlanes(const SeriesVolumeShape& shape, pipeline::PlacedPlanes& planes) {
    pipeline::LabelPlanes labels;
    for (const auto channel : shape.labels) {
        const bool nuclei = channel == pipeline::LabelChannel::Nuclei;
        labels[static_cast<std::size_t>(channel)] =
            std::move(nuclei ? planes.nuclei : planes.zones);
    }
    return labels;
}

}  // namespace

std::vector<pipeline::LabelChannel> seriesLabelChannels(bool segmented, bool zoned) {
    std::vector<pipeline::LabelChannel> labels;
    if (segmented) {
        labels.push_back(pipeline::LabelChannel::Nuclei);
    }
    if (zoned) {
        labels.push_back(pipeline::LabelChannel::Zones);
    }
    return labels;
}

std::vector<std::string> seriesVolumeChannels(const std::filesystem::path& output,
                                              const SeriesVolumeShape& shape) {
    return pipeline::channelNames(shape.colour() && !writesOmeZarr(output.string()), shape.labels);
}

Status writeSeriesVolume(const std::filesystem::path& output, const SeriesVolumeShape& shape,
                         const std::function<Result<pipeline::StackSlice>(int z)>& slice) {
    const int bits = shape.type == CV_16UC1 ? 16 : 8;
    if (writesOmeZarr(output.string())) {
        const pipeline::ZarrVolumeShape zarr{
            shape.canvas.width, shape.canvas.height, bits,
            shape.pixelSizeUm,  shape.pixelSizeUm,   static_cast<int>(shape.thicknessesUm.size()),
            shape.labels};
        return pipeline::writeOmeZarr(output, zarr, [&](int z) -> Result<pipeline::ZarrSection> {
            auto planes = placed(shape, z, slice);
            if (!planes) {
                return tl::unexpected(planes.error());
            }
            return pipeline::ZarrSection{pipeline::grayOf(planes->image),
                                         shape.thicknessesUm[static_cast<std::size_t>(z)],
                                         labelPlanes(shape, *planes)};
        });
    }
    const pipeline::OmeTiffShape tiff{shape.canvas.width, shape.canvas.height, bits,
                                      shape.pixelSizeUm,  shape.pixelSizeUm,   shape.thicknessesUm,
                                      shape.colour(),     shape.labels};
    return pipeline::writeOmeTiff(output, tiff, [&](int z) -> Result<pipeline::OmeTiffSection> {
        auto planes = placed(shape, z, slice);
        if (!planes) {
            return tl::unexpected(planes.error());
        }
        return pipeline::OmeTiffSection{pipeline::grayOf(planes->image),
                                        shape.colour() ? planes->image : cv::Mat{},
                                        labelPlanes(shape, *planes)};
    });
}

}  // namespace microvol::cli
