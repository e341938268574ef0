#include "tests/support/lossy_gige_link.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <deque>
#include <map>
#include <optional>
#include <random>
#include <utility>
#include <vector>

namespace microvol::testing {
namespace {

// GigE Vision 2.x, the parts the link touches (all fields big-endian).
constexpr std::uint16_t kGvcpPort = 3956;
constexpr std::uint16_t kPacketResendCmd = 0x0040;
constexpr std::uint16_t kWriteRegisterCmd = 0x0082;
constexpr std::uint16_t kWriteMemoryCmd = 0x0086;
constexpr std::uint32_t kStreamChannelPort = 0x0d00;         // SCP0: host port, low 16 bits
constexpr std::uint32_t kStreamChannelDestination = 0x0d18;  // SCDA0: host IPv4 address
constexpr std::size_t kGvcpHeader = 8;
constexpr std::size_t kGvspHeader = 8;
constexpr std::uint8_t kGvspPayload = 3;  // content type of a data packet (1 leader, 2 trailer)
constexpr std::size_t kBlocksKept = 32;   // the link's resend buffer, in frames

std::uint32_t readU32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) |
           p[3];
}
std::uint16_t readU16(const std::uint8_t* p) {
    return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

sockaddr_in socketAddress(const std::string& address, std::uint16_t port) {
    sockaddr_in result{};
    result.sin_family = AF_INET;
    result.sin_port = htons(port);
    ::inet_pton(AF_INET, address.c_str(), &result.sin_addr);
    return result;
}

// A UDP socket bound to address:port (0: any port), or -1.
int boundSocket(const std::string& address, std::uint16_t port) {
    const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd < 0) {
        return -1;
    }
    // Room for a few full frames: the link must not be where packets get lost. Beyond
    // net.core.rmem_max (often 208 KiB) only root may go (SO_RCVBUFFORCE).
    const int size = 32 << 20;
    if (::setsockopt(fd, SOL_SOCKET, SO_RCVBUFFORCE, &size, sizeof size) != 0) {
        ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &size, sizeof size);
    }
    const sockaddr_in local = socketAddress(address, port);
    if (::bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
        ::close(fd);
        return -1;
    }
    return fd;
}

std::uint16_t localPort(int fd) {
    sockaddr_in local{};
    socklen_t length = sizeof local;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&local), &length);
    return ntohs(local.sin_port);
}

void sendTo(int fd, const std::uint8_t* data, std::size_t size, const sockaddr_in& to) {
    ::sendto(fd, data, size, 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
}

// Where the client asked the camera to stream to, learnt from its writes to SCP0/SCDA0, which the
// link rewrites to point at itself.
struct StreamRedirect {
    std::array<std::uint8_t, 4> linkAddress{};
    std::uint16_t linkPort = 0;
    sockaddr_in client{};

    // Rewrites the 4-byte big-endian register value at `value` if `address` is one of the two.
    void rewrite(std::uint32_t address, std::uint8_t* value) {
        if (address == kStreamChannelDestination) {
            std::memcpy(&client.sin_addr, value, 4);
            client.sin_family = AF_INET;
            std::memcpy(value, linkAddress.data(), 4);
        } else if (address == kStreamChannelPort) {
            client.sin_port = htons(readU16(value + 2));
            value[2] = static_cast<std::uint8_t>(linkPort >> 8);
            value[3] = static_cast<std::uint8_t>(linkPort & 0xff);
        }
    }

    // A GVCP command on its way to the camera: WRITEREG (address, value pairs) and WRITEMEM
    // (an address, then bytes) may set the stream channel's destination.
    void rewriteCommand(std::vector<std::uint8_t>& packet) {
        if (packet.size() < kGvcpHeader) {
            return;
        }
        const std::uint16_t command = readU16(&packet[2]);
        std::uint8_t* body = packet.data() + kGvcpHeader;
        const std::size_t length = packet.size() - kGvcpHeader;
        if (command == kWriteRegisterCmd) {
            for (std::size_t at = 0; at + 8 <= length; at += 8) {
                rewrite(readU32(body + at), body + at + 4);
            }
        } else if (command == kWriteMemoryCmd && length >= 8) {
            const std::uint32_t base = readU32(body);
            for (std::size_t at = 4; at + 4 <= length; at += 4) {
                rewrite(base + static_cast<std::uint32_t>(at - 4), body + at);
            }
        }
    }
};

}  // namespace

LossyGigELink::LossyGigELink(Options options) : options_(std::move(options)) {
    control_ = boundSocket(options_.linkAddress, kGvcpPort);
    upstream_ = boundSocket(options_.linkAddress, 0);
    streamIn_ = boundSocket(options_.linkAddress, 0);
    if (control_ < 0 || upstream_ < 0 || streamIn_ < 0) {
        unavailable_ = "the lossy GigE link cannot bind UDP sockets on " + options_.linkAddress +
                       " (port " + std::to_string(kGvcpPort) + "): " + std::strerror(errno);
        return;
    }
    thread_ = std::thread([this] { run(); });
}

LossyGigELink::~LossyGigELink() {
    stop_ = true;
    if (thread_.joinable()) {
        thread_.join();
    }
    for (const int fd : {control_, upstream_, streamIn_}) {
        if (fd >= 0) {
            ::close(fd);
        }
    }
}

LossyGigELink::Stats LossyGigELink::stats() const {
    std::lock_guard lock(statsMutex_);
    return stats_;
}

