#pragma once

// The session's parameters on `session create|set|camera`. Processing: every field of the
// session's processing tables (daemon/parameters/processing_parameters.h) as its option, and
// beside them the groups and the optional threshold — --segment / --no-segment, --threshold
// N|otsu, --zones / --no-zones, --zone-table FILE. Camera: every field of its table
// (daemon/parameters/camera_settings.h). What an invocation gave is written over a message, so
// `set` and `camera` change only what they name.

#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "daemon/cli/tables/processing_options.h"
#include "daemon/parameters/camera_settings.h"
#include "daemon/parameters/processing_parameters.h"
#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"

namespace microvol::cli {

// Where the options are bound (stable addresses: CLI11 binds to them).
struct ProcessingOptions : ProcessingRecordOptions {
    bool segment = false;
    std::string threshold;
    bool zones = false;
    std::string zoneTable;
};

void addProcessingOptions(CLI::App& command, ProcessingOptions& options);

// Writes the options `command`'s invocation gave over `message` (create: an empty message, the
// daemon's defaults; set: the session's current parameters); returns whether it gave any.
// Errors name the option: "--min-size is a segmentation option: add --segment".
Result<bool> writeGivenProcessing(ProcessingOptions& options, const CLI::App& command,
                                  v1::ProcessingParameters& message);

struct CameraOptions {
    daemon::CameraSettings settings;
    ParameterTexts texts;
};

void addCameraOptions(CLI::App& command, CameraOptions& options);

// As writeGivenProcessing, for the camera settings.
Result<bool> writeGivenCamera(CameraOptions& options, const CLI::App& command,
                              v1::CameraSettings& message);

// The parameters as `session show` prints them: the catalog's JSON (processing_json.h,
// camera_settings.h).
nlohmann::json processingJson(const v1::ProcessingParameters& message);
nlohmann::json cameraSettingsJson(const v1::CameraSettings& message);

}  // namespace microvol::cli
