#include "pipeline/export/ome_zarr_reader.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <memory>

#include <blosc.h>
#include <fmt/format.h>
#include <tbb/parallel_for.h>
#include <nlohmann/json.hpp>

#include "pipeline/core/json_nesting.h"
#include "pipeline/core/limits.h"

namespace microvol::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Metadata files are a few kilobytes; a chunk is at most one decoded image's bytes.
constexpr std::uintmax_t kMaxMetadataBytes = 16u << 20;
constexpr std::uintmax_t kMaxChunkBytes = kMaxDecodedBytes + BLOSC_MAX_OVERHEAD;

// A store file's bytes, read into a buffer not zeroed first (chunks are read by the thousand).
// NotFound when it does not exist (a missing chunk is the fill value, not an error);
// ResourceExhausted beyond `limit`.
struct Bytes {
    std::unique_ptr<char[]> data;
    std::size_t size = 0;
    std::string_view view() const { return {data.get(), size}; }
};

Result<Bytes> readStoreFile(const fs::path& file, std::uintmax_t limit) {
    std::error_code ec;
    const auto size = fs::file_size(file, ec);
    if (ec) {
        return fail(
            ec == std::errc::no_such_file_or_directory ? ErrorCode::NotFound : ErrorCode::Io,
            "ome-zarr: cannot read {}: {}", file.string(), ec.message());
    }
    if (size > limit) {
        return fail(ErrorCode::ResourceExhausted,
                    "ome-zarr: {} holds {} bytes, more than the {} a store file may", file.string(),
                    size, limit);
    }
    Bytes bytes{std::unique_ptr<char[]>(new char[std::max<std::uintmax_t>(size, 1)]),
                static_cast<std::size_t>(size)};
    std::ifstream in(file, std::ios::binary);
    if (!in.read(bytes.data.get(), static_cast<std::streamsize>(size))) {
        return fail(ErrorCode::Io, "ome-zarr: cannot read {}", file.string());
    }
    return bytes;
}

Result<json> readJson(const fs::path& file) {
    auto bytes = readStoreFile(file, kMaxMetadataBytes);
    if (!bytes) {
        return tl::unexpected(bytes.error());
    }
    const std::string_view text = bytes->view();
    if (auto ok = checkJsonNesting(text, file.string()); !ok) {
        return tl::unexpected(ok.error());
    }
    json value = json::parse(text.begin(), text.end(), nullptr, false);
    if (value.is_discarded() || !value.is_object()) {
        return fail(ErrorCode::DataLoss, "ome-zarr: {} is not a JSON object", file.string());
    }
    return value;
}

Error invalid(const fs::path& file, const std::string& rule) {
    return Error(ErrorCode::InvalidArgument, fmt::format("ome-zarr: {}: {}", file.string(), rule));
}

// Micrometres per unit of an NGFF space axis.
Result<double> micrometresPer(const json& axis, const fs::path& file) {
    if (!axis.is_object() || !axis.contains("unit")) {
        return 1.0;  // no unit: taken as micrometres, as microvol writes them
    }
    const json& unit = axis["unit"];
    if (unit == "micrometer") {
        return 1.0;
    }
    if (unit == "nanometer") {
        return 1e-3;
    }
    if (unit == "millimeter") {
        return 1e3;
    }
    return tl::unexpected(invalid(
        file, fmt::format("axis unit {} is not micrometer, nanometer or millimeter", unit.dump())));
}

// The multiscales entry's datasets: path and scale [z, y, x] in µm.
struct Dataset {
    std::string path;
    std::array<double, 3> scaleUm{};
};

