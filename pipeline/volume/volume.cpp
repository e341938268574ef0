#include "pipeline/volume/volume.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <opencv2/core.hpp>

#include "pipeline/core/enum_names.h"

namespace microvol::pipeline {

namespace {
constexpr EnumNames kLabelChannelNames{std::array<std::pair<LabelChannel, std::string_view>, 2>{{
    {LabelChannel::Nuclei, "nuclei"},
    {LabelChannel::Zones, "zones"},
}}};
}  // namespace

std::string_view labelChannelName(LabelChannel channel) {
    return kLabelChannelNames.name(channel);
}

Result<LabelChannel> parseLabelChannel(std::string_view name) {
    return kLabelChannelNames.parse(name, "label channel");
}

Status Volume::checkGeometry(int width, int height, const std::vector<double>& thicknessesUm,
                             int bits, double spacingXUm, double spacingYUm) {
    if (width < 1 || height < 1 || thicknessesUm.empty()) {
        return fail(ErrorCode::InvalidArgument, "volume: size must be at least 1x1x1, got {}x{}x{}",
                    width, height, thicknessesUm.size());
    }
    if (bits != 8 && bits != 16) {
        return fail(ErrorCode::InvalidArgument, "volume: samples must be 8 or 16 bits, got {}",
                    bits);
    }
    for (double s : {spacingXUm, spacingYUm}) {
        if (!std::isfinite(s) || s <= 0) {
            return fail(ErrorCode::InvalidArgument, "volume: pixel size must be > 0 µm, got {}", s);
        }
    }
    for (std::size_t k = 0; k < thicknessesUm.size(); ++k) {
        if (!std::isfinite(thicknessesUm[k]) || thicknessesUm[k] <= 0) {
            return fail(ErrorCode::InvalidArgument, "slice {}: thickness must be > 0 µm, got {}", k,
                        thicknessesUm[k]);
        }
    }
    return {};
}

namespace {

// One zero plane per slice.
std::vector<cv::Mat> zeroPlanes(int width, int height, std::size_t depth, int type) {
    std::vector<cv::Mat> planes;
    planes.reserve(depth);
    for (std::size_t z = 0; z < depth; ++z) {
        planes.emplace_back(height, width, type, cv::Scalar::all(0));
    }
    return planes;
}

// Planes of one channel: none (optional channels) or one per slice, each `type`, the grid's
// size, continuous.
Status checkPlanes(const std::vector<cv::Mat>& planes, std::string_view channel, int type,
                   cv::Size size, std::size_t depth, bool optional) {
    if (planes.empty() && optional) {
        return {};
    }
    if (planes.size() != depth) {
        return fail(ErrorCode::InvalidArgument, "volume: {} channel has {} planes for {} slices",
                    channel, planes.size(), depth);
    }
    for (std::size_t z = 0; z < depth; ++z) {
        const cv::Mat& p = planes[z];
        if (p.type() != type || p.size() != size || !p.isContinuous()) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: {} plane must be a continuous {}x{} plane of the channel's "
                        "type, got {}x{} type {}",
                        z, channel, size.width, size.height, p.cols, p.rows, p.type());
        }
    }
    return {};
}

}  // namespace

Status Volume::checkShape(int width, int height, const std::vector<double>& thicknessesUm, int bits,
                          double spacingXUm, double spacingYUm) {
    if (auto ok = checkGeometry(width, height, thicknessesUm, bits, spacingXUm, spacingYUm); !ok) {
        return ok;
    }
    const std::uint64_t voxels = static_cast<std::uint64_t>(width) *
                                 static_cast<std::uint64_t>(height) * thicknessesUm.size();
    if (voxels > kMaxVoxels) {
        return fail(ErrorCode::ResourceExhausted, "volume: {}x{}x{} voxels exceed the limit of {}",
                    width, height, thicknessesUm.size(), kMaxVoxels);
    }
    return {};
}

