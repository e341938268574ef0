#pragma once

// One running camera per session, opened on the first capture and kept (so a replay source moves
// on frame by frame and a GigE camera is not renegotiated per slice). Captures of one session are
// serialised; different sessions capture independently. A camera that became Unavailable is
// dropped and reopened by the next capture. This is the daemon's one door to cameras: every URI
// is checked against the camera rules first (path_roots.h: replay files only beneath the replay
// roots), whatever session record it comes from.

#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "daemon/config/path_roots.h"
#include "daemon/store/slice_store.h"
#include "drivers/camera.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

inline constexpr std::chrono::milliseconds kReleaseDeadline{500};

class SessionCameras {
  public:
    explicit SessionCameras(PathRoots replayRoots) : replayRoots_(std::move(replayRoots)) {}
    // Releases the cameras, all at once and for at most kReleaseDeadline (a healthy camera closes
    // in milliseconds; the daemon's 3 s stop budget also holds 2 s for calls in flight): a camera
    // that vanished (a GigE camera, whose every control write now waits out its retries: 12 s
    // measured) must not hold up the daemon's shutdown. One not released by then is left to its
    // thread, which the process's exit ends; such a camera frees itself when its heartbeat
    // lapses. Call only with no grab in flight (the capture pool stopped).
    ~SessionCameras();
    SessionCameras(const SessionCameras&) = delete;
    SessionCameras& operator=(const SessionCameras&) = delete;

    // A frame and the configuration the camera took it with (the settings as the driver
    // adjusted them: what the slice records).
    struct Grabbed {
        Frame frame;
        drivers::CameraConfig config;
        bool reconfigured = false;  // restarted for new settings (its sequence starts again)
        // The number of the frame the camera handed out before this one (a capture's or a
        // preview's); nullopt for the first since it was opened or restarted.
        std::optional<std::uint64_t> previous;
    };
    // Grabs one frame from the session's camera (opening and starting it when needed, and
    // configuring it again when `settings` changed since the last grab). Errors name the URI;
    // settings the camera cannot come near are InvalidArgument.
    Result<Grabbed> grab(std::int64_t session, const std::string& uri,
                         const CameraSettings& settings, std::chrono::milliseconds timeout);
    // The same for looking, not keeping (drivers::Camera::preview): a replay's preview shows the
    // section its next grab takes.
    Result<Grabbed> preview(std::int64_t session, const std::string& uri,
                            const CameraSettings& settings, std::chrono::milliseconds timeout);
    // The session's camera's counters (drivers/camera.h); nullopt while it has none open.
    std::optional<drivers::CaptureCounters> counters(std::int64_t session);

  private:
    Result<Grabbed> take(std::int64_t session, const std::string& uri,
                         const CameraSettings& settings, std::chrono::milliseconds timeout,
                         bool preview);
    PathRoots replayRoots_;
    struct Entry {
        std::mutex mutex;  // held across a grab: one capture per session at a time
        std::string uri;
        CameraSettings settings;  // what `camera` was configured from
        std::mutex cameraMutex;   // guards `camera` itself, for counters() during a grab
        std::shared_ptr<drivers::Camera> camera;
    };
    std::mutex mutex_;
    std::map<std::int64_t, std::unique_ptr<Entry>> entries_;
};

}  // namespace microvol::daemon
