#include "daemon/rpc/convert.h"

#include <fmt/format.h>

#include "daemon/api/message_fields.h"
#include "daemon/rpc/status.h"
#include "daemon/store/processing_fields.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

ProcessingParameters processingFrom(const v1::ProcessingParameters& message) {
    ProcessingParameters out;
    const auto* descriptor = message.GetDescriptor();
    const auto* reflection = message.GetReflection();
    for (const ProcessingField& field : processingFields()) {
        const auto* f = descriptor->FindFieldByName(std::string(field.name));
        if (f == nullptr || !reflection->HasField(message, f)) {
            continue;  // unset (a string: empty): the default stays
        }
        std::visit([&](auto ref) { api::readField(message, f, ref(out)); }, field.ref);
    }
    if (message.has_zones()) {
        out.zones = ZoneParameters{message.zones().table_json()};
    }
    if (message.has_segmentation()) {
        const auto& g = message.segmentation();
        SegmentationParameters s;
        if (g.has_threshold()) {
            s.threshold = g.threshold();
        }
        s.channel = g.channel().empty() ? s.channel : g.channel();
        s.invert = g.invert();
        s.diskDiameter = g.disk_diameter() == 0 ? s.diskDiameter : g.disk_diameter();
        s.minSize = g.min_size();
        s.markValue = g.mark_value();
        out.segmentation = s;
    }
    return out;
}

void toProto(const ProcessingParameters& parameters, v1::ProcessingParameters* out) {
    ProcessingParameters p = parameters;  // the table's references are to a mutable record
    const auto* descriptor = out->GetDescriptor();
    for (const ProcessingField& field : processingFields()) {
        const auto* f = descriptor->FindFieldByName(std::string(field.name));
        if (f == nullptr) {
            continue;  // ProcessingFields.EveryOneIsInTheApiWithItsType keeps this from happening
        }
        std::visit([&](auto ref) { api::writeField(out, f, ref(p)); }, field.ref);
    }
    if (p.zones) {
        out->mutable_zones()->set_table_json(p.zones->tableJson);
    }
    if (const auto& g = p.segmentation) {
        auto* segmentation = out->mutable_segmentation();
        if (g->threshold) {
            segmentation->set_threshold(*g->threshold);
        }
        segmentation->set_channel(g->channel);
        segmentation->set_invert(g->invert);
        segmentation->set_disk_diameter(g->diskDiameter);
        segmentation->set_min_size(g->minSize);
        segmentation->set_mark_value(g->markValue);
    }
}

void toProto(const SliceRecord& r, v1::Slice* out) {
    out->set_id(r.id);
    out->set_session_id(r.session);
    out->set_index(r.metadata.index);
    out->set_thickness_um(r.metadata.thicknessUm);
    out->set_pixel_size_um(r.metadata.pixelSizeUm);
    out->set_thickness_source(r.metadata.thicknessSource);
    out->set_pixel_size_source(r.metadata.pixelSizeSource);
    out->set_zones_source(r.zonesSource);
    out->set_capture_time_ns(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 r.metadata.captureTime.time_since_epoch())
                                 .count());
    out->set_camera(r.metadata.cameraId);
    out->set_exposure_us(r.metadata.exposureUs);
    out->set_gain_db(r.metadata.gainDb);
    out->set_bit_depth(r.metadata.bitDepth);
    out->set_sequence(r.metadata.sequence);
    out->set_status(r.status);
    out->set_file(r.file.string());
    out->set_notes(r.notes);
    out->set_excluded(r.excluded);
}

grpc::ServerUnaryReactor* finishWith(grpc::CallbackServerContext* context,
                                     const grpc::Status& status) {
    auto* reactor = context->DefaultReactor();
    reactor->Finish(status);
    return reactor;
}

grpc::ServerUnaryReactor* runOnPool(grpc::CallbackServerContext* context, WorkPool& pool,
                                    std::function<Status()> work) {
    auto* reactor = context->DefaultReactor();
    const bool queued = pool.submit([reactor, work = std::move(work), name = pool.name()] {
        // The exception boundary of every pooled RPC: a library that throws (OpenCV, JSON, the
        // allocator) fails this call with INTERNAL, logged, and the daemon keeps serving.
        Status done;
        try {
            done = work();
        } catch (const std::exception& e) {
            log::get("rpc")->error("{} job: uncaught exception: {}", name, e.what());
            done = fail(ErrorCode::Internal, "internal error in a {} job: {}", name, e.what());
        }
        reactor->Finish(done ? grpc::Status::OK : toGrpcStatus(done.error()));
    });
    if (!queued) {
        reactor->Finish(
            grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                         fmt::format("the daemon's {} backlog is full; retry later", pool.name())));
    }
    return reactor;
}

}  // namespace microvol::daemon
