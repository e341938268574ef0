#include "pipeline/io/whole_slide.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>
#include <optional>
#include <string_view>
#include <system_error>

#include <openslide.h>
#include <tbb/parallel_for.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/limits.h"

namespace microvol::pipeline {

namespace {

using SlideHandle = std::unique_ptr<openslide_t, decltype(&openslide_close)>;

// A pixel size a scanner could have recorded, µm: anything else (a TIFF's 72 dpi default is
// 353 µm) is taken as not recorded.
constexpr double kMaxScanPixelUm = 100.0;
// Reading a level finer than asked is avoided within this tolerance: a scan recorded at
// 0.499 µm/px read at 0.5 or 1.0 µm/px uses the level at hand, not one four times larger.
constexpr double kPixelTolerance = 0.01;
// One band of a level read at once: OpenSlide's ARGB, 32 MiB.
constexpr std::int64_t kBandPixels = 8 << 20;
constexpr int kDefaultTileHeight = 256;
// Scanners write tiles of 240 to 1024 px; 8192 px (256 MiB of ARGB) is beyond any.
constexpr int kMaxTileSide = 8192;

std::optional<double> number(openslide_t* slide, const char* property) {
    const char* text = openslide_get_property_value(slide, property);
    if (text == nullptr) {
        return std::nullopt;
    }
    // from_chars: OpenSlide writes its numbers in the C locale, whatever the process's is.
    const std::string_view view(text);
    double value = 0;
    const auto [end, ec] = std::from_chars(view.data(), view.data() + view.size(), value);
    if (ec != std::errc() || end == view.data() || !std::isfinite(value)) {
        return std::nullopt;
    }
    return value;
}

double plausiblePixel(std::optional<double> um) {
    return um && *um > 0 && *um <= kMaxScanPixelUm ? *um : 0.0;
}

// Level 0's pixel size: OpenSlide's own properties, or (generic TIFF, for which OpenSlide 3.4
// sets none) the TIFF resolution tags it passes through.
void readPixelSize(openslide_t* slide, SlideInfo& info) {
    info.pixelWidthUm = plausiblePixel(number(slide, OPENSLIDE_PROPERTY_NAME_MPP_X));
    info.pixelHeightUm = plausiblePixel(number(slide, OPENSLIDE_PROPERTY_NAME_MPP_Y));
    if (info.hasPixelSize()) {
        return;
    }
    const char* unit = openslide_get_property_value(slide, "tiff.ResolutionUnit");
    const auto x = number(slide, "tiff.XResolution");
    const auto y = number(slide, "tiff.YResolution");
    if (unit == nullptr || !x || !y || !(*x > 0) || !(*y > 0)) {
        info.pixelWidthUm = info.pixelHeightUm = 0;
        return;
    }
    const std::string_view u(unit);
    const double umPerUnit = u == "centimeter" ? 1e4 : u == "inch" ? 25400.0 : 0.0;
    info.pixelWidthUm = plausiblePixel(umPerUnit / *x);
    info.pixelHeightUm = plausiblePixel(umPerUnit / *y);
    if (!info.hasPixelSize()) {
        info.pixelWidthUm = info.pixelHeightUm = 0;
    }
}

Result<SlideInfo> describe(openslide_t* slide, const std::string& name) {
    SlideInfo info;
    if (const char* vendor = openslide_get_property_value(slide, OPENSLIDE_PROPERTY_NAME_VENDOR)) {
        info.vendor = vendor;
    }
    const std::int32_t count = openslide_get_level_count(slide);
    for (std::int32_t level = 0; level < count; ++level) {
        SlideLevel l;
        openslide_get_level_dimensions(slide, level, &l.width, &l.height);
        l.downsample = openslide_get_level_downsample(slide, level);
        if (l.width < 1 || l.height < 1 || !(l.downsample >= 1)) {
            break;  // an error; reported below
        }
        info.levels.push_back(l);
    }
    if (const char* error = openslide_get_error(slide); error != nullptr || info.levels.empty()) {
        return fail(ErrorCode::DataLoss, "{}: cannot read the slide: {}", name,
                    error != nullptr ? error : "it has no levels");
    }
    readPixelSize(slide, info);
    info.objective =
        std::max(0.0, number(slide, OPENSLIDE_PROPERTY_NAME_OBJECTIVE_POWER).value_or(0.0));
    return info;
}

Result<SlideHandle> open(const std::filesystem::path& path, const std::string& name) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
        return fail(ErrorCode::NotFound, "{}: no such slide file", name);
    }
    SlideHandle slide(openslide_open(path.c_str()), &openslide_close);
    if (!slide) {
        return fail(ErrorCode::DataLoss, "{}: not a whole-slide image OpenSlide can read", name);
    }
    if (const char* error = openslide_get_error(slide.get())) {
        return fail(ErrorCode::DataLoss, "{}: cannot read the slide: {}", name, error);
    }
    return slide;
}

