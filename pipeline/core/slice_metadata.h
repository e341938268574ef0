#pragma once

// What microvol records about every slice at capture. Thickness comes first: without it the
// stack has no z scale. Units are in the names (µm, µs, dB).

#include <chrono>
#include <cstdint>
#include <string>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol {

struct SliceMetadata {
    int index = 0;             // position in the series, 0-based, >= 0
    double thicknessUm = 0.0;  // section thickness, > 0 and finite (microtomes: 1..100 µm)
    double pixelSizeUm = 0.0;  // camera pixel size in the specimen plane, > 0 and finite
    std::chrono::system_clock::time_point captureTime{};
    std::string cameraId;        // driver URI or model/serial of the camera
    double exposureUs = 0.0;     // >= 0 (0 = unknown)
    double gainDb = 0.0;         // finite
    int bitDepth = 8;            // significant bits per sample, 1..16
    std::uint64_t sequence = 0;  // the camera's frame sequence number
    // Where thickness and pixel size came from, in this order of precedence at capture:
    // "request" (the capture or import argument), "camera" (the driver's metadata, e.g. the
    // replay camera's replay.json), "session" (the session's default); later "edit" (an
    // expert's correction); "unknown" for slices stored before this was recorded.
    std::string thicknessSource = "session";
    std::string pixelSizeSource = "session";
};

// Whether `source` is one of the names above.
bool isMetadataSource(const std::string& source);

// Checks every field against its rule; the first violation is returned with the slice named, e.g.
// "slice 12: thickness must be > 0 µm, got -3".
Status validate(const SliceMetadata& metadata);

}  // namespace microvol
