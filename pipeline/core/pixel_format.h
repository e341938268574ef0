#pragma once

// Pixel layouts a Frame can hold. Multi-byte samples are native-endian; colour samples are in
// R, G, B order (not OpenCV's customary BGR) everywhere in microvol.

#include <cstddef>
#include <string_view>

#include "pipeline/core/error.h"

namespace microvol {

enum class PixelFormat {
    Mono8,   // 1 channel, uint8
    Mono16,  // 1 channel, uint16 (a 10/12/14-bit camera stores its samples in the low bits)
    RGB8,    // 3 channels, uint8, interleaved R G B
};

std::string_view pixelFormatName(PixelFormat format);
// Parses "Mono8", "Mono16" or "RGB8" (case-sensitive, GenICam spelling); an unknown name is an
// error listing the valid ones.
Result<PixelFormat> parsePixelFormat(std::string_view name);

int channelCount(PixelFormat format);
int bytesPerSample(PixelFormat format);
// Bits of one sample's container: 8 or 16.
int containerBits(PixelFormat format);
std::size_t bytesPerPixel(PixelFormat format);

}  // namespace microvol
