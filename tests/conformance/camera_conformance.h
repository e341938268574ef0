#pragma once

// One conformance suite for every camera driver (libcamera's lc-compliance idea). The cases
// (camera_conformance.cpp) are written against a Backend: how to open that driver's camera, and
// how to make it vanish and come back. Each test binary instantiates the suite for the backends
// it carries: the host binary for replay and aravis, the statically linked kernel binary (run
// inside a qemu VM) for v4l2 against vivid. A backend whose device is missing skips with the
// reason.

#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include <gtest/gtest.h>

#include "drivers/camera.h"

namespace microvol::drivers::conformance {

class Backend {
  public:
    virtual ~Backend() = default;
    // Empty when the backend cannot run here; the tests then skip with this reason.
    virtual std::string unavailableReason() { return {}; }
    virtual std::string uri() = 0;
    // Opens a camera by URI (through the driver table, or the one driver a binary carries).
    virtual Result<std::unique_ptr<Camera>> open(const std::string& uri) = 0;
    // Makes the open camera go away (the backend's own way: a fault, a killed peer, an unbound
    // kernel driver).
    virtual std::string disconnectingUri() { return uri(); }
    virtual void disconnect() {}
    virtual void reconnect() {}
    // Empty when disconnect() works here; else why not (a real camera nobody can unplug).
    virtual std::string cannotDisconnectReason() { return {}; }
    // The frame rate the suite asks for (0: as fast as the device goes). An emulated kernel is
    // slow enough that a device running flat out drops frames the suite counts.
    virtual double frameRate() { return 0; }
    // The pixel format the suite configures (one the device delivers).
    virtual PixelFormat format() { return PixelFormat::Mono16; }
};

struct DriverCase {
    const char* name;
    Backend* (*backend)();
};
// The case as test output names it ("GetParam() = aravis", not its bytes).
inline void PrintTo(const DriverCase& c, std::ostream* out) {
    *out << c.name;
}

class CameraConformance : public ::testing::TestWithParam<DriverCase> {
  protected:
    void SetUp() override;
    std::unique_ptr<Camera> open(const std::string& uri);
    std::unique_ptr<Camera> open() { return open(backend_->uri()); }
    // With the backend's format (Backend::format) unless one is given.
    Status configure(Camera& camera, std::optional<PixelFormat> format = std::nullopt,
                     bool softwareTrigger = false) const;

    Backend* backend_ = nullptr;
};

}  // namespace microvol::drivers::conformance
