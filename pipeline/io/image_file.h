#pragma once

// Reading and writing image files through OpenImageIO. TIFF, PNG and JPEG (recognised by their
// bytes, not their names: other formats are refused, so no other decoder is ever reached) of 8-
// or 16-bit unsigned samples load as a pipeline image (see image.h): 1 channel → gray, 3 → RGB;
// a 2nd (gray) or 4th (RGB) alpha channel is dropped, as microscope images carry no meaningful
// transparency.

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol::pipeline {

// Errors: NotFound (no such file), DataLoss (not TIFF, PNG or JPEG; corrupt or truncated:
// image_integrity.h), InvalidArgument (a sample type or channel count microvol does not handle,
// e.g. float or CMYK),
// ResourceExhausted (a file over kMaxEncodedBytes, or a header declaring an image that would
// decode to more than kMaxDecodedBytes: refused before decoding).
// `page` selects a page of a multi-page TIFF (0 = the first; every format has page 0).
Result<cv::Mat> readImage(const std::filesystem::path& path, int page = 0);

// The same from the bytes of a file (an upload): the one decoder of every image microvol
// takes in. `name` is for messages; TIFF, PNG and JPEG are recognised by their bytes.
// `maxDecodedBytes` (at most kMaxDecodedBytes) bounds the decoded image; the fuzz target uses a
// smaller bound so that it spends its time on parsing, not on allocating.
Result<cv::Mat> decodeImage(std::string_view bytes, const std::string& name, int page = 0,
                            std::uint64_t maxDecodedBytes = kMaxDecodedBytes);

// Number of pages (subimages) of an image file: 1 for single images, N for multi-page TIFF.
Result<int> countPages(const std::filesystem::path& path);

// The zlib level of every TIFF microvol writes (slices, a batch's intermediates, OME-TIFF
// volumes): 2 rather than zlib's default of 6. On processed sections level 6 took 1.6-6x as long
// to compress, for files only 3-10 % smaller (bench/README.md "TIFF compression level").
inline constexpr int kTiffZipLevel = 2;

// Writes a pipeline image, or an RGBA8 render (CV_8UC4, R G B A order), by extension (.png,
// .tif/.tiff, .jpg/.jpeg, ...). The file appears complete or not at all:
// pixels go to a temporary file in the same directory that is renamed into place. JPEG cannot
// hold 16-bit samples, so writing a Mono16 image as JPEG is an InvalidArgument error.
// `description`, when given, goes into the file's ImageDescription (TIFF) / comment.
Status writeImage(const std::filesystem::path& path, const cv::Mat& image,
                  std::string_view description = {});

// PNG bytes of a pipeline image or an RGBA8 render (R, G, B order), in memory (previews,
// renders and uploads).
Result<std::string> encodePng(const cv::Mat& image);

}  // namespace microvol::pipeline
