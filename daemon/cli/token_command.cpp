// `microvol token`: a new remote access token and the entry for microvold's token file (which
// holds only the hash).

#include <memory>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/config/token_hash.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::cli {

namespace {

struct TokenOptions {
    std::string name;
    std::string role = "viewer";
    std::string output;  // where the token goes (mode 0600); empty: stdout
};

int runToken(const TokenOptions& o) {
    if (o.role != "viewer" && o.role != "operator") {
        fmt::print(stderr, "microvol token: role must be viewer or operator, got '{}'\n", o.role);
        return kExitFailure;
    }
    const std::string token = daemon::newToken();
    const std::string entry = fmt::format("  - name: {}\n    role: {}\n    sha256: {}\n", o.name,
                                          o.role, daemon::sha256Hex(token));
    if (o.output.empty()) {
        fmt::print(
            "token (give it to the client; it is not stored anywhere else):\n{}\n\n"
            "entry for microvold's token_file, under 'tokens:':\n{}",
            token, entry);
        return kExitOk;
    }
    // A new private file renamed into place: an existing file's looser mode is not kept.
    if (auto ok = pipeline::writeTextFile(o.output, token + "\n", pipeline::kPrivateFile); !ok) {
        fmt::print(stderr, "microvol token: {}\n", ok.error().message());
        return kExitFailure;
    }
    fmt::print("{}", entry);
    return kExitOk;
}

}  // namespace

Command addTokenCommand(CLI::App& app) {
    auto o = std::make_shared<TokenOptions>();
    CLI::App* sub =
        app.add_subcommand("token", "Make a remote access token and its token-file entry");
    sub->add_option("--name", o->name, "Who or what the token is for")->required();
    sub->add_option("--role", o->role, "viewer (list, render, export) or operator")
        ->capture_default_str();
    sub->add_option("-o,--output", o->output,
                    "Write the token to this file (mode 0600) and print only the entry")
        ->check(outputPath());
    return Command{sub, [o] { return runToken(*o); }};
}

}  // namespace microvol::cli
