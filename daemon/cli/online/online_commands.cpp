// The online subcommands: talk to microvold over its socket (--socket, before the subcommand).

#include <memory>
#include <optional>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "daemon/cli/params/registration_options.h"

namespace microvol::cli {

namespace {

nlohmann::json segmentationJson(const v1::ProcessingParameters& p) {
    if (!p.has_segmentation()) {
        return nullptr;
    }
    const auto& g = p.segmentation();
    return {{"threshold", g.has_threshold() ? nlohmann::json(g.threshold()) : nullptr},
            {"channel", g.channel()},
            {"invert", g.invert()},
            {"disk", g.disk_diameter()},
            {"min_size", g.min_size()},
            {"mark_value", g.mark_value()}};
}

// The segmentation options of `session create|set` (the paper's chain; docs/daemon.md).
struct SegmentationOptions {
    bool enabled = false;
    std::optional<int> threshold;
    std::string channel = "luma";
    bool invert = false;
    int disk = 3;
    int minSize = 0;
    int mark = 0;
};

void addSegmentationOptions(CLI::App& command, SegmentationOptions& o) {
    command.add_flag("--segment", o.enabled, "segment nuclei and merge them into the slices");
    command.add_option("--threshold", o.threshold,
                       "segmentation gray level (default: Otsu on the first slice, recorded)");
    command.add_option("--channel", o.channel,
                       "luma (default)|red|green|blue|hematoxylin|dab: what RGB slices are "
                       "thresholded on");
    command.add_flag("--invert", o.invert, "nuclei brighter than the threshold");
    command.add_option("--disk", o.disk, "open/close disk diameter, px (default 3; 1 = none)");
    command.add_option("--min-size", o.minSize, "remove smaller components, px (default 0)");
    command.add_option("--mark", o.mark, "gray value merged into nuclei (default 0)");
}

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
            {"volume_slices", s.volume_slices()},
            {"volume_level", s.volume_level()},
            {"volume_bytes", s.volume_bytes()},
            {"processing_paused", s.processing_paused()},
            {"camera_settings",
             {{"format", s.camera_settings().format()},
              {"width", s.camera_settings().width()},
              {"height", s.camera_settings().height()},
              {"frame_rate", s.camera_settings().frame_rate()},
              {"exposure_us", s.camera_settings().exposure_us()},
              {"gain_db", s.camera_settings().gain_db()}}},
            {"camera",
             {{"frames_delivered", s.camera().frames_delivered()},
              {"sequence_gaps", s.camera().sequence_gaps()},
              {"errors", s.camera().errors()},
              {"packets_resent", s.camera().packets_resent()},
              {"packets_missing", s.camera().packets_missing()}}},
            {"processing",
             {{"median", s.processing().median()},
              {"contrast", s.processing().contrast()},
              {"registration", s.processing().registration()},
              {"min_scale", s.processing().min_scale()},
              {"max_scale", s.processing().max_scale()},
              {"max_anisotropy", s.processing().max_anisotropy()},
              {"max_skew", s.processing().max_skew()},
              {"mirror", s.processing().mirror()},
              {"accept_score", s.processing().accept_score()},
              {"segmentation", segmentationJson(s.processing())},
              {"zones", s.processing().has_zones()
                            ? nlohmann::json{{"table_json", s.processing().zones().table_json()}}
                            : nlohmann::json(nullptr)}}}};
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
    auto median = std::make_shared<std::optional<int>>();
    auto contrast = std::make_shared<std::string>();
    auto registration = std::make_shared<std::string>();
    auto rules = std::make_shared<RegistrationRules>();
    auto segmentation = std::make_shared<SegmentationOptions>();
    auto zones = std::make_shared<bool>(false);
    auto zoneTable = std::make_shared<std::string>();
    const auto addProcessingOptions = [&](CLI::App* command) {
        command->add_option("--median", *median, "median window side (0 = off; default 3)");
        command->add_option("--contrast", *contrast, "none (default)|stretch|equalize|clahe");
        command->add_option("--registration", *registration,
                            "affine (default)|elastic|similarity|rigid|translation|none");
        addRegistrationRules(*command, *rules);
        addSegmentationOptions(*command, *segmentation);
        command->add_flag("--zones", *zones,
                          "map tissue zones live: stored outlines, carried to the next slices");
        command->add_option("--zone-table", *zoneTable,
                            "the session's zone table (JSON file; default: each outline's own, "
                            "else the paper's Table 1)");
    };
    addProcessingOptions(create);
    // What the session asks of its camera (the daemon checks each value).
    auto cameraSettings = std::make_shared<v1::CameraSettings>();
    const auto addCameraOptions = [&](CLI::App* command) {
        auto& c = *cameraSettings;
        command->add_option_function<std::string>(
            "--format", [&c](const std::string& v) { c.set_format(v); },
            "pixel format: Mono8, Mono16 or RGB8 (default: the camera's own)");
        command->add_option_function<int>(
            "--width", [&c](int v) { c.set_width(v); }, "frame width, px (default: full)");
        command->add_option_function<int>(
            "--height", [&c](int v) { c.set_height(v); }, "frame height, px (default: full)");
        command->add_option_function<double>(
            "--frame-rate", [&c](double v) { c.set_frame_rate(v); },
            "frames/s (default: as fast as it goes)");
        command->add_option_function<double>(
            "--exposure", [&c](double v) { c.set_exposure_us(v); },
            "exposure, µs (default: automatic or the camera's own)");
        command->add_option_function<double>(
            "--gain", [&c](double v) { c.set_gain_db(v); }, "gain, dB (default 0)");
    };
    addCameraOptions(create);
    CLI::App* cameraCommand = sub->add_subcommand(
        "camera", "Change what a session asks of its camera (from its next capture on)");
    cameraCommand->add_option("ID", *id)->required();
    addCameraOptions(cameraCommand);
    CLI::App* set = sub->add_subcommand(
        "set", "Change a session's processing parameters (rebuilds its volume)");
    set->add_option("ID", *id)->required();
    addProcessingOptions(set);
    const auto processingGiven = [=]() -> Result<v1::ProcessingParameters> {
        v1::ProcessingParameters p;
        if (*median) {
            p.set_median(**median);
        }
        p.set_contrast(*contrast);
        p.set_registration(*registration);
        p.set_min_scale(rules->bounds.minScale);
        p.set_max_scale(rules->bounds.maxScale);
        p.set_max_anisotropy(rules->bounds.maxAnisotropy);
        p.set_max_skew(rules->bounds.maxSkew);
        p.set_mirror(!rules->noMirror);
        p.set_accept_score(rules->acceptScore);
        if (*zones || !zoneTable->empty()) {
            std::string table;
            if (!zoneTable->empty()) {
                auto text = readInputFile(*zoneTable);
                if (!text) {
                    return tl::unexpected(text.error());
                }
                table = *text;
            }
            p.mutable_zones()->set_table_json(table);
        }
        if (segmentation->enabled) {
            auto* g = p.mutable_segmentation();
            if (segmentation->threshold) {
                g->set_threshold(*segmentation->threshold);
            }
            g->set_channel(segmentation->channel);
            g->set_invert(segmentation->invert);
            g->set_disk_diameter(segmentation->disk);
            g->set_min_size(segmentation->minSize);
            g->set_mark_value(segmentation->mark);
        }
        return p;
    };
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
                auto processing = processingGiven();
                if (!processing) {
                    return reportError("session create", processing.error());
                }
                *request->mutable_processing() = *processing;
                *request->mutable_camera_settings() = *cameraSettings;
                v1::Session session;
                const auto status = stub->CreateSession(context.get(), *request, &session);
                if (!status.ok()) {
                    return reportStatus("session create", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
            } else if (cameraCommand->parsed()) {
                v1::SetCameraSettingsRequest change;
                change.set_session_id(*id);
                *change.mutable_settings() = *cameraSettings;
                v1::Session session;
                const auto status = stub->SetCameraSettings(context.get(), change, &session);
                if (!status.ok()) {
                    return reportStatus("session camera", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
            } else if (set->parsed()) {
                v1::SetProcessingRequest change;
                change.set_session_id(*id);
                auto processing = processingGiven();
                if (!processing) {
                    return reportError("session set", processing.error());
                }
                *change.mutable_processing() = *processing;
                v1::Session session;
                const auto status = stub->SetProcessing(context.get(), change, &session);
                if (!status.ok()) {
                    return reportStatus("session set", status);
                }
                fmt::print("{}\n", sessionJson(session).dump());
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
