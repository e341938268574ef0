// `microvol camera-preview --session N -o view.jpg`: the session's camera as microvold previews
// it (PreviewCamera), for focusing and framing from a terminal: each frame replaces the output
// file (atomically, so an image viewer that reloads it never shows half a frame) and prints one
// JSON line; nothing is stored.

#include <memory>
#include <string>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/online/daemon_client.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::cli {

namespace {

struct CameraPreviewOptions {
    std::int64_t session = 0;
    std::string output;
    int frames = 1;  // 0: until interrupted
    int maxSide = 0;
    double frameRate = 0;
    int quality = 0;
};

int runCameraPreview(const CameraPreviewOptions& o) {
    constexpr std::string_view kName = "camera-preview";
    if (o.frames < 0) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        fmt::format("--frames must be >= 0, got {}", o.frames)));
    }
    v1::PreviewCameraRequest request;  // the daemon checks the rest and names what it refuses
    request.set_session_id(o.session);
    request.set_max_side(o.maxSide);
    request.set_frame_rate(o.frameRate);
    request.set_quality(o.quality);
    auto stub = connect();
    auto context = contextWithDeadline(std::chrono::seconds(0));  // a stream: no deadline
    auto reader = stub->PreviewCamera(context.get(), request);
    v1::PreviewFrame frame;
    int received = 0;
    while ((o.frames == 0 || received < o.frames) && reader->Read(&frame)) {
        if (auto ok = pipeline::writeTextFile(o.output, frame.jpeg()); !ok) {
            context->TryCancel();
            return reportError(kName, ok.error());
        }
        ++received;
        fmt::print("{}\n", nlohmann::json{{"image", o.output},
                                          {"sequence", frame.sequence()},
                                          {"width", frame.width()},
                                          {"height", frame.height()},
                                          {"camera_width", frame.camera_width()},
                                          {"camera_height", frame.camera_height()},
                                          {"exposure_us", frame.exposure_us()},
                                          {"gain_db", frame.gain_db()},
                                          {"time_ns", frame.time_ns()}}
                               .dump());
        std::fflush(stdout);
    }
    if (o.frames > 0 && received == o.frames) {
        context->TryCancel();  // enough frames: the stream ends here, not with an error
        return kExitOk;
    }
    return reportStatus(kName, reader->Finish());
}

}  // namespace

Command addCameraPreviewCommand(CLI::App& app) {
    auto o = std::make_shared<CameraPreviewOptions>();
    CLI::App* sub = app.add_subcommand(
        "camera-preview", "Show the session's camera live (each frame replaces the JPEG -o names)");
    sub->add_option("--session", o->session, "The session whose camera to preview")->required();
    sub->add_option("-o,--output", o->output, "JPEG file each frame replaces")
        ->check(outputPath())
        ->required();
    sub->add_option("--frames", o->frames, "Frames to take, 0 = until interrupted")
        ->capture_default_str();
    sub->add_option("--max-side", o->maxSide, "Longer side at most, px (0: microvold's 640)");
    sub->add_option("--frame-rate", o->frameRate, "Frames/s at most (0: microvold's 5)");
    sub->add_option("--quality", o->quality, "JPEG quality 1..100 (0: microvold's 80)");
    return Command{sub, [o] { return runCameraPreview(*o); }};
}

}  // namespace microvol::cli
