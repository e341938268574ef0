#pragma once

// `microvol render VOLUME`: a volume file or store ray-cast here, with a timing mode (repeat).
// The options are parsed by the render command (render_fields.h names them); this is what it
// does with them when no daemon is involved.

#include <string>

#include "daemon/cli/offline/volume_input.h"
#include "pipeline/render/renderer.h"

namespace microvol::cli {

struct FileRender {
    VolumeInputOptions input;
    std::string output;  // the PNG
    pipeline::RenderParams params;
    pipeline::RenderSchedule schedule;
    // The classifier as JSON (classifier_json.h) read from `classifierFile`, replacing
    // params.classifier; empty: params.classifier, fitted to the volume when fitClassifier.
    std::string classifierJson;
    std::string classifierFile;
    bool fitClassifier = false;
    int repeat = 1;  // > 1: render this often, orbiting 1° each, and report the median time
};

// Renders, writes the PNG and prints the JSON report (image, size, samples, the classifier
// used, the volume level read; with repeat, renders and median_ms). Returns the exit code.
int renderVolumeFile(FileRender render);

}  // namespace microvol::cli
