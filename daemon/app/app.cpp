#include "daemon/app/app.h"

#include <signal.h>
#include <sys/stat.h>

#include <filesystem>
#include <string>

#include <fmt/core.h>
#include <grpcpp/grpcpp.h>
#include <CLI/CLI.hpp>

#include "daemon/rpc/microvol_service.h"
#include "daemon/store/slice_store.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxUnixPath = 107;  // sockaddr_un.sun_path less the terminator

}  // namespace

int runDaemon(int argc, char** argv) {
    CLI::App app{"microvold: serial-section capture, processing and rendering service"};
    std::string dataDir;
    std::string socketPath;
    std::string logLevel = "info";
    app.add_option("--data-dir", dataDir, "Catalog and slice files live here")->required();
    app.add_option("--socket", socketPath, "Unix socket path (default: <data-dir>/microvold.sock)");
    app.add_option("--log-level", logLevel, "trace|debug|info|warn|error|off")
        ->capture_default_str();
    CLI11_PARSE(app, argc, argv);

    auto logger = log::get("daemon");
    if (auto ok = log::setLevel(logLevel); !ok) {
        fmt::print(stderr, "microvold: {}\n", ok.error().message());
        return 2;
    }
    if (socketPath.empty()) {
        socketPath = (fs::path(dataDir) / "microvold.sock").string();
    }
    if (socketPath.size() > kMaxUnixPath) {
        fmt::print(stderr, "microvold: socket path must be at most {} bytes, got {}\n",
                   kMaxUnixPath, socketPath.size());
        return 2;
    }

    // Signals are taken synchronously on this thread: block them before any thread starts.
    sigset_t stopSignals;
    sigemptyset(&stopSignals);
    sigaddset(&stopSignals, SIGTERM);
    sigaddset(&stopSignals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);

    auto store = SliceStore::open(dataDir);
    if (!store) {
        fmt::print(stderr, "microvold: {}\n", store.error().message());
        return 1;
    }
    MicrovolService service(**store, fs::absolute(dataDir).string());
    std::error_code ec;
    fs::remove(socketPath, ec);  // a stale socket of a previous run
    grpc::ServerBuilder builder;
    builder.AddListeningPort("unix:" + socketPath, grpc::InsecureServerCredentials());
    builder.RegisterService(&service);
    builder.SetMaxReceiveMessageSize(64 << 20);
    std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
    if (!server) {
        fmt::print(stderr, "microvold: cannot listen on unix:{}\n", socketPath);
        return 1;
    }
    ::chmod(socketPath.c_str(), 0660);  // the socket's permissions are its access control
    logger->info("listening on unix:{} (data in {})", socketPath, dataDir);

    int signal = 0;
    sigwait(&stopSignals, &signal);
    logger->info("signal {}: stopping", signal);
    // In-flight calls get two seconds to finish; then they are cancelled.
    server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
    server->Wait();
    fs::remove(socketPath, ec);
    logger->info("stopped");
    return 0;
}

}  // namespace microvol::daemon
