#pragma once

// The newest volume snapshot of a session, for the RPCs that read it (Render, Export,
// ExportZarr).

#include <memory>

#include "daemon/session/live_sessions.h"
#include "daemon/store/slice_store.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

// Errors: NotFound (no such session), FailedPrecondition (no slice processed yet).
Result<std::shared_ptr<const VolumeSnapshot>> newestVolume(SliceStore& store,
                                                           const LiveSessions& sessions,
                                                           std::int64_t sessionId);

}  // namespace microvol::daemon