bool fits(std::int64_t width, std::int64_t height) {
    return width <= kMaxImageSide && height <= kMaxImageSide &&
           static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height) * 3u <=
               kMaxDecodedBytes;
}

cv::Vec3b backgroundOf(openslide_t* slide) {
    cv::Vec3b white(255, 255, 255);
    const char* text =
        openslide_get_property_value(slide, OPENSLIDE_PROPERTY_NAME_BACKGROUND_COLOR);
    if (text == nullptr || std::string_view(text).size() != 6) {
        return white;
    }
    unsigned rgb = 0;
    const auto [end, ec] = std::from_chars(text, text + 6, rgb, 16);
    if (ec != std::errc() || end != text + 6) {
        return white;
    }
    return {static_cast<std::uint8_t>(rgb >> 16), static_cast<std::uint8_t>(rgb >> 8),
            static_cast<std::uint8_t>(rgb)};
}

// OpenSlide's premultiplied ARGB (one native-endian word per pixel) over an opaque background
// colour, as RGB8: out = colour + background × (1 − alpha).
void composite(const std::uint32_t* argb, int width, cv::Vec3b background, std::uint8_t* rgb) {
    for (int x = 0; x < width; ++x) {
        const std::uint32_t p = argb[x];
        const unsigned alpha = p >> 24;
        unsigned c[3] = {(p >> 16) & 0xffu, (p >> 8) & 0xffu, p & 0xffu};
        if (alpha != 255) {
            for (int k = 0; k < 3; ++k) {
                c[k] = std::min(255u, c[k] + (background[k] * (255 - alpha) + 127) / 255);
            }
        }
        rgb[3 * x] = static_cast<std::uint8_t>(c[0]);
        rgb[3 * x + 1] = static_cast<std::uint8_t>(c[1]);
        rgb[3 * x + 2] = static_cast<std::uint8_t>(c[2]);
    }
}

struct ReadPlan {
    int level = 0;
    std::int64_t width = 0;  // of the section
    std::int64_t height = 0;
    double pixelSizeUm = 0;
};

