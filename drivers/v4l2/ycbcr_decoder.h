#pragma once

// Decodes frames of one Y'CbCr wire format (YUYV, UYVY, YVYU, NV12, YU12, MJPG, JPEG) into
// Mono8 (luma) or RGB8 frames: libv4lconvert unpacks or decodes into planar 4:2:0, ycbcr.h
// does the colour arithmetic with the format's declared colorimetry.

#include <linux/videodev2.h>

#include <cstdint>
#include <span>
#include <vector>

#include "drivers/v4l2/ycbcr.h"
#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"

struct v4lconvert_data;

namespace microvol::drivers::v4l2 {

class YCbCrDecoder {
  public:
    // `converter` (not owned) must outlive the decoder; `wire` is the format the device set.
    YCbCrDecoder(v4lconvert_data* converter, const v4l2_format& wire);

    // Fills `out`, which has the wire format's size. Errors: DataLoss when the frame cannot be
    // decoded (a truncated or corrupt MJPG frame), with libv4lconvert's reason.
    Status decode(std::span<const std::uint8_t> data, Frame& out);

  private:
    v4lconvert_data* converter_;
    v4l2_format wire_;
    v4l2_format planar_{};
    YCbCrEncoding encoding_;
    std::vector<std::uint8_t> scratch_;
};

}  // namespace microvol::drivers::v4l2
