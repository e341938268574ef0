#include "daemon/session/session_capture.h"

#include <utility>

#include <fmt/format.h>

namespace microvol::daemon {

namespace {
constexpr std::chrono::milliseconds kGrabTimeout{5000};
// A single capture takes the next frame when one arrives incomplete (a lossy link whose resends
// came too late): the section is still under the camera. At most this many frames per capture.
constexpr int kGrabAttempts = 3;
// Continuous capture polls its stop flag at least this often while the camera is silent.
constexpr std::chrono::milliseconds kContinuousPoll{250};
}  // namespace

SessionCapture::SessionCapture(SliceStore& store, LiveSessions& sessions, EventBus& events,
                               PathRoots replayRoots)
    : store_(store), sessions_(sessions), events_(events), cameras_(std::move(replayRoots)) {}

SessionCapture::~SessionCapture() {
    std::map<std::int64_t, std::unique_ptr<Continuous>> running;
    {
        std::lock_guard lock(mutex_);
        running.swap(continuous_);
    }
    for (auto& [id, state] : running) {
        state->stop = true;
        state->thread.join();
    }
}

std::string CaptureClient::describe() const {
    return fmt::format("'{}' ({})", name, identity);
}

Status SessionCapture::admit(std::int64_t session, const CaptureClient& client, bool continuous) {
    const auto now = std::chrono::steady_clock::now();
    std::lock_guard lock(mutex_);
    auto& lease = leases_[session];
    const bool held = lease.client && (lease.continuous || now - lease.lastUse < kLeaseIdle);
    if (held && *lease.client != client) {
        return fail(ErrorCode::FailedPrecondition,
                    "session {} is being captured by {} ({}); one client captures into a "
                    "session at a time",
                    session, lease.client->describe(),
                    lease.continuous
                        ? "continuous capture: stop it first"
                        : fmt::format("free {} s after its last capture", kLeaseIdle.count()));
    }
    if (held && lease.continuous) {
        return fail(ErrorCode::FailedPrecondition,
                    "session {}: continuous capture is running; stop it first", session);
    }
    lease = {client, now, continuous};
    return {};
}

Result<SliceRecord> SessionCapture::grabAndCommit(const SessionRecord& session, double thicknessUm,
                                                  const std::string& notes,
                                                  std::chrono::milliseconds timeout) {
    auto next = store_.nextIndex(session.id);
    if (!next) {
        return tl::unexpected(next.error());
    }
    SliceMetadata m;
    m.index = *next;  // for the messages until append() assigns the index it commits
    m.thicknessUm = thicknessUm == 0 ? session.defaultThicknessUm : thicknessUm;
    m.thicknessSource = thicknessUm == 0 ? "session" : "request";
    m.pixelSizeUm = session.pixelSizeUm;
    m.pixelSizeSource = "session";
    m.cameraId = session.cameraUri;
    // Validate before touching the camera: a rejected request must not consume a frame.
    if (auto ok = validate(m); !ok) {
        return tl::unexpected(ok.error());
    }
    auto grabbed = cameras_.grab(session.id, session.cameraUri, session.camera, timeout);
    if (!grabbed) {
        return tl::unexpected(grabbed.error().withContext(fmt::format("slice {}", m.index)));
    }
    const Frame* frame = &grabbed->frame;
    // What the camera was set to for this frame, as its driver adjusted it (0: unknown).
    m.exposureUs = grabbed->config.exposureUs;
    m.gainDb = grabbed->config.gainDb;
    m.captureTime = std::chrono::system_clock::now();
    // The camera's own metadata where the request gave none: it knows the section better than
    // the session's default (slice_metadata.h, order of precedence).
    if (thicknessUm == 0 && frame->thicknessUm > 0) {
        m.thicknessUm = frame->thicknessUm;
        m.thicknessSource = "camera";
    }
    if (frame->pixelSizeUm > 0) {
        m.pixelSizeUm = frame->pixelSizeUm;
        m.pixelSizeSource = "camera";
    }
    if (auto ok = validate(m); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("camera {}", session.cameraUri)));
    }
    m.bitDepth = frame->significantBits();
    m.sequence = frame->sequence;
    return sessions_.append(session, m, *frame, notes,
                            [&](int index) { announceFrame(session.id, index, *grabbed); });
}

void SessionCapture::noteDiscarded(std::int64_t session) {
    std::lock_guard lock(mutex_);
    ++discarded_[session];
}

void SessionCapture::announceFrame(std::int64_t session, int index,
                                   const SessionCameras::Grabbed& grabbed) {
    const std::uint64_t sequence = grabbed.frame.sequence;
    std::optional<std::uint64_t> lastCaptured;
    std::uint64_t discarded = 0;
    {
        std::lock_guard lock(mutex_);
        // A camera reconfigured for new settings numbers its frames afresh: nothing was lost.
        if (const auto it = lastSequence_.find(session);
            it != lastSequence_.end() && !grabbed.reconfigured) {
            lastCaptured = it->second;
        }
        lastSequence_[session] = sequence;
        discarded = std::exchange(discarded_[session], 0);
    }
    // Lost frames count from the frame the camera handed out last, which a preview may have
    // taken since the last capture; a restart shows against the last capture.
    const auto last = grabbed.previous ? grabbed.previous : lastCaptured;
    // Frames discarded as corrupt were reported then; the rest of the gap the camera lost.
    const std::uint64_t gap = last && sequence > *last + 1 ? sequence - *last - 1 : 0;
    if (gap > discarded) {
        auto event =
            makeEvent(EventKind::Dropped, session, index,
                      fmt::format("the camera lost {} frame(s) before this one", gap - discarded));
        event.count = gap - discarded;
        events_.publish(std::move(event));
    } else if (lastCaptured && sequence <= *lastCaptured) {
        // A reopened or reset camera numbers from 0 again: what it lost in between is unknown.
        events_.publish(makeEvent(
            EventKind::Dropped, session, index,
            fmt::format("the camera's frame sequence restarted ({} after {}): it was reopened or "
                        "reset, and frames lost across the restart cannot be counted",
                        sequence, *lastCaptured)));
    }
    events_.publish(makeEvent(EventKind::Captured, session, index));
}