Result<ReadPlan> plan(const SlideInfo& info, double pixelSizeUm, const std::string& name) {
    if (!std::isfinite(pixelSizeUm) || pixelSizeUm < 0) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: pixel size must be > 0 µm (or 0: the finest level that fits), got {}",
                    name, pixelSizeUm);
    }
    const auto& levels = info.levels;
    const auto fitting = std::find_if(levels.begin(), levels.end(),
                                      [](const SlideLevel& l) { return fits(l.width, l.height); });
    if (pixelSizeUm == 0 && fitting == levels.end()) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: even its coarsest level ({}x{} px) exceeds the image limits", name,
                    levels.back().width, levels.back().height);
    }
    if (!info.hasPixelSize()) {
        if (pixelSizeUm > 0) {
            return fail(ErrorCode::InvalidArgument,
                        "{}: its metadata records no pixel size, so it cannot be read at {} µm/px; "
                        "read it without a pixel size (its finest level that fits) and declare "
                        "the pixel size instead",
                        name, pixelSizeUm);
        }
        return ReadPlan{static_cast<int>(fitting - levels.begin()), fitting->width, fitting->height,
                        0.0};
    }
    const double coarser = std::max(info.pixelWidthUm, info.pixelHeightUm);
    if (pixelSizeUm == 0) {
        pixelSizeUm = coarser * fitting->downsample;  // the finest level that fits, as it is
    }
    if (pixelSizeUm < coarser * (1 - kPixelTolerance)) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: scanned at {:.4g} µm/px, it cannot be read at {} µm/px (finer than the "
                    "scan)",
                    name, coarser, pixelSizeUm);
    }
    ReadPlan p;
    p.pixelSizeUm = pixelSizeUm;
    // Rounded in double: a pixel size absurdly finer than the limits allow must not overflow.
    p.width = static_cast<std::int64_t>(
        std::min(1e12, std::max(1.0, std::round(static_cast<double>(levels[0].width) *
                                                info.pixelWidthUm / pixelSizeUm))));
    p.height = static_cast<std::int64_t>(
        std::min(1e12, std::max(1.0, std::round(static_cast<double>(levels[0].height) *
                                                info.pixelHeightUm / pixelSizeUm))));
    if (!fits(p.width, p.height)) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: at {} µm/px the section is {}x{} px, more than the image limits ({} px "
                    "per side, {} bytes); read it at {} µm/px or coarser",
                    name, pixelSizeUm, p.width, p.height, kMaxImageSide, kMaxDecodedBytes,
                    finestFittingPixelUm(info));
    }
    for (std::size_t l = 0; l < levels.size(); ++l) {
        if (coarser * levels[l].downsample <= pixelSizeUm * (1 + kPixelTolerance)) {
            p.level = static_cast<int>(l);
        }
    }
    // The level is reduced across first (band by band), then down: the partly reduced level
    // must fit the limit too.
    const auto& level = levels[static_cast<std::size_t>(p.level)];
    const auto between =
        static_cast<std::uint64_t>(p.width) * static_cast<std::uint64_t>(level.height) * 3u;
    if (between > kMaxDecodedBytes) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: reading it at {} µm/px reduces level {} ({}x{} px) through {} bytes, "
                    "more than the limit of {}; choose a coarser pixel size",
                    name, pixelSizeUm, p.level, level.width, level.height, between,
                    kMaxDecodedBytes);
    }
    return p;
}

}  // namespace

namespace {

// The whole-slide rule (whole_slide.h) for a slide OpenSlide opened.
bool isPyramid(const SlideInfo& info) {
    return info.vendor != "generic-tiff" ||
           (info.levels.size() >= 2 && info.levels[1].width < info.levels[0].width);
}

// The section from an opened slide (readSlide's contract).
Result<SlideSection> readOpened(openslide_t* osr, SlideInfo info, double pixelSizeUm,
                                const std::string& shown);

}  // namespace

bool isWholeSlide(const std::filesystem::path& path) {
    if (openslide_detect_vendor(path.c_str()) == nullptr) {
        return false;
    }
    auto slide = open(path, path.string());
    auto info = slide ? describe(slide->get(), path.string())
                      : Result<SlideInfo>(tl::unexpected(slide.error()));
    return info && isPyramid(*info);
}

std::optional<Result<SlideSection>> readIfWholeSlide(const std::filesystem::path& path,
                                                     double pixelSizeUm, const std::string& name) {
    if (openslide_detect_vendor(path.c_str()) == nullptr) {
        return std::nullopt;
    }
    const std::string shown = name.empty() ? path.string() : name;
    auto slide = open(path, shown);
    auto info =
        slide ? describe(slide->get(), shown) : Result<SlideInfo>(tl::unexpected(slide.error()));
    if (!info || !isPyramid(*info)) {
        return std::nullopt;  // for the flat-image reader, which names what is wrong
    }
    return readOpened(slide->get(), std::move(*info), pixelSizeUm, shown);
}

double finestFittingPixelUm(const SlideInfo& info) {
    if (!info.hasPixelSize() || info.levels.empty()) {
        return 0;
    }
    const double w = static_cast<double>(info.levels[0].width) * info.pixelWidthUm;
    const double h = static_cast<double>(info.levels[0].height) * info.pixelHeightUm;
    const double needed =
        std::max({w / kMaxImageSide, h / kMaxImageSide,
                  std::sqrt(w * h * 3.0 / static_cast<double>(kMaxDecodedBytes))}) *
        1.001;
    const double scan = std::max(info.pixelWidthUm, info.pixelHeightUm);
    if (needed <= scan) {
        return scan;  // the whole scan fits
    }
    const double unit = std::pow(10.0, std::floor(std::log10(needed)) - 2);
    // Printed and parsed back: 0.0271, not 0.027100000000000003.
    return std::stod(fmt::format("{:.3g}", std::ceil(needed / unit) * unit));
}

