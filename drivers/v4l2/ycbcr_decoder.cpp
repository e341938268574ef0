#include "drivers/v4l2/ycbcr_decoder.h"

#include <libv4lconvert.h>

#include "drivers/v4l2/v4l2_device.h"

namespace microvol::drivers::v4l2 {

YCbCrDecoder::YCbCrDecoder(v4lconvert_data* converter, const v4l2_format& wire)
    : converter_(converter),
      wire_(wire),
      encoding_(encodingOf(wire.fmt.pix.pixelformat, wire.fmt.pix.colorspace,
                           wire.fmt.pix.ycbcr_enc, wire.fmt.pix.quantization)) {
    planar_.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    planar_.fmt.pix = wire.fmt.pix;
    planar_.fmt.pix.pixelformat = V4L2_PIX_FMT_YUV420;
    v4lconvert_fixup_fmt(&planar_);
    scratch_.resize(planar_.fmt.pix.sizeimage);
}

namespace {

// libjpeg (inside libv4lconvert) only warns about a frame cut short and fills the rest with
// gray: a complete JPEG starts with SOI and ends with EOI, give or take the zero padding some
// UVC cameras leave after it.
bool isWholeJpeg(std::span<const std::uint8_t> data) {
    std::size_t end = data.size();
    while (end > 0 && data[end - 1] == 0) {
        --end;
    }
    return end >= 4 && data[0] == 0xff && data[1] == 0xd8 && data[end - 2] == 0xff &&
           data[end - 1] == 0xd9;
}

}  // namespace

Status YCbCrDecoder::decode(std::span<const std::uint8_t> data, Frame& out) {
    const std::uint32_t format = wire_.fmt.pix.pixelformat;
    if ((format == V4L2_PIX_FMT_MJPEG || format == V4L2_PIX_FMT_JPEG) && !isWholeJpeg(data)) {
        return fail(ErrorCode::DataLoss,
                    "{} frame is truncated or corrupt ({} bytes, no JPEG start and end markers)",
                    fourccName(format), data.size());
    }
    // libv4lconvert takes its source as non-const but only reads it.
    const int written = v4lconvert_convert(
        converter_, &wire_, &planar_, const_cast<std::uint8_t*>(data.data()),
        static_cast<int>(data.size()), scratch_.data(), static_cast<int>(scratch_.size()));
    if (written < 0) {
        return fail(ErrorCode::DataLoss, "{} frame cannot be decoded: {}",
                    fourccName(wire_.fmt.pix.pixelformat),
                    v4lconvert_get_error_message(converter_));
    }
    const std::size_t pitch = planar_.fmt.pix.bytesperline;
    convertYuv420(scratch_.data(), pitch, pitch / 2, encoding_, out);
    return {};
}

}  // namespace microvol::drivers::v4l2
