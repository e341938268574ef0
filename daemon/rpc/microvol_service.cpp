#include "daemon/rpc/microvol_service.h"

#include <fmt/format.h>

#include "daemon/rpc/convert.h"
#include "daemon/rpc/status.h"
#include "drivers/registry.h"
#include "microvol/version.h"

namespace microvol::daemon {

namespace {

constexpr std::chrono::milliseconds kCaptureTimeout{5000};

}  // namespace

// Who is calling: the identity its connection proves — the uid on the Unix socket (UnixListener),
// the call's token over TLS (its header, checked by remote_access.cpp before the call got here)
// — and the name it gives itself (CLI: --client, default user@host).
CaptureClient MicrovolService::callerOf(const grpc::CallbackServerContext& context) const {
    CaptureClient caller;
    const auto& metadata = context.client_metadata();
    const auto name = metadata.find("microvol-client");
    caller.name = name == metadata.end() ? "anonymous"
                                         : std::string(name->second.data(), name->second.size());
    const auto header = metadata.find("authorization");
    const TokenEntry* token =
        parts_.tokens && header != metadata.end()
            ? parts_.tokens->match(std::string_view(header->second.data(), header->second.size()))
            : nullptr;
    if (const auto peer = parts_.local.peerOf(context.peer())) {
        caller.identity = fmt::format("uid {} ({})", peer->uid, peer->user);
    } else if (token != nullptr) {
        caller.identity = "token " + token->name;
    } else {
        caller.identity = "peer " + context.peer();  // not expected: every door is one of those
    }
    return caller;
}

MicrovolService::MicrovolService(ServiceParts parts)
    : parts_(std::move(parts)),
      editor_(parts_.store, parts_.sessions),
      views_(parts_.store, parts_.sessions) {}

void MicrovolService::beginStop() {
    stopping_ = true;
    parts_.events.publish(makeEvent(EventKind::Stopping, 0, -1, "microvold is stopping"));
}

void MicrovolService::describe(const SessionRecord& s, v1::Session* out) const {
    out->set_id(s.id);
    out->set_specimen(s.specimen);
    out->set_stain(s.stain);
    out->set_magnification(s.magnification);
    out->set_pixel_size_um(s.pixelSizeUm);
    out->set_default_thickness_um(s.defaultThicknessUm);
    out->set_camera_uri(s.cameraUri);
    toProto(s.camera, out->mutable_camera_settings());
    toProto(s.processing, out->mutable_processing());
    if (const SessionProcessor* processor = parts_.sessions.find(s.id)) {
        const auto counters = processor->counters();
        const auto snapshot = processor->snapshot();
        out->set_volume_version(snapshot ? snapshot->version : 0);
        out->set_volume_slices(snapshot ? snapshot->slices : 0);
        out->set_volume_level(snapshot ? snapshot->level : 0);
        out->set_volume_bytes(snapshot ? snapshot->volume->memoryBytes() : 0);
        out->set_slices_queued(counters.queued);
        out->set_slices_processed(counters.processed);
        out->set_slices_failed(counters.failed);
        out->set_slices_placed_from_disk(counters.placedFromDisk);
        out->set_slices_placed_from_memory(counters.placedFromMemory);
        out->set_processing_paused(counters.paused);
    }
    if (const auto camera = parts_.capture.cameraCounters(s.id)) {
        auto* statistics = out->mutable_camera();
        statistics->set_frames_delivered(camera->delivered);
        statistics->set_sequence_gaps(camera->sequenceGaps);
        statistics->set_errors(camera->errors);
        statistics->set_packets_resent(camera->packetsResent);
        statistics->set_packets_missing(camera->packetsMissing);
    }
}

grpc::ServerUnaryReactor* MicrovolService::GetServerInfo(grpc::CallbackServerContext* context,
                                                         const v1::GetServerInfoRequest*,
                                                         v1::ServerInfo* response) {
    response->set_api_version("v1");
    response->set_server_version(std::string(kVersion));
    for (const auto& driver : drivers::builtInDrivers()) {
        response->add_drivers(std::string(driver->name()));
    }
    for (const char* classifier : {"density", "levoy", "drebin"}) {
        response->add_classifiers(classifier);
    }
    response->set_data_dir(parts_.dataDir);
    return finishWith(context, grpc::Status::OK);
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
    // The camera rules up front, so a session is never created on a camera it may not use (the
    // capture checks them again: the door to cameras is SessionCameras).
    if (!record.cameraUri.empty()) {
        if (auto ok = checkCameraUri(record.cameraUri, parts_.replayRoots); !ok) {
            return finishWith(context, toGrpcStatus(ok.error()));
        }
    }
    auto processing = processingFrom(request->processing());
    if (!processing) {
        return finishWith(context, toGrpcStatus(processing.error()));
    }
    record.processing = *processing;
    auto camera = cameraSettingsFrom(request->camera_settings());
    if (!camera) {
        return finishWith(context, toGrpcStatus(camera.error()));
    }
    record.camera = *camera;
    // A catalog write (synced): on the edit thread.
    return runOnPool(context, parts_.edits, [this, response, record]() -> Status {
        auto created = parts_.store.createSession(record);
        if (!created) {
            return tl::unexpected(created.error());
        }
        describe(*created, response);
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::ListSessions(grpc::CallbackServerContext* context,
                                                        const v1::ListSessionsRequest*,
                                                        v1::ListSessionsResponse* response) {
    auto sessions = parts_.store.sessions();
    if (!sessions) {
        return finishWith(context, toGrpcStatus(sessions.error()));
    }
    for (const auto& s : *sessions) {
        describe(s, response->add_sessions());
    }
    return finishWith(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::GetSession(grpc::CallbackServerContext* context,
                                                      const v1::GetSessionRequest* request,
                                                      v1::Session* response) {
    auto s = parts_.store.session(request->id());
    if (!s) {
        return finishWith(context, toGrpcStatus(s.error()));
    }
    describe(*s, response);
    return finishWith(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::SetProcessing(grpc::CallbackServerContext* context,
                                                         const v1::SetProcessingRequest* request,
                                                         v1::Session* response) {
    auto parameters = processingFrom(request->processing());
    if (!parameters) {
        return finishWith(context, toGrpcStatus(parameters.error()));
    }
    return runOnPool(
        context, parts_.edits,
        [this, response, session = request->session_id(), parameters = *parameters]() -> Status {
            auto updated = editor_.setProcessing(session, parameters);
            if (!updated) {
                return tl::unexpected(updated.error());
            }
            describe(*updated, response);
            return {};
        });
}

grpc::ServerUnaryReactor* MicrovolService::SetCameraSettings(
    grpc::CallbackServerContext* context, const v1::SetCameraSettingsRequest* request,
    v1::Session* response) {
    // Stored first (a synced catalog write, on the edit thread); the session's camera takes them
    // at its next grab (session_cameras.h).
    auto settings = cameraSettingsFrom(request->settings());
    if (!settings) {
        return finishWith(context, toGrpcStatus(settings.error()));
    }
    return runOnPool(
        context, parts_.edits,
        [this, response, session = request->session_id(), settings = *settings]() -> Status {
            auto updated = parts_.store.setCameraSettings(session, settings);
            if (!updated) {
                return tl::unexpected(updated.error());
            }
            describe(*updated, response);
            return {};
        });
}

grpc::ServerUnaryReactor* MicrovolService::ListCameras(grpc::CallbackServerContext* context,
                                                       const v1::ListCamerasRequest*,
                                                       v1::ListCamerasResponse* response) {
    // Enumeration probes devices (GigE discovery waits for answers): on the capture pool.
    return runOnPool(context, parts_.captures, [response]() -> Status {
        for (const auto& driver : drivers::builtInDrivers()) {
            for (const auto& info : driver->enumerate()) {
                auto* camera = response->add_cameras();
                camera->set_uri(info.uri);
                camera->set_model(info.model);
                camera->set_serial(info.serial);
                camera->set_max_width(info.maxWidth);
                camera->set_max_height(info.maxHeight);
                for (const auto format : info.formats) {
                    camera->add_formats(std::string(pixelFormatName(format)));
                }
            }
        }
        return {};
    });
}

grpc::ServerUnaryReactor* MicrovolService::CaptureSlice(grpc::CallbackServerContext* context,
                                                        const v1::CaptureSliceRequest* request,
                                                        v1::Slice* response) {
    auto session = parts_.store.session(request->session_id());
    if (!session) {
        return finishWith(context, toGrpcStatus(session.error()));
    }
    if (request->notes().size() > kMaxNotesBytes) {
        return finishWith(context,
                          grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                       fmt::format("slice notes: at most {} bytes, got {}",
                                                   kMaxNotesBytes, request->notes().size())));
    }
    return runOnPool(context, parts_.captures,
                     [this, response, session = *session, thickness = request->thickness_um(),
                      notes = request->notes(), client = callerOf(*context)]() -> Status {
                         auto record = parts_.capture.captureOne(session, thickness, notes, client);
                         if (!record) {
                             return tl::unexpected(record.error());
                         }
                         toProto(*record, response);
                         return {};
                     });
}

grpc::ServerUnaryReactor* MicrovolService::StartCapture(grpc::CallbackServerContext* context,
                                                        const v1::StartCaptureRequest* request,
                                                        v1::Session* response) {
    auto session = parts_.store.session(request->session_id());
    if (!session) {
        return finishWith(context, toGrpcStatus(session.error()));
    }
    if (auto ok = parts_.capture.startContinuous(*session, request->thickness_um(),
                                                 request->count(), callerOf(*context));
        !ok) {
        return finishWith(context, toGrpcStatus(ok.error()));
    }
    describe(*session, response);
    return finishWith(context, grpc::Status::OK);
}

grpc::ServerUnaryReactor* MicrovolService::StopCapture(grpc::CallbackServerContext* context,
                                                       const v1::StopCaptureRequest* request,
                                                       v1::CaptureSummary* response) {
    // Waits for the slice in hand (at most one grab): on the capture pool.
    return runOnPool(
        context, parts_.captures,
        [this, response, id = request->session_id(), client = callerOf(*context)]() -> Status {
            auto summary = parts_.capture.stopContinuous(id, client);
            if (!summary) {
                return tl::unexpected(summary.error());
            }
            response->set_captured(summary->captured);
            response->set_dropped(summary->dropped);
            response->set_stopped_because(summary->stoppedBecause);
            return {};
        });
}

grpc::ServerUnaryReactor* MicrovolService::ListSlices(grpc::CallbackServerContext* context,
                                                      const v1::ListSlicesRequest* request,
                                                      v1::ListSlicesResponse* response) {
    if (auto session = parts_.store.session(request->session_id()); !session) {
        return finishWith(context, toGrpcStatus(session.error()));
    }
    auto slices = parts_.store.slices(request->session_id());
    if (!slices) {
        return finishWith(context, toGrpcStatus(slices.error()));
    }
    for (const auto& r : *slices) {
        toProto(r, response->add_slices());
    }
    return finishWith(context, grpc::Status::OK);
}

}  // namespace microvol::daemon
