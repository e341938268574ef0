#pragma once

// What happens in the daemon, as a stream of events for WatchEvents clients: slices captured
// and committed, processed, registered, new volume versions, frames the camera dropped, errors.
// Publishers (capture and processing threads) call publish(); each subscriber's sink runs on the
// publisher's thread under the bus lock, so a sink only queues (it must not block or publish).
// Events carry a serial number, increasing across the daemon, so a client sees their order.

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <string_view>

namespace microvol::daemon {

// Stopping: the daemon is going down (session 0: every watcher gets it, as its last event).
enum class EventKind {
    Captured,
    Committed,
    Processed,
    Registered,
    VolumeVersion,
    Dropped,
    Error,
    Stopping
};
std::string_view eventKindName(EventKind kind);

struct DaemonEvent {
    std::uint64_t serial = 0;  // set by publish()
    EventKind kind = EventKind::Captured;
    std::int64_t session = 0;
    int sliceIndex = -1;              // -1 when the event is not about one slice
    std::uint64_t volumeVersion = 0;  // VolumeVersion: the new version
    double score = 0;                 // Registered: the alignment score
    std::uint64_t count = 0;          // Dropped: frames lost; VolumeVersion: slices in it
    std::string message;
    std::chrono::system_clock::time_point time{};  // set by publish()
};

// An event about `session` (and slice `sliceIndex`, -1 for none); set the other fields after.
DaemonEvent makeEvent(EventKind kind, std::int64_t session, int sliceIndex = -1,
                      std::string message = {});

class EventBus {
  public:
    using Sink = std::function<void(const DaemonEvent&)>;

    std::uint64_t subscribe(Sink sink);
    void unsubscribe(std::uint64_t subscription);
    void publish(DaemonEvent event);

  private:
    std::mutex mutex_;
    std::uint64_t nextSerial_ = 1;
    std::uint64_t nextSubscription_ = 1;
    std::map<std::uint64_t, Sink> sinks_;
};

}  // namespace microvol::daemon
