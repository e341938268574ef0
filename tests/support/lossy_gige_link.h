#pragma once

// A lossy network link in front of a GigE Vision camera, for testing packet resends. A FAKE,
// named as such: Debian's arv-fake-gv-camera-0.8 (Aravis 0.8.26) answers no PACKET_RESEND
// command, and its own loss option (-r) drops packets before they could be kept for a resend, so
// with it alone a lost packet is lost for good. The link stands between that real camera and a
// real client (Aravis's resend logic, microvol's driver): the client opens the camera at the
// link's address (a second loopback address), the link forwards GVCP both ways, points the
// camera's stream channel at itself, drops a share of the stream's payload packets on the way to
// the client and answers the client's PACKET_RESEND commands from the packets it forwarded — what
// a camera with a resend buffer behind a lossy cable does.
//
// Contract: one client at a time; GVSP with standard (16-bit) block ids, as that camera sends.

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>

namespace microvol::testing {

class LossyGigELink {
  public:
    struct Options {
        std::string cameraAddress = "127.0.0.1";  // where the real camera answers GVCP
        std::string linkAddress = "127.0.0.2";    // where the client opens it
        double payloadLossRatio = 0.02;           // share of payload packets dropped
        std::uint32_t seed = 1;                   // the drops are a fixed pseudo-random sequence
        // Resend requests for blocks (frames) whose id is a multiple of this are ignored, as by a
        // camera whose resend buffer was already overwritten; 0: every request is answered.
        int refuseResendEvery = 0;
    };
    struct Stats {
        std::uint64_t payloadForwarded = 0;
        std::uint64_t payloadDropped = 0;
        std::uint64_t resendRequests = 0;
        std::uint64_t packetsResent = 0;
        std::uint64_t resendsRefused = 0;  // requests ignored by refuseResendEvery
    };

    explicit LossyGigELink(Options options);
    ~LossyGigELink();
    LossyGigELink(const LossyGigELink&) = delete;
    LossyGigELink& operator=(const LossyGigELink&) = delete;

    // Empty when the link is listening, else why it is not (e.g. the address cannot be bound).
    const std::string& unavailableReason() const { return unavailable_; }
    Stats stats() const;

  private:
    void run();

    Options options_;
    std::string unavailable_;
    int control_ = -1;   // linkAddress:3956, the client's GVCP
    int upstream_ = -1;  // the link's GVCP to the camera
    int streamIn_ = -1;  // where the camera is told to send GVSP
    std::atomic<bool> stop_{false};
    mutable std::mutex statsMutex_;
    Stats stats_;
    std::thread thread_;
};

}  // namespace microvol::testing