void LossyGigELink::run() {
    const sockaddr_in camera = socketAddress(options_.cameraAddress, kGvcpPort);
    StreamRedirect redirect;
    redirect.linkPort = localPort(streamIn_);
    ::inet_pton(AF_INET, options_.linkAddress.c_str(), redirect.linkAddress.data());
    // The client may check where stream packets come from (Aravis's packet-socket filter: the
    // camera's address and its source port, GevSCSP, read from the camera): the link sends them
    // from its own address on the camera's source port, bound when the first packet shows it.
    int streamOut = -1;
    std::map<std::uint16_t, sockaddr_in> pendingReplies;  // GVCP request id → who asked
    std::map<std::uint16_t, std::map<std::uint32_t, std::vector<std::uint8_t>>> sent;
    std::deque<std::uint16_t> sentOrder;
    std::mt19937 random(options_.seed);
    std::bernoulli_distribution drop(options_.payloadLossRatio);
    std::vector<std::uint8_t> buffer(65536);

    const auto receive = [&](int fd, sockaddr_in& from) -> std::vector<std::uint8_t> {
        socklen_t length = sizeof from;
        const ssize_t n = ::recvfrom(fd, buffer.data(), buffer.size(), 0,
                                     reinterpret_cast<sockaddr*>(&from), &length);
        return n > 0 ? std::vector<std::uint8_t>(buffer.begin(), buffer.begin() + n)
                     : std::vector<std::uint8_t>{};
    };
    const auto answerResend = [&](const std::vector<std::uint8_t>& packet) {
        if (packet.size() < kGvcpHeader + 12) {
            return;
        }
        const auto block = static_cast<std::uint16_t>(readU32(&packet[kGvcpHeader]) & 0xffff);
        const std::uint32_t first = readU32(&packet[kGvcpHeader + 4]) & 0xffffff;
        const std::uint32_t last = readU32(&packet[kGvcpHeader + 8]) & 0xffffff;
        std::lock_guard lock(statsMutex_);
        ++stats_.resendRequests;
        if (options_.refuseResendEvery > 0 && block % options_.refuseResendEvery == 0) {
            ++stats_.resendsRefused;
            return;
        }
        const auto found = sent.find(block);
        if (found == sent.end() || streamOut < 0) {
            return;
        }
        for (auto it = found->second.lower_bound(first);
             it != found->second.end() && it->first <= last; ++it) {
            sendTo(streamOut, it->second.data(), it->second.size(), redirect.client);
            ++stats_.packetsResent;
        }
    };
    const auto forwardStream = [&](std::vector<std::uint8_t> packet, const sockaddr_in& from) {
        if (streamOut < 0) {
            streamOut = boundSocket(options_.linkAddress, ntohs(from.sin_port));
            if (streamOut < 0) {
                streamOut = streamIn_;  // then a client filtering on the port sees nothing
            }
        }
        if (packet.size() < kGvspHeader || (packet[4] & 0x80) != 0) {
            sendTo(streamOut, packet.data(), packet.size(), redirect.client);
            return;  // not GVSP with a standard id (a test packet, say): passed on untouched
        }
        const std::uint16_t block = readU16(&packet[2]);
        const std::uint8_t content = packet[4] & 0x7f;
        const std::uint32_t packetId = readU32(&packet[4]) & 0xffffff;
        if (!sent.contains(block)) {
            sentOrder.push_back(block);
            if (sentOrder.size() > kBlocksKept) {
                sent.erase(sentOrder.front());
                sentOrder.pop_front();
            }
        }
        auto& kept = sent[block][packetId];
        kept = std::move(packet);
        if (content == kGvspPayload) {
            std::lock_guard lock(statsMutex_);
            if (drop(random)) {
                ++stats_.payloadDropped;
                return;
            }
            ++stats_.payloadForwarded;
        }
        sendTo(streamOut, kept.data(), kept.size(), redirect.client);
    };

    std::array<pollfd, 3> fds{pollfd{control_, POLLIN, 0}, pollfd{upstream_, POLLIN, 0},
                              pollfd{streamIn_, POLLIN, 0}};
    while (!stop_) {
        if (::poll(fds.data(), fds.size(), 50) <= 0) {
            continue;
        }
        sockaddr_in from{};
        if ((fds[0].revents & POLLIN) != 0) {  // client → camera
            auto packet = receive(control_, from);
            if (packet.size() >= kGvcpHeader) {
                if (readU16(&packet[2]) == kPacketResendCmd) {
                    answerResend(packet);  // no acknowledge: the answer is the packets
                } else {
                    pendingReplies[readU16(&packet[6])] = from;
                    redirect.rewriteCommand(packet);
                    sendTo(upstream_, packet.data(), packet.size(), camera);
                }
            }
        }
        if ((fds[1].revents & POLLIN) != 0) {  // camera → client
            const auto packet = receive(upstream_, from);
            if (packet.size() >= kGvcpHeader) {
                const auto asker = pendingReplies.find(readU16(&packet[6]));
                if (asker != pendingReplies.end()) {  // kept: a PENDING_ACK has a sequel
                    sendTo(control_, packet.data(), packet.size(), asker->second);
                }
            }
        }
        if ((fds[2].revents & POLLIN) != 0) {  // the camera's stream
            auto packet = receive(streamIn_, from);
            if (!packet.empty() && redirect.client.sin_port != 0) {
                forwardStream(std::move(packet), from);
            }
        }
    }
    if (streamOut >= 0 && streamOut != streamIn_) {
        ::close(streamOut);
    }
}

}  // namespace microvol::testing
