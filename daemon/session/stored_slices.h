#pragma once

// Reading stored slices the way the live volume sees them: a slice with its pixels, the
// neighbour it is stacked onto, and its processed image (the session's 2D chain). Shared by the
// session editor and the RPCs that show slices (blink, zones, previews).

#include <cstdint>

#include <opencv2/core.hpp>

#include "daemon/store/slice_store.h"
#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"

namespace microvol::daemon {

// A slice's catalog record and its stored pixels.
struct StoredSlice {
    SliceRecord record;
    Frame frame;
};

// Errors: NotFound naming the session or the slice; DataLoss when its file cannot be read.
Result<StoredSlice> loadSlice(const SliceStore& store, std::int64_t session, int index);

// The slice the live volume stacks slice `index` onto, and whose frame its stored transform maps
// into: the nearest earlier slice in the volume (not excluded, not failed). Errors:
// FailedPrecondition when there is none.
Result<SliceRecord> volumeNeighbour(const SliceStore& store, std::int64_t session, int index);

// The slice's processed image (its session's live 2D chain).
Result<cv::Mat> processedImage(const SliceStore& store, const SliceRecord& slice);

}  // namespace microvol::daemon
