#pragma once

// The volume file of a registered series, written one slice at a time: an OME-Zarr store or an
// OME-TIFF, what `build` writes and, as OME-Zarr, the stack task of `microvol batch`, so that
// both make the same store byte for byte. Each slice is placed in the reference slice's frame,
// written, and let go before the next is asked for; the placed volume is never held whole.

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/volume/slice_stack.h"
#include "pipeline/volume/volume.h"

namespace microvol::cli {

struct SeriesVolumeShape {
    cv::Size canvas;  // the reference slice's size
    int type = 0;     // every slice's pixel format: CV_8UC1, CV_16UC1 or CV_8UC3
    double pixelSizeUm = 0;
    std::vector<double> thicknessesUm;  // one per slice: the depth
    // The volume's label channels; a slice without one's labels gets 0 there.
    std::vector<pipeline::LabelChannel> labels;

    bool colour() const { return type == CV_8UC3; }  // RGB sections: their colours are kept
};

// The volume's label channels, in the file's order: nuclei where the series was segmented, zones
// where it has zone outlines (every slice then has those labels).
std::vector<pipeline::LabelChannel> seriesLabelChannels(bool segmented, bool zoned);

// The channels the file at `output` holds (channelNames's names): density, the colours of RGB
// slices in an OME-TIFF (an OME-Zarr store keeps none, ome_zarr.h), then the label channels.
std::vector<std::string> seriesVolumeChannels(const std::filesystem::path& output,
                                              const SeriesVolumeShape& shape);

// Writes the volume at `output`, OME-Zarr for a name ending in .zarr, else OME-TIFF: `slice(z)`,
// for z = 0 .. depth − 1 in order, gives slice z unplaced with its transform into the reference
// frame (its thickness is the shape's). Errors: a slice of another pixel format than
// `shape.type` (naming it), slice()'s, placement's, the writer's.
Status writeSeriesVolume(const std::filesystem::path& output, const SeriesVolumeShape& shape,
                         const std::function<Result<pipeline::StackSlice>(int z)>& slice);

}  // namespace microvol::cli
