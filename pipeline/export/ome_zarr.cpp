#include "pipeline/export/ome_zarr.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numeric>

#include <blosc.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/atomic_file.h"
#include "pipeline/volume/label_colours.h"

namespace microvol::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

json compressorJson(const OmeZarrOptions& o) {
    // Byte shuffle groups the bytes of 16-bit samples; blocksize 0 lets blosc choose.
    return {{"id", "blosc"},
            {"cname", "zstd"},
            {"clevel", o.compressionLevel},
            {"shuffle", 1},
            {"blocksize", 0}};
}

// Blosc frame of `size` bytes of `typesize`-byte samples.
Result<std::string> compress(const void* data, std::size_t size, int typesize,
                             const OmeZarrOptions& o) {
    std::string out(size + BLOSC_MAX_OVERHEAD, '\0');
    const int n =
        blosc_compress_ctx(o.compressionLevel, BLOSC_SHUFFLE, static_cast<std::size_t>(typesize),
                           size, data, out.data(), out.size(), "zstd", 0, 1);
    if (n <= 0) {
        return fail(ErrorCode::Internal, "ome-zarr: blosc could not compress a chunk ({})", n);
    }
    out.resize(static_cast<std::size_t>(n));
    return out;
}

// The multiscales entry of one image: axes z, y, x; one dataset per level. `halfPixel`: the
// levels' pixels are averages (centre shifted by (2^k - 1) / 2 level-0 pixels) rather than
// every 2^k-th pixel (labels).
json multiscalesJson(const std::string& name, int levels, double zScale, double zOrigin,
                     double spacingX, double spacingY, bool halfPixel) {
    json datasets = json::array();
    for (int level = 0; level < levels; ++level) {
        const double factor = static_cast<double>(1 << level);
        const double shift = halfPixel ? (factor - 1) / 2 : 0.0;
        datasets.push_back(
            {{"path", std::to_string(level)},
             {"coordinateTransformations",
              {{{"type", "scale"}, {"scale", {zScale, spacingY * factor, spacingX * factor}}},
               {{"type", "translation"},
                {"translation", {zOrigin, spacingY * shift, spacingX * shift}}}}}});
    }
    const json axes = json::array({
        {{"name", "z"}, {"type", "space"}, {"unit", "micrometer"}},
        {{"name", "y"}, {"type", "space"}, {"unit", "micrometer"}},
        {{"name", "x"}, {"type", "space"}, {"unit", "micrometer"}},
    });
    json entry{{"version", "0.4"}, {"name", name}, {"axes", axes}, {"datasets", datasets}};
    if (halfPixel) {
        entry["type"] = "area";
    }
    return json::array({entry});
}

}  // namespace

Status validate(const OmeZarrOptions& o) {
    if (o.chunk < 16 || o.chunk > 4096) {
        return fail(ErrorCode::InvalidArgument,
                    "ome-zarr: chunk side must be within 16..4096, got {}", o.chunk);
    }
    if (o.compressionLevel < 1 || o.compressionLevel > 9) {
        return fail(ErrorCode::InvalidArgument,
                    "ome-zarr: compression level must be within 1..9, got {}", o.compressionLevel);
    }
    return {};
}

