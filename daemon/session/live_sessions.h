#pragma once

// Every session's processor, created on first use, and the start-up resume: the live volumes
// are in memory only, so at start every stored slice of every session is queued again in index
// order (the chain and registration are deterministic: the same volume comes back).

#include <map>
#include <memory>
#include <mutex>

#include "daemon/session/event_bus.h"
#include "daemon/session/session_processor.h"
#include "daemon/store/slice_store.h"

namespace microvol::daemon {

class LiveSessions {
  public:
    LiveSessions(SliceStore& store, EventBus& events, std::size_t queueCapacity);

    // Queues every stored slice again. Errors: the store's.
    Status resume();
    // The session's processor (created when needed).
    SessionProcessor& processor(const SessionRecord& session);
    // Null when the session has no processor yet (nothing captured since start).
    const SessionProcessor* find(std::int64_t session) const;

  private:
    SliceStore& store_;
    EventBus& events_;
    const std::size_t queueCapacity_;
    mutable std::mutex mutex_;
    std::map<std::int64_t, std::unique_ptr<SessionProcessor>> processors_;
};

}  // namespace microvol::daemon
