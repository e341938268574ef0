#pragma once

// The session's processing record on a command (daemon/parameters/processing_parameters.h): the
// records the options are bound to and the texts of their switches and choices, for the online
// `session create|set` and the offline commands of the 2D chain alike.

#include "daemon/cli/tables/parameter_options.h"
#include "daemon/parameters/processing_parameters.h"
#include "pipeline/core/error.h"

namespace microvol::cli {

// --disk-diameter, the name the offline commands and `preview` had for the session's --disk:
// still accepted, not shown in the help.
inline void addFormerDiskOption(CLI::App& command, daemon::SegmentationParameters& segmentation) {
    command.add_option("--disk-diameter", segmentation.diskDiameter)->group("");
}

struct ProcessingRecordOptions {
    daemon::ProcessingParameters processing;
    daemon::SegmentationParameters segmentation;
    ParameterTexts texts;
    ParameterTexts segmentationTexts;

    // After parsing: each switch and choice typed into its record (the first wrong one's error).
    Status readTexts() {
        if (auto ok = readParameterTexts(daemon::processingFields(), texts, processing); !ok) {
            return ok;
        }
        return readParameterTexts(daemon::segmentationFields(), segmentationTexts, segmentation);
    }
};

}  // namespace microvol::cli
