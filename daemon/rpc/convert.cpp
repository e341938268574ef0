#include "daemon/rpc/convert.h"

#include <fmt/format.h>

#include "daemon/rpc/status.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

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
