#pragma once

// The real microvold as a child process of a test: started on a data directory (its socket
// inside it), ready once its gRPC channel connects, SIGKILLed when the object goes (a crash)
// unless stop() sent SIGTERM first.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "microvol/v1/microvol.grpc.pb.h"

namespace microvol::testing {

class Daemon {
  public:
    // `config`: a microvold.yaml to start with (its data_dir is overridden by `dataDir`).
    explicit Daemon(const std::filesystem::path& dataDir, const std::filesystem::path& config = {})
        : socket_((dataDir / "microvold.sock").string()) {
        pid_ = ::fork();
        if (pid_ == 0) {
            if (config.empty()) {
                ::execl(MICROVOLD, MICROVOLD, "--data-dir", dataDir.c_str(), "--log-level", "warn",
                        static_cast<char*>(nullptr));
            } else {
                ::execl(MICROVOLD, MICROVOLD, "--config", config.c_str(), "--data-dir",
                        dataDir.c_str(), "--log-level", "warn", static_cast<char*>(nullptr));
            }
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
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, nullptr, 0);
        pid_ = 0;
    }

    // SIGTERM, then the exit status.
    int stop() {
        ::kill(pid_, SIGTERM);
        int status = 0;
        ::waitpid(pid_, &status, 0);
        pid_ = 0;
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

}  // namespace microvol::testing
