#pragma once

// A stack of registered sections as a 3D grid with anisotropic spacing (METHOD.md stage 5).
// Samples are 8- or 16-bit density (the slices' gray levels; dense tissue dark), x fastest, then
// y, then z (slice index). x/y spacing is the camera pixel size in the specimen plane; each slice
// has its own thickness, and slice centres sit at the accumulated thicknesses:
//     z_k = t_0 + ... + t_(k-1) + t_k / 2   (µm).
// Optional companions of the same grid (the volume's channels): RGB colours of RGB sections, and
// two label channels, the segmented nuclei and the expert's tissue zones, for colouring by
// material, label meshes and exports.
//
// Each slice of each channel is a plane of its own (a continuous, reference-counted cv::Mat), so
// volumes share planes: copying a Volume copies no voxels, and the live volume's next version
// references every plane it has in common with the one before (appending a slice costs the slice,
// not the stack). Planes are written only while a volume is being made (create(), then the
// writable slice accessors, before it is copied or shared); a volume made of existing planes
// (fromPlanes) must not be written through.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"

namespace microvol::pipeline {

// The label channels: categories per voxel (8-bit, 0 = none), resampled by nearest neighbour.
// Nuclei: the segmentation mask's value (255) where a nucleus is; Zones: the zone's label in the
// session's zone table (1..255).
enum class LabelChannel { Nuclei, Zones };
inline constexpr std::array kLabelChannels{LabelChannel::Nuclei, LabelChannel::Zones};
// "nuclei", "zones": the channel's name in exports and on the command line.
std::string_view labelChannelName(LabelChannel channel);
Result<LabelChannel> parseLabelChannel(std::string_view name);

class Volume {
  public:
    // Every channel's planes, one per slice: density CV_8UC1 or CV_16UC1; colour (empty, or
    // CV_8UC3 per slice); each label channel (empty, or CV_8UC1 per slice). All of one size,
    // continuous.
    struct Planes {
        std::vector<cv::Mat> density;
        std::vector<cv::Mat> colour;
        std::array<std::vector<cv::Mat>, kLabelChannels.size()> labels;  // by LabelChannel
    };

    // Zero-filled volume. bits must be 8 or 16; sizes >= 1; spacings > 0 and finite; one thickness
    // per slice.
    static Result<Volume> create(int width, int height, std::vector<double> thicknessesUm, int bits,
                                 double spacingXUm, double spacingYUm);
    // What create() and fromPlanes() require of a volume's shape (the errors they give), for a
    // caller to check before it makes the planes.
    static Status checkShape(int width, int height, const std::vector<double>& thicknessesUm,
                             int bits, double spacingXUm, double spacingYUm);
    // The same rules but the memory limit (kMaxVoxels): for a volume written to a file one
    // section at a time, never held whole.
    static Status checkGeometry(int width, int height, const std::vector<double>& thicknessesUm,
                                int bits, double spacingXUm, double spacingYUm);
    // A volume of existing planes, shared, not copied; the same rules as create(), and every plane
    // as Planes says (errors name the slice and the channel).
    static Result<Volume> fromPlanes(Planes planes, std::vector<double> thicknessesUm,
                                     double spacingXUm, double spacingYUm);

    int width() const { return width_; }
    int height() const { return height_; }
    int depth() const { return static_cast<int>(thicknesses_.size()); }
    int bits() const { return bits_; }
    double maxValue() const { return bits_ == 16 ? 65535.0 : 255.0; }
    double spacingXUm() const { return spacingX_; }
    double spacingYUm() const { return spacingY_; }
    const std::vector<double>& thicknessesUm() const { return thicknesses_; }
    // Centre of each slice along z, µm.
    std::vector<double> zPositionsUm() const;
    // True when all thicknesses are equal (within 1e-9 relative).
    bool uniformZ() const;
    // Mean slice thickness (the z spacing of a uniform volume), µm.
    double meanThicknessUm() const;
    std::uint64_t voxelCount() const;
    std::size_t bytesPerSample() const { return bits_ == 16 ? 2 : 1; }
    // The memory every channel's voxels take, bytes.
    std::uint64_t memoryBytes() const;

    // Slice z's plane (CV_8UC1 or CV_16UC1): the volume's memory, not a copy.
    cv::Mat slice(int z);
    cv::Mat slice(int z) const;  // do not write through it

    // Optional RGB colours (CV_8UC3 per slice, R G B order).
    bool hasColour() const { return !planes_.colour.empty(); }
    void enableColour();
    cv::Mat colourSlice(int z);
    cv::Mat colourSlice(int z) const;

    // Optional label channels (CV_8UC1 per slice; 0 = no label).
    bool hasLabels(LabelChannel channel) const { return !labels(channel).empty(); }
    void enableLabels(LabelChannel channel);
    cv::Mat labelSlice(int z, LabelChannel channel);
    cv::Mat labelSlice(int z, LabelChannel channel) const;

    // Every channel's planes (shared with this volume).
    const Planes& planes() const { return planes_; }

  private:
    Volume() = default;
    std::vector<cv::Mat>& labels(LabelChannel channel) {
        return planes_.labels[static_cast<std::size_t>(channel)];
    }
    const std::vector<cv::Mat>& labels(LabelChannel channel) const {
        return planes_.labels[static_cast<std::size_t>(channel)];
    }

    int width_ = 0;
    int height_ = 0;
    int bits_ = 8;
    double spacingX_ = 1.0;
    double spacingY_ = 1.0;
    std::vector<double> thicknesses_;
    Planes planes_;
};

// Centre of each slice along z for these thicknesses, µm (the formula above).
std::vector<double> zPositionsOf(const std::vector<double>& thicknessesUm);
// Their mean, µm (the z spacing of a uniform volume); 0 for none.
double meanThicknessOf(const std::vector<double>& thicknessesUm);

// One section's label planes, by channel (CV_8UC1; empty where there are none).
using LabelPlanes = std::array<cv::Mat, kLabelChannels.size()>;
// Slice z of `volume`'s label channels (empty where it has none).
LabelPlanes labelPlanesOf(const Volume& volume, int z);
// The label channels `volume` has, in kLabelChannels order.
std::vector<LabelChannel> labelChannelsOf(const Volume& volume);

// The volume's channels by name, in the order exports write them: "density", then "red", "green",
// "blue" (with colour), then the label channels it has ("nuclei", "zones").
std::vector<std::string> channelNames(const Volume& volume);
// The same for a volume of this shape, not (yet) made.
std::vector<std::string> channelNames(bool colour, const std::vector<LabelChannel>& labels);

// A copy with uniform z spacing, each new slice linearly interpolated between the two original
// slice centres around its z (label channels: the nearer slice); the volume itself when already
// uniform. The spacing is the thinnest slice's thickness (rounded down to divide the stack evenly),
// so every slice keeps at least one plane of its own — a thin slice between thick ones stays
// visible — but never finer than total / (kUniformZOversampling · depth): at most that many
// times the slices (then slices thinner than that spacing may blend into their neighbours).
inline constexpr int kUniformZOversampling = 4;
Volume resampledToUniformZ(const Volume& volume);

}  // namespace microvol::pipeline
