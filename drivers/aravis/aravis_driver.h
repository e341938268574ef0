#pragma once

// GenICam cameras (GigE Vision, USB3 Vision) through Aravis 0.8. URI: aravis:<address or device
// id>, e.g. aravis:127.0.0.1 or aravis:Fake-GV01. Pixel formats Mono8, Mono16 (and Mono12/14
// unpacked, delivered as Mono16 with their significant bits), RGB8; ExposureTime, Gain,
// AcquisitionFrameRate, region of interest (from the top-left corner), software trigger.
// Incomplete buffers (lost packets the resend could not recover) are reported as DataLoss, never
// delivered; the device's "control-lost" signal (emitted on an Aravis thread) only sets a flag
// that grab() turns into Unavailable on the caller's thread.

#include <memory>

#include "drivers/camera.h"

namespace microvol::drivers {

std::unique_ptr<Driver> makeAravisDriver();

}  // namespace microvol::drivers
