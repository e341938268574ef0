#include "pipeline/export/ome_tiff.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/core.h>

#include <OpenImageIO/imageio.h>
#include <opencv2/core.hpp>
#include <pugixml.hpp>

#include "microvol/version.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image_file.h"

namespace microvol::pipeline {

namespace {

constexpr int kMaxChannels = 16;
constexpr std::array<std::string_view, 3> kColourChannelNames{"red", "green", "blue"};

OmeTiffShape shapeOf(const Volume& v) {
    return {v.width(),      v.height(),        v.bits(),      v.spacingXUm(),
            v.spacingYUm(), v.thicknessesUm(), v.hasColour(), labelChannelsOf(v)};
}

// Section z's planes in the file's channel order, each in the density's pixel type; errors name
// the section and what is wrong.
Result<std::vector<cv::Mat>> planesOf(const OmeTiffSection& section, const OmeTiffShape& shape,
                                      int z) {
    const cv::Size size(shape.width, shape.height);
    const int type = shape.bits == 16 ? CV_16UC1 : CV_8UC1;
    const auto check = [&](const cv::Mat& plane, int wanted, std::string_view what) -> Status {
        if (plane.size() != size || plane.type() != wanted) {
            return fail(ErrorCode::InvalidArgument,
                        "section {}: the {} must be {}x{} of type {}, got {}x{} of type {}", z,
                        what, size.width, size.height, wanted, plane.cols, plane.rows,
                        plane.type());
        }
        return {};
    };
    std::vector<cv::Mat> planes;
    if (auto ok = check(section.density, type, "density"); !ok) {
        return tl::unexpected(ok.error());
    }
    planes.push_back(section.density);
    if (shape.colour) {
        if (auto ok = check(section.colour, CV_8UC3, "colour"); !ok) {
            return tl::unexpected(ok.error());
        }
        for (int c = 0; c < 3; ++c) {
            planes.emplace_back();
            cv::extractChannel(section.colour, planes.back(), c);
        }
    }
    for (const LabelChannel channel : shape.labels) {
        const cv::Mat& labels = section.labels[static_cast<std::size_t>(channel)];
        if (auto ok = check(labels, CV_8UC1, fmt::format("{} labels", labelChannelName(channel)));
            !ok) {
            return tl::unexpected(ok.error());
        }
        planes.push_back(labels);
    }
    for (cv::Mat& plane : planes) {
        if (plane.type() != type) {  // 8-bit colours and labels beside 16-bit density
            plane.convertTo(plane, type);
        }
    }
    return planes;
}

std::string omeXml(const OmeTiffShape& shape, const std::vector<std::string>& channels) {
    const int depth = static_cast<int>(shape.thicknessesUm.size());
    pugi::xml_document doc;
    auto decl = doc.append_child(pugi::node_declaration);
    decl.append_attribute("version") = "1.0";
    decl.append_attribute("encoding") = "UTF-8";
    auto ome = doc.append_child("OME");
    ome.append_attribute("xmlns") = "http://www.openmicroscopy.org/Schemas/OME/2016-06";
    ome.append_attribute("xmlns:xsi") = "http://www.w3.org/2001/XMLSchema-instance";
    ome.append_attribute("xsi:schemaLocation") =
        "http://www.openmicroscopy.org/Schemas/OME/2016-06 "
        "http://www.openmicroscopy.org/Schemas/OME/2016-06/ome.xsd";
    ome.append_attribute("Creator") = fmt::format("microvol {}", kVersion).c_str();
    auto image = ome.append_child("Image");
    image.append_attribute("ID") = "Image:0";
    auto pixels = image.append_child("Pixels");
    pixels.append_attribute("ID") = "Pixels:0";
    pixels.append_attribute("DimensionOrder") = "XYCZT";
    pixels.append_attribute("Type") = shape.bits == 16 ? "uint16" : "uint8";
    pixels.append_attribute("SizeX") = shape.width;
    pixels.append_attribute("SizeY") = shape.height;
    pixels.append_attribute("SizeZ") = depth;
    pixels.append_attribute("SizeC") = static_cast<int>(channels.size());
    pixels.append_attribute("SizeT") = 1;
    pixels.append_attribute("PhysicalSizeX") = shape.spacingXUm;
    pixels.append_attribute("PhysicalSizeXUnit") = "µm";
    pixels.append_attribute("PhysicalSizeY") = shape.spacingYUm;
    pixels.append_attribute("PhysicalSizeYUnit") = "µm";
    pixels.append_attribute("PhysicalSizeZ") = meanThicknessOf(shape.thicknessesUm);
    pixels.append_attribute("PhysicalSizeZUnit") = "µm";
    pixels.append_attribute("BigEndian") = "false";
    for (std::size_t c = 0; c < channels.size(); ++c) {
        auto channel = pixels.append_child("Channel");
        channel.append_attribute("ID") = fmt::format("Channel:0:{}", c).c_str();
        channel.append_attribute("Name") = channels[c].c_str();
        channel.append_attribute("SamplesPerPixel") = 1;
    }
    const int planeCount = depth * static_cast<int>(channels.size());
    auto tiffData = pixels.append_child("TiffData");
    tiffData.append_attribute("IFD") = 0;
    tiffData.append_attribute("PlaneCount") = planeCount;
    const auto z = zPositionsOf(shape.thicknessesUm);
    // XYCZT: the channel fastest, then z; the page of (z, c) is z * SizeC + c.
    for (int k = 0; k < depth; ++k) {
        for (std::size_t c = 0; c < channels.size(); ++c) {
            auto plane = pixels.append_child("Plane");
            plane.append_attribute("TheZ") = k;
            plane.append_attribute("TheC") = static_cast<int>(c);
            plane.append_attribute("TheT") = 0;
            plane.append_attribute("PositionZ") = z[static_cast<std::size_t>(k)];
            plane.append_attribute("PositionZUnit") = "µm";
        }
    }
    std::ostringstream out;
    doc.save(out, "  ", pugi::format_default, pugi::encoding_utf8);
    return out.str();
}

// Factor from an OME length unit to µm; 0 for units microvol does not convert.
double toMicrometres(std::string_view unit) {
    if (unit.empty() || unit == "µm" || unit == "um" || unit == "\xCE\xBCm" || unit == "micron") {
        return 1.0;
    }
    if (unit == "nm") {
        return 1e-3;
    }
    if (unit == "mm") {
        return 1e3;
    }
    if (unit == "m") {
        return 1e6;
    }
    return 0.0;
}

Result<double> lengthAttribute(const pugi::xml_node& node, const char* name, const char* unitName,
                               const std::string& where) {
    const auto attribute = node.attribute(name);
    if (!attribute) {
        return fail(ErrorCode::InvalidArgument, "{}: OME-XML has no {}", where, name);
    }
    const double value = attribute.as_double(-1.0);
    const double factor = toMicrometres(node.attribute(unitName).as_string());
    if (factor == 0.0) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: {} unit '{}' is not a length microvol converts", where, name,
                    node.attribute(unitName).as_string());
    }
    if (!std::isfinite(value) || value <= 0) {
        return fail(ErrorCode::InvalidArgument, "{}: {} must be > 0, got '{}'", where, name,
                    attribute.as_string());
    }
    return value * factor;
}

}  // namespace

