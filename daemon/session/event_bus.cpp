#include "daemon/session/event_bus.h"

namespace microvol::daemon {

std::string_view eventKindName(EventKind kind) {
    switch (kind) {
        case EventKind::Captured:
            return "captured";
        case EventKind::Committed:
            return "committed";
        case EventKind::Processed:
            return "processed";
        case EventKind::Registered:
            return "registered";
        case EventKind::VolumeVersion:
            return "volume";
        case EventKind::Dropped:
            return "dropped";
        case EventKind::Error:
            return "error";
        case EventKind::Stopping:
            return "stopping";
    }
    return "unknown";
}

DaemonEvent makeEvent(EventKind kind, std::int64_t session, int sliceIndex, std::string message) {
    DaemonEvent event;
    event.kind = kind;
    event.session = session;
    event.sliceIndex = sliceIndex;
    event.message = std::move(message);
    return event;
}

std::uint64_t EventBus::subscribe(Sink sink) {
    std::lock_guard lock(mutex_);
    const std::uint64_t id = nextSubscription_++;
    sinks_.emplace(id, std::move(sink));
    return id;
}

void EventBus::unsubscribe(std::uint64_t subscription) {
    std::lock_guard lock(mutex_);
    sinks_.erase(subscription);
}

void EventBus::publish(DaemonEvent event) {
    std::lock_guard lock(mutex_);
    event.serial = nextSerial_++;
    event.time = std::chrono::system_clock::now();
    for (const auto& [id, sink] : sinks_) {
        sink(event);
    }
}

}  // namespace microvol::daemon
