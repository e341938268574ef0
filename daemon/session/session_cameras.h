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
#include "drivers/camera.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

class SessionCameras {
  public:
    explicit SessionCameras(PathRoots replayRoots) : replayRoots_(std::move(replayRoots)) {}

    // Grabs one frame from the session's camera (opening and starting it when needed).
    Result<Frame> grab(std::int64_t session, const std::string& uri,
                       std::chrono::milliseconds timeout);
    // The session's camera's counters (drivers/camera.h); nullopt while it has none open.
    std::optional<drivers::CaptureCounters> counters(std::int64_t session);

  private:
    PathRoots replayRoots_;
    struct Entry {
        std::mutex mutex;  // held across a grab: one capture per session at a time
        std::string uri;
        std::mutex cameraMutex;  // guards `camera` itself, for counters() during a grab
        std::shared_ptr<drivers::Camera> camera;
    };
    std::mutex mutex_;
    std::map<std::int64_t, std::unique_ptr<Entry>> entries_;
};

}  // namespace microvol::daemon
