#pragma once

// USB/UVC and other Video4Linux2 capture devices. URI: v4l2:<device node>[?source=FOURCC], e.g.
// v4l2:/dev/video0 or v4l2:/dev/v4l/by-id/usb-...-video-index0?source=MJPG.
//
// What microvol delivers, and from which wire format:
//   Mono16  from Y16, Y12 or Y10 (little-endian, low bits; significant bits kept), copied
//   Mono8   from GREY, copied; or the luma of a Y'CbCr format (YUYV, UYVY, YVYU, NV12, YU12,
//           MJPG, JPEG), which libv4lconvert unpacks or decodes
//   RGB8    from RGB24, copied; or from one of those Y'CbCr formats
// Y'CbCr is expanded to full range with the format's declared encoding (BT.601/709) and
// quantization (ycbcr.h says why libv4lconvert's own RGB output is not used).
// `source=` forces the wire format (e.g. MJPG for full resolution at full rate over USB 2).
//
// Sizes go through VIDIOC_TRY_FMT (the driver's nearest size is reported as Adjusted); frame
// rate through VIDIOC_S_PARM (nearest enumerated interval); exposure through
// V4L2_CID_EXPOSURE_ABSOLUTE (100 µs units, auto exposure switched off); gain through
// V4L2_CID_GAIN in the device's own units (V4L2 defines no dB scale; the number is passed
// through, clamped to the control's range). A missing control adjusts the request to 0.
//
// Streaming: mmap buffers, poll() with the grab timeout, DQBUF/QBUF. Buffer sequence numbers
// become Frame::sequence (so frames the kernel dropped show as sequence gaps), kernel
// timestamps become Frame::timestamp. A buffer the driver flags V4L2_BUF_FLAG_ERROR, a short
// buffer, or an undecodable MJPEG frame is DataLoss; ENODEV (unplugged, driver unbound) is
// Unavailable. V4L2 has no software trigger: it is emulated by streaming continuously and
// delivering only the first frame exposed after each trigger() (sequence then counts triggers).

#include <memory>

#include "drivers/camera.h"

namespace microvol::drivers {

std::unique_ptr<Driver> makeV4l2Driver();

}  // namespace microvol::drivers
