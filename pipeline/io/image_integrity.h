#pragma once

// Whether an encoded image is all there before it is decoded: decoders fill what a truncated
// file lacks with zeros (libtiff for strips past the end of the file, libjpeg for a missing tail)
// and report success, so a half-copied section would be stored as a whole one.
//   TIFF: every strip and tile of every page lies within the bytes (libtiff reads the
//         directories);
//   JPEG: the end-of-image marker closes the data (within its last KiB: some writers pad);
//   PNG:  the IEND chunk closes the data.
// Other formats pass (their decoders' own checks apply).

#include <string_view>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

enum class EncodedFormat { Tiff, Png, Jpeg, Other };

// By the leading bytes (magic numbers), not the name.
EncodedFormat sniffFormat(std::string_view bytes);

// Errors: DataLoss naming `what` and the part missing ("x.tif: page 0 strip 3 ends at byte
// 200256, past the end of the file (100128 bytes)").
Status checkComplete(std::string_view bytes, std::string_view what);

}  // namespace microvol::pipeline
