#include "daemon/rpc/remote_access.h"

#include "daemon/config/token_hash.h"

#include <openssl/crypto.h>

#include <array>
#include <fstream>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <grpcpp/security/auth_metadata_processor.h>

namespace microvol::daemon {

namespace {

constexpr std::string_view kBearer = "Bearer ";

// What a viewer may call: reading, rendering, and exports streamed to the caller.
const std::set<std::string, std::less<>> kViewerMethods{
    "GetServerInfo",       "ListSessions", "GetSession",      "ListCameras",
    "ListSlices",          "GetSlice",     "GetRegistration", "BlinkSlices",
    "PreviewSegmentation", "Render",       "Export",          "WatchEvents",
};

Result<std::string> readFile(const std::filesystem::path& file, std::string_view what) {
    std::ifstream in(file, std::ios::binary);
    if (!in) {
        return fail(ErrorCode::NotFound, "{}: cannot read the {}", file.string(), what);
    }
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

class TokenCheck final : public grpc::AuthMetadataProcessor {
  public:
    explicit TokenCheck(std::shared_ptr<const TokenTable> tokens) : tokens_(std::move(tokens)) {}

    bool IsBlocking() const override { return false; }  // a hash and a table lookup

    // The header stays in the call's metadata (not consumed): the service names the caller from
    // it, since this context is the connection's and would not tell two tokens on it apart.
    grpc::Status Process(const InputMetadata& metadata, grpc::AuthContext*, OutputMetadata*,
                         OutputMetadata*) override {
        const auto header = metadata.find("authorization");
        if (header == metadata.end() ||
            !std::string_view(header->second.data(), header->second.size()).starts_with(kBearer)) {
            return {grpc::StatusCode::UNAUTHENTICATED,
                    "microvold: a bearer token is required (metadata 'authorization: Bearer "
                    "<token>')"};
        }
        const TokenEntry* match =
            tokens_->match(std::string_view(header->second.data(), header->second.size()));
        if (match == nullptr) {
            return {grpc::StatusCode::UNAUTHENTICATED, "microvold: unknown token"};
        }
        const auto path = metadata.find(":path");
        const std::string method = path == metadata.end()
                                       ? std::string()
                                       : std::string(path->second.data(), path->second.size());
        if (requiredRole(method) == Role::Operator && match->role != Role::Operator) {
            return {grpc::StatusCode::PERMISSION_DENIED,
                    fmt::format("microvold: token '{}' ({}) may not call {}: it needs the "
                                "operator role",
                                match->name, roleName(match->role),
                                method.substr(method.rfind('/') + 1))};
        }
        return grpc::Status::OK;
    }

  private:
    const std::shared_ptr<const TokenTable> tokens_;
};

}  // namespace

TokenTable::TokenTable(std::vector<TokenEntry> tokens) : tokens_(std::move(tokens)) {}

const TokenEntry* TokenTable::match(std::string_view authorization) const {
    if (!authorization.starts_with(kBearer)) {
        return nullptr;
    }
    const std::string hash = sha256Hex(std::string(authorization.substr(kBearer.size())));
    const TokenEntry* match = nullptr;
    for (const auto& entry : tokens_) {
        // Constant time: the comparison does not tell how much of a guess was right.
        if (entry.sha256.size() == hash.size() &&
            CRYPTO_memcmp(entry.sha256.data(), hash.data(), hash.size()) == 0) {
            match = &entry;
        }
    }
    return match;
}

Role requiredRole(std::string_view method) {
    const std::string_view name = method.substr(method.rfind('/') + 1);
    return kViewerMethods.count(name) != 0 ? Role::Viewer : Role::Operator;
}

Result<std::shared_ptr<grpc::ServerCredentials>> remoteCredentials(
    const std::filesystem::path& certificate, const std::filesystem::path& key,
    std::shared_ptr<const TokenTable> tokens) {
    auto chain = readFile(certificate, "TLS certificate");
    if (!chain) {
        return tl::unexpected(chain.error());
    }
    auto privateKey = readFile(key, "TLS key");
    if (!privateKey) {
        return tl::unexpected(privateKey.error());
    }
    grpc::SslServerCredentialsOptions options;
    options.pem_key_cert_pairs.push_back({*privateKey, *chain});
    auto credentials = grpc::SslServerCredentials(options);
    credentials->SetAuthMetadataProcessor(std::make_shared<TokenCheck>(std::move(tokens)));
    return credentials;
}

}  // namespace microvol::daemon
