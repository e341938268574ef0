#include "daemon/session/session_cameras.h"

#include <future>
#include <thread>
#include <vector>

#include "drivers/registry.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

SessionCameras::~SessionCameras() {
    std::vector<std::shared_ptr<drivers::Camera>> cameras;
    {
        std::lock_guard lock(mutex_);
        for (auto& [session, entry] : entries_) {
            std::lock_guard swap(entry->cameraMutex);
            if (entry->camera) {
                cameras.push_back(std::move(entry->camera));
            }
        }
    }
    if (cameras.empty()) {
        return;
    }
    auto released = std::make_shared<std::promise<void>>();
    std::future<void> done = released->get_future();
    std::thread releaser([cameras = std::move(cameras), released]() mutable {
        cameras.clear();  // each camera's stop and close
        released->set_value();
    });
    if (done.wait_for(kReleaseDeadline) == std::future_status::ready) {
        releaser.join();
        return;
    }
    log::get("capture")->warn("a camera did not close within {} ms (gone?): not waiting for it",
                              kReleaseDeadline.count());
    releaser.detach();
}

namespace {

// The camera's configuration for a session's settings.
Result<drivers::CameraConfig> configFor(const drivers::Camera& camera,
                                        const CameraSettings& settings) {
    drivers::CameraConfig config;
    config.format = camera.info().nativeFormat;  // pixels as the source has them, unless asked
    if (!settings.format.empty()) {
        auto format = parsePixelFormat(settings.format);
        if (!format) {
            return tl::unexpected(format.error().withContext("camera settings"));
        }
        config.format = *format;
    }
    config.width = settings.width;
    config.height = settings.height;
    config.frameRate = settings.frameRate;
    config.exposureUs = settings.exposureUs;
    config.gainDb = settings.gainDb;
    return config;
}

// Configures and starts `camera` (stopping it first when it runs).
Status startWith(drivers::Camera& camera, const CameraSettings& settings) {
    auto config = configFor(camera, settings);
    if (!config) {
        return tl::unexpected(config.error());
    }
    camera.stop();
    if (auto ok = camera.configure(*config); !ok) {
        return tl::unexpected(ok.error());
    }
    return camera.start();
}

}  // namespace

Result<SessionCameras::Grabbed> SessionCameras::grab(std::int64_t session, const std::string& uri,
                                                     const CameraSettings& settings,
                                                     std::chrono::milliseconds timeout) {
    return take(session, uri, settings, timeout, false);
}

Result<SessionCameras::Grabbed> SessionCameras::preview(std::int64_t session,
                                                        const std::string& uri,
                                                        const CameraSettings& settings,
                                                        std::chrono::milliseconds timeout) {
    return take(session, uri, settings, timeout, true);
}

Result<SessionCameras::Grabbed> SessionCameras::take(std::int64_t session, const std::string& uri,
                                                     const CameraSettings& settings,
                                                     std::chrono::milliseconds timeout,
                                                     bool preview) {
    if (auto ok = checkCameraUri(uri, replayRoots_); !ok) {
        return tl::unexpected(ok.error());
    }
    Entry* entry = nullptr;
    {
        std::lock_guard lock(mutex_);
        auto& slot = entries_[session];
        if (!slot) {
            slot = std::make_unique<Entry>();
        }
        entry = slot.get();
    }
    std::lock_guard lock(entry->mutex);
    if (entry->camera &&
        (entry->uri != uri || entry->camera->state() == drivers::CameraState::Unavailable)) {
        std::lock_guard swap(entry->cameraMutex);
        entry->camera.reset();
    }
    if (!entry->camera) {
        auto camera = drivers::openCamera(uri);
        if (!camera) {
            return tl::unexpected(camera.error());
        }
        if (auto ok = startWith(**camera, settings); !ok) {
            return tl::unexpected(ok.error());
        }
        std::lock_guard swap(entry->cameraMutex);
        entry->camera = std::move(*camera);
        entry->uri = uri;
        entry->settings = settings;
    }
    bool reconfigured = false;
    if (entry->settings != settings) {
        // New settings take effect at this grab: reconfigured in place (a camera keeps its
        // connection and its counters), and only when the camera would run differently (a
        // replay camera, which has no exposure to set, goes on with its files).
        auto config = configFor(*entry->camera, settings);
        if (!config) {
            return tl::unexpected(config.error());
        }
        if (entry->camera->validate(*config) == drivers::ConfigStatus::Invalid) {
            return fail(ErrorCode::InvalidArgument, "{}: cannot use these camera settings", uri);
        }
        if (!(*config == entry->camera->config())) {
            if (auto ok = startWith(*entry->camera, settings); !ok) {
                return tl::unexpected(ok.error());
            }
            reconfigured = true;
        }
        entry->settings = settings;
    }
    auto& camera = *entry->camera;
    const auto previous = camera.lastSequence();
    auto frame = preview ? camera.preview(timeout) : camera.grab(timeout);
    if (!frame) {
        return tl::unexpected(frame.error());
    }
    return Grabbed{std::move(*frame), camera.config(), reconfigured, previous};
}

std::optional<drivers::CaptureCounters> SessionCameras::counters(std::int64_t session) {
    Entry* entry = nullptr;
    {
        std::lock_guard lock(mutex_);
        const auto it = entries_.find(session);
        if (it == entries_.end()) {
            return std::nullopt;
        }
        entry = it->second.get();
    }
    // Not under the entry's mutex, which a grab holds for up to its timeout: the camera's own
    // counters are thread-safe, and the shared pointer keeps it while they are read.
    std::shared_ptr<drivers::Camera> camera;
    {
        std::lock_guard lock(entry->cameraMutex);
        camera = entry->camera;
    }
    if (!camera) {
        return std::nullopt;
    }
    return camera->counters();
}

}  // namespace microvol::daemon
