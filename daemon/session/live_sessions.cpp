#include "daemon/session/live_sessions.h"

namespace microvol::daemon {

LiveSessions::LiveSessions(SliceStore& store, EventBus& events, std::size_t queueCapacity)
    : store_(store), events_(events), queueCapacity_(queueCapacity) {}

Status LiveSessions::resume() {
    auto sessions = store_.sessions();
    if (!sessions) {
        return tl::unexpected(sessions.error());
    }
    for (const auto& session : *sessions) {
        auto slices = store_.slices(session.id);
        if (!slices) {
            return tl::unexpected(slices.error());
        }
        for (const auto& slice : *slices) {
            processor(session).enqueue(slice);
        }
    }
    return {};
}

SessionProcessor& LiveSessions::processor(const SessionRecord& session) {
    std::lock_guard lock(mutex_);
    auto& slot = processors_[session.id];
    if (!slot) {
        slot = std::make_unique<SessionProcessor>(store_, events_, session, queueCapacity_);
    }
    return *slot;
}

const SessionProcessor* LiveSessions::find(std::int64_t session) const {
    std::lock_guard lock(mutex_);
    const auto it = processors_.find(session);
    return it == processors_.end() ? nullptr : it->second.get();
}

}  // namespace microvol::daemon
