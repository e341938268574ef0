// The RPCs about individual slices, translated for the session layer: an expert's edits
// (thickness, notes, exclusion, order, manual transforms, outlines: SessionEditor, on the edit
// thread) and what the expert looks at and brings in (a slice's image, its registration, imports,
// the segmentation preview, zones, the blink comparator: SliceViews, on the render pool). Names
// are parsed here, before the work is queued.

#include <optional>
#include <utility>

#include <fmt/format.h>

#include "daemon/rpc/convert.h"
#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/status.h"
#include "pipeline/core/limits.h"
#include "pipeline/register/register.h"
#include "pipeline/register/warp.h"
#include "pipeline/stages/stain.h"

namespace microvol::daemon {

namespace {

void toProto(int index, const ProcessingResult& r, v1::Registration* out) {
    out->set_index(index);
    out->set_transform_json(r.toPreviousJson);
    out->set_provenance(r.provenance);
    out->set_score(r.score);
    out->set_needs_review(r.needsReview);
}

SliceImageKind kindOf(v1::GetSliceRequest::Image image) {
    switch (image) {
        case v1::GetSliceRequest::RAW:
            return SliceImageKind::Raw;
        case v1::GetSliceRequest::PROCESSED:
            return SliceImageKind::Processed;
        default:
            return SliceImageKind::None;
    }
}

}  // namespace

grpc::ServerUnaryReactor* MicrovolService::GetSlice(grpc::CallbackServerContext* context,
                                                    const v1::GetSliceRequest* request,
                                                    v1::SliceImage* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto image =
            views_.image(request->session_id(), request->index(), kindOf(request->image()));
        if (!image) {
            return tl::unexpected(image.error());
        }
        toProto(image->record, response->mutable_slice());
        response->set_image(std::move(image->bytes));
        response->set_format(image->format);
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
        auto record = views_.importSlice(
            request->session_id(),
            {request->name(), request->image(), request->thickness_um(), request->notes()});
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
    auto parameters = segmentationFrom(request->parameters());
    if (!parameters) {
        return finishWith(context, toGrpcStatus(parameters.error()));
    }
    const SegmentationPreviewRequest preview{*parameters};
    return runOnPool(context, parts_.renders, [this, request, response, preview]() -> Status {
        auto shown = views_.previewSegmentation(request->session_id(), request->index(), preview);
        if (!shown) {
            return tl::unexpected(shown.error());
        }
        response->set_png(std::move(shown->png));
        response->set_threshold(shown->threshold);
        response->set_threshold_suggested(shown->thresholdSuggested);
        response->set_objects(shown->objects);
        response->set_object_pixels(shown->objectPixels);
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::MapZones(grpc::CallbackServerContext* context,
                                                    const v1::MapZonesRequest* request,
                                                    v1::ZonedSlice* response) {
    // What to map: the request's outlines, or (none given) the ones stored with the slice.
    std::optional<ZoneRecord> outlines;
    if (request->has_geojson()) {
        outlines = ZoneRecord{"geojson", request->geojson(), request->table_json()};
    } else if (request->has_labels_png()) {
        outlines = ZoneRecord{"labels", request->labels_png(), request->table_json()};
    }
    // Storing the outlines is an edit (a catalog write and a rebuild): on the edit thread, in
    // order with the others; a look only, on the render pool.
    WorkPool& pool = request->store() ? parts_.edits : parts_.renders;
    return runOnPool(context, pool, [this, request, response, outlines]() -> Status {
        auto zoned = views_.mapZones(request->session_id(), request->index(), outlines);
        if (!zoned) {
            return tl::unexpected(zoned.error());
        }
        if (request->store()) {
            auto stored =
                editor_.storeZones(request->session_id(), zoned->sliceId, zoned->outlines);
            if (!stored) {
                return stored;
            }
        }
        response->set_zoned_png(std::move(zoned->zonedPng));
        response->set_labels_png(std::move(zoned->labelsPng));
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::GetRegistration(
    grpc::CallbackServerContext* context, const v1::GetRegistrationRequest* request,
    v1::Registration* response) {
    return runOnPool(context, parts_.renders, [this, request, response]() -> Status {
        auto registration = views_.registration(request->session_id(), request->index());
        if (!registration) {
            return tl::unexpected(registration.error());
        }
        toProto(request->index(), *registration, response);
        return {};
    });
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
    auto mode = pipeline::parseBlinkMode(request->mode().empty() ? "blend" : request->mode());
    if (!mode) {
        return finishWith(context, toGrpcStatus(mode.error()));
    }
    pipeline::BlinkParams params;
    if (request->opacity() != 0) {
        params.opacity = request->opacity();
    }
    return runOnPool(
        context, parts_.renders, [this, request, response, mode = *mode, params]() -> Status {
            auto png = views_.blink(request->session_id(), request->index(), mode, params);
            if (!png) {
                return tl::unexpected(png.error());
            }
            response->set_png(std::move(*png));
            return {};
        });
}

}  // namespace microvol::daemon
