#pragma once

// The gRPC adapter: translates requests into calls on the daemon's components and their results
// back; the only code that sees gRPC types. Callback API: handlers run on gRPC's threads and must
// not block for long (the store's calls are short transactions).

#include <string>

#include "daemon/session/session_cameras.h"
#include "daemon/store/slice_store.h"
#include "microvol/v1/microvol.grpc.pb.h"

namespace microvol::daemon {

class MicrovolService final : public microvol::v1::Microvol::CallbackService {
  public:
    // Borrows the store for the service's lifetime.
    MicrovolService(SliceStore& store, std::string dataDir);

    grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* context,
                                            const v1::GetServerInfoRequest* request,
                                            v1::ServerInfo* response) override;
    grpc::ServerUnaryReactor* CreateSession(grpc::CallbackServerContext* context,
                                            const v1::CreateSessionRequest* request,
                                            v1::Session* response) override;
    grpc::ServerUnaryReactor* ListSessions(grpc::CallbackServerContext* context,
                                           const v1::ListSessionsRequest* request,
                                           v1::ListSessionsResponse* response) override;
    grpc::ServerUnaryReactor* GetSession(grpc::CallbackServerContext* context,
                                         const v1::GetSessionRequest* request,
                                         v1::Session* response) override;
    grpc::ServerUnaryReactor* CaptureSlice(grpc::CallbackServerContext* context,
                                           const v1::CaptureSliceRequest* request,
                                           v1::Slice* response) override;
    grpc::ServerUnaryReactor* ListSlices(grpc::CallbackServerContext* context,
                                         const v1::ListSlicesRequest* request,
                                         v1::ListSlicesResponse* response) override;

  private:
    SliceStore& store_;
    std::string dataDir_;
    SessionCameras cameras_;
};

}  // namespace microvol::daemon
