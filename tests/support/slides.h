#pragma once

// Whole-slide images for tests, made the way scanners' software makes them: a generic pyramidal
// TIFF by vips (Debian's libvips-tools), from a real stained section enlarged to a scan's size.

#include <filesystem>
#include <string>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "tests/support/scratch.h"
#include "tests/support/test_data.h"

namespace microvol::testing {

inline bool haveVips() {
    return runCommand("command -v vips").exitCode == 0;
}

// tests/data's IHC section (512 x 512) enlarged to `side` x `side`: the level 0 of the slides.
inline cv::Mat slideSource(int side = 2048) {
    auto ihc = pipeline::readImage(ihcImagePath());
    cv::Mat source;
    if (ihc) {
        cv::resize(*ihc, source, cv::Size(side, side), 0, 0, cv::INTER_CUBIC);
    }
    return source;
}

// `from` (any image vips reads) as a pyramidal tiled TIFF at `out`, each level half the one
// before, its resolution tags at `pixelUm` (0: vips' default, which records no microscope's
// pixel size). Returns vips' exit status and output.
inline CommandResult makeVipsPyramid(const std::filesystem::path& from,
                                     const std::filesystem::path& out, double pixelUm) {
    std::string command = fmt::format(
        "vips tiffsave '{}' '{}' --tile --pyramid --compression deflate --tile-width 256 "
        "--tile-height 256",
        from.string(), out.string());
    if (pixelUm > 0) {
        command += fmt::format(" --xres {0} --yres {0}", 1000.0 / pixelUm);  // px per mm
    }
    return runCommand(command);
}

}  // namespace microvol::testing
