#pragma once

// Whole-slide images — the pyramidal files of slide scanners: Aperio SVS, Hamamatsu NDPI,
// 3DHISTECH MIRAX, Leica SCN, Ventana BIF, Philips TIFF and pyramidal generic TIFF — read
// through OpenSlide as one section at a chosen pixel size. OpenSlide delivers 8-bit colour with
// alpha; what the scanner did not image is composited onto the slide's background colour (white
// where it records none), so a section is always RGB8 (image.h), whatever the scanner stored.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

struct SlideLevel {
    std::int64_t width = 0;
    std::int64_t height = 0;
    double downsample = 1;  // level 0's pixels per pixel of this level
};

struct SlideInfo {
    std::string vendor;              // OpenSlide's name of the format: aperio, generic-tiff, ...
    std::vector<SlideLevel> levels;  // [0] is the scan at full resolution, then coarser
    // Level 0's pixel size from the scanner's metadata (OpenSlide's openslide.mpp-x/-y, or a
    // generic TIFF's resolution tags in pixels per centimetre or inch); 0 = not recorded.
    double pixelWidthUm = 0;
    double pixelHeightUm = 0;
    double objective = 0;  // the objective's magnification (openslide.objective-power); 0 = unknown

    bool hasPixelSize() const { return pixelWidthUm > 0 && pixelHeightUm > 0; }
};

// True when OpenSlide recognises the file as a whole-slide image: a scanner vendor's format, or
// a generic tiled TIFF holding a pyramid (a smaller tiled level after the first). A flat image,
// and a multi-page TIFF of equal pages (a series), are not whole slides.
bool isWholeSlide(const std::filesystem::path& path);

// The slide's levels, pixel size and objective. Errors: NotFound; DataLoss (not a whole-slide
// image, or one OpenSlide cannot read).
Result<SlideInfo> inspectSlide(const std::filesystem::path& path);

// The finest square pixel size, µm, at which the whole slide can be read as one section: its
// scan's, or where that exceeds the image limits (limits.h) the finest that fits, rounded up to
// three significant digits; 0 when the slide records no pixel size.
double finestFittingPixelUm(const SlideInfo& info);

struct SlideSection {
    cv::Mat image;           // RGB8
    double pixelSizeUm = 0;  // the (square) pixel size it was read at; 0 = the slide records none
    int level = 0;           // the pyramid level its pixels came from
    SlideInfo info;
};

// Reads the whole slide as one section of square `pixelSizeUm` pixels: from the coarsest
// pyramid level whose pixels are no larger than that, reduced by area averaging to exactly that
// pixel size (each side: level 0's side × level 0's pixel size / pixelSizeUm, rounded).
// pixelSizeUm = 0 reads the finest level that fits the image limits (limits.h) as it is.
// `name` names the slide in messages (default: the path).
// Errors: NotFound; DataLoss (not a whole slide, or corrupt); InvalidArgument (a pixel size but
// no pixel size in the slide's metadata; a pixel size finer than the scan, by more than 1 %);
// ResourceExhausted (the section, or the level it is reduced from, would exceed the image
// limits: the message names the finest pixel size that fits).
Result<SlideSection> readSlide(const std::filesystem::path& path, double pixelSizeUm = 0,
                               const std::string& name = {});

// readSlide when `path` is a whole slide (isWholeSlide), opening it once; nullopt when it is
// not one (or OpenSlide cannot open it: a flat image's reader then says what is wrong).
std::optional<Result<SlideSection>> readIfWholeSlide(const std::filesystem::path& path,
                                                     double pixelSizeUm = 0,
                                                     const std::string& name = {});

}  // namespace microvol::pipeline
