#include "pipeline/core/error.h"

namespace microvol {

std::string_view errorCodeName(ErrorCode code) {
    switch (code) {
        case ErrorCode::InvalidArgument:
            return "invalid_argument";
        case ErrorCode::NotFound:
            return "not_found";
        case ErrorCode::AlreadyExists:
            return "already_exists";
        case ErrorCode::OutOfRange:
            return "out_of_range";
        case ErrorCode::FailedPrecondition:
            return "failed_precondition";
        case ErrorCode::ResourceExhausted:
            return "resource_exhausted";
        case ErrorCode::NoSpace:
            return "no_space";
        case ErrorCode::Unavailable:
            return "unavailable";
        case ErrorCode::Timeout:
            return "timeout";
        case ErrorCode::DataLoss:
            return "data_loss";
        case ErrorCode::Io:
            return "io";
        case ErrorCode::Unimplemented:
            return "unimplemented";
        case ErrorCode::PermissionDenied:
            return "permission_denied";
        case ErrorCode::Cancelled:
            return "cancelled";
        case ErrorCode::Internal:
            return "internal";
    }
    return "unknown";
}

Error Error::withContext(std::string_view context) const {
    return Error(code_, fmt::format("{}: {}", context, message_));
}

}  // namespace microvol