Result<Volume> Volume::create(int width, int height, std::vector<double> thicknessesUm, int bits,
                              double spacingXUm, double spacingYUm) {
    if (auto ok = checkShape(width, height, thicknessesUm, bits, spacingXUm, spacingYUm); !ok) {
        return tl::unexpected(ok.error());
    }
    Volume v;
    v.width_ = width;
    v.height_ = height;
    v.bits_ = bits;
    v.spacingX_ = spacingXUm;
    v.spacingY_ = spacingYUm;
    v.thicknesses_ = std::move(thicknessesUm);
    v.planes_.density =
        zeroPlanes(width, height, v.thicknesses_.size(), bits == 16 ? CV_16UC1 : CV_8UC1);
    return v;
}

Result<Volume> Volume::fromPlanes(Planes planes, std::vector<double> thicknessesUm,
                                  double spacingXUm, double spacingYUm) {
    if (planes.density.empty()) {
        return fail(ErrorCode::InvalidArgument, "volume: no slices");
    }
    const cv::Mat& first = planes.density.front();
    const int bits = first.type() == CV_16UC1 ? 16 : first.type() == CV_8UC1 ? 8 : 0;
    if (auto ok = checkShape(first.cols, first.rows, thicknessesUm, bits, spacingXUm, spacingYUm);
        !ok) {
        return tl::unexpected(ok.error());
    }
    const std::size_t depth = thicknessesUm.size();
    if (auto ok = checkPlanes(planes.density, "density", first.type(), first.size(), depth, false);
        !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkPlanes(planes.colour, "colour", CV_8UC3, first.size(), depth, true); !ok) {
        return tl::unexpected(ok.error());
    }
    for (const LabelChannel channel : kLabelChannels) {
        if (auto ok = checkPlanes(planes.labels[static_cast<std::size_t>(channel)],
                                  labelChannelName(channel), CV_8UC1, first.size(), depth, true);
            !ok) {
            return tl::unexpected(ok.error());
        }
    }
    Volume v;
    v.width_ = first.cols;
    v.height_ = first.rows;
    v.bits_ = bits;
    v.spacingX_ = spacingXUm;
    v.spacingY_ = spacingYUm;
    v.thicknesses_ = std::move(thicknessesUm);
    v.planes_ = std::move(planes);
    return v;
}

std::vector<double> Volume::zPositionsUm() const {
    return zPositionsOf(thicknesses_);
}

std::vector<double> zPositionsOf(const std::vector<double>& thicknessesUm) {
    std::vector<double> z(thicknessesUm.size());
    double below = 0;
    for (std::size_t k = 0; k < thicknessesUm.size(); ++k) {
        z[k] = below + thicknessesUm[k] / 2;
        below += thicknessesUm[k];
    }
    return z;
}

bool Volume::uniformZ() const {
    for (double t : thicknesses_) {
        if (std::abs(t - thicknesses_.front()) > 1e-9 * thicknesses_.front()) {
            return false;
        }
    }
    return true;
}

double Volume::meanThicknessUm() const {
    return meanThicknessOf(thicknesses_);
}

double meanThicknessOf(const std::vector<double>& thicknessesUm) {
    return thicknessesUm.empty()
               ? 0.0
               : std::accumulate(thicknessesUm.begin(), thicknessesUm.end(), 0.0) /
                     static_cast<double>(thicknessesUm.size());
}

std::uint64_t Volume::voxelCount() const {
    return static_cast<std::uint64_t>(width_) * static_cast<std::uint64_t>(height_) *
           thicknesses_.size();
}

std::uint64_t Volume::memoryBytes() const {
    std::uint64_t perVoxel = bytesPerSample() + (hasColour() ? 3 : 0);
    for (const LabelChannel channel : kLabelChannels) {
        perVoxel += hasLabels(channel) ? 1 : 0;
    }
    return voxelCount() * perVoxel;
}

cv::Mat Volume::slice(int z) {
    return planes_.density[static_cast<std::size_t>(z)];
}

cv::Mat Volume::slice(int z) const {
    return planes_.density[static_cast<std::size_t>(z)];
}

void Volume::enableColour() {
    if (planes_.colour.empty()) {
        planes_.colour = zeroPlanes(width_, height_, thicknesses_.size(), CV_8UC3);
    }
}

cv::Mat Volume::colourSlice(int z) {
    return planes_.colour[static_cast<std::size_t>(z)];
}

