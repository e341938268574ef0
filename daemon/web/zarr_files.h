#pragma once

// The OME-Zarr stores beneath the export roots, read-only, for viewers on other machines
// (neuroglancer, vizarr, napari through fsspec's HTTP): the web gateway serves
// GET /zarr/<absolute path on the host> with CORS and range requests.

#include <filesystem>
#include <string>
#include <string_view>

#include "daemon/config/path_roots.h"
#include "pipeline/core/error.h"

namespace microvol::daemon {

// The bytes of the store file at `hostPath`, which must lie inside a directory named *.zarr
// beneath one of `roots` (after `..` and symlinks are resolved), be a regular file, not one of
// an unfinished write's temporary names, and hold at most 256 MiB. Every refusal is NotFound
// with the same words, so the door reveals nothing about other files.
Result<std::string> readZarrFile(const PathRoots& roots, const std::filesystem::path& hostPath);

// The Content-Type a store file is served with: JSON metadata (.zattrs, .zarray, .zgroup,
// zarr.json) as application/json, chunks as application/octet-stream.
std::string_view zarrContentType(const std::filesystem::path& file);

}  // namespace microvol::daemon
