#include "pipeline/io/image_file.h"

#include <algorithm>
#include <array>
#include <fstream>
#include <string>
#include <system_error>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_integrity.h"

namespace microvol::pipeline {

namespace {

std::string lowerExtension(const std::filesystem::path& path) {
    std::string ext = path.extension().string();
    for (auto& c : ext) {
        c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
    return ext;
}

}  // namespace

Result<int> countPages(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        return fail(ErrorCode::NotFound, "{}: no such image file", path.string());
    }
    auto input = OIIO::ImageInput::open(path.string());
    if (!input) {
        return fail(ErrorCode::DataLoss, "{}: cannot read image: {}", path.string(),
                    OIIO::geterror());
    }
    int pages = 1;
    while (input->seek_subimage(pages, 0)) {
        ++pages;
    }
    return pages;
}

Result<cv::Mat> readImage(const std::filesystem::path& path, int page) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        return fail(ErrorCode::NotFound, "{}: no such image file", path.string());
    }
    const auto size = std::filesystem::file_size(path, ec);
    if (ec) {
        return fail(ErrorCode::Io, "{}: cannot read: {}", path.string(), ec.message());
    }
    if (size > kMaxEncodedBytes) {
        return fail(ErrorCode::ResourceExhausted, "{}: {} bytes exceed the limit of {} per image",
                    path.string(), size, kMaxEncodedBytes);
    }
    std::string bytes(size, '\0');
    std::ifstream in(path, std::ios::binary);
    if (!in.read(bytes.data(), static_cast<std::streamsize>(size))) {
        return fail(ErrorCode::Io, "{}: cannot read", path.string());
    }
    return decodeImage(bytes, path.string(), page);
}

