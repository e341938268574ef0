#include "daemon/app/app.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <fmt/core.h>
#include <grpc/grpc.h>
#include <grpcpp/grpcpp.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "daemon/app/data_dir_lock.h"
#include "daemon/app/service_manager.h"
#include "daemon/config/daemon_config.h"
#include "daemon/config/path_roots.h"
#include "daemon/rpc/calls_in_flight.h"
#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/remote_access.h"
#include "daemon/rpc/unix_listener.h"
#include "daemon/session/event_bus.h"
#include "daemon/session/live_sessions.h"
#include "daemon/session/session_capture.h"
#include "daemon/session/work_pool.h"
#include "daemon/store/slice_store.h"
#include "daemon/web/web_gateway.h"
#include "microvol/version.h"
#include "pipeline/core/logging.h"

namespace microvol::daemon {

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kMaxUnixPath = 107;  // sockaddr_un.sun_path less the terminator
// Capture threads: one grab per camera at a time anyway; two let two sessions capture at once.
constexpr int kCaptureThreads = 2;
// Edits waiting for the edit thread: beyond, RESOURCE_EXHAUSTED (a client retries); each is a
// catalog write and at most the start of a rebuild, so a queue this long is seconds of work.
constexpr std::size_t kEditBacklog = 64;

// Files and directories the daemon creates: never world-readable, whatever umask it was started
// with (slices are patients' tissue). The socket is 0660 (UnixListener).
constexpr mode_t kDaemonUmask = 0027;

}  // namespace

