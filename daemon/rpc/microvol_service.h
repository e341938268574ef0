#pragma once

// The gRPC adapter: translates requests into calls on the daemon's components and their results
// back; the only code that sees gRPC types. Callback API: handlers run on gRPC's threads and
// never block there — camera grabs, renders, exports and every catalog write (the edits, which
// SessionEditor follows with what they rebuild; new sessions; camera settings) run on the
// daemon's work pools, whose bounded backlogs turn overload into RESOURCE_EXHAUSTED instead of
// unbounded memory. Catalog reads of one row or list (a session, the slice list) stay on gRPC's
// threads: the store reads on a connection of its own, which never waits for a write or its
// sync (slice_store.h).

#include <atomic>
#include <string>

#include "daemon/config/path_roots.h"
#include "daemon/rpc/remote_access.h"
#include "daemon/rpc/unix_listener.h"
#include "daemon/session/event_bus.h"
#include "daemon/session/live_sessions.h"
#include "daemon/session/session_capture.h"
#include "daemon/session/session_editor.h"
#include "daemon/session/slice_views.h"
#include "daemon/session/store_volumes.h"
#include "daemon/session/work_pool.h"
#include "daemon/store/export_journal.h"
#include "daemon/store/slice_store.h"
#include "microvol/v1/microvol.grpc.pb.h"

namespace microvol::daemon {

// What the service borrows for its lifetime.
struct ServiceParts {
    SliceStore& store;
    LiveSessions& sessions;
    EventBus& events;
    WorkPool& captures;              // camera grabs (they wait for the camera)
    WorkPool& renders;               // renders and exports
    WorkPool& edits;                 // catalog edits and the rebuilds they start (SessionEditor)
    std::uint64_t renderMaxSamples;  // the render-cost limit (VolumeRenderer::sampleBound)
    std::uint64_t meshMaxBytes;      // the mesh-size limit (pipeline::estimateSurface)
    SessionCapture& capture;
    ExportJournal& journal;                    // exports' scratch and crash records
    const UnixListener& local;                 // the Unix socket (its callers' uids)
    std::shared_ptr<const TokenTable> tokens;  // the TLS listener's tokens; null without it
    std::string dataDir;
    const PathRoots& exportRoots;  // where ExportZarr may write and Render may read stores
    StoreVolumes& stores;          // the stores Render reads (store_path)
    const PathRoots& replayRoots;  // where replay cameras may read
};

class MicrovolService final : public microvol::v1::Microvol::CallbackService {
  public:
    explicit MicrovolService(ServiceParts parts);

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
    grpc::ServerUnaryReactor* SetProcessing(grpc::CallbackServerContext* context,
                                            const v1::SetProcessingRequest* request,
                                            v1::Session* response) override;
    grpc::ServerUnaryReactor* SetCameraSettings(grpc::CallbackServerContext* context,
                                                const v1::SetCameraSettingsRequest* request,
                                                v1::Session* response) override;
    grpc::ServerUnaryReactor* ListCameras(grpc::CallbackServerContext* context,
                                          const v1::ListCamerasRequest* request,
                                          v1::ListCamerasResponse* response) override;
    grpc::ServerUnaryReactor* CaptureSlice(grpc::CallbackServerContext* context,
                                           const v1::CaptureSliceRequest* request,
                                           v1::Slice* response) override;
    grpc::ServerUnaryReactor* StartCapture(grpc::CallbackServerContext* context,
                                           const v1::StartCaptureRequest* request,
                                           v1::Session* response) override;
    grpc::ServerUnaryReactor* StopCapture(grpc::CallbackServerContext* context,
                                          const v1::StopCaptureRequest* request,
                                          v1::CaptureSummary* response) override;
    grpc::ServerUnaryReactor* ListSlices(grpc::CallbackServerContext* context,
                                         const v1::ListSlicesRequest* request,
                                         v1::ListSlicesResponse* response) override;
    grpc::ServerUnaryReactor* Render(grpc::CallbackServerContext* context,
                                     const v1::RenderRequest* request,
                                     v1::RenderResponse* response) override;
    grpc::ServerWriteReactor<v1::ExportChunk>* Export(grpc::CallbackServerContext* context,
                                                      const v1::ExportRequest* request) override;
    grpc::ServerWriteReactor<v1::ExportZarrProgress>* ExportZarr(
        grpc::CallbackServerContext* context, const v1::ExportZarrRequest* request) override;
    grpc::ServerWriteReactor<v1::PreviewFrame>* PreviewCamera(
        grpc::CallbackServerContext* context, const v1::PreviewCameraRequest* request) override;
    grpc::ServerWriteReactor<v1::Event>* WatchEvents(
        grpc::CallbackServerContext* context, const v1::WatchEventsRequest* request) override;

    grpc::ServerUnaryReactor* GetSlice(grpc::CallbackServerContext* context,
                                       const v1::GetSliceRequest* request,
                                       v1::SliceImage* response) override;
    grpc::ServerUnaryReactor* UpdateSlice(grpc::CallbackServerContext* context,
                                          const v1::UpdateSliceRequest* request,
                                          v1::Slice* response) override;
    grpc::ServerUnaryReactor* ReorderSlices(grpc::CallbackServerContext* context,
                                            const v1::ReorderSlicesRequest* request,
                                            v1::ListSlicesResponse* response) override;
    grpc::ServerUnaryReactor* ImportSlice(grpc::CallbackServerContext* context,
                                          const v1::ImportSliceRequest* request,
                                          v1::Slice* response) override;
    grpc::ServerUnaryReactor* PreviewSegmentation(grpc::CallbackServerContext* context,
                                                  const v1::PreviewSegmentationRequest* request,
                                                  v1::SegmentationPreview* response) override;
    grpc::ServerUnaryReactor* MapZones(grpc::CallbackServerContext* context,
                                       const v1::MapZonesRequest* request,
                                       v1::ZonedSlice* response) override;
    grpc::ServerUnaryReactor* GetRegistration(grpc::CallbackServerContext* context,
                                              const v1::GetRegistrationRequest* request,
                                              v1::Registration* response) override;
    grpc::ServerUnaryReactor* SetTransform(grpc::CallbackServerContext* context,
                                           const v1::SetTransformRequest* request,
                                           v1::Registration* response) override;
    grpc::ServerUnaryReactor* BlinkSlices(grpc::CallbackServerContext* context,
                                          const v1::BlinkSlicesRequest* request,
                                          v1::BlinkImage* response) override;

    // SIGTERM: every stream ends now (watchers get a last "stopping" event, live exports end
    // with the slices written so far) and running renders and exports stop within a tile, so
    // that the server's Shutdown need not wait out its deadline. All with UNAVAILABLE.
    void beginStop();
    bool stopping() const { return stopping_.load(); }

  private:
    // The session as the API shows it, with its live processing state.
    void describe(const SessionRecord& session, v1::Session* out) const;
    // The calling client, for the capture lease (session_capture.h).
    CaptureClient callerOf(const grpc::CallbackServerContext& context) const;
    ServiceParts parts_;
    SessionEditor editor_;  // UpdateSlice, ReorderSlices, SetProcessing, SetTransform, zones
    SliceViews views_;      // GetSlice, ImportSlice, previews, zones, registrations, blink
    std::atomic<bool> stopping_{false};
};

}  // namespace microvol::daemon
