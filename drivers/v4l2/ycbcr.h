#pragma once

// Y'CbCr to the full-range values microvol frames hold, honouring the colorimetry the V4L2
// format reports. Why not libv4lconvert's own RGB output: it ignores the quantization range
// and uses rounded BT.601 coefficients, so a YUYV webcam's black arrives as 16 and saturated
// stains drift by up to 10 levels (measured against vivid's own RGB24 rendering, see
// tests/conformance/v4l2_kernel_test.cpp). libv4lconvert still does the unpacking and
// decoding (YUYV, UYVY, MJPEG, ...) into planar YUV 4:2:0; this does only the arithmetic.

#include <cstdint>

#include "pipeline/core/frame.h"

namespace microvol::drivers::v4l2 {

struct YCbCrEncoding {
    double kr = 0.299;       // luma weights of red and blue: BT.601 (0.299, 0.114), BT.709
    double kb = 0.114;       // (0.2126, 0.0722)
    bool fullRange = false;  // false: Y' in 16..235 and Cb/Cr in 16..240 (studio range)
};

// The encoding a V4L2 format declares, with the kernel's defaults for unset fields. JPEG-coded
// frames are full range whatever the driver says (JFIF), as UVC drivers report sRGB for them.
YCbCrEncoding encodingOf(std::uint32_t pixelFormat, std::uint32_t colorspace,
                         std::uint32_t ycbcrEncoding, std::uint32_t quantization);

// Fills `out` (Mono8: the luma; RGB8: R, G, B) from planar 4:2:0 as libv4lconvert lays it out:
// the Y plane (`yPitch` bytes per row), then Cb and Cr planes of half width and height / 2 rows
// (at least 1), `cPitch` bytes per row.
void convertYuv420(const std::uint8_t* planes, std::size_t yPitch, std::size_t cPitch,
                   const YCbCrEncoding& encoding, Frame& out);

}  // namespace microvol::drivers::v4l2
