#pragma once

// The daemon's Unix socket, accepted here instead of by gRPC so that every connection's peer is
// known from the kernel (SO_PEERCRED: the uid of the process that connected), not from what the
// client says about itself. Each accepted connection is handed to the gRPC server
// (AddInsecureChannelFromFd), which then names the calls on it "fd:N" (ServerContext::peer);
// peerOf maps that name back to the credentials read at accept.

#include <sys/types.h>

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "pipeline/core/error.h"

namespace grpc {
class Server;
}

namespace microvol::daemon {

struct PeerCredentials {
    uid_t uid = 0;
    std::string user;  // the uid's login name, or the number when it has none
};

class UnixListener {
  public:
    // Creates the socket at `path` with mode 0660 from the start (bind under umask 0117) and
    // listens. A socket file no process serves is removed first. Errors: AlreadyExists (another
    // process serves `path`), Io.
    static Result<std::unique_ptr<UnixListener>> bind(const std::filesystem::path& path);
    // Stops accepting and removes the socket file.
    ~UnixListener();
    UnixListener(const UnixListener&) = delete;
    UnixListener& operator=(const UnixListener&) = delete;

    // Accepts connections into `server` (already started) until stop().
    void start(grpc::Server& server);
    // Stops accepting; connections already handed over stay with the server. Idempotent.
    void stop();

    // The credentials of the connection a call came on (its ServerContext::peer()); nullopt for
    // calls that did not come through this socket.
    std::optional<PeerCredentials> peerOf(const std::string& grpcPeer) const;

  private:
    UnixListener(std::filesystem::path path, int listenFd, int wakeFd);
    void acceptLoop(grpc::Server& server);

    const std::filesystem::path path_;
    const int listenFd_;
    const int wakeFd_;  // an eventfd that ends the accept loop
    std::thread thread_;
    mutable std::mutex mutex_;                      // guards peers_
    std::map<std::string, PeerCredentials> peers_;  // by "fd:N"; a reused fd number overwrites
};

}  // namespace microvol::daemon
