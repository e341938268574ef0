#pragma once

// Reading an input file the user named (a transform, a classifier, GeoJSON, a zone table, an
// image to import): the whole file, with a size limit so that a wrong path (a disk image, a
// device) is an error, not an allocation of its size.

#include <cstddef>
#include <string>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol::cli {

// NotFound when it cannot be opened, ResourceExhausted beyond `maxBytes`; errors name the path.
Result<std::string> readInputFile(const std::string& path,
                                  std::size_t maxBytes = kMaxInputFileBytes);

}  // namespace microvol::cli
