#include "daemon/rpc/microvol_service.h"

#include "daemon/rpc/status.h"
#include "drivers/registry.h"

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