namespace {

Result<cv::Mat> decodeUnguarded(std::string_view bytes, const std::string& name, int page,
                                std::uint64_t maxDecodedBytes) {
    if (bytes.empty()) {
        return fail(ErrorCode::DataLoss, "{}: empty image file", name);
    }
    if (bytes.size() > kMaxEncodedBytes) {
        return fail(ErrorCode::ResourceExhausted, "{}: {} bytes exceed the limit of {} per image",
                    name, bytes.size(), kMaxEncodedBytes);
    }
    if (auto ok = checkComplete(bytes, name); !ok) {
        return tl::unexpected(ok.error());
    }
    // TIFF, PNG and JPEG only, recognised by their bytes (an upload's name may say anything):
    // OpenImageIO would otherwise probe every reader it has, and some (HEIF) allocate gigabytes
    // for a few bytes of garbage (found by the image_decode fuzz target).
    static constexpr std::array<const char*, 3> kReaderNames{"image.tif", "image.png", "image.jpg"};
    const EncodedFormat format = sniffFormat(bytes);
    if (format == EncodedFormat::Other) {
        return fail(ErrorCode::DataLoss, "{}: not a TIFF, PNG or JPEG image", name);
    }
    const std::string readerName = kReaderNames[static_cast<std::size_t>(format)];
    // Keep stored colour values as they are: by default OIIO premultiplies by alpha on read.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    OIIO::Filesystem::IOMemReader memory(bytes.data(), bytes.size());
    // The proxy goes in the configuration too: OIIO 2.4 ignores the argument for some readers
    // (PNG) when a configuration is given.
    void* proxy = &memory;
    config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy);
    // That reader alone: ImageInput::open would, when it fails, try every other reader on the
    // bytes (the RAW one's LibRaw clears megabytes per attempt: 90 % of the image_decode fuzz
    // target's time was that memset), so a bad upload could reach readers it never names.
    auto input = OIIO::ImageInput::create(readerName, /*do_open=*/false, &config, &memory);
    if (!input) {
        return fail(ErrorCode::DataLoss, "{}: cannot read image: {}", name, OIIO::geterror());
    }
    input->set_ioproxy(&memory);
    OIIO::ImageSpec opened;
    if (!input->open(readerName, opened, config)) {
        return fail(ErrorCode::DataLoss, "{}: cannot read image: {}", name, input->geterror());
    }
    if (page < 0 || (page > 0 && !input->seek_subimage(page, 0))) {
        return fail(ErrorCode::OutOfRange, "{}: has no page {}", name, page);
    }
    const OIIO::ImageSpec& spec = input->spec();
    if (spec.format != OIIO::TypeDesc::UINT8 && spec.format != OIIO::TypeDesc::UINT16) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: samples must be 8- or 16-bit unsigned integers, got {}", name,
                    spec.format.c_str());
    }
    int keep = 0;
    switch (spec.nchannels) {
        case 1:
        case 2:
            keep = 1;
            break;
        case 3:
        case 4:
            keep = 3;
            break;
        default:
            return fail(ErrorCode::InvalidArgument,
                        "{}: image must have 1-4 channels (gray, gray+alpha, RGB, RGBA), got {}",
                        name, spec.nchannels);
    }
    if (spec.width < 1 || spec.height < 1 || spec.width > kMaxImageSide ||
        spec.height > kMaxImageSide || spec.depth > 1) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: image must be 2-D and at most {} px per side, got {}x{}x{}", name,
                    kMaxImageSide, spec.width, spec.height, spec.depth);
    }
    const bool sixteen = spec.format == OIIO::TypeDesc::UINT16;
    const std::uint64_t decoded = static_cast<std::uint64_t>(spec.width) *
                                  static_cast<std::uint64_t>(spec.height) *
                                  static_cast<std::uint64_t>(keep) * (sixteen ? 2u : 1u);
    if (decoded > std::min(maxDecodedBytes, kMaxDecodedBytes)) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: {}x{} px would decode to {} bytes, more than the limit of {} per image",
                    name, spec.width, spec.height, decoded,
                    std::min(maxDecodedBytes, kMaxDecodedBytes));
    }
    // A tiled file is read tile by tile through a buffer of one tile of every channel: a small
    // file declaring huge tiles (found by the fuzzer: 1 KiB, 48x36 px, a 4 GiB tile) must be
    // refused like a huge image.
    if (spec.tile_width > 0) {
        const std::uint64_t tileBytes = static_cast<std::uint64_t>(spec.tile_width) *
                                        static_cast<std::uint64_t>(std::max(spec.tile_height, 1)) *
                                        static_cast<std::uint64_t>(std::max(spec.tile_depth, 1)) *
                                        static_cast<std::uint64_t>(spec.nchannels) *
                                        (sixteen ? 2u : 1u);
        if (spec.tile_width > kMaxImageSide || spec.tile_height > kMaxImageSide ||
            tileBytes > std::min(maxDecodedBytes, kMaxDecodedBytes)) {
            return fail(ErrorCode::ResourceExhausted,
                        "{}: tiles of {}x{} px would decode to {} bytes each, more than the limit "
                        "of {} per image",
                        name, spec.tile_width, spec.tile_height, tileBytes,
                        std::min(maxDecodedBytes, kMaxDecodedBytes));
        }
    }
    // A stripped TIFF is read strip by strip through a buffer of RowsPerStrip rows, which
    // OpenImageIO does not clamp to the image's height (found by the fuzzer: 372 bytes, 12x9 px,
    // RowsPerStrip 385875977, a 4.6 GB buffer): refused like a huge image. A negative value is
    // the unsigned 2^32 - 1 that some writers use for "one strip".
    if (spec.tile_width <= 0) {
        if (const int declared = spec.get_int_attribute("tiff:RowsPerStrip", 0); declared != 0) {
            const std::uint64_t rows =
                declared > 0 ? static_cast<std::uint64_t>(declared) : std::uint64_t{0xffffffffu};
            const std::uint64_t stripBytes = rows * static_cast<std::uint64_t>(spec.width) *
                                             static_cast<std::uint64_t>(spec.nchannels) *
                                             (sixteen ? 2u : 1u);
            if (stripBytes > std::min(maxDecodedBytes, kMaxDecodedBytes)) {
                return fail(ErrorCode::ResourceExhausted,
                            "{}: strips of {} rows of {} px would decode to {} bytes each, more "
                            "than the limit of {} per image",
                            name, rows, spec.width, stripBytes,
                            std::min(maxDecodedBytes, kMaxDecodedBytes));
            }
        }
    }
    const int type = CV_MAKETYPE(sixteen ? CV_16U : CV_8U, keep);
    cv::Mat image(spec.height, spec.width, type);
    // The file's own sample type asked for as "native" (UNKNOWN): OpenImageIO then reads straight
    // into the image. Naming the type, even the same one, sends every read through a conversion
    // buffer of about 64 MB (OIIO 2.4's read_scanlines) and a copy; under the fuzzer's ASan that
    // was 80 % of the time. Files with per-channel types still name the common one.
    const OIIO::TypeDesc asked =
        !spec.channelformats.empty() ? spec.format : OIIO::TypeDesc::UNKNOWN;
    if (!input->read_image(page, 0, 0, keep, asked, image.data) || input->has_error()) {
        return fail(ErrorCode::DataLoss, "{}: image data is corrupt or truncated: {}", name,
                    input->geterror());
    }
    if (auto ok = checkImage(image, name); !ok) {
        return tl::unexpected(ok.error());  // 16-bit RGB: readable, but not a pipeline image
    }
    return image;
}

}  // namespace

