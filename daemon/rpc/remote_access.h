#pragma once

// Remote access: the API on a TCP address, only over TLS and only with a bearer token. Tokens
// live in a YAML file as SHA-256 hashes, each with a name and a role:
//     tokens:
//       - name: render-node-1
//         role: viewer          # lists, renders, exports (streamed to the client)
//         sha256: 3f1c...       # hex SHA-256 of the token (`microvol token` makes both)
// `operator` may also capture, change sessions and slices, and write on the daemon's host
// (ExportZarr). A call without a token or with an unknown one is UNAUTHENTICATED; a viewer's
// call that needs an operator is PERMISSION_DENIED. The Unix socket is not affected: its file
// permissions are its access control.

#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include <grpcpp/security/server_credentials.h>

#include "daemon/config/token_file.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

// The role an RPC needs over TCP; `method` is the gRPC path ("/microvol.v1.Microvol/Render")
// or the bare name. Unknown methods need an operator.
Role requiredRole(std::string_view method);

// Who a bearer token is.
class TokenTable {
  public:
    explicit TokenTable(std::vector<TokenEntry> tokens);
    // The entry of the token in `authorization` (the header's value, "Bearer <token>"); nullptr
    // for an unknown token or another scheme. Constant-time in the token's value.
    const TokenEntry* match(std::string_view authorization) const;

  private:
    std::vector<TokenEntry> tokens_;
};

// TLS server credentials from PEM files, with the token check attached.
Result<std::shared_ptr<grpc::ServerCredentials>> remoteCredentials(
    const std::filesystem::path& certificate, const std::filesystem::path& key,
    std::shared_ptr<const TokenTable> tokens);

}  // namespace microvol::daemon
