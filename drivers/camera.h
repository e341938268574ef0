#pragma once

// The camera interface every driver implements (DESIGN.md, libcamera-style). Camera's public
// methods are non-virtual and own the state machine; backends fill in the protected *Device
// hooks. State machine:
//
//     Opened --configure--> Configured --start--> Running --stop--> Configured
//        any state --(device lost)--> Unavailable   (reopen through the driver to recover)
//
// configure() is allowed in Opened and Configured; start() only in Configured; stop() in any
// state and idempotent (stop without start is fine); grab() only while Running. Threads: one
// thread drives a Camera (all methods); stats() may be read from any thread.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/pixel_format.h"

namespace microvol::drivers {

enum class CameraState { Opened, Configured, Running, Unavailable };
std::string_view cameraStateName(CameraState state);

// Requested capture settings. validate() adjusts what the device cannot do to the nearest it can.
struct CameraConfig {
    PixelFormat format = PixelFormat::Mono8;
    int width = 0;  // 0 = the device's full size
    int height = 0;
    double frameRate = 0.0;   // frames/s; 0 = as fast as the device goes
    double exposureUs = 0.0;  // 0 = device default / automatic
    double gainDb = 0.0;
    // Software trigger: the camera waits for trigger() before each frame (the microtome
    // workflow: cut, mount, trigger); off = free-running.
    bool softwareTrigger = false;

    bool operator==(const CameraConfig&) const = default;
};

// libcamera's negotiation: Valid as given, Adjusted (the config now holds what will be used), or
// Invalid (nothing close is possible).
enum class ConfigStatus { Valid, Adjusted, Invalid };

struct CameraInfo {
    std::string uri;  // how to open it again, e.g. "replay:/data/series?fps=5"
    std::string model;
    std::string serial;
    std::vector<PixelFormat> formats;
    // What the source delivers without conversion (replay: the files' format; a camera: its
    // current PixelFormat): the format to use when the user asks for none.
    PixelFormat nativeFormat = PixelFormat::Mono8;
    int maxWidth = 0;
    int maxHeight = 0;
};

struct CaptureCounters {
    std::uint64_t delivered = 0;     // frames handed out by grab()
    std::uint64_t sequenceGaps = 0;  // frames the device numbered but never delivered
    std::uint64_t errors = 0;        // grabs that failed (corrupt frame, timeout, device lost)
    // Network cameras (GigE Vision): stream packets recovered by a resend request, and packets
    // still missing when their frame was given up. 0 for other transports.
    std::uint64_t packetsResent = 0;
    std::uint64_t packetsMissing = 0;
};

class Camera {
  public:
    virtual ~Camera() = default;
    Camera(const Camera&) = delete;
    Camera& operator=(const Camera&) = delete;

    const CameraInfo& info() const { return info_; }
    CameraState state() const { return state_; }

    ConfigStatus validate(CameraConfig& config) const;
    // Validates (Adjusted is accepted; the adjusted values are what `config()` returns) and
    // applies. Errors: FailedPrecondition in the wrong state, InvalidArgument when Invalid.
    Status configure(const CameraConfig& config);
    const CameraConfig& config() const { return config_; }
    Status start();
    void stop();
    // The next frame, waiting up to `timeout`. Errors: Timeout (nothing arrived; the camera keeps
    // running), DataLoss (a corrupt frame; keeps running), Unavailable (the device is gone; the
    // camera moves to Unavailable), FailedPrecondition (not running).
    Result<Frame> grab(std::chrono::milliseconds timeout);
    // A frame for looking (focus, framing), not for keeping, with grab()'s errors: a camera
    // streams, so it is the next frame (which a grab then no longer gets); a replay shows the
    // file its next grab delivers without taking it. Not counted as delivered.
    Result<Frame> preview(std::chrono::milliseconds timeout);
    // The sequence number of the last frame grab() or preview() handed out, nullopt before one.
    std::optional<std::uint64_t> lastSequence() const;
    // With softwareTrigger: asks for one frame. FailedPrecondition unless Running in that mode.
    Status trigger();
    CaptureCounters counters() const;

  protected:
    explicit Camera(CameraInfo info) : info_(std::move(info)) {}

    virtual ConfigStatus validateDevice(CameraConfig& config) const = 0;
    virtual Status configureDevice(const CameraConfig& config) = 0;
    virtual Status startDevice() = 0;
    virtual void stopDevice() = 0;
    virtual Result<Frame> grabDevice(std::chrono::milliseconds timeout) = 0;
    virtual Status triggerDevice() = 0;
    // preview()'s frame; default: the next frame of the stream.
    virtual Result<Frame> previewDevice(std::chrono::milliseconds timeout) {
        return grabDevice(timeout);
    }
    // Adds what only the device knows (packet statistics) to the counters; default: nothing.
    virtual void addDeviceCounters(CaptureCounters&) const {}

  private:
    // Counts a frame from grabDevice (`kept`) or previewDevice, or its error.
    Result<Frame> account(Result<Frame> frame, bool kept);
    CameraInfo info_;
    CameraState state_ = CameraState::Opened;
    CameraConfig config_;
    std::optional<std::uint64_t> lastSequence_;
    mutable std::mutex countersMutex_;
    CaptureCounters counters_;
};

class Driver {
  public:
    virtual ~Driver() = default;
    virtual std::string_view name() const = 0;  // the URI scheme: "replay", "v4l2", ...
    // Cameras this backend can see now (replay sees none: it needs a path).
    virtual std::vector<CameraInfo> enumerate() const = 0;
    // `target` is the URI without "<scheme>:". Errors: NotFound, InvalidArgument, Unavailable.
    virtual Result<std::unique_ptr<Camera>> open(std::string_view target) const = 0;
};

}  // namespace microvol::drivers
