#pragma once

// Surface meshes of a volume for 3D printing and mesh viewers (METHOD.md: surface rendering by
// marching cubes is the paper's named alternative). The surface is extracted by marching
// tetrahedra: every grid cube is cut into the six tetrahedra around its main diagonal, the same
// way in every cube, so neighbouring cubes agree on their shared faces; this needs no case table,
// has no ambiguous cases, and gives a closed, consistently oriented surface (every edge shared by
// exactly two triangles) with vertices shared between triangles. Outside the grid counts as
// outside the surface, so a surface cut by the volume's boundary is closed there, half a voxel
// beyond the last sample. Coordinates are physical, µm: x, y from the pixel spacing, z from the
// slice centres (per-slice thickness).

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string_view>
#include <vector>

#include "pipeline/core/cancellation.h"
#include "pipeline/core/error.h"
#include "pipeline/core/progress.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

struct Mesh {
    std::vector<std::array<float, 3>> vertices;  // µm
    // Counter-clockwise seen from outside (normals point out of the surface).
    std::vector<std::array<std::uint32_t, 3>> triangles;
};

enum class MeshSource {
    Density,  // the iso-surface of the density at `level`
    Labels,   // the boundary of the nuclei channel's voxels (label != 0, or == `label` when > 0)
    Zones,    // the same for the zones channel (`label`: one zone)
};
std::string_view meshSourceName(MeshSource source);
Result<MeshSource> parseMeshSource(std::string_view name);

// Which side of the iso level is inside the surface: stained tissue is darker than the glass.
enum class MeshInside { Below, Above };
std::string_view meshInsideName(MeshInside inside);
Result<MeshInside> parseMeshInside(std::string_view name);

struct MeshParams {
    MeshSource source = MeshSource::Density;
    // Density: gray level on the 0-255 scale (16-bit volumes are scaled), and which side of it
    // is inside.
    double level = 128.0;
    MeshInside inside = MeshInside::Below;
    int label = 0;  // Labels, Zones: 0 = any label, else only this one (1..255)
    // Level of detail, 1..kMaxMeshDecimate: the surface of the volume reduced by this factor in
    // x and y (density: the mean of each block of voxels; labels: each block's first voxel),
    // z kept (sections are thick already). Triangles fall roughly with the factor squared.
    int decimate = 1;
};
inline constexpr int kMaxMeshDecimate = 16;

Status validate(const MeshParams& params);

// What extractSurface(volume, params) will make, counted without making it (the same cubes and
// tetrahedra, no vertices): the triangle count is exact, the vertex count estimated (a closed
// surface has about half as many vertices as triangles) and with it the PLY size.
struct MeshEstimate {
    std::uint64_t triangles = 0;
    std::uint64_t vertices = 0;
    std::uint64_t stlBytes() const { return 84 + 50 * triangles; }
    std::uint64_t plyBytes() const { return 256 + 12 * vertices + 13 * triangles; }
};

// Called after each slab of cubes: (slabs done, slabs in all).
using MeshProgress = StepProgress;

// Errors as extractSurface, without ResourceExhausted.
Result<MeshEstimate> estimateSurface(const Volume& volume, const MeshParams& params,
                                     const CancelCheck& cancelled = {},
                                     const MeshProgress& progress = {});

// Errors: InvalidArgument (bad parameters; Labels or Zones on a volume without that channel),
// ResourceExhausted (more than 2^32 vertices), Cancelled (`cancelled`, asked once per slab of
// cubes).
Result<Mesh> extractSurface(const Volume& volume, const MeshParams& params,
                            const CancelCheck& cancelled = {}, const MeshProgress& progress = {});

enum class MeshFormat { Ply, Stl };
std::string_view meshFormatName(MeshFormat format);  // "ply", "stl" (also the file extension)

// Binary little-endian PLY (float x y z; uchar-counted uint vertex indices) or binary STL (a
// facet normal per triangle). Written in memory, so the daemon can stream it.
std::vector<std::uint8_t> encodeMesh(const Mesh& mesh, MeshFormat format);
// Atomic like writeImage: the file appears complete or not at all.
Status writeMesh(const std::filesystem::path& path, const Mesh& mesh, MeshFormat format);

}  // namespace microvol::pipeline
