#pragma once

// A request to stop a long operation: polled between its units of work (a render tile, a plane
// of an export, a slab of a mesh), from any of the operation's threads. An empty check never
// cancels. Once it answers true the operation stops and fails with Cancelled, leaving nothing
// half-written behind (each operation's contract says what it removes).

#include <functional>
#include <string_view>

#include "pipeline/core/error.h"

namespace microvol {

using CancelCheck = std::function<bool()>;

// Cancelled "WHAT: cancelled" when `cancelled` says so, else success.
inline Status checkCancelled(const CancelCheck& cancelled, std::string_view what) {
    if (cancelled && cancelled()) {
        return fail(ErrorCode::Cancelled, "{}: cancelled", what);
    }
    return {};
}

}  // namespace microvol
