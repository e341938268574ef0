#pragma once

// What every RPC file of the service shares: store records <-> API messages, and the two ways a
// unary call ends (at once, or after work on a pool).

#include <functional>
#include <string>

#include <grpcpp/grpcpp.h>
#include <opencv2/core.hpp>

#include "daemon/session/work_pool.h"

#include "daemon/api/session_messages.h"
#include "daemon/store/slice_store.h"
#include "microvol/v1/microvol.pb.h"

namespace microvol::daemon {

void toProto(const SliceRecord& record, v1::Slice* out);

// Finishes a unary call at once with `status` and returns its reactor.
grpc::ServerUnaryReactor* finishWith(grpc::CallbackServerContext* context,
                                     const grpc::Status& status);

// Runs `work` on `pool` and finishes the call with its result (the request and response stay
// valid until then); RESOURCE_EXHAUSTED naming the pool when its backlog is full.
grpc::ServerUnaryReactor* runOnPool(grpc::CallbackServerContext* context, WorkPool& pool,
                                    std::function<Status()> work);

}  // namespace microvol::daemon
