#pragma once

// A Frame is one image as a camera delivered it: pixels plus the camera-side facts that travel
// with them (sequence number, timestamp, significant bits). It owns its pixels; copies are deep,
// moves are cheap. Rows are tightly packed (stride == width * bytesPerPixel).

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"
#include "pipeline/core/pixel_format.h"

namespace microvol {

class Frame {
  public:
    // Creates a zero-filled frame. Width and height must be in [1, kMaxImageSide];
    // significantBits must be in [1, containerBits(format)] (0 means "the whole container").
    static Result<Frame> create(PixelFormat format, int width, int height, int significantBits = 0);

    PixelFormat format() const { return format_; }
    int width() const { return width_; }
    int height() const { return height_; }
    std::size_t stride() const { return stride_; }
    int significantBits() const { return significantBits_; }

    std::span<std::uint8_t> bytes() { return pixels_; }
    std::span<const std::uint8_t> bytes() const { return pixels_; }
    std::uint8_t* row(int y) { return pixels_.data() + static_cast<std::size_t>(y) * stride_; }
    const std::uint8_t* row(int y) const {
        return pixels_.data() + static_cast<std::size_t>(y) * stride_;
    }

    // Camera-side sequence number (monotonic per stream; a gap means frames were lost).
    std::uint64_t sequence = 0;
    // When the sensor finished exposing the frame, as reported by the driver.
    std::chrono::system_clock::time_point timestamp{};
    // Hints from the source about the section, 0 when unknown (a camera knows neither; the replay
    // driver's sidecar may give both).
    double thicknessUm = 0.0;
    double pixelSizeUm = 0.0;

  private:
    Frame(PixelFormat format, int width, int height, int significantBits);

    PixelFormat format_;
    int width_;
    int height_;
    std::size_t stride_;
    int significantBits_;
    std::vector<std::uint8_t> pixels_;
};

}  // namespace microvol