Result<OmeZarrWriter> OmeZarrWriter::create(const fs::path& path, int width, int height, int bits,
                                            double spacingXUm, double spacingYUm,
                                            const std::string& name, OmeZarrOptions options,
                                            std::vector<LabelChannel> labels) {
    if (auto ok = validate(options); !ok) {
        return tl::unexpected(ok.error());
    }
    if (width < 1 || height < 1 || (bits != 8 && bits != 16) || !(spacingXUm > 0) ||
        !(spacingYUm > 0)) {
        return fail(ErrorCode::InvalidArgument,
                    "ome-zarr: need a size >= 1x1, 8 or 16 bits and spacings > 0, got {}x{}, {} "
                    "bits, {} x {} µm",
                    width, height, bits, spacingXUm, spacingYUm);
    }
    std::error_code ec;
    if (fs::exists(path, ec)) {
        return fail(ErrorCode::AlreadyExists, "ome-zarr: {} exists already", path.string());
    }
    if (!fs::create_directories(path, ec) || ec) {
        return fail(ErrorCode::Io, "ome-zarr: cannot create {}: {}", path.string(), ec.message());
    }
    OmeZarrWriter w;
    w.path_ = path;
    w.name_ = name;
    w.bits_ = bits;
    w.spacingX_ = spacingXUm;
    w.spacingY_ = spacingYUm;
    w.options_ = options;
    w.labels_ = std::move(labels);
    // Halve x and y until the level fits in one chunk.
    cv::Size size(width, height);
    w.levelSizes_.push_back(size);
    while (std::max(size.width, size.height) > options.chunk) {
        size = cv::Size(std::max(1, size.width / 2), std::max(1, size.height / 2));
        w.levelSizes_.push_back(size);
    }
    std::vector<fs::path> groups{path};
    if (!w.labels_.empty()) {
        groups.push_back(path / "labels");
        for (const LabelChannel channel : w.labels_) {
            groups.push_back(path / "labels" / std::string(labelChannelName(channel)));
        }
    }
    for (const auto& group : groups) {
        fs::create_directories(group, ec);
        if (auto ok = writeTextFile(group / ".zgroup", json{{"zarr_format", 2}}.dump()); !ok) {
            return tl::unexpected(ok.error());
        }
    }
    for (int level = 0; level < w.levels(); ++level) {
        fs::create_directories(w.levelDir(std::nullopt, level), ec);
        for (const LabelChannel channel : w.labels_) {
            fs::create_directories(w.levelDir(channel, level), ec);
        }
        if (auto ok = w.writeArrayMetadata(level); !ok) {
            return tl::unexpected(ok.error());
        }
    }
    if (auto ok = w.writeGroupMetadata(); !ok) {
        return tl::unexpected(ok.error());
    }
    return w;
}

fs::path OmeZarrWriter::levelDir(std::optional<LabelChannel> channel, int level) const {
    const fs::path image =
        channel ? path_ / "labels" / std::string(labelChannelName(*channel)) : path_;
    return image / std::to_string(level);
}

Status OmeZarrWriter::writeArrayMetadata(int level) const {
    const cv::Size size = levelSizes_[static_cast<std::size_t>(level)];
    const auto write = [&](std::optional<LabelChannel> channel) {
        const json array{
            {"zarr_format", 2},
            {"shape", {depth(), size.height, size.width}},
            {"chunks",
             {1, std::min(options_.chunk, size.height), std::min(options_.chunk, size.width)}},
            {"dtype", bits_ == 16 && !channel ? "<u2" : "|u1"},
            {"compressor", compressorJson(options_)},
            {"fill_value", 0},
            {"order", "C"},
            {"filters", nullptr},
            {"dimension_separator", "/"},
        };
        return writeTextFile(levelDir(channel, level) / ".zarray", array.dump(2));
    };
    for (const LabelChannel channel : labels_) {
        if (auto ok = write(channel); !ok) {
            return ok;
        }
    }
    return write(std::nullopt);
}

