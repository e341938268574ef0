#pragma once

// Every session's processor, created on first use, and the start-up resume: the live volumes
// are in memory only, so at start every session's volume is rebuilt from its stored slices, in
// index order (the chain and registration are deterministic, registrations are reused: the same
// volume comes back).

#include <functional>
#include <map>
#include <memory>
#include <mutex>

#include "daemon/session/event_bus.h"
#include "daemon/session/session_processor.h"
#include "daemon/store/slice_store.h"

namespace microvol::daemon {

class LiveSessions {
  public:
    // `memory`: the budget every session's live volume shares (null: unbounded); it must
    // outlive this.
    LiveSessions(SliceStore& store, EventBus& events, std::size_t queueCapacity,
                 VolumeMemory* memory = nullptr);

    // Queues every stored slice again. Errors: the store's.
    Status resume();
    // Stores a captured or imported slice as the session's next slice and queues it for
    // processing. The index (metadata.index is ignored) is picked here, under the lock every
    // append and rebuild() takes: concurrent appends never pick one index, so none is refused
    // after its frame was taken, and a slice is never queued twice, nor missed. `announce` runs
    // with the index just before the store writes (events that name it). Errors: the store's.
    Result<SliceRecord> append(const SessionRecord& session, SliceMetadata metadata,
                               const Frame& frame, const std::string& notes,
                               const std::function<void(int index)>& announce = {});
    // Builds the session's volume again from its stored slices (after an edit that changes it);
    // the current volume stays the session's until the rebuilt one holds them all.
    Status rebuild(const SessionRecord& session);
    // A stored slice's new thickness into the session's volume: re-stacked, not rebuilt (its
    // planes and registrations stay). Errors: ResourceExhausted (the queue is full).
    Status restack(const SessionRecord& session, std::int64_t sliceId, double thicknessUm);
    // The session's processor (created when needed).
    SessionProcessor& processor(const SessionRecord& session);
    // Null when the session has no processor yet (nothing captured since start).
    const SessionProcessor* find(std::int64_t session) const;

  private:
    SliceStore& store_;
    EventBus& events_;
    const std::size_t queueCapacity_;
    VolumeMemory* const memory_;
    // Queues the slices that are not excluded.
    Status queueSlices(const SessionRecord& session, const std::vector<SliceRecord>& slices);
    // A restart of the session's volume, then its slices.
    Status queueRebuild(const SessionRecord& session, const std::vector<SliceRecord>& slices);

    mutable std::mutex mutex_;  // guards processors_
    std::map<std::int64_t, std::unique_ptr<SessionProcessor>> processors_;
    std::mutex ingestMutex_;  // serialises append() against itself and rebuild()
};

}  // namespace microvol::daemon
