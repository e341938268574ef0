#include "daemon/app/app.h"

#include <signal.h>
#include <sys/stat.h>

#include <filesystem>
#include <optional>
#include <string>

#include <fmt/core.h>
#include <grpcpp/grpcpp.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "daemon/config/daemon_config.h"
#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/remote_access.h"
#include "daemon/session/event_bus.h"
#include "daemon/session/live_sessions.h"
#include "daemon/session/session_capture.h"
#include "daemon/session/work_pool.h"
#include "daemon/store/slice_store.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxUnixPath = 107;  // sockaddr_un.sun_path less the terminator
// Capture threads: one grab per camera at a time anyway; two let two sessions capture at once.
constexpr int kCaptureThreads = 2;

}  // namespace

int runDaemon(int argc, char** argv) {
    CLI::App app{"microvold: serial-section capture, processing and rendering service"};
    std::string configFile;
    std::optional<std::string> dataDirOption;
    std::optional<std::string> socketOption;
    std::optional<std::string> logLevelOption;
    bool checkOnly = false;
    app.add_option("--config", configFile,
                   "YAML configuration (config/microvold.yaml documents it)");
    app.add_option("--data-dir", dataDirOption, "Catalog and slice files (overrides data_dir)");
    app.add_option("--socket", socketOption, "Unix socket path (overrides socket)");
    app.add_option("--log-level", logLevelOption,
                   "trace|debug|info|warn|error|off (overrides log_level)");
    app.add_flag("--check-config", checkOnly, "Validate the configuration, print it, and exit");
    CLI11_PARSE(app, argc, argv);

    DaemonConfig config;
    if (!configFile.empty()) {
        auto loaded = loadConfig(configFile);
        if (!loaded) {
            fmt::print(stderr, "microvold: {}\n", loaded.error().message());
            return 2;
        }
        config = *loaded;
    }
    config.dataDir = dataDirOption.value_or(config.dataDir);
    config.socket = socketOption.value_or(config.socket);
    config.logLevel = logLevelOption.value_or(config.logLevel);
    if (config.dataDir.empty()) {
        fmt::print(stderr,
                   "microvold: no data directory: give --data-dir or data_dir in --config\n");
        return 2;
    }
    const std::string dataDir = config.dataDir;
    std::string socketPath = config.socket;
    const std::string logLevel = config.logLevel;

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
    if (checkOnly) {
        fmt::print("{}\n", nlohmann::json{{"data_dir", dataDir},
                                          {"socket", socketPath},
                                          {"log_level", logLevel},
                                          {"render_threads", config.renderThreads},
                                          {"render_backlog", config.renderBacklog},
                                          {"capture_backlog", config.captureBacklog},
                                          {"processing_queue", config.processingQueue},
                                          {"tcp_listen", config.tcpListen}}
                               .dump());
        return 0;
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
    // Start-up order: store, events, live sessions (resuming stored slices), work pools, then
    // the server; teardown runs in reverse (members of this scope), so nothing outlives what it
    // borrows.
    EventBus events;
    LiveSessions sessions(**store, events, static_cast<std::size_t>(config.processingQueue));
    if (auto ok = sessions.resume(); !ok) {
        fmt::print(stderr, "microvold: resuming stored slices: {}\n", ok.error().message());
        return 1;
    }
    SessionCapture capture(**store, sessions, events);
    // The pools outlive the server (declared before it): Shutdown waits for the calls whose
    // work they hold, and they outlive nothing they use.
    WorkPool captures("capture", kCaptureThreads, static_cast<std::size_t>(config.captureBacklog));
    WorkPool renders("render", config.renderThreads,
                     static_cast<std::size_t>(config.renderBacklog));
    MicrovolService service(
        {**store, sessions, events, captures, renders, capture, fs::absolute(dataDir).string()});
    std::error_code ec;
    fs::remove(socketPath, ec);  // a stale socket of a previous run
    grpc::ServerBuilder builder;
    builder.AddListeningPort("unix:" + socketPath, grpc::InsecureServerCredentials());
    int tcpPort = 0;
    if (!config.tcpListen.empty()) {
        auto tokens = loadTokenFile(config.tokenFile);
        if (!tokens) {
            fmt::print(stderr, "microvold: {}\n", tokens.error().message());
            return 2;
        }
        auto credentials = remoteCredentials(config.tlsCert, config.tlsKey, std::move(*tokens));
        if (!credentials) {
            fmt::print(stderr, "microvold: {}\n", credentials.error().message());
            return 2;
        }
        builder.AddListeningPort(config.tcpListen, *credentials, &tcpPort);
    }
    builder.RegisterService(&service);
    builder.SetMaxReceiveMessageSize(64 << 20);
    std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
    if (!server) {
        fmt::print(stderr, "microvold: cannot listen on unix:{}\n", socketPath);
        return 1;
    }
    ::chmod(socketPath.c_str(), 0660);  // the socket's permissions are its access control
    logger->info("listening on unix:{} (data in {})", socketPath, dataDir);
    if (!config.tcpListen.empty()) {
        if (tcpPort == 0) {
            fmt::print(stderr, "microvold: cannot listen on {}\n", config.tcpListen);
            return 1;
        }
        logger->info("listening on {} with TLS and tokens (port {})", config.tcpListen, tcpPort);
    }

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
