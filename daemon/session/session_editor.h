#pragma once

// SessionEditor: the edits an expert makes to a stored session — a slice's thickness, notes or
// exclusion, the slices' order, the processing parameters, a slice's transform or tissue
// outlines — each stored and followed by what it invalidates in the live volume, no more: notes
// change nothing, a thickness re-stacks, an exclusion, a new order, new processing parameters, a
// transform or outlines in a session mapping zones live rebuild. The RPC handlers only translate
// to and from it. Blocking (catalog writes are synced; a rebuild takes the ingest lock): callers
// run it on a work pool, never on gRPC's threads. Thread-safe as the store and LiveSessions are.

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "daemon/session/live_sessions.h"
#include "daemon/store/slice_store.h"
#include "pipeline/core/error.h"
#include "pipeline/register/register.h"

namespace microvol::daemon {

// An expert's transform for a slice onto its neighbour in the volume: a whole one (the JSON of
// pipeline::toJson) or increments on the stored one (the blink comparator's nudges).
using TransformEdit = std::variant<std::string, pipeline::TransformNudge>;

class SessionEditor {
  public:
    // Both must outlive the editor.
    SessionEditor(SliceStore& store, LiveSessions& sessions);

    // Errors, for all three: NotFound naming the session (or the slice), InvalidArgument naming
    // the rule broken (the store validates), ResourceExhausted when the processing queue is full.
    Result<SliceRecord> updateSlice(std::int64_t session, int index, const SliceUpdate& update);
    // `order`: every slice id of the session once; returns the slices in their new order.
    Result<std::vector<SliceRecord>> reorderSlices(std::int64_t session,
                                                   const std::vector<std::int64_t>& order);
    Result<SessionRecord> setProcessing(std::int64_t session,
                                        const ProcessingParameters& parameters);
    // Stores the transform as the expert's (provenance manual), scored against the neighbour, and
    // rebuilds. Also InvalidArgument for the first slice, a transform that does not parse, a
    // nudge that is not finite and a result that cannot be inverted; FailedPrecondition when no
    // earlier slice is in the volume.
    Result<ProcessingResult> setTransform(std::int64_t session, int index,
                                          const TransformEdit& edit);
    // Stores outlines for slice `sliceId` of the session (map them first: the catalog never keeps
    // outlines that do not map; by id, so that a reorder in between cannot move them onto another
    // slice) and, in a session that maps zones live, rebuilds to carry them on from there.
    Status storeZones(std::int64_t session, std::int64_t sliceId, const ZoneRecord& outlines);

  private:
    SliceStore& store_;
    LiveSessions& sessions_;
};

}  // namespace microvol::daemon
