#pragma once

// OME-TIFF volumes: one TIFF page per slice (z order), the OME-XML metadata in the first page's
// ImageDescription. Written: DimensionOrder XYZCT, Type uint8/uint16, SizeX/Y/Z,
// PhysicalSizeX/Y/Z in µm (Z = mean thickness) and one Plane per slice with its PositionZ (µm),
// so slices of different thickness keep their true z. Read: any single-channel OME-TIFF of 8- or
// 16-bit unsigned samples, e.g. from python3-tifffile (`imwrite(..., ome=True,
// metadata={'PhysicalSizeX': ...})`), Bio-Formats or Fiji; units nm/µm/mm/m are converted to µm;
// Plane PositionZ (when every plane has one) gives per-slice thickness, else PhysicalSizeZ.

#include <filesystem>

#include "pipeline/core/error.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// Atomic like writeImage: the file appears complete or not at all.
Status writeOmeTiff(const std::filesystem::path& path, const Volume& volume);

// Errors: NotFound, DataLoss (not TIFF, truncated, pages disagree), InvalidArgument (no or
// unusable OME-XML, unsupported pixel type, several channels).
Result<Volume> readOmeTiff(const std::filesystem::path& path);

}  // namespace microvol::pipeline
