#pragma once

// The volume an offline command reads (render, export): an OME-TIFF file, or an OME-Zarr store
// (microvol build -o x.zarr, microvol batch, a live export, or another writer's NGFF image) read
// at one pyramid level — the one asked for, or else the finest whose voxels fit the memory
// budget, so a reconstruction larger than memory is read at the resolution the machine holds.

#include <cstdint>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "pipeline/core/error.h"
#include "pipeline/volume/volume.h"

namespace microvol::cli {

struct VolumeInputOptions {
    std::string path;
    int level = -1;              // OME-Zarr: this level; -1: the finest within maxMemoryMbytes
    double maxMemoryMbytes = 0;  // 0: a quarter of the machine's memory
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

}  // namespace microvol::cli
