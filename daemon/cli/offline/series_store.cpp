#include "daemon/cli/offline/series_store.h"

#include <fmt/core.h>

#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/image.h"

namespace microvol::cli {

Status writeSeriesStore(const std::filesystem::path& output, const SeriesStoreShape& shape,
                        const std::function<Result<pipeline::StackSlice>(int z)>& slice) {
    const pipeline::StackParams stack{shape.canvas, shape.pixelSizeUm};
    const pipeline::ZarrVolumeShape zarr{
        shape.canvas.width, shape.canvas.height, shape.type == CV_16UC1 ? 16 : 8,
        shape.pixelSizeUm,  shape.pixelSizeUm,   shape.depth,
        shape.labels};
    return pipeline::writeOmeZarr(output, zarr, [&](int z) -> Result<pipeline::ZarrSection> {
        auto unplaced = slice(z);
        if (!unplaced) {
            return tl::unexpected(unplaced.error());
        }
        if (unplaced->image.type() != shape.type) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: pixel format differs from the reference slice's (one series, "
                        "one format)",
                        z);
        }
        auto placed = pipeline::placeOnCanvas(*unplaced, stack);
        if (!placed) {
            return tl::unexpected(placed.error().withContext(fmt::format("slice {}", z)));
        }
        pipeline::ZarrSection section{pipeline::grayOf(placed->image), unplaced->thicknessUm, {}};
        for (const auto channel : shape.labels) {
            // A slice without the channel's labels: 0 there, as assembleVolume makes it.
            const cv::Mat& labels =
                channel == pipeline::LabelChannel::Nuclei ? placed->nuclei : placed->zones;
            section.labels[static_cast<std::size_t>(channel)] =
                labels.empty() ? cv::Mat::zeros(shape.canvas, CV_8UC1) : labels;
        }
        return section;
    });
}

}  // namespace microvol::cli
