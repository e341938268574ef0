#include "daemon/parameters/camera_settings.h"

#include <cmath>
#include <utility>

#include "daemon/parameters/catalog_json.h"
#include "pipeline/core/limits.h"
#include "pipeline/core/pixel_format.h"

namespace microvol::daemon {

const std::vector<CameraSettingsField>& cameraSettingsFields() {
    using C = CameraSettings;
    static const std::vector<CameraSettingsField> fields{
        {"format",
         "format",
         "pixel format: Mono8, Mono16 or RGB8 (empty: the camera's own)",
         +[](C& c) -> std::string& { return c.format; },
         {"format"}},
        {"width",
         "width",
         "frame width, px (0: full)",
         +[](C& c) -> int& { return c.width; },
         {"width"}},
        {"height",
         "height",
         "frame height, px (0: full)",
         +[](C& c) -> int& { return c.height; },
         {"height"}},
        {"frame-rate",
         "frame_rate",
         "frames/s (0: as fast as it goes)",
         +[](C& c) -> double& { return c.frameRate; },
         {"frame_rate"}},
        {"exposure",
         "exposure_us",
         "exposure, µs (0: automatic or the camera's own)",
         +[](C& c) -> double& { return c.exposureUs; },
         {"exposure_us"}},
        {"gain", "gain_db", "gain, dB", +[](C& c) -> double& { return c.gainDb; }, {"gain_db"}},
    };
    return fields;
}

std::string cameraSettingsJson(const CameraSettings& settings) {
    nlohmann::json j = nlohmann::json::object();
    api::writeCatalogJson(cameraSettingsFields(), settings, j);
    return j.dump();
}

CameraSettings cameraSettingsFromJson(const std::string& text) {
    CameraSettings settings;
    const auto j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_object()) {
        api::readCatalogJson(cameraSettingsFields(), j, settings);
    }
    return settings;
}

Status validate(const CameraSettings& c) {
    if (!c.format.empty()) {
        if (auto format = parsePixelFormat(c.format); !format) {
            return tl::unexpected(format.error().withContext("camera settings"));
        }
    }
    for (const auto& [value, name] : {std::pair{c.width, "width"}, std::pair{c.height, "height"}}) {
        if (value < 0 || value > kMaxImageSide) {
            return fail(ErrorCode::InvalidArgument,
                        "camera settings: {} must be within 0..{} px, got {}", name, kMaxImageSide,
                        value);
        }
    }
    struct Range {
        double value;
        double low;
        double high;
        const char* what;
    };
    for (const Range& r : {Range{c.frameRate, 0, 1000, "frame rate must be within 0..1000 /s"},
                           Range{c.exposureUs, 0, 60e6, "exposure must be within 0..60000000 µs"},
                           Range{c.gainDb, -100, 100, "gain must be within -100..100 dB"}}) {
        if (!std::isfinite(r.value) || r.value < r.low || r.value > r.high) {
            return fail(ErrorCode::InvalidArgument, "camera settings: {}, got {}", r.what, r.value);
        }
    }
    return {};
}

}  // namespace microvol::daemon
