#include "pipeline/core/pixel_format.h"

#include <array>

namespace microvol {

namespace {

struct FormatInfo {
    PixelFormat format;
    std::string_view name;
    int channels;
    int bytesPerSample;
};

constexpr std::array kFormats{
    FormatInfo{PixelFormat::Mono8, "Mono8", 1, 1},
    FormatInfo{PixelFormat::Mono16, "Mono16", 1, 2},
    FormatInfo{PixelFormat::RGB8, "RGB8", 3, 1},
};

const FormatInfo& info(PixelFormat format) {
    for (const auto& entry : kFormats) {
        if (entry.format == format) {
            return entry;
        }
    }
    return kFormats.front();  // unreachable: kFormats lists every enumerator
}

}  // namespace

std::string_view pixelFormatName(PixelFormat format) {
    return info(format).name;
}

Result<PixelFormat> parsePixelFormat(std::string_view name) {
    for (const auto& entry : kFormats) {
        if (entry.name == name) {
            return entry.format;
        }
    }
    return fail(ErrorCode::InvalidArgument,
                "pixel format '{}' is unknown (valid: Mono8, Mono16, RGB8)", name);
}

int channelCount(PixelFormat format) {
    return info(format).channels;
}
int bytesPerSample(PixelFormat format) {
    return info(format).bytesPerSample;
}
int containerBits(PixelFormat format) {
    return 8 * info(format).bytesPerSample;
}
std::size_t bytesPerPixel(PixelFormat format) {
    return static_cast<std::size_t>(info(format).channels * info(format).bytesPerSample);
}

}  // namespace microvol
