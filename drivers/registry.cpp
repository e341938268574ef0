#include "drivers/registry.h"

#include "drivers/replay/replay_driver.h"
#ifdef MICROVOL_HAVE_ARAVIS
#include "drivers/aravis/aravis_driver.h"
#endif
#ifdef MICROVOL_HAVE_V4L2
#include "drivers/v4l2/v4l2_driver.h"
#endif
#ifdef MICROVOL_HAVE_LIBCAMERA
#include "drivers/libcamera/libcamera_driver.h"
#endif

namespace microvol::drivers {

const std::vector<std::unique_ptr<Driver>>& builtInDrivers() {
    static const auto table = [] {
        std::vector<std::unique_ptr<Driver>> drivers;
        drivers.push_back(makeReplayDriver());
#ifdef MICROVOL_HAVE_ARAVIS
        drivers.push_back(makeAravisDriver());
#endif
#ifdef MICROVOL_HAVE_V4L2
        drivers.push_back(makeV4l2Driver());
#endif
#ifdef MICROVOL_HAVE_LIBCAMERA
        drivers.push_back(makeLibcameraDriver());
#endif
        return drivers;
    }();
    return table;
}

Result<std::unique_ptr<Camera>> openCamera(std::string_view uri) {
    const auto colon = uri.find(':');
    const std::string_view scheme = uri.substr(0, colon);
    std::string known;
    for (const auto& driver : builtInDrivers()) {
        if (colon != std::string_view::npos && driver->name() == scheme) {
            return driver->open(uri.substr(colon + 1));
        }
        known += (known.empty() ? "" : ", ") + std::string(driver->name());
    }
    return fail(ErrorCode::InvalidArgument, "camera '{}': unknown driver '{}' (built in: {})", uri,
                scheme, known);
}

}  // namespace microvol::drivers
