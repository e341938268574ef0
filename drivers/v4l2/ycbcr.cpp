#include "drivers/v4l2/ycbcr.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <array>
#include <cmath>

namespace microvol::drivers::v4l2 {

YCbCrEncoding encodingOf(std::uint32_t pixelFormat, std::uint32_t colorspace,
                         std::uint32_t ycbcrEncoding, std::uint32_t quantization) {
    YCbCrEncoding encoding;
    if (ycbcrEncoding == V4L2_YCBCR_ENC_DEFAULT) {
        ycbcrEncoding = V4L2_MAP_YCBCR_ENC_DEFAULT(colorspace);
    }
    if (ycbcrEncoding == V4L2_YCBCR_ENC_709 || ycbcrEncoding == V4L2_YCBCR_ENC_XV709) {
        encoding.kr = 0.2126;
        encoding.kb = 0.0722;
    }
    const bool jpeg = pixelFormat == V4L2_PIX_FMT_MJPEG || pixelFormat == V4L2_PIX_FMT_JPEG;
    if (quantization == V4L2_QUANTIZATION_DEFAULT) {
        quantization = V4L2_MAP_QUANTIZATION_DEFAULT(false, colorspace, ycbcrEncoding);
    }
    encoding.fullRange = jpeg || quantization == V4L2_QUANTIZATION_FULL_RANGE;
    return encoding;
}

namespace {

std::uint8_t toByte(double value) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
}

}  // namespace

void convertYuv420(const std::uint8_t* planes, std::size_t yPitch, std::size_t cPitch,
                   const YCbCrEncoding& encoding, Frame& out) {
    const int width = out.width();
    const int height = out.height();
    // Studio range: Y' spans 219 codes from 16, chroma 224 codes around 128.
    const double yScale = encoding.fullRange ? 1.0 : 255.0 / 219.0;
    const double yOffset = encoding.fullRange ? 0.0 : 16.0;
    const double cScale = encoding.fullRange ? 1.0 : 255.0 / 224.0;
    std::array<std::uint8_t, 256> luma{};
    for (int code = 0; code < 256; ++code) {
        luma[code] = toByte((code - yOffset) * yScale);
    }
    const std::uint8_t* yPlane = planes;
    if (out.format() == PixelFormat::Mono8) {
        for (int y = 0; y < height; ++y) {
            const std::uint8_t* in = yPlane + yPitch * y;
            std::uint8_t* row = out.row(y);
            for (int x = 0; x < width; ++x) {
                row[x] = luma[in[x]];
            }
        }
        return;
    }
    // R' = Y' + 2(1-Kr) Cr, B' = Y' + 2(1-Kb) Cb, G' from Y' = Kr R' + Kg G' + Kb B'.
    const double kg = 1.0 - encoding.kr - encoding.kb;
    const double crToR = 2.0 * (1.0 - encoding.kr) * cScale;
    const double cbToB = 2.0 * (1.0 - encoding.kb) * cScale;
    const double cbToG = -2.0 * encoding.kb * (1.0 - encoding.kb) / kg * cScale;
    const double crToG = -2.0 * encoding.kr * (1.0 - encoding.kr) / kg * cScale;
    const std::uint8_t* cbPlane = yPlane + yPitch * static_cast<std::size_t>(height);
    // libv4lconvert's 4:2:0 layout has height / 2 chroma rows (an odd last row reuses the one
    // above).
    const int chromaRows = std::max(1, height / 2);
    const std::uint8_t* crPlane = cbPlane + cPitch * static_cast<std::size_t>(chromaRows);
    for (int y = 0; y < height; ++y) {
        const std::uint8_t* in = yPlane + yPitch * y;
        const int chromaRow = std::min(y / 2, chromaRows - 1);
        const std::uint8_t* cb = cbPlane + cPitch * chromaRow;
        const std::uint8_t* cr = crPlane + cPitch * chromaRow;
        std::uint8_t* row = out.row(y);
        for (int x = 0; x < width; ++x) {
            const double l = (in[x] - yOffset) * yScale;
            const double u = cb[x / 2] - 128.0;
            const double v = cr[x / 2] - 128.0;
            row[3 * x + 0] = toByte(l + crToR * v);
            row[3 * x + 1] = toByte(l + cbToG * u + crToG * v);
            row[3 * x + 2] = toByte(l + cbToB * u);
        }
    }
}

}  // namespace microvol::drivers::v4l2