Result<cv::Mat> decodeImage(std::string_view bytes, const std::string& name, int page,
                            std::uint64_t maxDecodedBytes) {
    // OpenImageIO throws on some malformed files (found by the fuzzer: std::length_error from
    // read_tiles on a 309-byte tiled TIFF, tests/data/bad/tile-length-error.tif): that is the
    // file's fault, answered like any other undecodable file.
    try {
        return decodeUnguarded(bytes, name, page, maxDecodedBytes);
    } catch (const std::exception& e) {
        return fail(ErrorCode::DataLoss, "{}: image data cannot be decoded: {}", name, e.what());
    }
}

Status writeImage(const std::filesystem::path& path, const cv::Mat& image,
                  std::string_view description) {
    if (image.type() != CV_8UC4) {  // RGBA8: renders, the one output-only layout
        if (auto ok = checkImage(image, path.string()); !ok) {
            return ok;
        }
    }
    const std::string ext = lowerExtension(path);
    if (image.depth() == CV_16U && (ext == ".jpg" || ext == ".jpeg")) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: JPEG holds only 8-bit samples; write 16-bit images as .tif or .png",
                    path.string());
    }
    auto output = OIIO::ImageOutput::create(path.string());
    if (!output) {
        return fail(ErrorCode::InvalidArgument, "{}: no image writer for extension '{}'",
                    path.string(), ext);
    }
    const OIIO::TypeDesc type =
        image.depth() == CV_16U ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8;
    OIIO::ImageSpec spec(image.cols, image.rows, image.channels(), type);
    if (ext == ".tif" || ext == ".tiff") {
        spec.attribute("compression", "zip");
        spec.attribute("tiff:zipquality", kTiffZipLevel);
    }
    if (!description.empty()) {
        spec.attribute("ImageDescription", std::string(description));
    }
    const auto temp = tempPathFor(path);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    std::error_code ignored;
    if (!output->open(temp->string(), spec)) {
        const Error error = writeFailure(
            path, fmt::format("{}: cannot create: {}", path.string(), output->geterror()));
        std::filesystem::remove(*temp, ignored);
        return tl::unexpected(error);
    }
    const bool written =
        output->write_image(type, image.data, static_cast<OIIO::stride_t>(image.elemSize()),
                            static_cast<OIIO::stride_t>(image.step[0]));
    const bool closed = output->close();
    if (!written || !closed) {
        // Judged before the partial file goes: its removal frees the space that ran out.
        const Error error = writeFailure(
            path, fmt::format("{}: write failed: {}", path.string(), output->geterror()));
        std::filesystem::remove(*temp, ignored);
        return tl::unexpected(error);
    }
    return commitFile(*temp, path);
}

Result<std::string> encodePng(const cv::Mat& image) {
    cv::Mat ordered = image;  // OpenCV's codec wants BGR
    if (image.channels() == 3) {
        cv::cvtColor(image, ordered, cv::COLOR_RGB2BGR);
    } else if (image.channels() == 4) {
        cv::cvtColor(image, ordered, cv::COLOR_RGBA2BGRA);
    }
    std::vector<std::uint8_t> bytes;
    if (!cv::imencode(".png", ordered, bytes)) {
        return fail(ErrorCode::Internal, "PNG encoding failed");
    }
    return std::string(bytes.begin(), bytes.end());
}

}  // namespace microvol::pipeline
