#pragma once

// The remote-access token file (daemon/rpc/remote_access.h): a YAML list of hashed tokens, each
// with a name and a role:
//     tokens:
//       - name: render-node-1
//         role: viewer          # or operator
//         sha256: 3f1c...       # hex SHA-256 of the token (`microvol token` makes both)
// Strict: every entry needs the three keys as plain strings, a known role and a 64-digit
// lower-case hex hash; a file without tokens is an error.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::daemon {

enum class Role { Viewer, Operator };
std::string_view roleName(Role role);

struct TokenEntry {
    std::string name;
    Role role = Role::Viewer;
    std::string sha256;  // lower-case hex
};

// Errors name `source` (the file) and the entry.
Result<std::vector<TokenEntry>> parseTokenFile(const std::string& text, const std::string& source);
Result<std::vector<TokenEntry>> loadTokenFile(const std::filesystem::path& file);

}  // namespace microvol::daemon
