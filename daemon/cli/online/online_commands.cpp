// The online subcommands: talk to microvold over its socket (--socket, before the subcommand).

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "daemon/cli/online/session_options.h"

namespace microvol::cli {

namespace {

nlohmann::json sessionJson(const v1::Session& s) {
    return {{"id", s.id()},
            {"specimen", s.specimen()},
            {"stain", s.stain()},
            {"magnification", s.magnification()},
            {"pixel_size_um", s.pixel_size_um()},
            {"default_thickness_um", s.default_thickness_um()},
            {"camera_uri", s.camera_uri()},
            {"volume_version", s.volume_version()},
            {"slices_queued", s.slices_queued()},
            {"slices_processed", s.slices_processed()},
            {"slices_failed", s.slices_failed()},
            {"slices_placed_from_disk", s.slices_placed_from_disk()},
            {"slices_placed_from_memory", s.slices_placed_from_memory()},
            {"volume_slices", s.volume_slices()},
            {"volume_level", s.volume_level()},
            {"volume_bytes", s.volume_bytes()},
            {"processing_paused", s.processing_paused()},
            {"camera_settings", cameraSettingsJson(s.camera_settings())},
            {"camera",
             {{"frames_delivered", s.camera().frames_delivered()},
              {"sequence_gaps", s.camera().sequence_gaps()},
              {"errors", s.camera().errors()},
              {"packets_resent", s.camera().packets_resent()},
              {"packets_missing", s.camera().packets_missing()}}},
            {"processing", processingJson(s.processing())}};
}

// `set` and `camera` change what they are given: the daemon's calls take the whole set, so the
// options go over what the session has now.
constexpr const char* kChangesOnlyWhatIsGiven =
    "The values shown are a new session's defaults; this changes only the options given, the "
    "others stay as the session has them (session show lists them).";

// `set` and `camera`: reads the session, lets `write` put the options given over its current
// parameters in `Request`, and sends it with `call` (refused when nothing was given).
template <typename Request>
int changeSession(std::string_view command, v1::Microvol::Stub& stub, std::int64_t id,
                  grpc::Status (v1::Microvol::Stub::*call)(grpc::ClientContext*, const Request&,
                                                           v1::Session*),
                  const std::function<Result<bool>(const v1::Session&, Request&)>& write) {
    v1::GetSessionRequest get;
    get.set_id(id);
    v1::Session session;
    auto context = contextWithDeadline();
    if (auto status = stub.GetSession(context.get(), get, &session); !status.ok()) {
        return reportStatus(command, status);
    }
    Request change;
    change.set_session_id(id);
    auto given = write(session, change);
    if (!given) {
        return reportError(command, given.error());
    }
    if (!*given) {
        return reportError(command,
                           Error{ErrorCode::InvalidArgument,
                                 fmt::format("session {}: nothing to change: give the parameters "
                                             "to change (session show lists them)",
                                             id)});
    }
    context = contextWithDeadline();
    if (auto status = (stub.*call)(context.get(), change, &session); !status.ok()) {
        return reportStatus(command, status);
    }
    fmt::print("{}\n", sessionJson(session).dump());
    return kExitOk;
}

}  // namespace

Command addInfoCommand(CLI::App& app) {
    CLI::App* sub = app.add_subcommand("info", "Show microvold's API version and capabilities");
    return Command{sub, [] {
                       v1::ServerInfo info;
                       auto context = contextWithDeadline();
                       const auto status = connect()->GetServerInfo(context.get(), {}, &info);
                       if (!status.ok()) {
                           return reportStatus("info", status);
                       }
                       fmt::print("{}\n", nlohmann::json{{"api_version", info.api_version()},
                                                         {"server_version", info.server_version()},
                                                         {"drivers", info.drivers()},
                                                         {"classifiers", info.classifiers()},
                                                         {"data_dir", info.data_dir()}}
                                              .dump());
                       return kExitOk;
                   }};
}

Command addSessionCommand(CLI::App& app) {
    CLI::App* sub = app.add_subcommand("session", "Create, list or show capture sessions");
    sub->require_subcommand(1);
    auto request = std::make_shared<v1::CreateSessionRequest>();
    auto specimen = std::make_shared<std::string>();
    auto stain = std::make_shared<std::string>();
    auto camera = std::make_shared<std::string>();
    auto magnification = std::make_shared<double>(0);
    auto pixelSize = std::make_shared<double>(0);
    auto thickness = std::make_shared<double>(0);
    auto id = std::make_shared<std::int64_t>(0);
    CLI::App* create = sub->add_subcommand("create", "Start a new session (one specimen series)");
    create->add_option("--specimen", *specimen)->required();
    create->add_option("--stain", *stain);
    create->add_option("--magnification", *magnification, "objective, e.g. 20");
    create->add_option("--pixel-size", *pixelSize, "µm in the specimen plane")->required();
    create->add_option("--thickness", *thickness, "default section thickness, µm")->required();
    create->add_option("--camera", *camera, "camera URI");
    auto processing = std::make_shared<ProcessingOptions>();
    addProcessingOptions(*create, *processing);
    // What the session asks of its camera (the daemon checks each value).
    auto cameraSettings = std::make_shared<CameraOptions>();
    addCameraOptions(*create, *cameraSettings);
    CLI::App* cameraCommand = sub->add_subcommand(
        "camera", "Change what a session asks of its camera (from its next capture on)");
    cameraCommand->add_option("ID", *id)->required();
    addCameraOptions(*cameraCommand, *cameraSettings);
    cameraCommand->footer(kChangesOnlyWhatIsGiven);
    CLI::App* set = sub->add_subcommand(
        "set",
        "Change the processing parameters given, the others as they are (rebuilds the volume)");
    set->add_option("ID", *id)->required();
    addProcessingOptions(*set, *processing);
    set->footer(kChangesOnlyWhatIsGiven);
    CLI::App* list = sub->add_subcommand("list", "List sessions");
    CLI::App* show = sub->add_subcommand("show", "Show one session");
    show->add_option("ID", *id)->required();
    return Command{
        sub, [=] {
            auto stub = connect();
            auto context = contextWithDeadline();
            if (create->parsed()) {
                request->set_specimen(*specimen);
                request->set_stain(*stain);
                request->set_magnification(*magnification);
                request->set_pixel_size_um(*pixelSize);
                request->set_default_thickness_um(*thickness);
                request->set_camera_uri(*camera);
                auto given =
                    writeGivenProcessing(*processing, *create, *request->mutable_processing());
                if (!given) {
                    return reportError("session create", given.error());
                }
                auto cameraGiven =
                    writeGivenCamera(*cameraSettings, *create, *request->mutable_camera_settings());
                if (!cameraGiven) {
                    return reportError("session create", cameraGiven.error());
                }
                v1::Session session;
                const auto status = stub->CreateSession(context.get(), *request, &session);
                if (!status.ok()) {
                    return reportStatus("session create", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
            } else if (cameraCommand->parsed()) {
                return changeSession<v1::SetCameraSettingsRequest>(
                    "session camera", *stub, *id, &v1::Microvol::Stub::SetCameraSettings,
                    [&](const v1::Session& current, v1::SetCameraSettingsRequest& change) {
                        *change.mutable_settings() = current.camera_settings();
                        return writeGivenCamera(*cameraSettings, *cameraCommand,
                                                *change.mutable_settings());
                    });
            } else if (set->parsed()) {
                return changeSession<v1::SetProcessingRequest>(
                    "session set", *stub, *id, &v1::Microvol::Stub::SetProcessing,
                    [&](const v1::Session& current, v1::SetProcessingRequest& change) {
                        *change.mutable_processing() = current.processing();
                        return writeGivenProcessing(*processing, *set,
                                                    *change.mutable_processing());
                    });
            } else if (list->parsed()) {
                v1::ListSessionsResponse response;
                const auto status = stub->ListSessions(context.get(), {}, &response);
                if (!status.ok()) {
                    return reportStatus("session list", status);
                }
                for (const auto& s : response.sessions()) {
                    fmt::print("{}\n", sessionJson(s).dump());
                }
            } else {
                v1::GetSessionRequest get;
                get.set_id(*id);
                v1::Session session;
                const auto status = stub->GetSession(context.get(), get, &session);
                if (!status.ok()) {
                    return reportStatus("session show", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
            }
            return kExitOk;
        }};
}

Command addCaptureCommand(CLI::App& app) {
    struct Options {
        std::int64_t session = 0;
        double thickness = 0;
        int count = 1;
        bool continuous = false;
        bool stop = false;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub =
        app.add_subcommand("capture", "Capture slices from the session's camera (stored first)");
    sub->add_option("--session", o->session, "Session id")->required();
    sub->add_option("--thickness", o->thickness,
                    "Section thickness, µm (0 = the session's default)");
    sub->add_option("--count", o->count,
                    "Slices to capture, one after the other (with --continuous: 0 = until "
                    "--stop)")
        ->capture_default_str();
    sub->add_flag("--continuous", o->continuous,
                  "Start continuous capture on the daemon: every frame becomes a slice");
    sub->add_flag("--stop", o->stop, "Stop the session's continuous capture and summarise it");
    return Command{
        sub, [o, sub] {
            auto stub = connect();
            if (o->stop) {
                v1::StopCaptureRequest request;
                request.set_session_id(o->session);
                v1::CaptureSummary summary;
                auto context = contextWithDeadline();
                const auto status = stub->StopCapture(context.get(), request, &summary);
                if (!status.ok()) {
                    return reportStatus("capture", status);
                }
                fmt::print("{}\n", nlohmann::json{{"captured", summary.captured()},
                                                  {"dropped", summary.dropped()},
                                                  {"stopped_because", summary.stopped_because()}}
                                       .dump());
                return kExitOk;
            }
            if (sub->get_option("--thickness")->count() == 0) {
                fmt::print(stderr, "microvol capture: --thickness is required\n");
                return kExitFailure;
            }
            if (o->continuous) {
                if (o->count < 0) {
                    fmt::print(stderr, "microvol capture: count must be >= 0\n");
                    return kExitFailure;
                }
                v1::StartCaptureRequest request;
                request.set_session_id(o->session);
                request.set_thickness_um(o->thickness);
                // Without --count, continuous capture runs until --stop.
                const bool counted = sub->get_option("--count")->count() > 0;
                request.set_count(counted ? static_cast<std::uint64_t>(o->count) : 0);
                v1::Session session;
                auto context = contextWithDeadline();
                const auto status = stub->StartCapture(context.get(), request, &session);
                if (!status.ok()) {
                    return reportStatus("capture", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
                return kExitOk;
            }
            if (o->count < 1 || o->count > 100000) {
                fmt::print(stderr, "microvol capture: count must be within 1..100000, got {}\n",
                           o->count);
                return kExitFailure;
            }
            for (int i = 0; i < o->count; ++i) {
                v1::CaptureSliceRequest request;
                request.set_session_id(o->session);
                request.set_thickness_um(o->thickness);
                v1::Slice slice;
                auto context = contextWithDeadline();
                const auto status = stub->CaptureSlice(context.get(), request, &slice);
                if (!status.ok()) {
                    return reportStatus("capture", status);
                }
                fmt::print("{}\n", sliceJson(slice).dump());
            }
            return kExitOk;
        }};
}

Command addSlicesCommand(CLI::App& app) {
    auto session = std::make_shared<std::int64_t>(0);
    CLI::App* sub = app.add_subcommand("slices", "List a session's slices");
    sub->add_option("--session", *session, "Session id")->required();
    return Command{sub, [session] {
                       v1::ListSlicesRequest request;
                       request.set_session_id(*session);
                       v1::ListSlicesResponse response;
                       auto context = contextWithDeadline();
                       const auto status = connect()->ListSlices(context.get(), request, &response);
                       if (!status.ok()) {
                           return reportStatus("slices", status);
                       }
                       for (const auto& s : response.slices()) {
                           fmt::print("{}\n", sliceJson(s).dump());
                       }
                       return kExitOk;
                   }};
}

}  // namespace microvol::cli
