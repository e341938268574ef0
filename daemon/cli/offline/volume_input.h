#pragma once

// The volume an offline command reads (render, export): an OME-TIFF file, or an OME-Zarr store
// (microvol build -o x.zarr, microvol batch, a live export, or another writer's NGFF image) read
// at one pyramid level — the one asked for, or else the finest whose voxels fit the memory
// budget, so a reconstruction larger than memory is read at the resolution the machine holds;
// or, for an export to a volume file, either read a section at a time, a store at full
// resolution.

#include <cstdint>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "pipeline/core/error.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/volume/volume.h"

namespace microvol::cli {

struct VolumeInputOptions {
    std::string path;
    int level = -1;              // OME-Zarr: this level; -1: the finest within maxMemoryMbytes
    double maxMemoryMbytes = 0;  // 0: a quarter of the memory the process may take (the machine's,
                                 // or its control group's limit)
};

// --level and --max-memory (the path is the command's positional argument).
void addVolumeInputOptions(CLI::App& command, VolumeInputOptions& options);

struct VolumeInput {
    pipeline::Volume volume;
    int level = 0;   // the pyramid level read (0 for OME-TIFF: full resolution)
    int levels = 1;  // levels the file has
};

// Reads the volume. Errors name the path: --level on an OME-TIFF or beyond the store's levels
// (InvalidArgument, OutOfRange), no level within the budget (ResourceExhausted naming the
// coarsest level's size), and whatever reading the file finds.
Result<VolumeInput> readVolumeInput(const VolumeInputOptions& options);

// The level read, for the command's JSON report: "volume_level", "volume_levels",
// "volume_size" [x, y, z] and "volume_spacing_um" [x, y, mean z].
nlohmann::json describeVolumeInput(const VolumeInput& input);

// The input read a section at a time (an export to a volume file), never whole: an OME-TIFF
// page by page, an OME-Zarr store at --level (default 0: one section is all it holds) a z block
// of chunks at a time. --max-memory, which bounds a volume read whole, is refused, saying so.
struct VolumeSections {
    pipeline::OmeTiffShape shape;  // the volume's (an OME-Zarr store holds no colours)
    // Section z, for z = 0 .. depth − 1 in order.
    std::function<Result<pipeline::OmeTiffSection>(int z)> section;
    int level = 0;  // as VolumeInput
    int levels = 1;
};
// Errors name the path: readVolumeInput's, but the memory budget's.
Result<VolumeSections> openVolumeSections(const VolumeInputOptions& options);

// describeVolumeInput's fields for what a VolumeSections reads.
nlohmann::json describeVolumeSections(const VolumeSections& input);

}  // namespace microvol::cli
