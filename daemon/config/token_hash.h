#pragma once

// Remote access tokens (daemon/rpc/remote_access.h): how they are made and stored. The daemon's
// token file holds only SHA-256 hashes; the token itself stays with the client.

#include <string>
#include <string_view>

namespace microvol::daemon {

// Lower-case hex SHA-256 of `text`.
std::string sha256Hex(std::string_view text);

// A new random token: 32 bytes from the kernel's random source, as 64 hex digits.
std::string newToken();

}  // namespace microvol::daemon