int runDaemon(int argc, char** argv) {
    CLI::App app{"microvold: serial-section capture, processing and rendering service"};
    app.set_version_flag("--version", fmt::format("microvold {}", kVersion));
    std::string configFile;
    std::optional<std::string> dataDirOption;
    std::optional<std::string> socketOption;
    std::optional<std::string> logLevelOption;
    std::vector<std::string> exportRootOptions;
    std::vector<std::string> replayRootOptions;
    bool checkOnly = false;
    app.add_option("--config", configFile,
                   "YAML configuration (config/microvold.yaml documents it)");
    app.add_option("--data-dir", dataDirOption, "Catalog and slice files (overrides data_dir)");
    app.add_option("--socket", socketOption, "Unix socket path (overrides socket)");
    app.add_option("--log-level", logLevelOption,
                   "trace|debug|info|warn|error|off (overrides log_level)");
    app.add_option("--export-root", exportRootOptions,
                   "Where ExportZarr may write; repeatable (overrides export_roots)");
    app.add_option("--replay-root", replayRootOptions,
                   "Where replay cameras may read; repeatable (overrides replay_roots)");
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
    for (auto& [options, roots, fallback] :
         {std::tuple{&exportRootOptions, &config.exportRoots, "exports"},
          std::tuple{&replayRootOptions, &config.replayRoots, "replay"}}) {
        if (!options->empty()) {
            *roots = *options;
        }
        if (roots->empty()) {
            roots->push_back((fs::absolute(config.dataDir) / fallback).string());
        }
        for (const auto& root : *roots) {
            if (!fs::path(root).is_absolute()) {
                fmt::print(stderr, "microvold: root '{}' must be an absolute directory\n", root);
                return 2;
            }
        }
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
                                          {"render_max_gigasamples", config.renderMaxGigasamples},
                                          {"mesh_max_mbytes", config.meshMaxMbytes},
                                          {"volume_memory_mbytes", config.volumeMemoryMbytes},
                                          {"tcp_listen", config.tcpListen},
                                          {"web_listen", config.webListen},
                                          {"web_public_zarr", config.webPublicZarr},
                                          {"export_roots", config.exportRoots},
                                          {"replay_roots", config.replayRoots}}
                               .dump());
        return 0;
    }

    // Signals are taken synchronously on this thread: block them before any thread starts.
    sigset_t stopSignals;
    sigemptyset(&stopSignals);
    sigaddset(&stopSignals, SIGTERM);
    sigaddset(&stopSignals, SIGINT);
    pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);

    ::umask(kDaemonUmask);
    // The lock first: a second daemon on the same data stops here, before it touches the store
    // or the first one's socket.
    auto lock = DataDirLock::acquire(dataDir);
    if (!lock) {
        fmt::print(stderr, "microvold: {}\n", lock.error().message());
        return 1;
    }
    auto store = SliceStore::open(dataDir);
    if (!store) {
        fmt::print(stderr, "microvold: {}\n", store.error().message());
        return 1;
    }
    // What a daemon that died left of its exports goes before any export can start.
    ExportJournal journal(fs::absolute(dataDir));
    auto recovered = journal.recover();
    if (!recovered) {
        fmt::print(stderr, "microvold: {}\n", recovered.error().message());
        return 1;
    }
    for (const auto& path : *recovered) {
        logger->info("removed {} (left by an export that did not finish)", path.string());
    }
    // Start-up order: store, events, live sessions (resuming stored slices), work pools, then
    // the server; teardown runs in reverse (members of this scope), so nothing outlives what it
    // borrows.
    std::error_code ec;
    EventBus events;
    // The live volumes' memory budget: configured, or a quarter of the memory the process may take
    // (the machine's, or its control group's limit).
    VolumeMemory volumeMemory(config.volumeMemoryMbytes > 0
                                  ? static_cast<std::uint64_t>(config.volumeMemoryMbytes) << 20
                                  : defaultVolumeMemoryBytes());
    logger->info("live volumes: {} MiB of memory, beyond that a coarser resolution",
                 volumeMemory.budget() >> 20);
    LiveSessions sessions(**store, events, static_cast<std::size_t>(config.processingQueue),
                          &volumeMemory);
    if (auto ok = sessions.resume(); !ok) {
        fmt::print(stderr, "microvold: resuming stored slices: {}\n", ok.error().message());
        return 1;
    }
    // What clients may name on this host (path_roots.h); the default roots exist from the start.
    for (const auto* roots : {&config.exportRoots, &config.replayRoots}) {
        for (const auto& root : *roots) {
            fs::create_directories(root, ec);
        }
    }
    const PathRoots exportRoots({config.exportRoots.begin(), config.exportRoots.end()});
    const PathRoots replayRoots({config.replayRoots.begin(), config.replayRoots.end()});
    SessionCapture capture(**store, sessions, events, replayRoots);
    // OME-Zarr stores Render draws (a batch's reconstruction), in the live volumes' budget.
    StoreVolumes stores(&volumeMemory);
    // The pools outlive the server (declared before it): Shutdown waits for the calls whose
    // work they hold, and they outlive nothing they use.
    WorkPool captures("capture", kCaptureThreads, static_cast<std::size_t>(config.captureBacklog));
    WorkPool renders("render", config.renderThreads,
                     static_cast<std::size_t>(config.renderBacklog));
    // Edits on their own thread: never queued behind renders, applied one after another.
    WorkPool edits("edit", 1, kEditBacklog);
    // The socket before the service (which asks it who its callers are); created with mode 0660.
    auto local = UnixListener::bind(socketPath);
    if (!local) {
        fmt::print(stderr, "microvold: {}\n", local.error().message());
        return 1;
    }
    std::shared_ptr<const TokenTable> tokens;
    if (!config.tcpListen.empty() || !config.webListen.empty()) {
        auto entries = loadTokenFile(config.tokenFile);
        if (!entries) {
            fmt::print(stderr, "microvold: {}\n", entries.error().message());
            return 2;
        }
        tokens = std::make_shared<const TokenTable>(std::move(*entries));
    }
    MicrovolService service({**store, sessions, events, captures, renders, edits,
                             static_cast<std::uint64_t>(config.renderMaxGigasamples) * 1000000000u,
                             static_cast<std::uint64_t>(config.meshMaxMbytes) << 20, capture,
                             journal, **local, tokens, fs::absolute(dataDir).string(), exportRoots,
                             stores, replayRoots});
    CallsInFlight calls;          // before the server: its interceptors count into it
    grpc::ServerBuilder builder;  // the Unix socket's connections come from UnixListener
    {
        std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>>
            counting;
        counting.push_back(calls.interceptorFactory());
        builder.experimental().SetInterceptorCreators(std::move(counting));
    }
    int tcpPort = 0;
    if (!config.tcpListen.empty()) {
        auto credentials = remoteCredentials(config.tlsCert, config.tlsKey, tokens);
        if (!credentials) {
            fmt::print(stderr, "microvold: {}\n", credentials.error().message());
            return 2;
        }
        builder.AddListeningPort(config.tcpListen, *credentials, &tcpPort);
    }
    builder.RegisterService(&service);
    builder.SetMaxReceiveMessageSize(64 << 20);
    // One reference to the gRPC library that is never given back, so that destroying the server
    // at exit does not run grpc_shutdown: that joins gRPC's executor threads, and one of them
    // may sit in a poll with a deadline up to 10 s away (gRPC 1.51; seen in 2 of 16 stops here),
    // which broke the 3 s stop. Every call has ended by then; the process exit ends those threads.
    grpc_init();
    std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
    if (!server) {
        fmt::print(stderr, "microvold: cannot start the gRPC server\n");
        return 1;
    }
    // The browser interface, on an in-process channel to this server: listening before the
    // Unix socket accepts, so a client that reached the socket finds the page too.
    std::unique_ptr<WebGateway> web;
    if (!config.webListen.empty()) {
        grpc::ChannelArguments arguments;
        arguments.SetMaxReceiveMessageSize(-1);  // the daemon's own replies
        WebGatewayOptions options{config.webHost, config.webPort, config.tlsCert, config.tlsKey};
        options.zarrRoots = &exportRoots;
        options.publicZarr = config.webPublicZarr;
        auto started = WebGateway::start(options, server->InProcessChannel(arguments), tokens);
        if (!started) {
            fmt::print(stderr, "microvold: {}\n", started.error().message());
            return 1;
        }
        web = std::move(*started);
        logger->info("web interface on {}://{}:{}/", config.tlsCert.empty() ? "http" : "https",
                     config.webHost, web->port());
    }
    (*local)->start(*server);
    logger->info("listening on unix:{} (data in {})", socketPath, dataDir);
    if (!config.tcpListen.empty()) {
        if (tcpPort == 0) {
            fmt::print(stderr, "microvold: cannot listen on {}\n", config.tcpListen);
            return 1;
        }
        logger->info("listening on {} with TLS and tokens (port {})", config.tcpListen, tcpPort);
    }
    notifyServiceManager("READY=1");  // systemd (Type=notify) starts what is ordered after us

    int signal = 0;
    sigwait(&stopSignals, &signal);
    logger->info("signal {}: stopping", signal);
    notifyServiceManager("STOPPING=1");
    // No new connections; in-flight calls get two seconds to finish, then they are cancelled.
    constexpr auto kGrace = std::chrono::seconds(2);
    (*local)->stop();
    if (web) {
        web->stop();  // its streams end first (CANCELLED): they are calls on this server
    }
    // Then the API's streams end and renders stop, so Shutdown's deadline is rarely waited out.
    service.beginStop();
    std::thread shutdown([&] { server->Shutdown(std::chrono::system_clock::now() + kGrace); });
    // Shutdown would also wait its deadline out for connections that carry no call (a client
    // that stays connected): once no call is left, they are closed.
    if (calls.waitUntilNone(std::chrono::steady_clock::now() + kGrace)) {
        grpc_server_cancel_all_calls(server->c_server());
    }
    shutdown.join();
    server->Wait();
    logger->info("stopped");
    return 0;
}

}  // namespace microvol::daemon