bool needsBigTiff(std::uint64_t planeBytes, std::uint64_t planes) {
    // Deflate's worst case adds well under 1/256 (zlib's compressBound: ~1/3000 and 13 bytes a
    // strip); each page's
    // directory (~200 bytes), strip tables (8 bytes per 32 rows) and its Plane in the OME-XML
    // (~150 bytes) take far less than 16 KiB.
    constexpr std::uint64_t kPageOverhead = 16 * 1024;
    constexpr std::uint64_t kClassicLimit = std::uint64_t{1} << 32;
    const std::uint64_t bytes = planeBytes * planes;
    return bytes + bytes / 256 + planes * kPageOverhead >= kClassicLimit;
}

Status writeOmeTiff(const std::filesystem::path& path, const Volume& v,
                    const CancelCheck& cancelled) {
    return writeOmeTiff(
        path, shapeOf(v),
        [&v](int z) -> Result<OmeTiffSection> {
            return OmeTiffSection{v.slice(z), v.hasColour() ? v.colourSlice(z) : cv::Mat{},
                                  labelPlanesOf(v, z)};
        },
        cancelled);
}

Status writeOmeTiff(const std::filesystem::path& path, const OmeTiffShape& shape,
                    const std::function<Result<OmeTiffSection>(int z)>& section,
                    const CancelCheck& cancelled) {
    // The file may hold more than a Volume may (kMaxVoxels): it is written a section at a time.
    if (auto ok = Volume::checkGeometry(shape.width, shape.height, shape.thicknessesUm, shape.bits,
                                        shape.spacingXUm, shape.spacingYUm);
        !ok) {
        return ok;
    }
    auto output = OIIO::ImageOutput::create("tif");
    if (!output) {
        return fail(ErrorCode::Internal, "{}: OpenImageIO has no TIFF writer", path.string());
    }
    const auto tempPath = tempPathFor(path);
    if (!tempPath) {
        return tl::unexpected(tempPath.error());
    }
    const std::filesystem::path& temp = *tempPath;
    std::error_code ec;
    const OIIO::TypeDesc type = shape.bits == 16 ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8;
    const auto channels = channelNames(shape.colour, shape.labels);
    const int depth = static_cast<int>(shape.thicknessesUm.size());
    std::vector<OIIO::ImageSpec> specs(static_cast<std::size_t>(depth) * channels.size(),
                                       OIIO::ImageSpec(shape.width, shape.height, 1, type));
    const bool big = needsBigTiff(specs.front().image_bytes(), specs.size());
    for (auto& spec : specs) {
        spec.attribute("compression", "zip");
        spec.attribute("tiff:zipquality", kTiffZipLevel);
        spec.attribute("tiff:PlanarConfiguration", "contig");
        if (big) {  // OpenImageIO cannot know the file's size from one page: it is told
            spec.attribute("tiff:bigtiff", 1);
        }
    }
    specs.front().attribute("ImageDescription", omeXml(shape, channels));
    if (!output->open(temp.string(), static_cast<int>(specs.size()), specs.data())) {
        std::filesystem::remove(temp, ec);
        return fail(ErrorCode::Io, "{}: cannot create: {}", path.string(), output->geterror());
    }
    // Any failure: the partial file goes, the first error is returned.
    const auto abandon = [&](Error error) -> Status {
        output->close();
        std::filesystem::remove(temp, ec);
        return tl::unexpected(std::move(error));
    };
    std::size_t page = 0;
    for (int z = 0; z < depth; ++z) {
        if (cancelled && cancelled()) {
            return abandon(
                Error{ErrorCode::Cancelled, fmt::format("{}: cancelled", path.string())});
        }
        auto given = section(z);
        if (!given) {
            return abandon(given.error());
        }
        auto planes = planesOf(*given, shape, z);
        if (!planes) {
            return abandon(planes.error().withContext(path.string()));
        }
        *given = {};  // an RGB section's image goes once its channels are copied out
        for (const cv::Mat& plane : *planes) {
            const bool ok = (page == 0 || output->open(temp.string(), specs[page],
                                                       OIIO::ImageOutput::AppendSubimage)) &&
                            output->write_image(type, plane.data);
            ++page;
            if (!ok) {
                return abandon(
                    Error{ErrorCode::Io,
                          fmt::format("{}: write failed: {}", path.string(), output->geterror())});
            }
        }
    }
    if (!output->close()) {
        std::filesystem::remove(temp, ec);
        return fail(ErrorCode::Io, "{}: write failed: {}", path.string(), output->geterror());
    }
    return commitFile(temp, path);
}

