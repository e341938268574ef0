// The RPCs about individual slices: reading one (raw or processed), an expert's edits (thickness,
// notes, exclusion, order, manual transforms: translated for the SessionEditor, on the edit
// thread), importing files, and the interactive views (segmentation preview, zones, blink
// comparator). Pixel work runs on the render pool.

#include <fstream>
#include <sstream>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "daemon/rpc/convert.h"
#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/status.h"
#include "daemon/session/stored_slices.h"
#include "daemon/session/zone_labels.h"
#include "pipeline/core/limits.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/register.h"
#include "pipeline/register/warp.h"
#include "pipeline/stages/merge.h"
#include "pipeline/stages/slice_chain.h"
#include "pipeline/stages/zones.h"
#include "pipeline/stages/zones_geojson.h"

namespace microvol::daemon {

namespace {

// A section from an upload's bytes (the pipeline's one decoder: complete files only, limits
// checked from the header; a whole slide read at `pixelSizeUm`); RGBA drops its alpha. Errors:
// InvalidArgument, DataLoss, ResourceExhausted, each naming the upload.
Result<pipeline::SectionImage> decodeUpload(const std::string& bytes, std::string_view name,
                                            double pixelSizeUm) {
    auto section = pipeline::decodeSection(bytes, fmt::format("import '{}'", name), pixelSizeUm);
    if (!section && section.error().code() == ErrorCode::DataLoss) {
        // A client's bytes that do not decode are a bad argument, not lost data.
        return fail(ErrorCode::InvalidArgument, "{}", section.error().message());
    }
    return section;
}

void toProto(int index, const ProcessingResult& r, v1::Registration* out) {
    out->set_index(index);
    out->set_transform_json(r.toPreviousJson);
    out->set_provenance(r.provenance);
    out->set_score(r.score);
    out->set_needs_review(r.needsReview);
}

}  // namespace

grpc::ServerUnaryReactor* MicrovolService::GetSlice(grpc::CallbackServerContext* context,
                                                    const v1::GetSliceRequest* request,
                                                    v1::SliceImage* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto slice = parts_.store.slice(request->session_id(), request->index());
        if (!slice) {
            return tl::unexpected(slice.error());
        }
        toProto(*slice, response->mutable_slice());
        if (request->image() == v1::GetSliceRequest::RAW) {
            std::ifstream in(slice->file, std::ios::binary);
            std::ostringstream bytes;
            bytes << in.rdbuf();
            if (!in) {
                return fail(ErrorCode::DataLoss, "slice {}: its file {} cannot be read",
                            request->index(), slice->file.string());
            }
            response->set_image(bytes.str());
            response->set_format("tiff");
        } else if (request->image() == v1::GetSliceRequest::PROCESSED) {
            auto image = processedImage(parts_.store, *slice);
            auto png = image ? pipeline::encodePng(*image) : tl::unexpected(image.error());
            if (!png) {
                return tl::unexpected(png.error());
            }
            response->set_image(std::move(*png));
            response->set_format("png");
        }
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::UpdateSlice(grpc::CallbackServerContext* context,
                                                       const v1::UpdateSliceRequest* request,
                                                       v1::Slice* response) {
    SliceUpdate update;
    if (request->has_thickness_um()) {
        update.thicknessUm = request->thickness_um();
    }
    if (request->has_notes()) {
        update.notes = request->notes();
    }
    if (request->has_excluded()) {
        update.excluded = request->excluded();
    }
    return runOnPool(context, parts_.edits, [this, request, response, update]() -> Status {
        auto updated = editor_.updateSlice(request->session_id(), request->index(), update);
        if (!updated) {
            return tl::unexpected(updated.error());
        }
        toProto(*updated, response);
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::ReorderSlices(grpc::CallbackServerContext* context,
                                                         const v1::ReorderSlicesRequest* request,
                                                         v1::ListSlicesResponse* response) {
    return runOnPool(context, parts_.edits, [this, request, response]() -> Status {
        const std::vector<std::int64_t> order(request->slice_ids().begin(),
                                              request->slice_ids().end());
        auto slices = editor_.reorderSlices(request->session_id(), order);
        if (!slices) {
            return tl::unexpected(slices.error());
        }
        for (const auto& r : *slices) {
            toProto(r, response->add_slices());
        }
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::ImportSlice(grpc::CallbackServerContext* context,
                                                       const v1::ImportSliceRequest* request,
                                                       v1::Slice* response) {
    if (request->image().size() > kMaxImportBytes) {
        return finishWith(
            context, grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                  fmt::format("import '{}': {} bytes; at most {}", request->name(),
                                              request->image().size(), kMaxImportBytes)));
    }
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto session = parts_.store.session(request->session_id());
        if (!session) {
            return tl::unexpected(session.error());
        }
        // A whole slide is read at the session's pixel size.
        auto section = decodeUpload(request->image(), request->name(), session->pixelSizeUm);
        if (!section) {
            return tl::unexpected(section.error());
        }
        auto frame = pipeline::toFrame(section->image);
        if (!frame) {
            return tl::unexpected(frame.error());
        }
        auto next = parts_.store.nextIndex(session->id);
        if (!next) {
            return tl::unexpected(next.error());
        }
        SliceMetadata m;
        m.index = *next;  // for the messages below; append() assigns the index it commits
        m.thicknessUm =
            request->thickness_um() == 0 ? session->defaultThicknessUm : request->thickness_um();
        m.thicknessSource = request->thickness_um() == 0 ? "session" : "request";
        m.pixelSizeUm = session->pixelSizeUm;
        m.pixelSizeSource = "session";
        m.cameraId = "import:" + request->name();
        if (!section->origin.empty()) {
            m.cameraId += " (" + section->origin + ")";
        }
        m.captureTime = std::chrono::system_clock::now();
        m.bitDepth = frame->significantBits();
        if (auto ok = validate(m); !ok) {
            return tl::unexpected(ok.error());
        }
        auto record = parts_.sessions.append(*session, m, *frame, request->notes());
        if (!record) {
            return tl::unexpected(record.error());
        }
        toProto(*record, response);
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::PreviewSegmentation(
    grpc::CallbackServerContext* context, const v1::PreviewSegmentationRequest* request,
    v1::SegmentationPreview* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto slice = loadSlice(parts_.store, request->session_id(), request->index());
        if (!slice) {
            return tl::unexpected(slice.error());
        }
        const cv::Mat raw = pipeline::viewOf(slice->frame);
        const auto& p = request->parameters();
        auto session = parts_.store.session(request->session_id());
        if (!session) {
            return tl::unexpected(session.error());
        }
        pipeline::SliceChainParams chain = liveChainParams(session->processing);
        pipeline::SegmentParams segment;
        if (!p.channel().empty()) {
            auto channel = pipeline::parseGrayChannel(p.channel());
            if (!channel) {
                return tl::unexpected(channel.error());
            }
            segment.channel = *channel;
        }
        segment.invert = p.invert();
        segment.diskDiameter = p.disk_diameter() == 0 ? 3 : p.disk_diameter();
        segment.minSize = p.min_size();
        bool suggested = !p.has_threshold();
        if (suggested) {
            // Otsu's suggestion on the slice as the threshold sees it (after the median).
            auto enhanced = pipeline::processSlice(raw, chain, request->index());
            auto threshold = enhanced ? pipeline::suggestThreshold(enhanced->image, segment.channel)
                                      : tl::unexpected(enhanced.error());
            if (!threshold) {
                return tl::unexpected(threshold.error());
            }
            segment.threshold = *threshold;
        } else {
            segment.threshold = p.threshold();
        }
        chain.segment = segment;
        auto processed = pipeline::processSlice(raw, chain, request->index());
        if (!processed) {
            return tl::unexpected(processed.error());
        }
        auto preview = pipeline::segmentationPreview(raw, processed->mask, {});
        auto png = preview ? pipeline::encodePng(*preview) : tl::unexpected(preview.error());
        if (!png) {
            return tl::unexpected(png.error());
        }
        cv::Mat labels;
        const int objects = cv::connectedComponents(processed->mask, labels, 8, CV_32S) - 1;
        response->set_png(std::move(*png));
        response->set_threshold(segment.threshold);
        response->set_threshold_suggested(suggested);
        response->set_objects(objects);
        response->set_object_pixels(cv::countNonZero(processed->mask));
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::MapZones(grpc::CallbackServerContext* context,
                                                    const v1::MapZonesRequest* request,
                                                    v1::ZonedSlice* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto slice = loadSlice(parts_.store, request->session_id(), request->index());
        if (!slice) {
            return tl::unexpected(slice.error());
        }
        const cv::Mat image = pipeline::viewOf(slice->frame);
        // What to map: the request's outlines, or the ones stored with the slice.
        ZoneRecord given;
        if (request->has_geojson()) {
            given = {"geojson", request->geojson(), request->table_json()};
        } else if (request->has_labels_png()) {
            given = {"labels", request->labels_png(), request->table_json()};
        } else {
            auto stored = parts_.store.zones(slice->record.id);
            if (!stored) {
                return tl::unexpected(stored.error());
            }
            if (!*stored) {
                return fail(ErrorCode::InvalidArgument,
                            "zones: slice {} has no stored outlines; give a label image or "
                            "GeoJSON",
                            request->index());
            }
            given = **stored;
        }
        auto labelled = zoneLabelsOf(given, image);
        if (!labelled) {
            return tl::unexpected(labelled.error());
        }
        const cv::Mat& labels = labelled->labels;
        auto zoned = pipeline::mapZones(image, labels, labelled->table);
        if (!zoned) {
            return tl::unexpected(zoned.error().withContext("zones"));
        }
        auto zonedPng = pipeline::encodePng(*zoned);
        auto labelsPng = pipeline::encodePng(labels);
        if (!zonedPng || !labelsPng) {
            return fail(ErrorCode::Internal, "zones: PNG encoding failed");
        }
        // Stored only once they mapped: the catalog never keeps outlines that do not work.
        if (request->store()) {
            if (auto ok = parts_.store.storeZones(slice->record.id, given); !ok) {
                return ok;
            }
            // A session that maps zones live propagates them from this slice on: rebuild.
            auto session = parts_.store.session(request->session_id());
            if (!session) {
                return tl::unexpected(session.error());
            }
            if (session->processing.zones) {
                if (auto ok = parts_.sessions.rebuild(*session); !ok) {
                    return ok;
                }
            }
        }
        response->set_zoned_png(std::move(*zonedPng));
        response->set_labels_png(std::move(*labelsPng));
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::GetRegistration(
    grpc::CallbackServerContext* context, const v1::GetRegistrationRequest* request,
    v1::Registration* response) {
    auto slice = parts_.store.slice(request->session_id(), request->index());
    if (!slice) {
        return finishWith(context, toGrpcStatus(slice.error()));
    }
    auto stored = parts_.store.transform(slice->id);
    if (!stored) {
        return finishWith(context, toGrpcStatus(stored.error()));
    }
    if (!*stored) {
        return finishWith(
            context, grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                  fmt::format("slice {}: not registered yet", request->index())));
    }
    toProto(request->index(), **stored, response);
    return finishWith(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::SetTransform(grpc::CallbackServerContext* context,
                                                        const v1::SetTransformRequest* request,
                                                        v1::Registration* response) {
    TransformEdit edit;
    if (request->has_transform_json()) {
        edit = request->transform_json();
    } else if (request->has_nudge()) {
        const auto& n = request->nudge();
        edit = pipeline::TransformNudge{n.scale_x(), n.scale_y(), n.rotation_deg(),
                                        n.skew(),    n.tx(),      n.ty()};
    } else {
        return finishWith(context,
                          grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                       fmt::format("slice {}: give a transform (matrix JSON) or "
                                                   "a nudge",
                                                   request->index())));
    }
    return runOnPool(context, parts_.edits, [this, request, response, edit]() -> Status {
        auto result = editor_.setTransform(request->session_id(), request->index(), edit);
        if (!result) {
            return tl::unexpected(result.error());
        }
        toProto(request->index(), *result, response);
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::BlinkSlices(grpc::CallbackServerContext* context,
                                                       const v1::BlinkSlicesRequest* request,
                                                       v1::BlinkImage* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        if (request->index() < 1) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: the blink comparator shows a slice over the one before it in "
                        "the volume",
                        request->index());
        }
        auto slice = parts_.store.slice(request->session_id(), request->index());
        auto previous = volumeNeighbour(parts_.store, request->session_id(), request->index());
        if (!slice || !previous) {
            return tl::unexpected(!slice ? slice.error() : previous.error());
        }
        auto mode = pipeline::parseBlinkMode(request->mode().empty() ? "blend" : request->mode());
        if (!mode) {
            return tl::unexpected(mode.error());
        }
        auto stored = parts_.store.transform(slice->id);
        if (!stored) {
            return tl::unexpected(stored.error());
        }
        auto transform = *stored ? pipeline::transformFromJson((*stored)->toPreviousJson)
                                 : Result<pipeline::Transform2D>(pipeline::Transform2D{});
        auto reference = processedImage(parts_.store, *previous);
        auto moving = processedImage(parts_.store, *slice);
        if (!transform || !reference || !moving) {
            return tl::unexpected(!transform ? transform.error()
                                             : (!reference ? reference.error() : moving.error()));
        }
        pipeline::BlinkParams params;
        if (request->opacity() != 0) {
            params.opacity = request->opacity();
        }
        auto blink = pipeline::blinkImage(*reference, *moving, *transform, *mode, params);
        auto png = blink ? pipeline::encodePng(*blink) : tl::unexpected(blink.error());
        if (!png) {
            return tl::unexpected(png.error());
        }
        response->set_png(std::move(*png));
        return {};
    });
}

}  // namespace microvol::daemon
