#include "daemon/rpc/status.h"

namespace microvol::daemon {

grpc::Status toGrpcStatus(const Error& error) {
    grpc::StatusCode code = grpc::StatusCode::INTERNAL;
    switch (error.code()) {
        case ErrorCode::InvalidArgument:
            code = grpc::StatusCode::INVALID_ARGUMENT;
            break;
        case ErrorCode::NotFound:
            code = grpc::StatusCode::NOT_FOUND;
            break;
        case ErrorCode::AlreadyExists:
            code = grpc::StatusCode::ALREADY_EXISTS;
            break;
        case ErrorCode::OutOfRange:
            code = grpc::StatusCode::OUT_OF_RANGE;
            break;
        case ErrorCode::FailedPrecondition:
            code = grpc::StatusCode::FAILED_PRECONDITION;
            break;
        case ErrorCode::ResourceExhausted:
        case ErrorCode::NoSpace:
            code = grpc::StatusCode::RESOURCE_EXHAUSTED;
            break;
        case ErrorCode::Unavailable:
            code = grpc::StatusCode::UNAVAILABLE;
            break;
        case ErrorCode::Timeout:
            code = grpc::StatusCode::DEADLINE_EXCEEDED;
            break;
        case ErrorCode::DataLoss:
            code = grpc::StatusCode::DATA_LOSS;
            break;
        case ErrorCode::Io:
            code = grpc::StatusCode::INTERNAL;
            break;
        case ErrorCode::Unimplemented:
            code = grpc::StatusCode::UNIMPLEMENTED;
            break;
        case ErrorCode::PermissionDenied:
            code = grpc::StatusCode::PERMISSION_DENIED;
            break;
        case ErrorCode::Cancelled:
            code = grpc::StatusCode::CANCELLED;
            break;
        case ErrorCode::Internal:
            code = grpc::StatusCode::INTERNAL;
            break;
    }
    return grpc::Status(code, error.message());
}

}  // namespace microvol::daemon