struct OmeTiffReader::Input {
    std::unique_ptr<OIIO::ImageInput> file;
};

OmeTiffReader::OmeTiffReader() = default;
OmeTiffReader::OmeTiffReader(OmeTiffReader&&) noexcept = default;
OmeTiffReader& OmeTiffReader::operator=(OmeTiffReader&&) noexcept = default;
OmeTiffReader::~OmeTiffReader() = default;

Result<OmeTiffReader> OmeTiffReader::open(const std::filesystem::path& path) {
    const std::string where = path.string();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
        return fail(ErrorCode::NotFound, "{}: no such volume file", where);
    }
    auto input = OIIO::ImageInput::open(where);
    if (!input) {
        return fail(ErrorCode::DataLoss, "{}: cannot read TIFF: {}", where, OIIO::geterror());
    }
    const std::string description = input->spec().get_string_attribute("ImageDescription");
    pugi::xml_document doc;
    if (description.empty() || !doc.load_string(description.c_str())) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: no OME-XML in the first page's ImageDescription", where);
    }
    const pugi::xml_node pixels = doc.select_node("//*[local-name()='Pixels']").node();
    if (!pixels) {
        return fail(ErrorCode::InvalidArgument, "{}: OME-XML has no Pixels element", where);
    }
    const std::string type = pixels.attribute("Type").as_string();
    if (type != "uint8" && type != "uint16") {
        return fail(ErrorCode::InvalidArgument, "{}: pixel type must be uint8 or uint16, got '{}'",
                    where, type);
    }
    const int sizeX = pixels.attribute("SizeX").as_int();
    const int sizeY = pixels.attribute("SizeY").as_int();
    const int sizeZ = pixels.attribute("SizeZ").as_int(1);
    const int sizeC = pixels.attribute("SizeC").as_int(1);
    const int sizeT = pixels.attribute("SizeT").as_int(1);
    if (sizeT != 1) {
        return fail(ErrorCode::InvalidArgument, "{}: microvol reads one time point, got SizeT={}",
                    where, sizeT);
    }
    if (sizeC < 1 || sizeC > kMaxChannels) {
        return fail(ErrorCode::InvalidArgument, "{}: SizeC must be within 1..{}, got {}", where,
                    kMaxChannels, sizeC);
    }
    if (sizeX > kMaxImageSide || sizeY > kMaxImageSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "{}: planes of {}x{} are over the {} px a side an image may have", where, sizeX,
                    sizeY, kMaxImageSide);
    }
    OmeTiffReader reader;
    reader.where_ = where;
    reader.input_ = std::make_unique<Input>(Input{std::move(input)});
    // Which page holds (z, c): the order of Z and C in DimensionOrder (T is 1).
    const std::string order = pixels.attribute("DimensionOrder").as_string("XYZCT");
    reader.zFastest_ = order.find('Z') < order.find('C');
    reader.sizeC_ = sizeC;
    // Channel roles by name; without names (or a "density" among them) channel 0 is the density.
    for (const auto& node : pixels.children()) {
        if (std::string_view(node.name()).ends_with("Channel")) {
            reader.names_.emplace_back(node.attribute("Name").as_string());
        }
    }
    reader.names_.resize(static_cast<std::size_t>(sizeC));
    const auto channelNamed = [&](std::string_view name) {
        const auto it = std::find(reader.names_.begin(), reader.names_.end(), name);
        return it == reader.names_.end() ? -1 : static_cast<int>(it - reader.names_.begin());
    };
    reader.density_ = std::max(0, channelNamed("density"));
    auto sx = lengthAttribute(pixels, "PhysicalSizeX", "PhysicalSizeXUnit", where);
    auto sy = lengthAttribute(pixels, "PhysicalSizeY", "PhysicalSizeYUnit", where);
    auto sz = lengthAttribute(pixels, "PhysicalSizeZ", "PhysicalSizeZUnit", where);
    for (const auto* r : {&sx, &sy, &sz}) {
        if (!*r) {
            return tl::unexpected(r->error());
        }
    }
    // Per-slice thickness from plane positions when every plane has one, else uniform.
    std::vector<double> thicknesses(static_cast<std::size_t>(std::max(sizeZ, 0)), *sz);
    std::vector<double> positions(thicknesses.size(), std::nan(""));
    for (const auto& plane : pixels.children()) {
        if (std::string_view(plane.name()).ends_with("Plane") && plane.attribute("PositionZ")) {
            const int z = plane.attribute("TheZ").as_int(-1);
            const double factor = toMicrometres(plane.attribute("PositionZUnit").as_string());
            if (z >= 0 && z < sizeZ && factor > 0) {
                positions[static_cast<std::size_t>(z)] =
                    plane.attribute("PositionZ").as_double() * factor;
            }
        }
    }
    const bool allPositions = sizeZ > 1 && std::none_of(positions.begin(), positions.end(),
                                                        [](double p) { return std::isnan(p); });
    if (allPositions) {
        // Centres z_k with thickness t_k: z_(k+1) - z_k = (t_k + t_(k+1)) / 2, t_0 from
        // PhysicalSizeZ consistent with the first gap.
        std::vector<double> t(thicknesses.size());
        t[0] = std::max(1e-9, 2.0 * positions[0]);
        bool monotonic = true;
        for (std::size_t k = 1; k < t.size(); ++k) {
            t[k] = 2.0 * (positions[k] - positions[k - 1]) - t[k - 1];
            monotonic = monotonic && positions[k] > positions[k - 1] && t[k] > 0;
        }
        if (monotonic && positions[0] > 0) {
            thicknesses = t;
        }
    }
    OmeTiffShape& shape = reader.shape_;
    shape = {sizeX, sizeY, type == "uint16" ? 16 : 8, *sx, *sy, std::move(thicknesses), false, {}};
    if (auto ok = Volume::checkGeometry(shape.width, shape.height, shape.thicknessesUm, shape.bits,
                                        shape.spacingXUm, shape.spacingYUm);
        !ok) {
        return tl::unexpected(ok.error().withContext(where));
    }
    for (std::size_t c = 0; c < reader.colour_.size(); ++c) {
        reader.colour_[c] = channelNamed(kColourChannelNames[c]);
    }
    shape.colour =
        std::all_of(reader.colour_.begin(), reader.colour_.end(), [](int c) { return c >= 0; });
    for (const LabelChannel channel : kLabelChannels) {
        if (const int c = channelNamed(labelChannelName(channel)); c >= 0) {
            shape.labels.push_back(channel);
            reader.labels_[static_cast<std::size_t>(channel)] = c;
        }
    }
    return reader;
}