cv::Mat Volume::colourSlice(int z) const {
    return planes_.colour[static_cast<std::size_t>(z)];
}

void Volume::enableLabels(LabelChannel channel) {
    if (labels(channel).empty()) {
        labels(channel) = zeroPlanes(width_, height_, thicknesses_.size(), CV_8UC1);
    }
}

cv::Mat Volume::labelSlice(int z, LabelChannel channel) {
    return labels(channel)[static_cast<std::size_t>(z)];
}

cv::Mat Volume::labelSlice(int z, LabelChannel channel) const {
    return labels(channel)[static_cast<std::size_t>(z)];
}

LabelPlanes labelPlanesOf(const Volume& volume, int z) {
    LabelPlanes planes;
    for (const LabelChannel channel : kLabelChannels) {
        if (volume.hasLabels(channel)) {
            planes[static_cast<std::size_t>(channel)] = volume.labelSlice(z, channel);
        }
    }
    return planes;
}

std::vector<LabelChannel> labelChannelsOf(const Volume& volume) {
    std::vector<LabelChannel> channels;
    for (const LabelChannel channel : kLabelChannels) {
        if (volume.hasLabels(channel)) {
            channels.push_back(channel);
        }
    }
    return channels;
}

std::vector<std::string> channelNames(bool colour, const std::vector<LabelChannel>& labels) {
    std::vector<std::string> names{"density"};
    if (colour) {
        names.insert(names.end(), {"red", "green", "blue"});
    }
    for (const LabelChannel channel : labels) {
        names.emplace_back(labelChannelName(channel));
    }
    return names;
}

std::vector<std::string> channelNames(const Volume& volume) {
    return channelNames(volume.hasColour(), labelChannelsOf(volume));
}

Volume resampledToUniformZ(const Volume& v) {
    if (v.uniformZ()) {
        return v;
    }
    const auto& thicknesses = v.thicknessesUm();
    const double total = std::accumulate(thicknesses.begin(), thicknesses.end(), 0.0);
    const double thinnest = *std::min_element(thicknesses.begin(), thicknesses.end());
    const double finest = total / (kUniformZOversampling * static_cast<double>(v.depth()));
    const double spacing = std::max(thinnest, finest);
    const int depth = std::max(1, static_cast<int>(std::floor(total / spacing + 1e-9)));
    Volume out = *Volume::create(
        v.width(), v.height(), std::vector<double>(static_cast<std::size_t>(depth), total / depth),
        v.bits(), v.spacingXUm(), v.spacingYUm());
    if (v.hasColour()) {
        out.enableColour();
    }
    for (const LabelChannel channel : kLabelChannels) {
        if (v.hasLabels(channel)) {
            out.enableLabels(channel);
        }
    }
    const auto from = v.zPositionsUm();
    const auto to = out.zPositionsUm();
    std::size_t k = 0;
    for (int z = 0; z < depth; ++z) {
        const double zz = to[static_cast<std::size_t>(z)];
        while (k + 2 < from.size() && from[k + 1] < zz) {
            ++k;
        }
        const std::size_t k1 = std::min(k + 1, from.size() - 1);
        const double span = from[k1] - from[k];
        const double w = span > 0 ? std::clamp((zz - from[k]) / span, 0.0, 1.0) : 0.0;
        // Destination headers share the volume's memory; same size and type, so no reallocation.
        cv::Mat density = out.slice(z);
        cv::addWeighted(v.slice(static_cast<int>(k)), 1.0 - w, v.slice(static_cast<int>(k1)), w,
                        0.0, density, density.type());
        if (v.hasColour()) {
            cv::Mat colour = out.colourSlice(z);
            cv::addWeighted(v.colourSlice(static_cast<int>(k)), 1.0 - w,
                            v.colourSlice(static_cast<int>(k1)), w, 0.0, colour, CV_8UC3);
        }
        for (const LabelChannel channel : kLabelChannels) {
            if (v.hasLabels(channel)) {  // labels are categories: nearest slice, not a blend
                v.labelSlice(static_cast<int>(w < 0.5 ? k : k1), channel)
                    .copyTo(out.labelSlice(z, channel));
            }
        }
    }
    return out;
}

}  // namespace microvol::pipeline