Status OmeZarrWriter::writeGroupMetadata() const {
    const double meanThickness =
        thicknesses_.empty() ? 1.0
                             : std::accumulate(thicknesses_.begin(), thicknesses_.end(), 0.0) /
                                   static_cast<double>(thicknesses_.size());
    // z: the first slice's centre, where the OME-TIFF's PositionZ and the meshes put it (slice k
    // at below_k + t_k / 2); NGFF 0.4 has one z scale, so later slices are at the mean spacing
    // (the exact positions are in "microvol"."thicknesses_um").
    const double firstCentre = thicknesses_.empty() ? 0.0 : thicknesses_.front() / 2;
    // Label groups first: the root lists them only once they are complete.
    for (const LabelChannel channel : labels_) {
        json colours = json::array();
        const auto& seen = seen_[static_cast<std::size_t>(channel)];
        for (int value = 1; value < 256; ++value) {
            if (seen[static_cast<std::size_t>(value)]) {
                const auto rgb = labelColour(channel, value);
                colours.push_back(
                    {{"label-value", value}, {"rgba", {rgb[0], rgb[1], rgb[2], 255}}});
            }
        }
        json imageLabel{{"version", "0.4"}, {"source", {{"image", "../../"}}}};
        if (!colours.empty()) {  // NGFF: when present, at least one colour
            imageLabel["colors"] = colours;
        }
        const std::string name(labelChannelName(channel));
        const json attributes{
            {"multiscales", multiscalesJson(name, levels(), meanThickness, firstCentre, spacingX_,
                                            spacingY_, false)},
            {"image-label", imageLabel},
        };
        if (auto ok = writeTextFile(path_ / "labels" / name / ".zattrs", attributes.dump(2)); !ok) {
            return ok;
        }
    }
    if (!labels_.empty()) {
        json names = json::array();
        for (const LabelChannel channel : labels_) {
            names.push_back(std::string(labelChannelName(channel)));
        }
        if (auto ok = writeTextFile(path_ / "labels" / ".zattrs", json{{"labels", names}}.dump(2));
            !ok) {
            return ok;
        }
    }
    const int maxValue = bits_ == 16 ? 65535 : 255;
    const json omero{
        {"name", name_},
        {"version", "0.4"},
        {"channels",
         json::array(
             {{{"label", "density"},
               {"color", "FFFFFF"},
               {"active", true},
               {"coefficient", 1},
               {"family", "linear"},
               {"inverted", false},
               {"window", {{"min", 0}, {"max", maxValue}, {"start", 0}, {"end", maxValue}}}}})},
        {"rdefs", {{"model", "greyscale"}, {"defaultT", 0}, {"defaultZ", depth() / 2}}},
    };
    const json attributes{
        {"multiscales",
         multiscalesJson(name_, levels(), meanThickness, firstCentre, spacingX_, spacingY_, true)},
        {"omero", omero},
        {"microvol", {{"thicknesses_um", thicknesses_}, {"slices", depth()}}},
    };
    return writeTextFile(path_ / ".zattrs", attributes.dump(2));
}

Status OmeZarrWriter::writeChunks(const fs::path& levelDir, int z, const cv::Mat& image) const {
    const int c = options_.chunk;
    const int chunkH = std::min(c, image.rows);
    const int chunkW = std::min(c, image.cols);
    const int rows = (image.rows + chunkH - 1) / chunkH;
    const int cols = (image.cols + chunkW - 1) / chunkW;
    const int typesize = static_cast<int>(image.elemSize());
    const fs::path dir = levelDir / std::to_string(z);
    std::error_code ec;
    for (int cy = 0; cy < rows; ++cy) {
        fs::create_directories(dir / std::to_string(cy), ec);
    }
    // Chunks are independent: compressed and written in parallel (zstd and fsync dominate).
    std::vector<Status> results(static_cast<std::size_t>(rows * cols));
    tbb::parallel_for(0, rows * cols, [&](int i) {
        const int cy = i / cols;
        const int cx = i % cols;
        // Edge chunks are stored whole, the part outside the image at the fill value.
        const cv::Rect inside = cv::Rect(cx * chunkW, cy * chunkH, chunkW, chunkH) &
                                cv::Rect(0, 0, image.cols, image.rows);
        cv::Mat chunk(chunkH, chunkW, image.type(), cv::Scalar(0));
        image(inside).copyTo(chunk(cv::Rect(0, 0, inside.width, inside.height)));
        auto bytes = compress(chunk.data, chunk.total() * chunk.elemSize(), typesize, options_);
        results[static_cast<std::size_t>(i)] =
            bytes ? writeFileUnsynced(dir / std::to_string(cy) / std::to_string(cx), *bytes)
                  : Status(tl::unexpected(bytes.error()));
    });
    for (const auto& r : results) {
        if (!r) {
            return r;
        }
    }
    return {};
}