Result<std::vector<Dataset>> datasetsOf(const json& attributes, const fs::path& file) {
    const json& multiscales = attributes.value("multiscales", json());
    if (!multiscales.is_array() || multiscales.empty() || !multiscales[0].is_object()) {
        return tl::unexpected(invalid(file, "no multiscales image"));
    }
    const json& image = multiscales[0];
    const json& axes = image.value("axes", json());
    if (!axes.is_array() || axes.size() != 3) {
        return tl::unexpected(
            axes.is_array() && axes.size() > 3
                ? Error(ErrorCode::Unimplemented,
                        fmt::format("ome-zarr: {}: {} axes; only z, y, x images are read",
                                    file.string(), axes.size()))
                : invalid(file, "axes must be z, y, x"));
    }
    std::array<double, 3> unit{};
    for (std::size_t i = 0; i < 3; ++i) {
        const json& axis = axes[i];
        const json name = axis.is_object() ? axis.value("name", json()) : axis;
        if (name != std::string(1, "zyx"[i])) {
            return tl::unexpected(invalid(file, "axes must be z, y, x"));
        }
        auto factor = micrometresPer(axis, file);
        if (!factor) {
            return tl::unexpected(factor.error());
        }
        unit[i] = *factor;
    }
    const json& datasets = image.value("datasets", json());
    if (!datasets.is_array() || datasets.empty()) {
        return tl::unexpected(invalid(file, "the multiscales image lists no datasets"));
    }
    std::vector<Dataset> out;
    for (const json& d : datasets) {
        const json& path = d.is_object() ? d.value("path", json()) : json();
        // A dataset's path is a name inside the store, never a way out of it.
        if (!path.is_string() || path.get<std::string>().empty() ||
            path.get<std::string>().find("..") != std::string::npos ||
            path.get<std::string>().front() == '/') {
            return tl::unexpected(invalid(file, "a dataset's path must be a name in the store"));
        }
        Dataset dataset{path.get<std::string>(), {1, 1, 1}};
        for (const json& t : d.value("coordinateTransformations", json::array())) {
            if (t.is_object() && t.value("type", json()) == "scale") {
                const json& s = t.value("scale", json());
                if (!s.is_array() || s.size() != 3) {
                    return tl::unexpected(invalid(file, "a scale must have three values"));
                }
                for (std::size_t i = 0; i < 3; ++i) {
                    if (!s[i].is_number() || !(s[i].get<double>() > 0) ||
                        !std::isfinite(s[i].get<double>())) {
                        return tl::unexpected(invalid(file, "scales must be finite and > 0"));
                    }
                    dataset.scaleUm[i] = s[i].get<double>() * unit[i];
                }
            }
        }
        out.push_back(dataset);
    }
    return out;
}

}  // namespace

