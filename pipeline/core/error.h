#pragma once

// Errors are values (DESIGN.md rule 7): every fallible function returns Result<T>. The codes are
// chosen to map 1:1 onto gRPC status codes in daemon/rpc/, and messages name the object and the
// rule that was broken ("slice 12: thickness must be > 0 µm, got -3").

#include <string>
#include <string_view>
#include <utility>

#include <fmt/format.h>
#include <tl/expected.hpp>

namespace microvol {

enum class ErrorCode {
    InvalidArgument,     // the caller passed a value that breaks a documented rule
    NotFound,            // a named object (file, slice, session, camera) does not exist
    AlreadyExists,       // creating something that is already there
    OutOfRange,          // an index or coordinate outside the valid span
    FailedPrecondition,  // the call is valid, but not in the object's current state
    ResourceExhausted,   // a size or count limit was exceeded, or a queue is full
    NoSpace,             // the file system is full; retrying once space is freed may succeed
    Unavailable,         // a device or peer went away; retrying later may succeed
    Timeout,             // nothing arrived before a deadline
    DataLoss,            // stored or received data is corrupt or truncated
    Io,                  // the operating system refused a read or write
    Unimplemented,       // the feature is not built in or not supported by this backend
    PermissionDenied,    // the caller may not do this (e.g. a path outside the allowed roots)
    Cancelled,           // the operation was stopped on request
    Internal,            // a bug in microvol; the message says where
};

// Stable lower-case name of a code, e.g. "invalid_argument".
std::string_view errorCodeName(ErrorCode code);

class Error {
  public:
    Error(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}

    ErrorCode code() const { return code_; }
    const std::string& message() const { return message_; }

    // Returns a copy whose message is "<context>: <message>", for adding the name of the
    // enclosing object as an error travels outward.
    Error withContext(std::string_view context) const;

  private:
    ErrorCode code_;
    std::string message_;
};

template <typename T>
using Result = tl::expected<T, Error>;
using Status = Result<void>;

// Builds an unexpected Error with a fmt-formatted message; `return fail(ErrorCode::NotFound,
// "slice {}: not found", index);` reads like the message it produces.
template <typename... Args>
tl::unexpected<Error> fail(ErrorCode code, fmt::format_string<Args...> format, Args&&... args) {
    return tl::unexpected<Error>(Error(code, fmt::format(format, std::forward<Args>(args)...)));
}

}  // namespace microvol
