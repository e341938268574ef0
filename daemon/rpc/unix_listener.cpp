#include "daemon/rpc/unix_listener.h"

#include <fcntl.h>
#include <poll.h>
#include <pwd.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <system_error>

#include <fmt/format.h>
#include <grpcpp/server.h>
#include <grpcpp/server_posix.h>

#include "pipeline/core/logging.h"

namespace microvol::daemon {

namespace fs = std::filesystem;

namespace {

// The socket's mode is 0660: bind() creates it under this umask.
constexpr mode_t kSocketUmask = 0117;

sockaddr_un addressOf(const fs::path& path) {
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    path.string().copy(address.sun_path, sizeof address.sun_path - 1);
    return address;
}

// Whether a process accepts connections on the socket at `path` (then it is not stale).
bool socketInUse(const fs::path& path) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return false;
    }
    const sockaddr_un address = addressOf(path);
    const bool accepted =
        ::connect(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
    ::close(fd);
    return accepted;
}

std::string userName(uid_t uid) {
    std::array<char, 1024> buffer{};
    passwd entry{};
    passwd* found = nullptr;
    if (::getpwuid_r(uid, &entry, buffer.data(), buffer.size(), &found) == 0 && found != nullptr) {
        return found->pw_name;
    }
    return std::to_string(uid);
}

}  // namespace

Result<std::unique_ptr<UnixListener>> UnixListener::bind(const fs::path& path) {
    if (path.string().size() >= sizeof(sockaddr_un::sun_path)) {
        return fail(ErrorCode::InvalidArgument, "socket {}: the path is longer than {} bytes",
                    path.string(), sizeof(sockaddr_un::sun_path) - 1);
    }
    if (socketInUse(path)) {
        return fail(ErrorCode::AlreadyExists, "socket {} is in use by another process",
                    path.string());
    }
    std::error_code ec;
    fs::remove(path, ec);  // a stale socket of a previous run
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (fd < 0) {
        return fail(ErrorCode::Io, "socket {}: {}", path.string(),
                    std::generic_category().message(errno));
    }
    const sockaddr_un address = addressOf(path);
    const mode_t previous = ::umask(kSocketUmask);
    const int bound = ::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address);
    const int bindError = errno;
    ::umask(previous);
    if (bound != 0 || ::listen(fd, SOMAXCONN) != 0) {
        const int error = bound != 0 ? bindError : errno;
        ::close(fd);
        return fail(ErrorCode::Io, "cannot listen on unix:{}: {}", path.string(),
                    std::generic_category().message(error));
    }
    const int wake = ::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
    if (wake < 0) {
        ::close(fd);
        return fail(ErrorCode::Io, "socket {}: eventfd: {}", path.string(),
                    std::generic_category().message(errno));
    }
    return std::unique_ptr<UnixListener>(new UnixListener(path, fd, wake));
}

UnixListener::UnixListener(fs::path path, int listenFd, int wakeFd)
    : path_(std::move(path)), listenFd_(listenFd), wakeFd_(wakeFd) {}

UnixListener::~UnixListener() {
    stop();
    ::close(listenFd_);
    ::close(wakeFd_);
    std::error_code ec;
    fs::remove(path_, ec);
}

void UnixListener::start(grpc::Server& server) {
    thread_ = std::thread([this, &server] { acceptLoop(server); });
}

void UnixListener::stop() {
    if (!thread_.joinable()) {
        return;
    }
    const std::uint64_t one = 1;
    (void)::write(wakeFd_, &one, sizeof one);
    thread_.join();
}

void UnixListener::acceptLoop(grpc::Server& server) {
    std::array<pollfd, 2> fds{pollfd{listenFd_, POLLIN, 0}, pollfd{wakeFd_, POLLIN, 0}};
    while (true) {
        if (::poll(fds.data(), fds.size(), -1) < 0) {
            if (errno == EINTR) {
                continue;
            }
            log::get("daemon")->error("socket {}: poll: {}", path_.string(),
                                      std::generic_category().message(errno));
            return;
        }
        if ((fds[1].revents & POLLIN) != 0) {
            return;
        }
        const int fd = ::accept4(listenFd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
        if (fd < 0) {
            continue;  // EAGAIN (another wake-up took it), ECONNABORTED, EMFILE: try again
        }
        ucred credentials{};
        socklen_t length = sizeof credentials;
        if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &credentials, &length) != 0) {
            ::close(fd);  // no credentials, no connection
            continue;
        }
        {
            // Before gRPC sees the connection: its first call finds its peer.
            std::lock_guard lock(mutex_);
            peers_[fmt::format("fd:{}", fd)] =
                PeerCredentials{credentials.uid, userName(credentials.uid)};
        }
        grpc::AddInsecureChannelFromFd(&server, fd);  // the server owns the fd from here
    }
}

std::optional<PeerCredentials> UnixListener::peerOf(const std::string& grpcPeer) const {
    std::lock_guard lock(mutex_);
    const auto it = peers_.find(grpcPeer);
    return it == peers_.end() ? std::nullopt : std::optional(it->second);
}

}  // namespace microvol::daemon