Result<OmeZarrReader> OmeZarrReader::open(const fs::path& path) {
    std::error_code ec;
    if (!fs::is_directory(path, ec)) {
        return fail(ErrorCode::NotFound, "ome-zarr: {} is not a directory (an OME-Zarr store)",
                    path.string());
    }
    auto attributes = readJson(path / ".zattrs");
    if (!attributes) {
        return tl::unexpected(attributes.error().code() == ErrorCode::NotFound
                                  ? invalid(path, "not an OME-Zarr image (no .zattrs)")
                                  : attributes.error());
    }
    auto datasets = datasetsOf(*attributes, path / ".zattrs");
    if (!datasets) {
        return tl::unexpected(datasets.error());
    }
    OmeZarrReader reader;
    reader.path_ = path;
    // Each array's metadata; `shape` receives [z, y, x].
    const auto readArray = [&](const fs::path& dir, std::array<std::int64_t, 3>& shape,
                               int& bits) -> Result<Array> {
        const fs::path file = dir / ".zarray";
        auto meta = readJson(file);
        if (!meta) {
            return tl::unexpected(meta.error());
        }
        if (meta->value("zarr_format", json()) != 2) {
            return fail(ErrorCode::Unimplemented, "ome-zarr: {}: only Zarr v2 arrays are read",
                        file.string());
        }
        const json& s = meta->value("shape", json());
        const json& c = meta->value("chunks", json());
        if (!s.is_array() || s.size() != 3 || !c.is_array() || c.size() != 3) {
            return tl::unexpected(invalid(file, "shape and chunks must be [z, y, x]"));
        }
        Array array;
        array.dir = dir;
        for (std::size_t i = 0; i < 3; ++i) {
            if (!s[i].is_number_integer() || s[i].get<std::int64_t>() < 1 ||
                s[i].get<std::int64_t>() > (std::int64_t{1} << 31) || !c[i].is_number_integer() ||
                c[i].get<std::int64_t>() < 1 ||
                c[i].get<std::int64_t>() > (std::int64_t{1} << 31)) {
                return tl::unexpected(invalid(file, "shape and chunks must be positive sizes"));
            }
            shape[i] = s[i].get<std::int64_t>();
            array.chunks.push_back(static_cast<int>(c[i].get<std::int64_t>()));
        }
        const json& dtype = meta->value("dtype", json());
        if (dtype == "|u1" || dtype == "<u1" || dtype == ">u1") {
            bits = 8;
        } else if (dtype == "<u2" || dtype == ">u2") {
            bits = 16;
            array.bigEndian = dtype == ">u2";
        } else {
            return fail(ErrorCode::Unimplemented,
                        "ome-zarr: {}: dtype {} (only unsigned 8- and 16-bit samples are read)",
                        file.string(), dtype.dump());
        }
        array.typesize = bits / 8;
        const std::uint64_t chunkBytes = static_cast<std::uint64_t>(array.chunks[0]) *
                                         static_cast<std::uint64_t>(array.chunks[1]) *
                                         static_cast<std::uint64_t>(array.chunks[2]) *
                                         static_cast<std::uint64_t>(array.typesize);
        if (chunkBytes > kMaxDecodedBytes) {
            return fail(ErrorCode::ResourceExhausted,
                        "ome-zarr: {}: chunks of {} bytes, more than the {} one may hold",
                        file.string(), chunkBytes, kMaxDecodedBytes);
        }
        if (meta->value("order", json("C")) != "C") {
            return fail(ErrorCode::Unimplemented, "ome-zarr: {}: only C-order arrays are read",
                        file.string());
        }
        const json& filters = meta->value("filters", json());
        if (!filters.is_null() && !(filters.is_array() && filters.empty())) {
            return fail(ErrorCode::Unimplemented, "ome-zarr: {}: filters are not read",
                        file.string());
        }
        const json& compressor = meta->value("compressor", json());
        if (!compressor.is_null()) {
            if (!compressor.is_object() || compressor.value("id", json()) != "blosc") {
                return fail(ErrorCode::Unimplemented,
                            "ome-zarr: {}: compressor {} (only blosc or none are read)",
                            file.string(), compressor.value("id", json()).dump());
            }
            array.blosc = true;
        }
        const json& separator = meta->value("dimension_separator", json("."));
        if (separator != "." && separator != "/") {
            return tl::unexpected(invalid(file, "dimension_separator must be '.' or '/'"));
        }
        array.separator = separator.get<std::string>().front();
        const json& fill = meta->value("fill_value", json());
        array.fill = fill.is_number() ? fill.get<double>() : 0.0;
        return array;
    };
    std::int64_t depth = 0;
    for (std::size_t k = 0; k < datasets->size(); ++k) {
        const Dataset& d = (*datasets)[k];
        std::array<std::int64_t, 3> shape{};
        int bits = 8;
        auto array = readArray(path / d.path, shape, bits);
        if (!array) {
            return tl::unexpected(array.error());
        }
        if (k == 0) {
            depth = shape[0];
            reader.bits_ = bits;
        } else if (shape[0] != depth || bits != reader.bits_) {
            return tl::unexpected(
                invalid(path / d.path,
                        fmt::format("level {} must have level 0's depth ({}) and type", k, depth)));
        }
        Level level;
        level.shape.width = static_cast<int>(shape[2]);
        level.shape.height = static_cast<int>(shape[1]);
        level.shape.spacingXUm = d.scaleUm[2];
        level.shape.spacingYUm = d.scaleUm[1];
        level.density = std::move(*array);
        reader.levels_.push_back(std::move(level));
    }
    // Slice thicknesses: microvol's own record, else the z scale for every slice.
    const json& own = attributes->value("microvol", json::object()).value("thicknesses_um", json());
    if (own.is_array() && static_cast<std::int64_t>(own.size()) == depth &&
        std::all_of(own.begin(), own.end(), [](const json& t) {
            return t.is_number() && t.get<double>() > 0 && std::isfinite(t.get<double>());
        })) {
        reader.thicknesses_ = own.get<std::vector<double>>();
    } else {
        reader.thicknesses_.assign(static_cast<std::size_t>(depth), datasets->front().scaleUm[0]);
    }
    // The label images microvol knows (nuclei, zones); others are left alone.
    if (fs::exists(path / "labels" / ".zattrs", ec)) {
        auto group = readJson(path / "labels" / ".zattrs");
        if (!group) {
            return tl::unexpected(group.error());
        }
        for (const json& name : group->value("labels", json::array())) {
            auto channel =
                name.is_string()
                    ? parseLabelChannel(name.get<std::string>())
                    : Result<LabelChannel>(tl::unexpected(Error(ErrorCode::NotFound, "")));
            if (!channel) {
                continue;
            }
            const fs::path image = path / "labels" / name.get<std::string>();
            auto labelAttributes = readJson(image / ".zattrs");
            if (!labelAttributes) {
                return tl::unexpected(labelAttributes.error());
            }
            auto labelDatasets = datasetsOf(*labelAttributes, image / ".zattrs");
            if (!labelDatasets) {
                return tl::unexpected(labelDatasets.error());
            }
            if (labelDatasets->size() < reader.levels_.size()) {
                return tl::unexpected(
                    invalid(image, fmt::format("the label image has {} levels, the image {}",
                                               labelDatasets->size(), reader.levels_.size())));
            }
            for (std::size_t k = 0; k < reader.levels_.size(); ++k) {
                std::array<std::int64_t, 3> shape{};
                int bits = 8;
                auto array = readArray(image / (*labelDatasets)[k].path, shape, bits);
                if (!array) {
                    return tl::unexpected(array.error());
                }
                const ZarrLevel& level = reader.levels_[k].shape;
                if (bits != 8 || shape[0] != depth || shape[1] != level.height ||
                    shape[2] != level.width) {
                    return tl::unexpected(
                        invalid(image / (*labelDatasets)[k].path,
                                fmt::format("level {} must be 8-bit, {}x{}x{} like the image's", k,
                                            level.width, level.height, depth)));
                }
                reader.levels_[k].labels.push_back(std::move(*array));
            }
            reader.labelChannels_.push_back(*channel);
        }
    }
    for (Level& level : reader.levels_) {
        level.shape.memoryBytes =
            static_cast<std::uint64_t>(level.shape.width) *
            static_cast<std::uint64_t>(level.shape.height) * static_cast<std::uint64_t>(depth) *
            static_cast<std::uint64_t>(reader.bits_ / 8 + static_cast<int>(level.labels.size()));
    }
    return reader;
}

