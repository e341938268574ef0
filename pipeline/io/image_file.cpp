#include "pipeline/io/image_file.h"

#include <string>
#include <system_error>

#include <OpenImageIO/imageio.h>

#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"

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
    // Keep stored colour values as they are: by default OIIO premultiplies by alpha on read.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto input = OIIO::ImageInput::open(path.string(), &config);
    if (!input) {
        return fail(ErrorCode::DataLoss, "{}: cannot read image: {}", path.string(),
                    OIIO::geterror());
    }
    if (page < 0 || (page > 0 && !input->seek_subimage(page, 0))) {
        return fail(ErrorCode::OutOfRange, "{}: has no page {}", path.string(), page);
    }
    const OIIO::ImageSpec& spec = input->spec();
    if (spec.format != OIIO::TypeDesc::UINT8 && spec.format != OIIO::TypeDesc::UINT16) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: samples must be 8- or 16-bit unsigned integers, got {}", path.string(),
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
                        path.string(), spec.nchannels);
    }
    if (spec.width < 1 || spec.height < 1 || spec.width > kMaxImageSide ||
        spec.height > kMaxImageSide || spec.depth > 1) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: image must be 2-D and at most {} px per side, got {}x{}x{}", path.string(),
                    kMaxImageSide, spec.width, spec.height, spec.depth);
    }
    const bool sixteen = spec.format == OIIO::TypeDesc::UINT16;
    const int type = CV_MAKETYPE(sixteen ? CV_16U : CV_8U, keep);
    cv::Mat image(spec.height, spec.width, type);
    if (!input->read_image(page, 0, 0, keep,
                           sixteen ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8, image.data)) {
        return fail(ErrorCode::DataLoss, "{}: image data is corrupt or truncated: {}",
                    path.string(), input->geterror());
    }
    if (auto ok = checkImage(image, path.string()); !ok) {
        return tl::unexpected(ok.error());  // 16-bit RGB: readable, but not a pipeline image
    }
    return image;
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
    }
    if (!description.empty()) {
        spec.attribute("ImageDescription", std::string(description));
    }
    const auto temp = tempPathFor(path);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    if (!output->open(temp->string(), spec)) {
        return fail(ErrorCode::Io, "{}: cannot create: {}", path.string(), output->geterror());
    }
    const bool written =
        output->write_image(type, image.data, static_cast<OIIO::stride_t>(image.elemSize()),
                            static_cast<OIIO::stride_t>(image.step[0]));
    const bool closed = output->close();
    if (!written || !closed) {
        std::error_code ignored;
        std::filesystem::remove(*temp, ignored);
        return fail(ErrorCode::Io, "{}: write failed: {}", path.string(), output->geterror());
    }
    return commitFile(*temp, path);
}

}  // namespace microvol::pipeline
