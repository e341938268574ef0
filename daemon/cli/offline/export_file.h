#pragma once

// `microvol export VOLUME`: a volume file or store converted here — OME-TIFF, OME-Zarr, or a
// PLY/STL surface mesh in µm. The options are parsed by the export command (the mesh's by
// daemon/volume_parameters/mesh_fields.h); this is what it does with them when no daemon is
// involved.

#include <string>

#include "daemon/cli/offline/volume_input.h"
#include "pipeline/export/export_format.h"
#include "pipeline/export/mesh.h"

namespace microvol::cli {

struct FileExport {
    VolumeInputOptions input;
    std::string output;
    pipeline::ExportFormat format = pipeline::ExportFormat::OmeTiff;
    pipeline::MeshParams mesh;  // ply, stl (validated)
    int chunk = 256;            // OME-Zarr: chunk side in x and y
};

// Writes the output (progress on a terminal for meshes, OME-Zarr and a store's sections) and
// prints the JSON report (output, format, the volume level read; vertices and triangles, or
// slices). Returns the exit code. To OME-TIFF or OME-Zarr the input is read a section at a time
// (openVolumeSections; a store at --level, default 0: full resolution), never whole; a mesh
// reads the volume whole (readVolumeInput).
int exportVolumeFile(const FileExport& job);

}  // namespace microvol::cli
