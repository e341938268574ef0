#include "daemon/cli/daemon_client.h"

#include <unistd.h>

#include <cstdlib>

#include <fmt/core.h>

#include "daemon/cli/commands.h"
#include "daemon/cli/report.h"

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

void addSocketOption(CLI::App& app) {
    app.add_option("--socket", socketOption(), "microvold's Unix socket")->capture_default_str();
    app.add_option("--client", clientOption(),
                   "This client's name (one client captures into a session at a time)")
        ->capture_default_str();
}

std::unique_ptr<v1::Microvol::Stub> connect() {
    return v1::Microvol::NewStub(
        grpc::CreateChannel("unix:" + socketOption(), grpc::InsecureChannelCredentials()));
}

int reportStatus(std::string_view command, const grpc::Status& status) {
    const std::string message = status.error_code() == grpc::StatusCode::UNAVAILABLE
                                    ? fmt::format("cannot reach microvold at unix:{} ({})",
                                                  socketOption(), status.error_message())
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
    return context;
}

nlohmann::json sliceJson(const v1::Slice& s) {
    return {{"id", s.id()},
            {"session", s.session_id()},
            {"index", s.index()},
            {"thickness_um", s.thickness_um()},
            {"pixel_size_um", s.pixel_size_um()},
            {"camera", s.camera()},
            {"bit_depth", s.bit_depth()},
            {"sequence", s.sequence()},
            {"status", s.status()},
            {"excluded", s.excluded()},
            {"notes", s.notes()},
            {"file", s.file()}};
}

}  // namespace microvol::cli
