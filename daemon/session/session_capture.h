#pragma once

// Capture into sessions: one slice on request (the microtome workflow) or continuously from the
// session's camera until stopped or a count is reached, with the rule that one client captures
// into a session at a time.
//
// The capture lease: a client that captures holds the session for kLeaseIdle after its last
// capture, and for as long as its continuous capture runs; another client's capture meanwhile is
// FailedPrecondition naming the holder. A client is its proven identity (the token over TLS, the
// uid on the Unix socket) and the name it gives itself (e.g. "alice@station-2"): a name alone
// never takes over another identity's lease. Frames the
// camera numbered but never delivered become "dropped" events with their count; a sequence that
// starts again (a reopened camera) is a "dropped" event saying so. A frame once grabbed is
// always stored: the slice's index is assigned when it is committed (LiveSessions::append).

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "daemon/session/event_bus.h"
#include "daemon/session/live_sessions.h"
#include "daemon/session/session_cameras.h"
#include "daemon/store/slice_store.h"

namespace microvol::daemon {

inline constexpr std::chrono::seconds kLeaseIdle{30};

// Who captures. `identity`: what the connection proves ("token render-node", "uid 1000 (alice)");
// `name`: what the client calls itself (the CLI's --client, default user@host).
struct CaptureClient {
    std::string identity;
    std::string name;
    bool operator==(const CaptureClient&) const = default;
    // "'alice@station-2' (uid 1000 (alice))", for messages.
    std::string describe() const;
};

struct ContinuousSummary {
    std::uint64_t captured = 0;
    std::uint64_t dropped = 0;
    std::string stoppedBecause;  // "stopped", "count reached", or the error that ended it
};

class SessionCapture {
  public:
    // `replayRoots`: where replay cameras may read (SessionCameras).
    SessionCapture(SliceStore& store, LiveSessions& sessions, EventBus& events,
                   PathRoots replayRoots);
    // Stops every continuous capture.
    ~SessionCapture();
    SessionCapture(const SessionCapture&) = delete;
    SessionCapture& operator=(const SessionCapture&) = delete;

    // Grabs, stores and queues one slice; a frame that arrives incomplete is discarded (a
    // "dropped" event) and the next one taken, up to 3 frames. thicknessUm 0 = the session's
    // default. Errors:
    // FailedPrecondition (no camera URI; another client holds the session; continuous capture
    // runs), InvalidArgument (thickness), the camera's and the store's.
    Result<SliceRecord> captureOne(const SessionRecord& session, double thicknessUm,
                                   const std::string& notes, const CaptureClient& client);
    // Captures every frame the camera delivers until stopContinuous, `count` slices (0 = no
    // limit) or a camera error. Errors as captureOne's, before anything starts.
    Status startContinuous(const SessionRecord& session, double thicknessUm, std::uint64_t count,
                           const CaptureClient& client);
    // Stops it (waiting for the slice in hand) and says what it did. NotFound when none ran.
    Result<ContinuousSummary> stopContinuous(std::int64_t session, const CaptureClient& client);
    // A frame of the session's camera for looking, not stored (SessionCameras::preview). No
    // lease is needed: captures and previews take turns at the camera. Errors:
    // FailedPrecondition (no camera URI; continuous capture runs, whose every frame is a
    // slice), the camera's.
    Result<SessionCameras::Grabbed> preview(const SessionRecord& session,
                                            std::chrono::milliseconds timeout);
    // The session's camera's counters since the daemon opened it; nullopt before its first
    // capture.
    std::optional<drivers::CaptureCounters> cameraCounters(std::int64_t session);

  private:
    struct Lease {
        std::optional<CaptureClient> client;
        std::chrono::steady_clock::time_point lastUse{};
        bool continuous = false;
    };
    struct Continuous {
        std::atomic<bool> stop{false};
        std::atomic<bool> finished{false};
        ContinuousSummary summary;  // written by its thread until finished
        std::thread thread;
    };

    // Takes or renews the lease; `continuous` marks it held until released.
    Status admit(std::int64_t session, const CaptureClient& client, bool continuous);
    Result<SliceRecord> grabAndCommit(const SessionRecord& session, double thicknessUm,
                                      const std::string& notes, std::chrono::milliseconds timeout);
    // The events of a grabbed frame that becomes slice `index`: "dropped" when the camera's
    // sequence skipped numbers (with the count) or restarted, then "captured".
    void announceFrame(std::int64_t session, int index, const SessionCameras::Grabbed& grabbed);
    // A frame grabbed corrupt and discarded (already reported): not counted again in the gap.
    void noteDiscarded(std::int64_t session);
    void runContinuous(SessionRecord session, double thicknessUm, std::uint64_t count,
                       Continuous& state);

    SliceStore& store_;
    LiveSessions& sessions_;
    EventBus& events_;
    SessionCameras cameras_;

    std::mutex mutex_;  // guards leases_, lastSequence_, discarded_, continuous_
    std::map<std::int64_t, Lease> leases_;
    std::map<std::int64_t, std::uint64_t> lastSequence_;
    std::map<std::int64_t, std::uint64_t> discarded_;  // since the last stored frame
    std::map<std::int64_t, std::unique_ptr<Continuous>> continuous_;
};

}  // namespace microvol::daemon
