// The online commands about a session's live volume: `watch` (events as JSON lines, optionally
// until the volume holds N slices) and the daemon side of `render --session` (`export` has its
// own file: it works offline too).

#include <unistd.h>

#include <memory>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "daemon/cli/online/live_volume.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::cli {

namespace {

nlohmann::json eventJson(const v1::Event& e) {
    nlohmann::json j{{"serial", e.serial()}, {"kind", e.kind()}, {"session", e.session_id()}};
    if (e.slice_index() >= 0) {
        j["slice"] = e.slice_index();
    }
    if (e.kind() == "volume") {
        j["volume_version"] = e.volume_version();
        j["slices"] = e.count();
    }
    if (e.kind() == "registered") {
        j["score"] = e.score();
    }
    if (e.kind() == "dropped") {
        j["count"] = e.count();
    }
    if (!e.message().empty()) {
        j["message"] = e.message();
    }
    if (e.events_lost() > 0) {
        j["events_lost"] = e.events_lost();
    }
    return j;
}

struct WatchOptions {
    std::int64_t session = 0;
    std::uint64_t untilSlices = 0;
    int timeoutS = 0;
    bool quiet = false;
};

int runWatch(const WatchOptions& o) {
    constexpr std::string_view kName = "watch";
    auto stub = connect();
    auto contextPointer = contextWithDeadline(std::chrono::seconds(o.timeoutS));  // 0: none
    grpc::ClientContext& context = *contextPointer;
    v1::WatchEventsRequest request;
    request.set_session_id(o.session);
    auto reader = stub->WatchEvents(&context, request);
    v1::Event event;
    // The server's first event says the subscription stands: from here on nothing is missed, so
    // the current state can be checked without a race.
    if (!reader->Read(&event)) {
        return reportStatus(kName, reader->Finish());
    }
    const auto reached = [&](std::uint64_t slices) {
        return o.untilSlices > 0 && slices >= o.untilSlices;
    };
    if (o.untilSlices > 0) {
        v1::GetSessionRequest get;
        get.set_id(o.session);
        v1::Session session;
        auto getContext = contextWithDeadline();
        if (const auto status = stub->GetSession(getContext.get(), get, &session); !status.ok()) {
            context.TryCancel();
            return reportStatus(kName, status);
        }
        if (reached(session.volume_slices())) {
            context.TryCancel();
            fmt::print("{}\n", nlohmann::json{{"session", o.session},
                                              {"volume_version", session.volume_version()},
                                              {"slices", session.volume_slices()}}
                                   .dump());
            return kExitOk;
        }
    }
    while (reader->Read(&event)) {
        if (!o.quiet) {
            fmt::print("{}\n", eventJson(event).dump());
            std::fflush(stdout);
        }
        if (event.kind() == "volume" && reached(event.count())) {
            context.TryCancel();
            if (o.quiet) {
                fmt::print("{}\n", nlohmann::json{{"session", o.session},
                                                  {"volume_version", event.volume_version()},
                                                  {"slices", event.count()}}
                                       .dump());
            }
            return kExitOk;
        }
    }
    const grpc::Status status = reader->Finish();
    if (status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) {
        fmt::print(stderr, "microvol watch: the volume did not reach {} slices within {} s\n",
                   o.untilSlices, o.timeoutS);
        return kExitFailure;
    }
    return status.ok() ? kExitOk : reportStatus(kName, status);
}

}  // namespace

int renderThroughDaemon(const v1::RenderRequest& request, const std::string& output) {
    constexpr std::string_view kName = "render";
    v1::RenderResponse response;
    auto context = contextWithDeadline(std::chrono::seconds(120));
    const auto status = connect()->Render(context.get(), request, &response);
    if (!status.ok()) {
        return reportStatus(kName, status);
    }
    if (auto ok = pipeline::writeTextFile(output, response.png()); !ok) {
        return reportError(kName, ok.error());
    }
    fmt::print("{}\n",
               nlohmann::json{{"image", output},
                              {"volume_version", response.volume_version()},
                              {"render_ms", response.render_ms()},
                              {"samples", response.samples()},
                              {"width", response.width()},
                              {"height", response.height()},
                              {"classifier",
                               nlohmann::json::parse(response.classifier_json(), nullptr, false)},
                              {"classifier_fitted", response.classifier_fitted()},
                              {"volume_level", response.volume_level()}}
                   .dump());
    return kExitOk;
}

Command addWatchCommand(CLI::App& app) {
    auto o = std::make_shared<WatchOptions>();
    CLI::App* sub = app.add_subcommand("watch", "Print microvold's events as JSON lines");
    sub->add_option("--session", o->session, "Only this session's events (0 = all)")
        ->capture_default_str();
    sub->add_option("--until-slices", o->untilSlices,
                    "Exit once the session's volume holds this many slices (needs --session)");
    sub->add_option("--timeout", o->timeoutS, "Give up after this many seconds (0 = never)")
        ->capture_default_str();
    sub->add_flag("--quiet", o->quiet, "Print only the final state (with --until-slices)");
    return Command{sub, [o] {
                       if (o->untilSlices > 0 && o->session == 0) {
                           fmt::print(stderr, "microvol watch: --until-slices needs --session\n");
                           return kExitFailure;
                       }
                       if (o->timeoutS < 0) {
                           fmt::print(stderr, "microvol watch: timeout must be >= 0, got {}\n",
                                      o->timeoutS);
                           return kExitFailure;
                       }
                       return runWatch(*o);
                   }};
}

}  // namespace microvol::cli
