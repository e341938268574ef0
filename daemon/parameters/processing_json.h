#pragma once

// A session's processing parameters as JSON, by the catalog keys of processingFields() and
// segmentationFields() (processing_parameters.h): the store's `processing` column, and what
// `microvol session show` prints.

#include <string>

#include "daemon/parameters/processing_parameters.h"

namespace microvol::daemon {

// Every field (defaults included), then segmentation and zones when set.
std::string processingJson(const ProcessingParameters& parameters);
// Keys missing from an older catalog take the defaults; text that is not a JSON object gives the
// defaults.
ProcessingParameters processingFromJson(const std::string& text);

}  // namespace microvol::daemon
