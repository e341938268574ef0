#pragma once

// The real microvold as a child process of a test: started on a data directory (its socket
// inside it), ready once its gRPC channel connects, SIGKILLed when the object goes (a crash)
// unless stop() sent SIGTERM first.

#include <poll.h>
#include <signal.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "microvol/v1/microvol.grpc.pb.h"

namespace microvol::testing {

// Where a test daemon's clients may point it (microvold's --replay-root and --export-root):
// by default the repo's test data and the test's own scratch tree (the top directory of
// `dataDir` under the temporary directory), so tests replay and export where they create files;
// DaemonRoots::kDaemonDefaults passes none, leaving microvold's own defaults (<data>/replay,
// <data>/exports).
enum class DaemonRoots { kTestTree, kDaemonDefaults };

inline std::filesystem::path scratchTop(const std::filesystem::path& dir) {
    const auto temp = std::filesystem::temp_directory_path();
    const auto relative = std::filesystem::absolute(dir).lexically_relative(temp);
    if (relative.empty() || *relative.begin() == "..") {
        return std::filesystem::absolute(dir);
    }
    return temp / *relative.begin();
}

class Daemon {
  public:
    // `config`: a microvold.yaml to start with (its data_dir is overridden by `dataDir`).
    explicit Daemon(const std::filesystem::path& dataDir, const std::filesystem::path& config = {},
                    DaemonRoots roots = DaemonRoots::kTestTree)
        : socket_((dataDir / "microvold.sock").string()) {
        std::vector<std::string> args{MICROVOLD, "--data-dir", dataDir.string(), "--log-level",
                                      "warn"};
        if (!config.empty()) {
            args.insert(args.end(), {"--config", config.string()});
        }
        if (roots == DaemonRoots::kTestTree) {
            const std::string top = scratchTop(dataDir).string();
            const std::string testData =
                std::filesystem::path(MICROVOL_SAMPLE_SERIES).parent_path().parent_path().string();
            args.insert(args.end(),
                        {"--replay-root", top, "--replay-root", testData, "--export-root", top});
        }
        pid_ = ::fork();
        if (pid_ == 0) {
            std::vector<char*> argv;
            for (auto& arg : args) {
                argv.push_back(arg.data());
            }
            argv.push_back(nullptr);
            ::execv(MICROVOLD, argv.data());
            ::_exit(127);
        }
        channel_ = grpc::CreateChannel("unix:" + socket_, grpc::InsecureChannelCredentials());
        // Ready when the channel connects (bounded wait, no fixed sleep).
        ready_ =
            channel_->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(20));
        stub_ = v1::Microvol::NewStub(channel_);
    }
    Daemon(const Daemon&) = delete;
    Daemon& operator=(const Daemon&) = delete;
    ~Daemon() {
        if (pid_ > 0) {
            ::kill(pid_, SIGKILL);
            ::waitpid(pid_, nullptr, 0);
        }
    }
    bool ready() const { return ready_; }
    pid_t pid() const { return pid_; }
    const std::string& socket() const { return socket_; }
    v1::Microvol::Stub& stub() { return *stub_; }

    // SIGKILL now: a crash at whatever the daemon is doing.
    void kill() {
        if (pid_ <= 0) {
            return;  // already stopped (kill(0) would signal the test's own process group)
        }
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
        pid_ = 0;
    }

    // SIGTERM, then the exit status: -1 when it did not exit normally, kStopTimedOut when it
    // had not exited after `limit` (then it is SIGKILLed: a daemon that hangs fails its test
    // instead of stalling the suite).
    static constexpr int kStopTimedOut = -2;
    int stop(std::chrono::seconds limit = std::chrono::seconds(60)) {
        ::kill(pid_, SIGTERM);
        // The process as a file descriptor that becomes readable when it exits (Linux 5.3).
        const int exited = static_cast<int>(::syscall(SYS_pidfd_open, pid_, 0));
        bool timedOut = false;
        if (exited >= 0) {
            pollfd wait{exited, POLLIN, 0};
            timedOut = ::poll(&wait, 1, static_cast<int>(limit.count() * 1000)) == 0;
            ::close(exited);
        }
        if (timedOut) {
            ::kill(pid_, SIGKILL);
        }
        int status = 0;
        ::waitpid(pid_, &status, 0);
        pid_ = 0;
        if (timedOut) {
            return kStopTimedOut;
        }
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    }

  private:
    std::string socket_;
    pid_t pid_ = 0;
    std::shared_ptr<grpc::Channel> channel_;
    std::unique_ptr<v1::Microvol::Stub> stub_;
    bool ready_ = false;
};

// A client context with a deadline, for unary calls.
inline std::unique_ptr<grpc::ClientContext> context(
    std::chrono::seconds timeout = std::chrono::seconds(10)) {
    auto c = std::make_unique<grpc::ClientContext>();
    c->set_deadline(std::chrono::system_clock::now() + timeout);
    return c;
}

// Streams an Export from the daemon into `file` (within 120 s), showing each chunk to `onChunk`
// (a test's checks on its version or level); the call's status, with the file closed.
inline grpc::Status exportToFile(v1::Microvol::Stub& stub, const v1::ExportRequest& request,
                                 const std::filesystem::path& file,
                                 const std::function<void(const v1::ExportChunk&)>& onChunk = {}) {
    const auto call = context(std::chrono::seconds(120));  // outlives the stream
    auto reader = stub.Export(call.get(), request);
    std::ofstream out(file, std::ios::binary);
    v1::ExportChunk chunk;
    while (reader->Read(&chunk)) {
        out << chunk.data();
        if (onChunk) {
            onChunk(chunk);
        }
    }
    return reader->Finish();
}

// The OME-TIFF export of a session into `file`.
inline grpc::Status exportToFile(v1::Microvol::Stub& stub, std::int64_t session,
                                 const std::filesystem::path& file) {
    v1::ExportRequest request;
    request.set_session_id(session);
    return exportToFile(stub, request, file);
}

}  // namespace microvol::testing