Result<int> OmeZarrReader::finestLevelWithin(std::uint64_t maxBytes) const {
    for (int k = 0; k < levels(); ++k) {
        const ZarrLevel& l = level(k);
        const std::uint64_t voxels = static_cast<std::uint64_t>(l.width) *
                                     static_cast<std::uint64_t>(l.height) *
                                     static_cast<std::uint64_t>(depth());
        if (l.memoryBytes <= maxBytes && voxels <= kMaxVoxels) {
            return k;
        }
    }
    const ZarrLevel& coarsest = level(levels() - 1);
    return fail(ErrorCode::ResourceExhausted,
                "ome-zarr: {}: even its coarsest level ({}, {}x{}x{}) needs {:.3g} MiB; there is "
                "room for {:.3g} MiB",
                path_.string(), levels() - 1, coarsest.width, coarsest.height, depth(),
                static_cast<double>(coarsest.memoryBytes) / 1048576.0,
                static_cast<double>(maxBytes) / 1048576.0);
}

Status OmeZarrReader::readBlock(const Array& array, int z0, int z1,
                                std::vector<cv::Mat>& planes) const {
    const int height = planes[static_cast<std::size_t>(z0)].rows;
    const int width = planes[static_cast<std::size_t>(z0)].cols;
    const int cz = array.chunks[0];
    const int cy = array.chunks[1];
    const int cx = array.chunks[2];
    const int rows = (height + cy - 1) / cy;
    const int cols = (width + cx - 1) / cx;
    const std::size_t chunkBytes = static_cast<std::size_t>(cz) * static_cast<std::size_t>(cy) *
                                   static_cast<std::size_t>(cx) *
                                   static_cast<std::size_t>(array.typesize);
    const double maxValue = array.typesize == 2 ? 65535.0 : 255.0;
    const cv::Scalar fill(std::clamp(array.fill, 0.0, maxValue));
    std::vector<Status> results(static_cast<std::size_t>(rows * cols));
    tbb::parallel_for(0, rows * cols, [&](int i) {
        const int by = i / cols;
        const int bx = i % cols;
        // The chunk's part inside the image (edge chunks reach past it).
        const int x0 = bx * cx;
        const int y0 = by * cy;
        const int w = std::min(cx, width - x0);
        const int h = std::min(cy, height - y0);
        const fs::path file = array.dir / fmt::format("{}{}{}{}{}", z0 / cz, array.separator, by,
                                                      array.separator, bx);
        Status& result = results[static_cast<std::size_t>(i)];
        auto bytes = readStoreFile(file, kMaxChunkBytes);
        if (!bytes) {
            if (bytes.error().code() != ErrorCode::NotFound) {
                result = tl::unexpected(bytes.error());
                return;
            }
            for (int z = z0; z < z1; ++z) {  // a missing chunk is the fill value
                planes[static_cast<std::size_t>(z)](cv::Rect(x0, y0, w, h)).setTo(fill);
            }
            return;
        }
        const char* raw = bytes->data.get();
        std::unique_ptr<char[]> decoded;
        if (array.blosc) {
            std::size_t size = 0;
            if (blosc_cbuffer_validate(bytes->data.get(), bytes->size, &size) != 0 ||
                size != chunkBytes) {
                result =
                    fail(ErrorCode::DataLoss, "ome-zarr: chunk {} is not a blosc frame of {} bytes",
                         file.string(), chunkBytes);
                return;
            }
            decoded.reset(new char[chunkBytes]);
            if (blosc_decompress_ctx(bytes->data.get(), decoded.get(), chunkBytes, 1) !=
                static_cast<int>(chunkBytes)) {
                result = fail(ErrorCode::DataLoss, "ome-zarr: chunk {} does not decompress",
                              file.string());
                return;
            }
            raw = decoded.get();
        } else if (bytes->size != chunkBytes) {
            result = fail(ErrorCode::DataLoss, "ome-zarr: chunk {} holds {} bytes, not {}",
                          file.string(), bytes->size, chunkBytes);
            return;
        }
        const std::size_t rowBytes = static_cast<std::size_t>(cx) * array.typesize;
        for (int z = z0; z < z1; ++z) {
            const char* slab =
                raw + static_cast<std::size_t>(z - z0) * static_cast<std::size_t>(cy) * rowBytes;
            cv::Mat& plane = planes[static_cast<std::size_t>(z)];
            for (int y = 0; y < h; ++y) {
                char* row = plane.ptr<char>(y0 + y) + static_cast<std::size_t>(x0) * array.typesize;
                std::copy_n(slab + static_cast<std::size_t>(y) * rowBytes,
                            static_cast<std::size_t>(w) * array.typesize, row);
                if (array.bigEndian) {
                    for (int x = 0; x < w; ++x) {
                        std::swap(row[2 * x], row[2 * x + 1]);
                    }
                }
            }
        }
    });
    for (const Status& r : results) {
        if (!r) {
            return r;
        }
    }
    return {};
}

