#include "pipeline/core/frame.h"

namespace microvol {

Frame::Frame(PixelFormat format, int width, int height, int significantBits)
    : format_(format),
      width_(width),
      height_(height),
      stride_(static_cast<std::size_t>(width) * bytesPerPixel(format)),
      significantBits_(significantBits),
      pixels_(stride_ * static_cast<std::size_t>(height)) {}

Result<Frame> Frame::create(PixelFormat format, int width, int height, int significantBits) {
    if (width < 1 || width > kMaxImageSide || height < 1 || height > kMaxImageSide) {
        return fail(ErrorCode::InvalidArgument,
                    "frame size must be within 1..{} px per side, got {}x{}", kMaxImageSide, width,
                    height);
    }
    const int container = containerBits(format);
    if (significantBits == 0) {
        significantBits = container;
    }
    if (significantBits < 1 || significantBits > container) {
        return fail(ErrorCode::InvalidArgument,
                    "frame significant bits must be within 1..{} for {}, got {}", container,
                    pixelFormatName(format), significantBits);
    }
    return Frame(format, width, height, significantBits);
}

}  // namespace microvol
