#include "daemon/session/live_sessions.h"

#include <algorithm>

namespace microvol::daemon {

LiveSessions::LiveSessions(SliceStore& store, EventBus& events, std::size_t queueCapacity,
                           VolumeMemory* memory)
    : store_(store), events_(events), queueCapacity_(queueCapacity), memory_(memory) {}

Status LiveSessions::resume() {
    auto sessions = store_.sessions();
    if (!sessions) {
        return tl::unexpected(sessions.error());
    }
    std::lock_guard lock(ingestMutex_);
    for (const auto& session : *sessions) {
        auto slices = store_.slices(session.id);
        if (!slices) {
            return tl::unexpected(slices.error());
        }
        if (auto ok = queueRebuild(session, *slices); !ok) {
            return ok;
        }
    }
    return {};
}

Status LiveSessions::queueRebuild(const SessionRecord& session,
                                  const std::vector<SliceRecord>& slices) {
    const auto included = static_cast<std::size_t>(std::count_if(
        slices.begin(), slices.end(), [](const SliceRecord& s) { return !s.excluded; }));
    if (!processor(session).enqueueRestart(session, included)) {
        return fail(ErrorCode::ResourceExhausted,
                    "session {}: the processing queue is full; retry the change later", session.id);
    }
    return queueSlices(session, slices);
}

Status LiveSessions::queueSlices(const SessionRecord& session,
                                 const std::vector<SliceRecord>& slices) {
    for (const auto& slice : slices) {
        if (!slice.excluded && !processor(session).enqueue(slice)) {
            return fail(ErrorCode::ResourceExhausted,
                        "session {}: the processing queue is full; slice {} onwards will be "
                        "processed at the next start",
                        session.id, slice.metadata.index);
        }
    }
    return {};
}

Result<SliceRecord> LiveSessions::append(const SessionRecord& session, SliceMetadata metadata,
                                         const Frame& frame, const std::string& notes,
                                         const std::function<void(int index)>& announce) {
    std::lock_guard lock(ingestMutex_);
    auto index = store_.nextIndex(session.id);
    if (!index) {
        return tl::unexpected(index.error());
    }
    metadata.index = *index;
    if (announce) {
        announce(metadata.index);
    }
    auto record = store_.commitSlice(session.id, metadata, frame, notes);
    if (record) {
        events_.publish(makeEvent(EventKind::Committed, session.id, metadata.index));
        if (!processor(session).enqueue(*record)) {
            events_.publish(makeEvent(EventKind::Error, session.id, metadata.index,
                                      "processing queue full: the slice is stored and will be "
                                      "processed when the daemon restarts"));
        }
    }
    return record;
}

Status LiveSessions::rebuild(const SessionRecord& session) {
    std::lock_guard lock(ingestMutex_);
    auto slices = store_.slices(session.id);
    if (!slices) {
        return tl::unexpected(slices.error());
    }
    return queueRebuild(session, *slices);
}

Status LiveSessions::restack(const SessionRecord& session, std::int64_t sliceId,
                             double thicknessUm) {
    std::lock_guard lock(ingestMutex_);
    if (!processor(session).enqueueThickness(sliceId, thicknessUm)) {
        return fail(ErrorCode::ResourceExhausted,
                    "session {}: the processing queue is full; retry the change later", session.id);
    }
    return {};
}

SessionProcessor& LiveSessions::processor(const SessionRecord& session) {
    std::lock_guard lock(mutex_);
    auto& slot = processors_[session.id];
    if (!slot) {
        slot =
            std::make_unique<SessionProcessor>(store_, events_, session, queueCapacity_, memory_);
    }
    return *slot;
}

const SessionProcessor* LiveSessions::find(std::int64_t session) const {
    std::lock_guard lock(mutex_);
    const auto it = processors_.find(session);
    return it == processors_.end() ? nullptr : it->second.get();
}

}  // namespace microvol::daemon