Result<Volume> OmeZarrReader::readLevel(int k, const StepProgress& progress) const {
    if (k < 0 || k >= levels()) {
        return fail(ErrorCode::OutOfRange, "ome-zarr: {} has levels 0..{}, not {}", path_.string(),
                    levels() - 1, k);
    }
    const Level& level = levels_[static_cast<std::size_t>(k)];
    const std::uint64_t voxels = static_cast<std::uint64_t>(level.shape.width) *
                                 static_cast<std::uint64_t>(level.shape.height) *
                                 static_cast<std::uint64_t>(depth());
    if (voxels > kMaxVoxels || level.shape.width > kMaxImageSide ||
        level.shape.height > kMaxImageSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "ome-zarr: {}: level {} is {}x{}x{}, over the {} voxels (and {} px a side) a "
                    "volume may hold; read a coarser level",
                    path_.string(), k, level.shape.width, level.shape.height, depth(), kMaxVoxels,
                    kMaxImageSide);
    }
    // The arrays to read, each into its planes; progress counts z blocks over all of them.
    Volume::Planes planes;
    std::vector<std::pair<const Array*, std::vector<cv::Mat>*>> arrays{
        {&level.density, &planes.density}};
    for (std::size_t i = 0; i < labelChannels_.size(); ++i) {
        arrays.emplace_back(&level.labels[i],
                            &planes.labels[static_cast<std::size_t>(labelChannels_[i])]);
    }
    int blocks = 0;
    for (const auto& [array, out] : arrays) {
        blocks += (depth() + array->chunks[0] - 1) / array->chunks[0];
    }
    int done = 0;
    for (const auto& [array, out] : arrays) {
        const int type = array->typesize == 2 ? CV_16UC1 : CV_8UC1;
        // Not filled here: every pixel is written, from its chunk or as the fill value.
        for (int z = 0; z < depth(); ++z) {
            out->emplace_back(level.shape.height, level.shape.width, type);
        }
        for (int z0 = 0; z0 < depth(); z0 += array->chunks[0]) {
            if (auto ok = readBlock(*array, z0, std::min(depth(), z0 + array->chunks[0]), *out);
                !ok) {
                return tl::unexpected(ok.error());
            }
            if (progress) {
                progress(++done, blocks);
            }
        }
    }
    return Volume::fromPlanes(std::move(planes), thicknesses_, level.shape.spacingXUm,
                              level.shape.spacingYUm);
}