Result<SlideInfo> inspectSlide(const std::filesystem::path& path) {
    auto slide = open(path, path.string());
    if (!slide) {
        return tl::unexpected(slide.error());
    }
    return describe(slide->get(), path.string());
}

Result<SlideSection> readSlide(const std::filesystem::path& path, double pixelSizeUm,
                               const std::string& name) {
    const std::string shown = name.empty() ? path.string() : name;
    auto slide = open(path, shown);
    if (!slide) {
        return tl::unexpected(slide.error());
    }
    auto info = describe(slide->get(), shown);
    if (!info) {
        return tl::unexpected(info.error());
    }
    return readOpened(slide->get(), std::move(*info), pixelSizeUm, shown);
}

namespace {

Result<SlideSection> readOpened(openslide_t* osr, SlideInfo slideInfo, double pixelSizeUm,
                                const std::string& shown) {
    auto p = plan(slideInfo, pixelSizeUm, shown);
    if (!p) {
        return tl::unexpected(p.error());
    }
    const SlideLevel& level = slideInfo.levels[static_cast<std::size_t>(p->level)];
    const int levelWidth = static_cast<int>(level.width);
    const int levelHeight = static_cast<int>(level.height);
    const int width = static_cast<int>(p->width);  // both within kMaxImageSide (plan())
    const int height = static_cast<int>(p->height);
    const bool asIs = width == levelWidth && height == levelHeight;
    // Bands of whole tile rows, so that no tile is decoded twice. OpenSlide decodes a tile at
    // a time: a file declaring absurd tiles (an upload's) is refused before it allocates one.
    const double tileWidth =
        number(osr, fmt::format("openslide.level[{}].tile-width", p->level).c_str())
            .value_or(kDefaultTileHeight);
    const int tileHeight = static_cast<int>(
        std::clamp(number(osr, fmt::format("openslide.level[{}].tile-height", p->level).c_str())
                       .value_or(kDefaultTileHeight),
                   0.0, 1e9));
    if (tileWidth > kMaxTileSide || tileHeight > kMaxTileSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: level {} declares tiles of {}x{} px, more than {} px per side", shown,
                    p->level, tileWidth, tileHeight, kMaxTileSide);
    }
    int bandRows =
        static_cast<int>(std::clamp<std::int64_t>(kBandPixels / level.width, 1, levelHeight));
    if (tileHeight > 0 && bandRows > tileHeight) {
        bandRows -= bandRows % tileHeight;
    }
    const int bands = (levelHeight + bandRows - 1) / bandRows;
    const cv::Vec3b background = backgroundOf(osr);
    // Each band is composited and, unless the level is the section as it is, reduced across to
    // the section's width; then the whole is reduced down (area averaging is separable).
    cv::Mat across(levelHeight, width, CV_8UC3);
    tbb::parallel_for(0, bands, [&](int band) {
        const int y0 = band * bandRows;
        const int rows = std::min(bandRows, levelHeight - y0);
        std::vector<std::uint32_t> argb(static_cast<std::size_t>(levelWidth) *
                                        static_cast<std::size_t>(rows));
        openslide_read_region(osr, argb.data(), 0,
                              std::llround(static_cast<double>(y0) * level.downsample), p->level,
                              levelWidth, rows);
        cv::Mat rgb = asIs ? across.rowRange(y0, y0 + rows) : cv::Mat(rows, levelWidth, CV_8UC3);
        for (int y = 0; y < rows; ++y) {
            composite(argb.data() + static_cast<std::size_t>(y) * levelWidth, levelWidth,
                      background, rgb.ptr<std::uint8_t>(y));
        }
        if (!asIs) {
            cv::Mat out = across.rowRange(y0, y0 + rows);
            cv::resize(rgb, out, out.size(), 0, 0, cv::INTER_AREA);
        }
    });
    if (const char* error = openslide_get_error(osr)) {
        return fail(ErrorCode::DataLoss, "{}: level {} is corrupt: {}", shown, p->level, error);
    }
    SlideSection section;
    if (asIs) {
        section.image = std::move(across);
    } else {
        cv::resize(across, section.image, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    }
    section.pixelSizeUm = p->pixelSizeUm;
    section.level = p->level;
    section.info = std::move(slideInfo);
    return section;
}

}  // namespace

}  // namespace microvol::pipeline
