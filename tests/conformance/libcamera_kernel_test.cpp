// The conformance suite for the libcamera driver against a real kernel camera: vimc, the
// kernel's virtual camera, which Debian builds no module of — tests/kernel/run-in-vm.sh --vimc
// builds it out of tree from Debian's kernel source for the kernel the VM boots, loads it, and
// runs this binary (with its shared libraries and libcamera's IPA modules) inside the VM, where
// libcamera's own vimc pipeline handler drives vimc's media graph. Outside the VM libcamera finds
// no vimc camera and every case skips with that reason.

#include <algorithm>
#include <string>

#include <gtest/gtest.h>

#include "drivers/libcamera/libcamera_driver.h"
#include "tests/conformance/camera_conformance.h"

namespace microvol::drivers {
namespace {

using conformance::Backend;
using conformance::CameraConformance;
using conformance::DriverCase;

const Driver& libcameraDriver() {
    static const auto driver = makeLibcameraDriver();
    return *driver;
}

// The first camera libcamera lists whose id names vimc (e.g. "platform/vimc.0 Sensor B").
std::string vimcUri() {
    for (const auto& camera : libcameraDriver().enumerate()) {
        if (camera.uri.find("vimc") != std::string::npos) {
            return camera.uri;
        }
    }
    return {};
}

class VimcBackend final : public Backend {
  public:
    std::string unavailableReason() override {
        if (uri_.empty()) {
            uri_ = vimcUri();
        }
        return uri_.empty() ? "libcamera sees no vimc camera: this test runs inside the qemu VM "
                              "with vimc (ctest -L kernel)"
                            : "";
    }
    std::string uri() override { return uri_; }
    Result<std::unique_ptr<Camera>> open(const std::string& uri) override {
        constexpr std::string_view kScheme = "libcamera:";
        if (!uri.starts_with(kScheme)) {
            return fail(ErrorCode::InvalidArgument, "not a libcamera URI: {}", uri);
        }
        return libcameraDriver().open(std::string_view(uri).substr(kScheme.size()));
    }
    // libcamera learns that a camera went away from udev's hotplug events; the VM runs no udev
    // daemon, so unbinding vimc would go unnoticed by libcamera's enumerator.
    std::string cannotDisconnectReason() override {
        return "libcamera hears of unplugging through udev, which the test VM does not run";
    }
    // vimc's RGB path (debayer + scaler in software) under TCG emulation: ~5 frames/s.
    double frameRate() override { return 5; }
    // What libcamera's vimc pipeline delivers: BGR888, here RGB8.
    PixelFormat format() override { return PixelFormat::RGB8; }

  private:
    std::string uri_;
};

Backend* vimcBackend() {
    static VimcBackend backend;
    return &backend;
}

INSTANTIATE_TEST_SUITE_P(Kernel, CameraConformance,
                         ::testing::Values(DriverCase{"libcamera_vimc", vimcBackend}),
                         [](const auto& instance) { return std::string(instance.param.name); });

}  // namespace
}  // namespace microvol::drivers
