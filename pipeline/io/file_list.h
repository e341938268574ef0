#pragma once

// Ordering and discovery of slice image files.

#include <filesystem>
#include <string_view>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

// Natural ("human") order: digit runs compare by value, so "s9" < "s10"; otherwise byte order.
bool naturalLess(std::string_view a, std::string_view b);

// True for the extensions microvol reads as slices (any case): .png .tif .tiff .jpg .jpeg, and
// the whole-slide formats OpenSlide reads from one named file (whole_slide.h): .svs .ndpi .scn
// .bif .mrxs .vms .vmu.
bool isSliceImageFile(const std::filesystem::path& path);

// Expands each input into slice files, in order: a directory contributes its slice image files
// in natural order of their names (not recursive); a file is taken as given. Errors: NotFound for
// a missing input, InvalidArgument when the result is empty.
Result<std::vector<std::filesystem::path>> expandSliceInputs(
    const std::vector<std::filesystem::path>& inputs);

}  // namespace microvol::pipeline
