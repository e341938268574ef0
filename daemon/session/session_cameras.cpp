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

Result<Frame> SessionCameras::grab(std::int64_t session, const std::string& uri,
                                   std::chrono::milliseconds timeout) {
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
        drivers::CameraConfig config;
        config.format = (*camera)->info().nativeFormat;  // pixels as the source has them
        if (auto ok = (*camera)->configure(config); !ok) {
            return tl::unexpected(ok.error());
        }
        if (auto ok = (*camera)->start(); !ok) {
            return tl::unexpected(ok.error());
        }
        std::lock_guard swap(entry->cameraMutex);
        entry->camera = std::move(*camera);
        entry->uri = uri;
    }
    return entry->camera->grab(timeout);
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
