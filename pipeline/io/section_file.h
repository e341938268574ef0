#pragma once

// One section image from a file, whatever kind of file holds it: a flat TIFF, PNG or JPEG
// (image_file.h) as it is, or a whole-slide image (whole_slide.h) read at a pixel size. Every
// place that takes sections — the CLI's commands, the replay camera, ImportSlice — reads them
// here, so a slide gives the same pixels through each.

#include <filesystem>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

struct SectionImage {
    cv::Mat image;  // a pipeline image (image.h)
    // The pixel size the image was read at, µm, where the file records its scale (a whole
    // slide); 0 for a flat image, whose pixel size the caller declares.
    double pixelSizeUm = 0;
    // For a whole slide, what it was read from, for the slice's record: "aperio slide, 20x
    // objective, scanned at 0.499 µm/px, level 1 of 3"; empty for a flat image.
    std::string origin;
};

// `page` selects a page of a multi-page flat TIFF. `pixelSizeUm` is the pixel size to read a
// whole slide at (0: its finest level that fits the image limits); a flat image ignores it.
// Errors: those of readImage and readSlide.
Result<SectionImage> readSection(const std::filesystem::path& path, int page = 0,
                                 double pixelSizeUm = 0);

// The same from a file's bytes (an upload), `name` naming it in messages. A whole slide arrives
// as one TIFF-based file (SVS, NDPI, SCN, BIF, Philips, pyramidal TIFF); it is read from memory
// through a memfd, never written to disk.
Result<SectionImage> decodeSection(std::string_view bytes, const std::string& name,
                                   double pixelSizeUm = 0);

// Pages of a section file as a series: 1 for a whole slide (its pages are its pyramid), the
// pages of a multi-page TIFF, else 1.
Result<int> countSections(const std::filesystem::path& path);

}  // namespace microvol::pipeline
