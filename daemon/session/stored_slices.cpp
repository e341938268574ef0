#include "daemon/session/stored_slices.h"

#include "daemon/parameters/processing_pipeline.h"
#include "daemon/session/session_processor.h"
#include "pipeline/io/image.h"
#include "pipeline/stages/slice_chain.h"

namespace microvol::daemon {

Result<StoredSlice> loadSlice(const SliceStore& store, std::int64_t session, int index) {
    auto record = store.slice(session, index);
    if (!record) {
        return tl::unexpected(record.error());
    }
    auto frame = store.readSlicePixels(*record);
    if (!frame) {
        return tl::unexpected(frame.error());
    }
    return StoredSlice{std::move(*record), std::move(*frame)};
}

Result<SliceRecord> volumeNeighbour(const SliceStore& store, std::int64_t session, int index) {
    auto slices = store.slices(session);
    if (!slices) {
        return tl::unexpected(slices.error());
    }
    const SliceRecord* neighbour = nullptr;
    for (const auto& s : *slices) {
        if (s.metadata.index < index && !s.excluded && !s.status.starts_with("failed")) {
            neighbour = &s;  // listed by index: the last one below wins
        }
    }
    if (neighbour == nullptr) {
        return fail(ErrorCode::FailedPrecondition,
                    "slice {}: no earlier slice in the volume to compare it with", index);
    }
    return *neighbour;
}

Result<cv::Mat> processedImage(const SliceStore& store, const SliceRecord& slice) {
    auto frame = store.readSlicePixels(slice);
    auto session = store.session(slice.session);
    if (!frame || !session) {
        return tl::unexpected(!frame ? frame.error() : session.error());
    }
    auto processed = pipeline::processSlice(
        pipeline::viewOf(*frame), chainParamsOf(session->processing), slice.metadata.index);
    if (!processed) {
        return tl::unexpected(processed.error());
    }
    return processed->image;
}

}  // namespace microvol::daemon
