#include "drivers/camera.h"

namespace microvol::drivers {

std::string_view cameraStateName(CameraState state) {
    switch (state) {
        case CameraState::Opened:
            return "opened";
        case CameraState::Configured:
            return "configured";
        case CameraState::Running:
            return "running";
        case CameraState::Unavailable:
            return "unavailable";
    }
    return "unknown";
}

ConfigStatus Camera::validate(CameraConfig& config) const {
    if (config.width < 0 || config.height < 0 || !(config.frameRate >= 0) ||
        !(config.exposureUs >= 0)) {
        return ConfigStatus::Invalid;
    }
    return validateDevice(config);
}

Status Camera::configure(const CameraConfig& requested) {
    if (state_ != CameraState::Opened && state_ != CameraState::Configured) {
        return fail(ErrorCode::FailedPrecondition, "{}: cannot configure while {}", info_.uri,
                    cameraStateName(state_));
    }
    CameraConfig config = requested;
    if (validate(config) == ConfigStatus::Invalid) {
        return fail(ErrorCode::InvalidArgument, "{}: configuration is not possible ({} {}x{})",
                    info_.uri, pixelFormatName(requested.format), requested.width,
                    requested.height);
    }
    if (auto ok = configureDevice(config); !ok) {
        return ok;
    }
    config_ = config;
    state_ = CameraState::Configured;
    return {};
}

Status Camera::start() {
    if (state_ != CameraState::Configured) {
        return fail(ErrorCode::FailedPrecondition, "{}: cannot start while {}", info_.uri,
                    cameraStateName(state_));
    }
    if (auto ok = startDevice(); !ok) {
        if (ok.error().code() == ErrorCode::Unavailable) {
            state_ = CameraState::Unavailable;
        }
        return ok;
    }
    lastSequence_.reset();
    state_ = CameraState::Running;
    return {};
}

void Camera::stop() {
    if (state_ == CameraState::Running) {
        stopDevice();
        state_ = CameraState::Configured;
    }
}

Result<Frame> Camera::grab(std::chrono::milliseconds timeout) {
    if (state_ != CameraState::Running) {
        return fail(ErrorCode::FailedPrecondition, "{}: cannot grab while {}", info_.uri,
                    cameraStateName(state_));
    }
    return account(grabDevice(timeout), true);
}

Result<Frame> Camera::preview(std::chrono::milliseconds timeout) {
    if (state_ != CameraState::Running) {
        return fail(ErrorCode::FailedPrecondition, "{}: cannot preview while {}", info_.uri,
                    cameraStateName(state_));
    }
    return account(previewDevice(timeout), false);
}

Result<Frame> Camera::account(Result<Frame> frame, bool kept) {
    std::lock_guard lock(countersMutex_);
    if (!frame) {
        ++counters_.errors;
        if (frame.error().code() == ErrorCode::Unavailable) {
            state_ = CameraState::Unavailable;
        }
        return frame;
    }
    // Frames the stream lost before this one are lost whoever looks; a replay's preview (the
    // number its next grab delivers) moves nothing back.
    if (lastSequence_ && frame->sequence > *lastSequence_ + 1) {
        counters_.sequenceGaps += frame->sequence - *lastSequence_ - 1;
    }
    if (kept || !lastSequence_ || frame->sequence > *lastSequence_) {
        lastSequence_ = frame->sequence;
    }
    if (kept) {
        ++counters_.delivered;
    }
    return frame;
}

std::optional<std::uint64_t> Camera::lastSequence() const {
    std::lock_guard lock(countersMutex_);
    return lastSequence_;
}

Status Camera::trigger() {
    if (state_ != CameraState::Running || !config_.softwareTrigger) {
        return fail(ErrorCode::FailedPrecondition,
                    "{}: trigger needs a running camera in software-trigger mode", info_.uri);
    }
    auto ok = triggerDevice();
    if (!ok && ok.error().code() == ErrorCode::Unavailable) {
        state_ = CameraState::Unavailable;
    }
    return ok;
}

CaptureCounters Camera::counters() const {
    CaptureCounters counters;
    {
        std::lock_guard lock(countersMutex_);
        counters = counters_;
    }
    addDeviceCounters(counters);
    return counters;
}

}  // namespace microvol::drivers
