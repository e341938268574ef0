#pragma once

// What a session asks of its camera: the record the store keeps and the session's cameras apply
// at their next grab, and its fields described once (parameter_field.h) — option, name in the
// API's CameraSettings, key in the catalog's JSON.

#include <string>
#include <vector>

#include "daemon/parameters/parameter_field.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

// What a session asks of its camera (drivers::CameraConfig's user-facing part); 0 and "" leave
// each to the camera.
struct CameraSettings {
    std::string format;  // a pixel format name (pixel_format.h); "": the camera's native one
    int width = 0;       // 0: full size
    int height = 0;
    double frameRate = 0;   // frames/s
    double exposureUs = 0;  // 0: automatic or the camera's default
    double gainDb = 0;

    bool operator==(const CameraSettings&) const = default;
};

// Errors name the setting: "camera settings: exposure must be within 0..60000000 µs, got -5".
Status validate(const CameraSettings& settings);

using CameraSettingsField = api::ParameterField<CameraSettings, api::CatalogKey>;

// format, width, height, frame_rate, exposure_us, gain_db (the same names in the API and the
// catalog).
const std::vector<CameraSettingsField>& cameraSettingsFields();

// The catalog's form (every field), and back: keys missing take the defaults, text that is not
// a JSON object gives the defaults.
std::string cameraSettingsJson(const CameraSettings& settings);
CameraSettings cameraSettingsFromJson(const std::string& text);

}  // namespace microvol::daemon
