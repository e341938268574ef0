#include "daemon/rpc/microvol_service.h"

#include "daemon/rpc/status.h"
#include "drivers/registry.h"

#include <fmt/format.h>

namespace microvol::daemon {

namespace {

grpc::ServerUnaryReactor* finish(grpc::CallbackServerContext* context, const grpc::Status& status) {
    auto* reactor = context->DefaultReactor();
    reactor->Finish(status);
    return reactor;
}

void toProto(const SessionRecord& s, v1::Session* out) {
    out->set_id(s.id);
    out->set_specimen(s.specimen);
    out->set_stain(s.stain);
    out->set_magnification(s.magnification);
    out->set_pixel_size_um(s.pixelSizeUm);
    out->set_default_thickness_um(s.defaultThicknessUm);
    out->set_camera_uri(s.cameraUri);
}

void toProto(const SliceRecord& r, v1::Slice* out) {
    out->set_id(r.id);
    out->set_session_id(r.session);
    out->set_index(r.metadata.index);
    out->set_thickness_um(r.metadata.thicknessUm);
    out->set_pixel_size_um(r.metadata.pixelSizeUm);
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
}

constexpr std::chrono::milliseconds kCaptureTimeout{5000};

}  // namespace

MicrovolService::MicrovolService(SliceStore& store, std::string dataDir)
    : store_(store), dataDir_(std::move(dataDir)) {}

grpc::ServerUnaryReactor* MicrovolService::GetServerInfo(grpc::CallbackServerContext* context,
                                                         const v1::GetServerInfoRequest*,
                                                         v1::ServerInfo* response) {
    response->set_api_version("v1");
    response->set_server_version("0.1.0");
    for (const auto& driver : drivers::builtInDrivers()) {
        response->add_drivers(std::string(driver->name()));
    }
    for (const char* classifier : {"density", "levoy", "drebin"}) {
        response->add_classifiers(classifier);
    }
    response->set_data_dir(dataDir_);
    return finish(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::CreateSession(grpc::CallbackServerContext* context,
                                                         const v1::CreateSessionRequest* request,
                                                         v1::Session* response) {
    SessionRecord record;
    record.specimen = request->specimen();
    record.stain = request->stain();
    record.magnification = request->magnification();
    record.pixelSizeUm = request->pixel_size_um();
    record.defaultThicknessUm = request->default_thickness_um();
    record.cameraUri = request->camera_uri();
    auto created = store_.createSession(record);
    if (!created) {
        return finish(context, toGrpcStatus(created.error()));
    }
    toProto(*created, response);
    return finish(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::ListSessions(grpc::CallbackServerContext* context,
                                                        const v1::ListSessionsRequest*,
                                                        v1::ListSessionsResponse* response) {
    auto sessions = store_.sessions();
    if (!sessions) {
        return finish(context, toGrpcStatus(sessions.error()));
    }
    for (const auto& s : *sessions) {
        toProto(s, response->add_sessions());
    }
    return finish(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::GetSession(grpc::CallbackServerContext* context,
                                                      const v1::GetSessionRequest* request,
                                                      v1::Session* response) {
    auto s = store_.session(request->id());
    if (!s) {
        return finish(context, toGrpcStatus(s.error()));
    }
    toProto(*s, response);
    return finish(context, grpc::Status::OK);
}

}  // namespace microvol::daemon

namespace microvol::daemon {

grpc::ServerUnaryReactor* MicrovolService::CaptureSlice(grpc::CallbackServerContext* context,
                                                        const v1::CaptureSliceRequest* request,
                                                        v1::Slice* response) {
    auto session = store_.session(request->session_id());
    if (!session) {
        return finish(context, toGrpcStatus(session.error()));
    }
    if (session->cameraUri.empty()) {
        return finish(context,
                      grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                   fmt::format("session {}: has no camera URI", session->id)));
    }
    auto existing = store_.slices(session->id);
    if (!existing) {
        return finish(context, toGrpcStatus(existing.error()));
    }
    SliceMetadata m;
    m.index = static_cast<int>(existing->size());
    m.thicknessUm =
        request->thickness_um() == 0 ? session->defaultThicknessUm : request->thickness_um();
    m.pixelSizeUm = session->pixelSizeUm;
    m.cameraId = session->cameraUri;
    // Validate before touching the camera: a rejected request must not consume a frame.
    if (auto ok = validate(m); !ok) {
        return finish(context, toGrpcStatus(ok.error()));
    }
    auto frame = cameras_.grab(session->id, session->cameraUri, kCaptureTimeout);
    if (!frame) {
        return finish(context,
                      toGrpcStatus(frame.error().withContext(fmt::format("slice {}", m.index))));
    }
    m.captureTime = std::chrono::system_clock::now();
    m.bitDepth = frame->significantBits();
    m.sequence = frame->sequence;
    auto record = store_.commitSlice(session->id, m, *frame);
    if (!record) {
        return finish(context, toGrpcStatus(record.error()));
    }
    toProto(*record, response);
    return finish(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::ListSlices(grpc::CallbackServerContext* context,
                                                      const v1::ListSlicesRequest* request,
                                                      v1::ListSlicesResponse* response) {
    if (auto session = store_.session(request->session_id()); !session) {
        return finish(context, toGrpcStatus(session.error()));
    }
    auto slices = store_.slices(request->session_id());
    if (!slices) {
        return finish(context, toGrpcStatus(slices.error()));
    }
    for (const auto& r : *slices) {
        toProto(r, response->add_slices());
    }
    return finish(context, grpc::Status::OK);
}

}  // namespace microvol::daemon