Status OmeZarrWriter::checkSlice(int z, const cv::Mat& slice, const LabelPlanes& labels) const {
    const int type = bits_ == 16 ? CV_16UC1 : CV_8UC1;
    const cv::Size size = levelSizes_.front();
    if (slice.type() != type || slice.size() != size) {
        return fail(ErrorCode::InvalidArgument,
                    "ome-zarr: slice {} must be {}x{} {}-bit gray, got {}x{} type {}", z,
                    size.width, size.height, bits_, slice.cols, slice.rows, slice.type());
    }
    for (const LabelChannel channel : kLabelChannels) {
        const cv::Mat& plane = labels[static_cast<std::size_t>(channel)];
        const bool held = std::find(labels_.begin(), labels_.end(), channel) != labels_.end();
        if (held && (plane.type() != CV_8UC1 || plane.size() != size)) {
            return fail(ErrorCode::InvalidArgument,
                        "ome-zarr: slice {}: the {} labels must be {}x{} 8-bit, got {}x{} type {}",
                        z, labelChannelName(channel), size.width, size.height, plane.cols,
                        plane.rows, plane.type());
        }
        if (!held && !plane.empty()) {
            return fail(ErrorCode::InvalidArgument,
                        "ome-zarr: slice {}: the store has no {} labels", z,
                        labelChannelName(channel));
        }
    }
    return {};
}

Status OmeZarrWriter::writeSlice(int z, const cv::Mat& slice, const LabelPlanes& labels) {
    // Labels are categories: each level takes every second pixel of the one before.
    const auto downsample = [&](const cv::Mat& image, int level, bool categories) {
        const cv::Size size = levelSizes_[static_cast<std::size_t>(level)];
        // An exact 2×2 step: an odd last row or column is left out, so the level's scale is
        // exactly twice the one before.
        const cv::Rect even(0, 0, std::min(2 * size.width, image.cols),
                            std::min(2 * size.height, image.rows));
        cv::Mat half;
        cv::resize(image(even), half, size, 0, 0, categories ? cv::INTER_NEAREST : cv::INTER_AREA);
        return half;
    };
    const auto writeLevels = [&](std::optional<LabelChannel> channel, cv::Mat image) -> Status {
        for (int level = 0; level < levels(); ++level) {
            if (level > 0) {
                image = downsample(image, level, channel.has_value());
            }
            if (auto ok = writeChunks(levelDir(channel, level), z, image); !ok) {
                return ok;
            }
        }
        return {};
    };
    if (auto ok = writeLevels(std::nullopt, slice); !ok) {
        return ok;
    }
    for (const LabelChannel channel : labels_) {
        const cv::Mat& plane = labels[static_cast<std::size_t>(channel)];
        if (auto ok = writeLevels(channel, plane); !ok) {
            return ok;
        }
        // The values present, for the colours in the metadata.
        std::array<int, 256> counts{};
        for (int y = 0; y < plane.rows; ++y) {
            const std::uint8_t* row = plane.ptr<std::uint8_t>(y);
            for (int x = 0; x < plane.cols; ++x) {
                ++counts[row[x]];
            }
        }
        for (std::size_t value = 1; value < 256; ++value) {
            seen_[static_cast<std::size_t>(channel)][value] |= counts[value] > 0;
        }
    }
    // The chunks reach the disk before anything that relies on them (one syncfs for all of
    // them: an fsync per chunk cost more than compressing it).
    return syncFileSystem(path_);
}

Status OmeZarrWriter::append(const cv::Mat& slice, double thicknessUm, const LabelPlanes& labels) {
    if (auto ok = checkSlice(depth(), slice, labels); !ok) {
        return ok;
    }
    if (!(thicknessUm > 0) || !std::isfinite(thicknessUm)) {
        return fail(ErrorCode::InvalidArgument,
                    "ome-zarr: slice {}: thickness must be > 0 µm, got {}", depth(), thicknessUm);
    }
    // Every level's chunks first, then the shapes that make them visible.
    if (auto ok = writeSlice(depth(), slice, labels); !ok) {
        return ok;
    }
    thicknesses_.push_back(thicknessUm);
    for (int level = 0; level < levels(); ++level) {
        if (auto ok = writeArrayMetadata(level); !ok) {
            return ok;
        }
    }
    return writeGroupMetadata();
}

