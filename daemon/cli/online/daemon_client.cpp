#include "daemon/cli/online/daemon_client.h"

#include <unistd.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"

namespace microvol::cli {

namespace {
constexpr std::string_view kDefaultSocket = "/run/microvol/microvold.sock";
}  // namespace

// Who this client is, for the daemon's one-capturing-client-per-session rule.
std::string& clientOption() {
    static std::string client = [] {
        const char* user = std::getenv("USER");
        char host[256] = {};
        ::gethostname(host, sizeof host - 1);
        return fmt::format("{}@{}", user != nullptr ? user : "user", host);
    }();
    return client;
}

std::string& socketOption() {
    static std::string socket(kDefaultSocket);
    return socket;
}

namespace {

// Remote access (--address): the TLS listener, a token and the CA that signed the daemon.
struct RemoteOptions {
    std::string address;
    std::string tokenFile;
    std::string ca;
    std::string token;  // read from tokenFile by checkRemoteOptions
    std::string caPem;
};
RemoteOptions& remote() {
    static RemoteOptions options;
    return options;
}

std::string target() {
    return remote().address.empty() ? "unix:" + socketOption() : remote().address;
}

Result<std::string> readTrimmed(const std::string& file, std::string_view what) {
    std::ifstream in(file);
    if (!in) {
        return fail(ErrorCode::NotFound, "{}: cannot read the {}", file, what);
    }
    std::ostringstream text;
    text << in.rdbuf();
    std::string value = text.str();
    while (!value.empty() && std::isspace(static_cast<unsigned char>(value.back())) != 0) {
        value.pop_back();
    }
    return value;
}

}  // namespace

void addSocketOption(CLI::App& app) {
    app.add_option("--socket", socketOption(), "microvold's Unix socket")->capture_default_str();
    app.add_option("--client", clientOption(),
                   "This client's name (one client captures into a session at a time)")
        ->capture_default_str();
    app.add_option("--address", remote().address,
                   "HOST:PORT of microvold's TLS listener instead of the Unix socket");
    app.add_option("--token-file", remote().tokenFile,
                   "With --address: a file holding the bearer token");
    app.add_option("--ca", remote().ca,
                   "With --address: PEM of the CA that signed microvold's certificate "
                   "(default: the system's)");
}

Status checkRemoteOptions() {
    RemoteOptions& r = remote();
    if (r.address.empty()) {
        if (!r.tokenFile.empty() || !r.ca.empty()) {
            return fail(ErrorCode::InvalidArgument, "--token-file and --ca need --address");
        }
        return {};
    }
    if (r.tokenFile.empty()) {
        return fail(ErrorCode::InvalidArgument,
                    "--address needs --token-file: microvold's TCP listener takes only calls "
                    "with a token");
    }
    auto token = readTrimmed(r.tokenFile, "token file");
    if (!token) {
        return tl::unexpected(token.error());
    }
    r.token = *token;
    if (!r.ca.empty()) {
        auto pem = readTrimmed(r.ca, "CA certificate");
        if (!pem) {
            return tl::unexpected(pem.error());
        }
        r.caPem = *pem + "\n";
    }
    return {};
}

std::unique_ptr<v1::Microvol::Stub> connect() {
    if (remote().address.empty()) {
        return v1::Microvol::NewStub(
            grpc::CreateChannel("unix:" + socketOption(), grpc::InsecureChannelCredentials()));
    }
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = remote().caPem;
    return v1::Microvol::NewStub(grpc::CreateChannel(remote().address, grpc::SslCredentials(tls)));
}

int reportStatus(std::string_view command, const grpc::Status& status) {
    const std::string message =
        status.error_code() == grpc::StatusCode::UNAVAILABLE
            ? fmt::format("cannot reach microvold at {} ({})", target(), status.error_message())
            : status.error_message();
    fmt::print(stderr, "microvol {}: {}\n", command, message);
    return kExitFailure;
}

std::unique_ptr<grpc::ClientContext> contextWithDeadline(std::chrono::seconds timeout) {
    auto context = std::make_unique<grpc::ClientContext>();
    if (timeout.count() > 0) {
        context->set_deadline(std::chrono::system_clock::now() + timeout);
    }
    context->AddMetadata("microvol-client", clientOption());
    if (!remote().token.empty()) {
        context->AddMetadata("authorization", "Bearer " + remote().token);
    }
    return context;
}

nlohmann::json sliceJson(const v1::Slice& s) {
    return {{"id", s.id()},
            {"session", s.session_id()},
            {"index", s.index()},
            {"thickness_um", s.thickness_um()},
            {"thickness_source", s.thickness_source()},
            {"pixel_size_um", s.pixel_size_um()},
            {"pixel_size_source", s.pixel_size_source()},
            {"camera", s.camera()},
            {"bit_depth", s.bit_depth()},
            {"sequence", s.sequence()},
            {"status", s.status()},
            {"excluded", s.excluded()},
            {"zones_source", s.zones_source()},
            {"notes", s.notes()},
            {"file", s.file()}};
}

}  // namespace microvol::cli