Result<cv::Mat> OmeTiffReader::readPage(int z, int c, int type) {
    const int page = zFastest_ ? c * depth() + z : z * sizeC_ + c;
    if (!input_->file->seek_subimage(page, 0)) {
        return fail(ErrorCode::DataLoss, "{}: {} planes declared but the file has {} pages", where_,
                    depth() * sizeC_, page);
    }
    const auto& spec = input_->file->spec();
    if (spec.width != shape_.width || spec.height != shape_.height || spec.nchannels != 1) {
        return fail(ErrorCode::DataLoss, "{}: page {} is {}x{}x{} channel(s), expected {}x{}x1",
                    where_, page, spec.width, spec.height, spec.nchannels, shape_.width,
                    shape_.height);
    }
    const bool wide = shape_.bits == 16;
    cv::Mat plane(shape_.height, shape_.width, wide ? CV_16UC1 : CV_8UC1);
    if (!input_->file->read_image(
            page, 0, 0, 1, wide ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8, plane.data)) {
        return fail(ErrorCode::DataLoss, "{}: page {} is corrupt or truncated: {}", where_, page,
                    input_->file->geterror());
    }
    if (type == plane.type()) {
        return plane;
    }
    // An 8-bit colour or label channel beside 16-bit density: values up to 255 only.
    double highest = 0;
    cv::minMaxLoc(plane, nullptr, &highest);
    if (highest > 255) {
        return fail(ErrorCode::InvalidArgument,
                    "{}: channel '{}' holds {} at z {}, more than its 255 allows", where_,
                    names_[static_cast<std::size_t>(c)], highest, z);
    }
    plane.convertTo(plane, type);
    return plane;
}

