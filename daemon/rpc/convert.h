#pragma once

// Store records -> API messages, and the one-line finish of a unary call: shared by every RPC
// file of the service.

#include <grpcpp/grpcpp.h>

#include "daemon/store/slice_store.h"
#include "microvol/v1/microvol.pb.h"

namespace microvol::daemon {

void toProto(const SliceRecord& record, v1::Slice* out);

// Finishes a unary call at once with `status` and returns its reactor.
grpc::ServerUnaryReactor* finishWith(grpc::CallbackServerContext* context,
                                     const grpc::Status& status);

}  // namespace microvol::daemon
