#include "daemon/rpc/newest_volume.h"

namespace microvol::daemon {

Result<std::shared_ptr<const VolumeSnapshot>> newestVolume(SliceStore& store,
                                                           const LiveSessions& sessions,
                                                           std::int64_t sessionId) {
    if (auto session = store.session(sessionId); !session) {
        return tl::unexpected(session.error());
    }
    const SessionProcessor* processor = sessions.find(sessionId);
    auto snapshot = processor != nullptr ? processor->snapshot() : nullptr;
    if (!snapshot) {
        return fail(ErrorCode::FailedPrecondition,
                    "session {}: no volume yet (no slice has been processed)", sessionId);
    }
    return snapshot;
}

}  // namespace microvol::daemon
