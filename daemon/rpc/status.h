#pragma once

// microvol Error -> gRPC status, 1:1 by code, the message unchanged.

#include <grpcpp/support/status.h>

#include "pipeline/core/error.h"

namespace microvol::daemon {

grpc::Status toGrpcStatus(const Error& error);

}  // namespace microvol::daemon