Status OmeZarrWriter::replace(int z, const cv::Mat& slice, const LabelPlanes& labels) {
    if (z < 0 || z >= depth()) {
        return fail(ErrorCode::OutOfRange, "ome-zarr: slice {} is not in the store (0..{})", z,
                    depth() - 1);
    }
    if (auto ok = checkSlice(z, slice, labels); !ok) {
        return ok;
    }
    if (auto ok = writeSlice(z, slice, labels); !ok) {
        return ok;
    }
    return labels_.empty() ? Status{} : writeGroupMetadata();  // new label values' colours
}

bool isOmeZarrStore(const fs::path& path) {
    std::error_code ec;
    if (fs::is_symlink(path, ec) || !fs::is_directory(path, ec)) {
        return false;
    }
    std::ifstream in(path / ".zattrs");
    const json attributes = json::parse(in, nullptr, false);
    return fs::is_regular_file(path / ".zgroup", ec) && attributes.is_object() &&
           attributes.contains("multiscales");
}

Status writeOmeZarr(const fs::path& path, const Volume& volume, OmeZarrOptions options,
                    const StepProgress& progress) {
    const ZarrVolumeShape shape{volume.width(),         volume.height(),     volume.bits(),
                                volume.spacingXUm(),    volume.spacingYUm(), volume.depth(),
                                labelChannelsOf(volume)};
    return writeOmeZarr(
        path, shape,
        [&](int z) -> Result<ZarrSection> {
            return ZarrSection{volume.slice(z), volume.thicknessesUm()[static_cast<std::size_t>(z)],
                               labelPlanesOf(volume, z)};
        },
        options, progress);
}

Status writeOmeZarr(const fs::path& path, const ZarrVolumeShape& shape,
                    const std::function<Result<ZarrSection>(int z)>& slice, OmeZarrOptions options,
                    const StepProgress& progress) {
    std::error_code ec;
    // Replacing removes the old store: only ever one, never whatever else the path names.
    if (fs::exists(fs::symlink_status(path, ec)) && !isOmeZarrStore(path)) {
        return fail(ErrorCode::AlreadyExists,
                    "ome-zarr: {} exists and is not an OME-Zarr store (not replaced)",
                    path.string());
    }
    auto tempDir = tempDirectoryFor(path);
    if (!tempDir) {
        return tl::unexpected(tempDir.error());
    }
    // The writer creates its store itself: a fresh name inside the new, private directory.
    const fs::path temp = *tempDir / "store";
    const auto discard = [&] { fs::remove_all(*tempDir, ec); };
    auto writer =
        OmeZarrWriter::create(temp, shape.width, shape.height, shape.bits, shape.spacingXUm,
                              shape.spacingYUm, path.filename().string(), options, shape.labels);
    if (!writer) {
        discard();
        return tl::unexpected(writer.error());
    }
    for (int z = 0; z < shape.depth; ++z) {
        auto section = slice(z);
        if (!section) {
            discard();
            return tl::unexpected(section.error());
        }
        if (auto ok = writer->append(section->density, section->thicknessUm, section->labels);
            !ok) {
            discard();
            return ok;
        }
        if (progress) {
            progress(z + 1, shape.depth);
        }
    }
    // A directory cannot be renamed over another: the old store goes first.
    fs::remove_all(path, ec);
    fs::rename(temp, path, ec);
    const std::string reason = ec ? ec.message() : "";
    discard();
    if (!reason.empty()) {
        return fail(ErrorCode::Io, "ome-zarr: cannot move {} into place: {}", path.string(),
                    reason);
    }
    return {};
}

}  // namespace microvol::pipeline
