#pragma once

// OME-TIFF volumes: one TIFF page per plane, the OME-XML metadata in the first page's
// ImageDescription. Written: DimensionOrder XYZCT, Type uint8/uint16, SizeX/Y/Z,
// PhysicalSizeX/Y/Z in µm (Z = mean thickness) and one Plane per slice and channel with its
// PositionZ (µm), so slices of different thickness keep their true z. The volume's channels
// (volume.h) are OME channels with Names: "density", then "red", "green", "blue" (volumes of RGB
// sections), "nuclei" and "zones" (the label channels) where the volume has them; all in the
// density's pixel type (labels keep their values). Read: any OME-TIFF of 8- or 16-bit unsigned
// samples and one time point, e.g. from python3-tifffile (`imwrite(..., ome=True,
// metadata={'PhysicalSizeX': ...})`), Bio-Formats or Fiji, Z before or after C; channels are
// taken by name as above, and without a "density" channel the first one is the density
// (unnamed channels are ignored); units nm/µm/mm/m are converted to µm; Plane PositionZ (when
// every plane has one) gives per-slice thickness, else PhysicalSizeZ.

#include <filesystem>

#include "pipeline/core/cancellation.h"
#include "pipeline/core/error.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// Atomic like writeImage: the file appears complete or not at all. `cancelled` is asked before
// each plane; a cancelled write is Cancelled and leaves no file.
Status writeOmeTiff(const std::filesystem::path& path, const Volume& volume,
                    const CancelCheck& cancelled = {});

// Errors: NotFound, DataLoss (not TIFF, truncated, pages disagree), InvalidArgument (no or
// unusable OME-XML, unsupported pixel type, several time points, more than 16 channels, a
// colour or label channel with values above 255).
Result<Volume> readOmeTiff(const std::filesystem::path& path);

}  // namespace microvol::pipeline