Result<SliceRecord> SessionCapture::captureOne(const SessionRecord& session, double thicknessUm,
                                               const std::string& notes,
                                               const CaptureClient& client) {
    if (session.cameraUri.empty()) {
        return fail(ErrorCode::FailedPrecondition, "session {}: has no camera URI", session.id);
    }
    if (auto ok = admit(session.id, client, false); !ok) {
        return tl::unexpected(ok.error());
    }
    for (int attempt = 1;; ++attempt) {
        auto record = grabAndCommit(session, thicknessUm, notes, kGrabTimeout);
        if (record || record.error().code() != ErrorCode::DataLoss || attempt == kGrabAttempts) {
            return record;
        }
        noteDiscarded(session.id);
        auto event = makeEvent(EventKind::Dropped, session.id, -1,
                               fmt::format("{}; discarded, taking the next frame ({} of {})",
                                           record.error().message(), attempt + 1, kGrabAttempts));
        event.count = 1;
        events_.publish(std::move(event));
    }
}

Result<SessionCameras::Grabbed> SessionCapture::preview(const SessionRecord& session,
                                                        std::chrono::milliseconds timeout) {
    if (session.cameraUri.empty()) {
        return fail(ErrorCode::FailedPrecondition, "session {}: has no camera URI", session.id);
    }
    {
        std::lock_guard lock(mutex_);
        if (continuous_.count(session.id) != 0) {
            return fail(ErrorCode::FailedPrecondition,
                        "session {} is capturing continuously: every frame is a slice, none is "
                        "left for a preview",
                        session.id);
        }
    }
    return cameras_.preview(session.id, session.cameraUri, session.camera, timeout);
}

std::optional<drivers::CaptureCounters> SessionCapture::cameraCounters(std::int64_t session) {
    return cameras_.counters(session);
}

Status SessionCapture::startContinuous(const SessionRecord& session, double thicknessUm,
                                       std::uint64_t count, const CaptureClient& client) {
    if (session.cameraUri.empty()) {
        return fail(ErrorCode::FailedPrecondition, "session {}: has no camera URI", session.id);
    }
    const double thickness = thicknessUm == 0 ? session.defaultThicknessUm : thicknessUm;
    if (!(thickness > 0) || thickness > kMaxThicknessUm) {
        return fail(ErrorCode::InvalidArgument, "session {}: thickness must be > 0 µm, got {}",
                    session.id, thicknessUm);
    }
    if (auto ok = admit(session.id, client, true); !ok) {
        return ok;
    }
    std::lock_guard lock(mutex_);
    auto& slot = continuous_[session.id];
    if (slot && slot->thread.joinable()) {
        slot->stop = true;  // a finished run of the same client: collect it
        slot->thread.join();
    }
    slot = std::make_unique<Continuous>();
    Continuous& state = *slot;
    state.thread = std::thread([this, session, thickness, count, &state] {
        runContinuous(session, thickness, count, state);
    });
    return {};
}

void SessionCapture::runContinuous(SessionRecord session, double thicknessUm, std::uint64_t count,
                                   Continuous& state) {
    while (!state.stop && (count == 0 || state.summary.captured < count)) {
        auto record = grabAndCommit(session, thicknessUm, "", kContinuousPoll);
        if (record) {
            ++state.summary.captured;
            continue;
        }
        if (record.error().code() == ErrorCode::Timeout) {
            continue;  // the camera is silent (the grab waited kContinuousPoll): check stop
        }
        if (record.error().code() == ErrorCode::DataLoss) {
            ++state.summary.dropped;  // a corrupt frame: reported, capture goes on
            noteDiscarded(session.id);
            events_.publish(makeEvent(EventKind::Error, session.id, -1, record.error().message()));
            continue;
        }
        state.summary.stoppedBecause = record.error().message();
        events_.publish(makeEvent(EventKind::Error, session.id, -1,
                                  "continuous capture stopped: " + record.error().message()));
        break;
    }
    if (state.summary.stoppedBecause.empty()) {
        state.summary.stoppedBecause = state.stop ? "stopped" : "count reached";
    }
    {
        std::lock_guard lock(mutex_);
        auto& lease = leases_[session.id];
        lease.continuous = false;
        lease.lastUse = std::chrono::steady_clock::now();
    }
    state.finished = true;
}

Result<ContinuousSummary> SessionCapture::stopContinuous(std::int64_t session,
                                                         const CaptureClient& client) {
    std::unique_ptr<Continuous> state;
    {
        std::lock_guard lock(mutex_);
        const auto it = continuous_.find(session);
        if (it == continuous_.end()) {
            return fail(ErrorCode::NotFound, "session {}: no continuous capture to stop", session);
        }
        const auto& lease = leases_[session];
        if (lease.client && *lease.client != client && lease.continuous) {
            return fail(ErrorCode::FailedPrecondition,
                        "session {}: the continuous capture belongs to {}", session,
                        lease.client->describe());
        }
        state = std::move(it->second);
        continuous_.erase(it);
    }
    state->stop = true;
    state->thread.join();
    return state->summary;
}

}  // namespace microvol::daemon
