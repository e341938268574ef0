#pragma once

// The OME-Zarr store of a registered series, written one slice at a time: what `build` and the
// stack task of `microvol batch` write, so that both make the same store byte for byte. Each
// slice is placed in the reference slice's frame, written, and let go before the next is asked
// for; the placed volume is never held whole.

#include <filesystem>
#include <functional>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/volume/slice_stack.h"
#include "pipeline/volume/volume.h"

namespace microvol::cli {

struct SeriesStoreShape {
    cv::Size canvas;  // the reference slice's size
    int type = 0;     // every slice's pixel format: CV_8UC1, CV_16UC1 or CV_8UC3
    double pixelSizeUm = 0;
    int depth = 0;
    // The store's label channels; a slice without one's labels gets 0 there.
    std::vector<pipeline::LabelChannel> labels;
};

// Writes the store at `output`: `slice(z)`, for z = 0 .. depth − 1 in order, gives slice z
// unplaced with its thickness and its transform into the reference frame. Errors: a slice of
// another pixel format than `shape.type` (naming it), slice()'s, placement's, the writer's.
Status writeSeriesStore(const std::filesystem::path& output, const SeriesStoreShape& shape,
                        const std::function<Result<pipeline::StackSlice>(int z)>& slice);

}  // namespace microvol::cli
