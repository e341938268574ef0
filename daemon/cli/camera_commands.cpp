// microvol cameras: what every built-in driver sees. microvol snap URI -o slice.tif: one frame.
// microvol serve-gige URI: a camera (typically a replay) served as a GigE Vision camera.

#include <pthread.h>
#include <signal.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "drivers/registry.h"
#ifdef MICROVOL_HAVE_ARAVIS
#include "drivers/aravis/gige_replay_server.h"
#endif
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"

namespace microvol::cli {

namespace {

int runCameras() {
    for (const auto& driver : drivers::builtInDrivers()) {
        const auto cameras = driver->enumerate();
        if (cameras.empty()) {
            fmt::print("{}: no devices{}\n", driver->name(),
                       driver->name() == "replay"
                           ? " to list (open one as replay:DIR or replay:FILE)"
                           : "");
        }
        for (const auto& camera : cameras) {
            fmt::print("{}  {} {} ({}x{})\n", camera.uri, camera.model, camera.serial,
                       camera.maxWidth, camera.maxHeight);
        }
    }
    return kExitOk;
}

int runCamerasOnDaemon() {
    v1::ListCamerasResponse response;
    auto context = contextWithDeadline(std::chrono::seconds(60));
    const auto status = connect()->ListCameras(context.get(), {}, &response);
    if (!status.ok()) {
        return reportStatus("cameras", status);
    }
    for (const auto& camera : response.cameras()) {
        fmt::print("{}  {} {} ({}x{})\n", camera.uri(), camera.model(), camera.serial(),
                   camera.max_width(), camera.max_height());
    }
    if (response.cameras().empty()) {
        fmt::print("microvold sees no cameras\n");
    }
    return kExitOk;
}

struct SnapOptions {
    std::string uri;
    std::string output;
    std::optional<double> exposureUs;
    std::optional<double> gainDb;
    std::string format = "Mono8";
    int timeoutMs = 2000;
};

int runSnap(const SnapOptions& o) {
    constexpr std::string_view kName = "snap";
    auto format = parsePixelFormat(o.format);
    if (!format) {
        return reportError(kName, format.error());
    }
    if (o.timeoutMs < 1 || o.timeoutMs > 600000) {
        return reportError(
            kName, Error(ErrorCode::InvalidArgument,
                         fmt::format("timeout must be within 1..600000 ms, got {}", o.timeoutMs)));
    }
    auto camera = drivers::openCamera(o.uri);
    if (!camera) {
        return reportError(kName, camera.error());
    }
    drivers::CameraConfig config;
    config.format = *format;
    config.exposureUs = o.exposureUs.value_or(0.0);
    config.gainDb = o.gainDb.value_or(0.0);
    if (auto ok = (*camera)->configure(config); !ok) {
        return reportError(kName, ok.error());
    }
    if (auto ok = (*camera)->start(); !ok) {
        return reportError(kName, ok.error());
    }
    // A damaged frame (DataLoss: packets lost on a busy GigE link, a frame the driver flags
    // corrupt) is discarded and the next one taken, as the daemon's capture does, up to three.
    constexpr int kAttempts = 3;
    auto frame = (*camera)->grab(std::chrono::milliseconds(o.timeoutMs));
    for (int attempt = 2;
         !frame && frame.error().code() == ErrorCode::DataLoss && attempt <= kAttempts; ++attempt) {
        fmt::print(stderr, "microvol snap: {}; discarded, taking the next frame ({} of {})\n",
                   frame.error().message(), attempt, kAttempts);
        frame = (*camera)->grab(std::chrono::milliseconds(o.timeoutMs));
    }
    (*camera)->stop();
    if (!frame) {
        return reportError(kName, frame.error());
    }
    if (auto ok = pipeline::writeImage(o.output, pipeline::viewOf(*frame)); !ok) {
        return reportError(kName, ok.error());
    }
    fmt::print("{{\"sequence\": {}, \"format\": \"{}\", \"width\": {}, \"height\": {}}}\n",
               frame->sequence, pixelFormatName(frame->format()), frame->width(), frame->height());
    return kExitOk;
}

struct ServeGigeOptions {
    std::string uri;
    std::string interfaceAddress = "127.0.0.1";
    std::string serial = "microvol-replay";
    std::string format = "Mono8";
};

int runServeGige(const ServeGigeOptions& o) {
    constexpr std::string_view kName = "serve-gige";
#ifdef MICROVOL_HAVE_ARAVIS
    auto format = parsePixelFormat(o.format);
    if (!format) {
        return reportError(kName, format.error());
    }
    // Blocked before Aravis starts its threads, so that they inherit the mask and only sigwait
    // below sees SIGINT and SIGTERM.
    sigset_t stopSignals;
    sigemptyset(&stopSignals);
    sigaddset(&stopSignals, SIGINT);
    sigaddset(&stopSignals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);
    auto source = drivers::openCamera(o.uri);
    if (!source) {
        return reportError(kName, source.error());
    }
    drivers::CameraConfig config;
    config.format = *format;
    if (auto ok = (*source)->configure(config); !ok) {
        return reportError(kName, ok.error());
    }
    if (auto ok = (*source)->start(); !ok) {
        return reportError(kName, ok.error());
    }
    auto server =
        drivers::GigeReplayServer::start(std::move(*source), o.interfaceAddress, o.serial);
    if (!server) {
        return reportError(kName, server.error());
    }
    fmt::print("serving {} as GigE Vision camera {} on {} (aravis:{}); Ctrl-C stops\n", o.uri,
               o.serial, o.interfaceAddress, o.interfaceAddress);
    std::fflush(stdout);
    int signal = 0;
    sigwait(&stopSignals, &signal);
    fmt::print("{{\"served\": {}, \"source_failures\": {}}}\n", (*server)->framesServed(),
               (*server)->sourceFailures());
    return kExitOk;
#else
    (void)o;
    return reportError(kName, Error(ErrorCode::Unimplemented,
                                    "microvol was built without Aravis (apt-get install "
                                    "libaravis-dev, then rebuild)"));
#endif
}

}  // namespace

Command addServeGigeCommand(CLI::App& app) {
    auto o = std::make_shared<ServeGigeOptions>();
    CLI::App* sub = app.add_subcommand(
        "serve-gige", "Serve a camera (e.g. a replay of sections) as a GigE Vision camera");
    sub->add_option("URI", o->uri, "Source camera, e.g. replay:DIR?fps=5&loop=1")->required();
    sub->add_option("--interface", o->interfaceAddress, "Address to serve on")
        ->capture_default_str();
    sub->add_option("--serial", o->serial, "Serial number the camera reports")
        ->capture_default_str();
    sub->add_option("--format", o->format, "Source format: Mono8|Mono16|RGB8")
        ->capture_default_str();
    return Command{sub, [o] { return runServeGige(*o); }};
}

Command addCamerasCommand(CLI::App& app) {
    auto onDaemon = std::make_shared<bool>(false);
    CLI::App* sub = app.add_subcommand("cameras", "List the cameras every built-in driver sees");
    sub->add_flag("--daemon", *onDaemon, "Ask microvold (over --socket) what it sees instead");
    return Command{sub, [onDaemon] { return *onDaemon ? runCamerasOnDaemon() : runCameras(); }};
}

Command addSnapCommand(CLI::App& app) {
    auto o = std::make_shared<SnapOptions>();
    CLI::App* sub = app.add_subcommand("snap", "Grab one frame from a camera into an image file");
    sub->add_option("URI", o->uri, "Camera URI, e.g. replay:DIR")->required();
    sub->add_option("-o,--output", o->output, "Image file (.tif keeps 16-bit)")
        ->check(outputPath())
        ->required();
    sub->add_option("--exposure", o->exposureUs, "µs");
    sub->add_option("--gain", o->gainDb, "dB");
    sub->add_option("--format", o->format, "Mono8|Mono16|RGB8")->capture_default_str();
    sub->add_option("--timeout", o->timeoutMs, "ms to wait for the frame")->capture_default_str();
    return Command{sub, [o] { return runSnap(*o); }};
}

}  // namespace microvol::cli