Result<OmeZarrReader::SectionCursor> OmeZarrReader::sections(int k) const {
    if (k < 0 || k >= levels()) {
        return fail(ErrorCode::OutOfRange, "ome-zarr: {} has levels 0..{}, not {}", path_.string(),
                    levels() - 1, k);
    }
    const ZarrLevel& shape = levels_[static_cast<std::size_t>(k)].shape;
    if (shape.width > kMaxImageSide || shape.height > kMaxImageSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "ome-zarr: {}: level {} is {}x{} a section, over the {} px a side an image may "
                    "have; read a coarser level",
                    path_.string(), k, shape.width, shape.height, kMaxImageSide);
    }
    SectionCursor cursor(*this, k);
    cursor.blocks_.resize(1 + labelChannels_.size());
    return cursor;
}

Result<ZarrSection> OmeZarrReader::SectionCursor::read(int z) {
    const OmeZarrReader& r = *reader_;
    if (z < next_ || z >= r.depth()) {
        return fail(ErrorCode::OutOfRange,
                    "ome-zarr: {}: section {} is not within {}..{} (read in order)",
                    r.path_.string(), z, next_, r.depth() - 1);
    }
    next_ = z + 1;
    const Level& level = r.levels_[static_cast<std::size_t>(level_)];
    ZarrSection section;
    section.thicknessUm = r.thicknesses_[static_cast<std::size_t>(z)];
    for (std::size_t i = 0; i < blocks_.size(); ++i) {
        const Array& array = i == 0 ? level.density : level.labels[i - 1];
        Block& block = blocks_[i];
        if (z >= block.z1) {  // the next block of chunks: the last one goes first
            block.z0 = z - z % array.chunks[0];
            block.z1 = std::min(r.depth(), block.z0 + array.chunks[0]);
            // readBlock takes planes by absolute z: empty headers below the block.
            block.planes.assign(static_cast<std::size_t>(block.z1), cv::Mat());
            const int type = array.typesize == 2 ? CV_16UC1 : CV_8UC1;
            for (int k = block.z0; k < block.z1; ++k) {
                block.planes[static_cast<std::size_t>(k)].create(level.shape.height,
                                                                 level.shape.width, type);
            }
            if (auto ok = r.readBlock(array, block.z0, block.z1, block.planes); !ok) {
                block.z1 = 0;
                return tl::unexpected(ok.error());
            }
        }
        cv::Mat plane = std::move(block.planes[static_cast<std::size_t>(z)]);
        if (i == 0) {
            section.density = std::move(plane);
        } else {
            section.labels[static_cast<std::size_t>(r.labelChannels_[i - 1])] = std::move(plane);
        }
    }
    return section;
}

}  // namespace microvol::pipeline
