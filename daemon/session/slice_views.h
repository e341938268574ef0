#pragma once

// SliceViews: what the expert looks at slice by slice — a slice's stored or processed image, its
// registration, the segmentation preview with its suggested threshold, the tissue zones mapped
// from outlines, the blink comparator — and bringing a file into a session as a slice (an
// import). The RPC handlers only translate to and from it; the catalog and pixel work here block,
// so callers run it on a work pool, never on gRPC's threads. Thread-safe as the store and
// LiveSessions are. Errors name the slice or the upload and the rule broken: NotFound for an
// unknown session or slice, InvalidArgument for bad parameters, DataLoss for an unreadable file.

#include <cstdint>
#include <optional>
#include <string>

#include "daemon/session/live_sessions.h"
#include "daemon/store/slice_store.h"
#include "pipeline/core/error.h"
#include "pipeline/register/warp.h"
#include "pipeline/stages/segment.h"

namespace microvol::daemon {

// A slice's image as sent to a client.
struct SliceImageBytes {
    SliceRecord record;
    std::string bytes;   // empty when only the record was asked for
    std::string format;  // "tiff" (the stored file), "png" (the processed image), or empty
};
enum class SliceImageKind { None, Raw, Processed };

// A file a client sends to become the session's next slice.
struct SliceUpload {
    std::string name;        // the client's name for it (recorded as camera "import:<name>")
    std::string bytes;       // TIFF, PNG, JPEG, or a whole slide (read at the session's pixel size)
    double thicknessUm = 0;  // 0: the session's default thickness
    std::string notes;
};

// The interactive threshold: the segmentation as the expert sets it (a session's parameters, which
// it may become), threshold unset for Otsu's suggestion on the slice after the session's median.
struct SegmentationPreviewRequest {
    SegmentationParameters parameters;  // markValue aside: the preview outlines, merges nothing
};
struct SegmentationPreview {
    std::string png;  // the slice with the segmented nuclei outlined
    int threshold = 0;
    bool thresholdSuggested = false;
    int objects = 0;  // connected components (8-connected) after the clean-up
    int objectPixels = 0;
};

struct ZoneMap {
    std::string zonedPng;      // the slice with every zone compressed into its gray range
    std::string labelsPng;     // the region label of every pixel
    ZoneRecord outlines;       // what was mapped (given, or the slice's stored outlines)
    std::int64_t sliceId = 0;  // the slice they were mapped on
};

class SliceViews {
  public:
    // Both must outlive the views.
    SliceViews(SliceStore& store, LiveSessions& sessions);

    Result<SliceImageBytes> image(std::int64_t session, int index, SliceImageKind kind) const;
    // The slice's stored registration onto its neighbour; FailedPrecondition before it has one.
    Result<ProcessingResult> registration(std::int64_t session, int index) const;
    // Decodes the upload (complete files only, the decoder's limits), records its metadata and
    // commits it as the next slice (LiveSessions::append). Bytes that do not decode are
    // InvalidArgument (a client's bad argument, not lost data).
    Result<SliceRecord> importSlice(std::int64_t session, const SliceUpload& upload);
    Result<SegmentationPreview> previewSegmentation(
        std::int64_t session, int index, const SegmentationPreviewRequest& request) const;
    // Maps `outlines`, or the slice's stored ones (InvalidArgument when it has none).
    Result<ZoneMap> mapZones(std::int64_t session, int index,
                             const std::optional<ZoneRecord>& outlines) const;
    // Slice `index` over the slice before it in the volume through its stored transform, as a PNG.
    // InvalidArgument for the first slice.
    Result<std::string> blink(std::int64_t session, int index, pipeline::BlinkMode mode,
                              const pipeline::BlinkParams& params) const;

  private:
    SliceStore& store_;
    LiveSessions& sessions_;
};

}  // namespace microvol::daemon
