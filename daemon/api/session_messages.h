#pragma once

// A session's parameters (daemon/parameters/: its processing and its camera settings) to and
// from the API's messages: the daemon reads requests and writes replies with these, the online
// CLI reads the replies.

#include "daemon/parameters/camera_settings.h"
#include "daemon/parameters/processing_parameters.h"
#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

// The session's processing parameters to and from the API's message, the scalars by the names
// of processingFields() and segmentationFields() (daemon/parameters/processing_parameters.h)
// through protobuf reflection (daemon/api/parameter_table.h); a field the message leaves unset
// (or a string left empty) keeps its default, an unset threshold stays unset (Otsu's
// suggestion). The values are checked by validate(), where they are used.
Result<ProcessingParameters> processingFrom(const v1::ProcessingParameters& message);
Result<SegmentationParameters> segmentationFrom(const v1::SegmentationParameters& message);
void toProto(const ProcessingParameters& parameters, v1::ProcessingParameters* out);

// The camera settings by cameraSettingsFields(); unset (zero or empty) keeps the default, which
// is the same: the camera's own.
Result<CameraSettings> cameraSettingsFrom(const v1::CameraSettings& message);
void toProto(const CameraSettings& settings, v1::CameraSettings* out);

}  // namespace microvol::daemon
