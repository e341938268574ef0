#include "daemon/session/slice_views.h"

#include <chrono>
#include <fstream>
#include <sstream>
#include <utility>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "daemon/parameters/processing_pipeline.h"
#include "daemon/session/session_processor.h"
#include "daemon/session/stored_slices.h"
#include "daemon/session/zone_labels.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/transform.h"
#include "pipeline/stages/merge.h"
#include "pipeline/stages/slice_chain.h"
#include "pipeline/stages/zones.h"

namespace microvol::daemon {

SliceViews::SliceViews(SliceStore& store, LiveSessions& sessions)
    : store_(store), sessions_(sessions) {}

Result<SliceImageBytes> SliceViews::image(std::int64_t session, int index,
                                          SliceImageKind kind) const {
    auto slice = store_.slice(session, index);
    if (!slice) {
        return tl::unexpected(slice.error());
    }
    SliceImageBytes out{*slice, {}, {}};
    if (kind == SliceImageKind::Raw) {
        std::ifstream in(slice->file, std::ios::binary);
        std::ostringstream bytes;
        bytes << in.rdbuf();
        if (!in) {
            return fail(ErrorCode::DataLoss, "slice {}: its file {} cannot be read", index,
                        slice->file.string());
        }
        out.bytes = bytes.str();
        out.format = "tiff";
    } else if (kind == SliceImageKind::Processed) {
        auto processed = processedImage(store_, *slice);
        auto png = processed ? pipeline::encodePng(*processed) : tl::unexpected(processed.error());
        if (!png) {
            return tl::unexpected(png.error());
        }
        out.bytes = std::move(*png);
        out.format = "png";
    }
    return out;
}

Result<ProcessingResult> SliceViews::registration(std::int64_t session, int index) const {
    auto slice = store_.slice(session, index);
    if (!slice) {
        return tl::unexpected(slice.error());
    }
    auto stored = store_.transform(slice->id);
    if (!stored) {
        return tl::unexpected(stored.error());
    }
    if (!*stored) {
        return fail(ErrorCode::FailedPrecondition, "slice {}: not registered yet", index);
    }
    return **stored;
}

Result<SliceRecord> SliceViews::importSlice(std::int64_t sessionId, const SliceUpload& upload) {
    auto session = store_.session(sessionId);
    if (!session) {
        return tl::unexpected(session.error());
    }
    // A whole slide is read at the session's pixel size.
    auto section = pipeline::decodeSection(upload.bytes, fmt::format("import '{}'", upload.name),
                                           session->pixelSizeUm);
    if (!section) {
        if (section.error().code() == ErrorCode::DataLoss) {
            return fail(ErrorCode::InvalidArgument, "{}", section.error().message());
        }
        return tl::unexpected(section.error());
    }
    auto frame = pipeline::toFrame(section->image);  // RGBA drops its alpha
    if (!frame) {
        return tl::unexpected(frame.error());
    }
    auto next = store_.nextIndex(session->id);
    if (!next) {
        return tl::unexpected(next.error());
    }
    SliceMetadata m;
    m.index = *next;  // for the messages below; append() assigns the index it commits
    m.thicknessUm = upload.thicknessUm == 0 ? session->defaultThicknessUm : upload.thicknessUm;
    m.thicknessSource = upload.thicknessUm == 0 ? "session" : "request";
    m.pixelSizeUm = session->pixelSizeUm;
    m.pixelSizeSource = "session";
    m.cameraId = "import:" + upload.name;
    if (!section->origin.empty()) {
        m.cameraId += " (" + section->origin + ")";
    }
    m.captureTime = std::chrono::system_clock::now();
    m.bitDepth = frame->significantBits();
    if (auto ok = validate(m); !ok) {
        return tl::unexpected(ok.error());
    }
    return sessions_.append(*session, m, *frame, upload.notes);
}

Result<SegmentationPreview> SliceViews::previewSegmentation(
    std::int64_t sessionId, int index, const SegmentationPreviewRequest& request) const {
    auto slice = loadSlice(store_, sessionId, index);
    if (!slice) {
        return tl::unexpected(slice.error());
    }
    auto session = store_.session(sessionId);
    if (!session) {
        return tl::unexpected(session.error());
    }
    const cv::Mat raw = pipeline::viewOf(slice->frame);
    pipeline::SliceChainParams chain = chainParamsOf(session->processing);
    pipeline::SegmentParams segment = segmentParamsOf(request.parameters);
    if (!request.parameters.threshold) {
        auto threshold = pipeline::suggestSliceThreshold(raw, chain, segment.channel, index);
        if (!threshold) {
            return tl::unexpected(threshold.error());
        }
        segment.threshold = *threshold;
    }
    chain.segment = segment;
    auto processed = pipeline::processSlice(raw, chain, index);
    if (!processed) {
        return tl::unexpected(processed.error());
    }
    auto preview = pipeline::segmentationPreview(raw, processed->mask, {});
    auto png = preview ? pipeline::encodePng(*preview) : tl::unexpected(preview.error());
    if (!png) {
        return tl::unexpected(png.error());
    }
    cv::Mat labels;
    SegmentationPreview out;
    out.png = std::move(*png);
    out.threshold = segment.threshold;
    out.thresholdSuggested = !request.parameters.threshold;
    out.objects = cv::connectedComponents(processed->mask, labels, 8, CV_32S) - 1;
    out.objectPixels = cv::countNonZero(processed->mask);
    return out;
}

Result<ZoneMap> SliceViews::mapZones(std::int64_t session, int index,
                                     const std::optional<ZoneRecord>& outlines) const {
    auto slice = loadSlice(store_, session, index);
    if (!slice) {
        return tl::unexpected(slice.error());
    }
    ZoneRecord given;
    if (outlines) {
        given = *outlines;
    } else {
        auto stored = store_.zones(slice->record.id);
        if (!stored) {
            return tl::unexpected(stored.error());
        }
        if (!*stored) {
            return fail(ErrorCode::InvalidArgument,
                        "zones: slice {} has no stored outlines; give a label image or GeoJSON",
                        index);
        }
        given = **stored;
    }
    const cv::Mat image = pipeline::viewOf(slice->frame);
    auto labelled = zoneLabelsOf(given, image);
    if (!labelled) {
        return tl::unexpected(labelled.error());
    }
    auto zoned = pipeline::mapZones(image, labelled->labels, labelled->table);
    if (!zoned) {
        return tl::unexpected(zoned.error().withContext("zones"));
    }
    auto zonedPng = pipeline::encodePng(*zoned);
    auto labelsPng = pipeline::encodePng(labelled->labels);
    if (!zonedPng || !labelsPng) {
        return fail(ErrorCode::Internal, "zones: PNG encoding failed");
    }
    return ZoneMap{std::move(*zonedPng), std::move(*labelsPng), std::move(given), slice->record.id};
}

Result<std::string> SliceViews::blink(std::int64_t session, int index, pipeline::BlinkMode mode,
                                      const pipeline::BlinkParams& params) const {
    if (index < 1) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: the blink comparator shows a slice over the one before it in the "
                    "volume",
                    index);
    }
    auto slice = store_.slice(session, index);
    auto previous = volumeNeighbour(store_, session, index);
    if (!slice || !previous) {
        return tl::unexpected(!slice ? slice.error() : previous.error());
    }
    auto stored = store_.transform(slice->id);
    if (!stored) {
        return tl::unexpected(stored.error());
    }
    auto transform = *stored ? pipeline::transformFromJson((*stored)->toPreviousJson)
                             : Result<pipeline::Transform2D>(pipeline::Transform2D{});
    auto reference = processedImage(store_, *previous);
    auto moving = processedImage(store_, *slice);
    if (!transform || !reference || !moving) {
        return tl::unexpected(!transform ? transform.error()
                                         : (!reference ? reference.error() : moving.error()));
    }
    auto image = pipeline::blinkImage(*reference, *moving, *transform, mode, params);
    return image ? pipeline::encodePng(*image) : tl::unexpected(image.error());
}

}  // namespace microvol::daemon
