#pragma once

// The file formats a volume can be exported to, by name (CLI --format, ExportRequest.format).

#include <optional>
#include <string_view>

#include "pipeline/core/error.h"
#include "pipeline/export/mesh.h"

namespace microvol::pipeline {

enum class ExportFormat {
    OmeTiff,  // the volume (pipeline/export/ome_tiff.h)
    OmeZarr,  // the volume as an OME-Zarr pyramid (pipeline/export/ome_zarr.h)
    Ply,      // a surface mesh (pipeline/export/mesh.h)
    Stl,
};

std::string_view exportFormatName(ExportFormat format);
// Errors: InvalidArgument naming the valid formats.
Result<ExportFormat> parseExportFormat(std::string_view name);
// The format an output's name says: .tif or .tiff (as .ome.tif) OME-TIFF, .zarr (with or
// without a trailing '/') OME-Zarr, .ply and .stl meshes; nullopt for any other name.
std::optional<ExportFormat> exportFormatOfName(std::string_view path);
// The mesh format of a mesh export; nullopt for the volume formats.
std::optional<MeshFormat> meshFormatOf(ExportFormat format);

}  // namespace microvol::pipeline
