#pragma once

// A thin, owning wrapper over one V4L2 video-capture node: the file descriptor, EINTR-safe ioctls
// and the queries the camera needs (capabilities, formats, frame sizes and intervals, integer
// controls). No state beyond the descriptor; every call reports errno in its error message.
// ENODEV (the device was unplugged or its driver unbound) is always ErrorCode::Unavailable.

#include <linux/videodev2.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::drivers::v4l2 {

// "YUYV", "MJPG", "GREY" ...; unprintable codes as hex.
std::string fourccName(std::uint32_t fourcc);
// The inverse, for URI options; exactly four characters.
Result<std::uint32_t> parseFourcc(std::string_view name);

struct FrameSize {
    int width = 0;
    int height = 0;
};

struct IntegerControl {
    std::int32_t minimum = 0;
    std::int32_t maximum = 0;
    std::int32_t step = 1;
};

class Device {
  public:
    // Opens `path` non-blocking (grab polls) and checks that it is a streaming capture node.
    // Errors: NotFound (no such file), Unavailable (permission or busy: the message says which),
    // InvalidArgument (not a V4L2 capture device).
    static Result<Device> open(const std::string& path);

    Device(Device&& other) noexcept;
    Device& operator=(Device&& other) noexcept;
    Device(const Device&) = delete;
    Device& operator=(const Device&) = delete;
    ~Device();

    int fd() const { return fd_; }
    const std::string& path() const { return path_; }
    const v4l2_capability& capability() const { return capability_; }

    // ioctl retried on EINTR; on failure an Error naming `what` and errno.
    Status control(unsigned long request, void* argument, const char* what) const;
    // The same for non-blocking requests: false when the device said EAGAIN (nothing ready).
    Result<bool> tryControl(unsigned long request, void* argument, const char* what) const;

    // Formats the device offers natively (VIDIOC_ENUM_FMT).
    std::vector<std::uint32_t> formats() const;
    // The largest frame size offered for `fourcc` (ENUM_FRAMESIZES; falls back to TRY_FMT with
    // a huge request for drivers that do not enumerate).
    FrameSize largestSize(std::uint32_t fourcc) const;
    // Frame intervals offered for a format and size, as frames per second, fastest first; empty
    // when the driver does not enumerate them.
    std::vector<double> frameRates(std::uint32_t fourcc, FrameSize size) const;
    // An integer control's range, or nullopt when the device has none (or it is disabled).
    std::optional<IntegerControl> integerControl(std::uint32_t id) const;
    Status setControl(std::uint32_t id, std::int32_t value) const;

  private:
    Device(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}

    int fd_ = -1;
    std::string path_;
    v4l2_capability capability_{};
};

}  // namespace microvol::drivers::v4l2
