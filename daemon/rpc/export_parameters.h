#pragma once

// ExportRequest (the API's message) -> what to export: the format and, for meshes, the surface.
// Unknown names and broken mesh rules are InvalidArgument; unset fields take the defaults
// (OME-TIFF; an iso-surface at gray level 128 with the dark side inside).

#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"
#include "pipeline/export/export_format.h"
#include "pipeline/export/mesh.h"

namespace microvol::daemon {

struct ExportJob {
    pipeline::ExportFormat format = pipeline::ExportFormat::OmeTiff;
    pipeline::MeshParams mesh;
    bool allowLarge = false;  // a mesh over the daemon's size limit is made all the same
};

Result<ExportJob> exportJobFrom(const v1::ExportRequest& request);

}  // namespace microvol::daemon