Result<OmeTiffSection> OmeTiffReader::readSection(int z) {
    if (z < 0 || z >= depth()) {
        return fail(ErrorCode::OutOfRange, "{}: no section {}, the volume has 0..{}", where_, z,
                    depth() - 1);
    }
    OmeTiffSection section;
    auto density = readPage(z, density_, shape_.bits == 16 ? CV_16UC1 : CV_8UC1);
    if (!density) {
        return tl::unexpected(density.error());
    }
    section.density = std::move(*density);
    if (shape_.colour) {
        std::array<cv::Mat, 3> planes;
        for (std::size_t c = 0; c < planes.size(); ++c) {
            auto plane = readPage(z, colour_[c], CV_8UC1);
            if (!plane) {
                return tl::unexpected(plane.error());
            }
            planes[c] = std::move(*plane);
        }
        cv::merge(planes.data(), planes.size(), section.colour);
    }
    for (const LabelChannel channel : shape_.labels) {
        auto plane = readPage(z, labels_[static_cast<std::size_t>(channel)], CV_8UC1);
        if (!plane) {
            return tl::unexpected(plane.error());
        }
        section.labels[static_cast<std::size_t>(channel)] = std::move(*plane);
    }
    return section;
}

Result<Volume> readOmeTiff(const std::filesystem::path& path) {
    auto reader = OmeTiffReader::open(path);
    if (!reader) {
        return tl::unexpected(reader.error());
    }
    const OmeTiffShape& shape = reader->shape();
    auto volume = Volume::create(shape.width, shape.height, shape.thicknessesUm, shape.bits,
                                 shape.spacingXUm, shape.spacingYUm);
    if (!volume) {
        return tl::unexpected(volume.error().withContext(path.string()));
    }
    if (shape.colour) {
        volume->enableColour();
    }
    for (const LabelChannel channel : shape.labels) {
        volume->enableLabels(channel);
    }
    for (int z = 0; z < volume->depth(); ++z) {
        auto section = reader->readSection(z);
        if (!section) {
            return tl::unexpected(section.error());
        }
        // Into the volume's own planes (same size and type: copies, no reallocation).
        cv::Mat density = volume->slice(z);
        section->density.copyTo(density);
        if (shape.colour) {
            cv::Mat colour = volume->colourSlice(z);
            section->colour.copyTo(colour);
        }
        for (const LabelChannel channel : shape.labels) {
            cv::Mat labels = volume->labelSlice(z, channel);
            section->labels[static_cast<std::size_t>(channel)].copyTo(labels);
        }
    }
    return volume;
}

}  // namespace microvol::pipeline
