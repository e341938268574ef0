#pragma once

// Cameras behind libcamera (Debian's 0.0.3 API): embedded CSI sensors with a pipeline handler
// (Raspberry Pi, Rockchip ISP, i.MX ISI, IPU3...) and UVC cameras through its uvcvideo handler.
// URI: libcamera:<camera id> as `microvol cameras` lists it (e.g.
// libcamera:/base/soc/i2c0mux/i2c@1/imx477@1a).
//
// One StillCapture stream. Mono8 from R8, Mono16 from R12/R10 (low bits, significant bits kept;
// 0.0.3 has no R16), RGB8 from BGR888 (libcamera names formats by their little-endian word order:
// BGR888 is R, G, B in memory). Configuration goes through CameraConfiguration::validate(), whose
// Adjusted is passed on. ExposureTime (µs) and AnalogueGain (dB here, linear in libcamera) are
// set on every request, the frame rate through FrameDurationLimits.
//
// Every request is queued while running, in both modes (a device may stream only with several
// buffers queued: vimc needs two); a software trigger delivers the first frame completed after
// it, the frames completed before it going back to the camera unread.
//
// Threads: requestCompleted and disconnected arrive on libcamera's own thread; the handlers only
// queue the request (or raise a flag) and notify. grab() waits for that queue, copies the frame
// out of the mapped buffer and requeues the request on the caller's thread. libcamera allows
// one CameraManager per process: the driver and its cameras share one.

#include <memory>

#include "drivers/camera.h"

namespace microvol::drivers {

std::unique_ptr<Driver> makeLibcameraDriver();

}  // namespace microvol::drivers
