#pragma once

// A stack of registered sections as a 3D grid with anisotropic spacing (METHOD.md stage 5).
// Samples are 8- or 16-bit density (the slices' gray levels; dense tissue dark), x fastest, then
// y, then z (slice index). x/y spacing is the camera pixel size in the specimen plane; each slice
// has its own thickness, and slice centres sit at the accumulated thicknesses:
//     z_k = t_0 + ... + t_(k-1) + t_k / 2   (µm).
// Optional companions of the same grid (the volume's channels): RGB colours of RGB sections, and
// two label channels, the segmented nuclei and the expert's tissue zones, for colouring by
// material, label meshes and exports.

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
    // Zero-filled volume. bits must be 8 or 16; sizes >= 1; spacings > 0 and finite; one thickness
    // per slice.
    static Result<Volume> create(int width, int height, std::vector<double> thicknessesUm, int bits,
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

    // Slice z as a Mat sharing the volume's memory (CV_8UC1 or CV_16UC1).
    cv::Mat slice(int z);
    cv::Mat slice(int z) const;  // do not write through it
    const std::uint8_t* data() const { return samples_.data(); }

    // Optional RGB colours (CV_8UC3 per slice, R G B order).
    bool hasColour() const { return !colour_.empty(); }
    void enableColour();
    cv::Mat colourSlice(int z);
    cv::Mat colourSlice(int z) const;
    const std::uint8_t* colourData() const { return colour_.data(); }

    // Optional label channels (CV_8UC1 per slice; 0 = no label).
    bool hasLabels(LabelChannel channel) const { return !labels(channel).empty(); }
    void enableLabels(LabelChannel channel);
    cv::Mat labelSlice(int z, LabelChannel channel);
    cv::Mat labelSlice(int z, LabelChannel channel) const;
    const std::uint8_t* labelData(LabelChannel channel) const { return labels(channel).data(); }

  private:
    Volume() = default;
    std::vector<std::uint8_t>& labels(LabelChannel channel) {
        return labels_[static_cast<std::size_t>(channel)];
    }
    const std::vector<std::uint8_t>& labels(LabelChannel channel) const {
        return labels_[static_cast<std::size_t>(channel)];
    }

    int width_ = 0;
    int height_ = 0;
    int bits_ = 8;
    double spacingX_ = 1.0;
    double spacingY_ = 1.0;
    std::vector<double> thicknesses_;
    std::vector<std::uint8_t> samples_;
    std::vector<std::uint8_t> colour_;
    std::array<std::vector<std::uint8_t>, kLabelChannels.size()> labels_;
};

// The volume's channels by name, in the order exports write them: "density", then "red", "green",
// "blue" (with colour), then the label channels it has ("nuclei", "zones").
std::vector<std::string> channelNames(const Volume& volume);

// A copy with uniform z spacing, each new slice linearly interpolated between the two original
// slice centres around its z (label channels: the nearer slice); the volume itself when already
// uniform. The spacing is the thinnest slice's thickness (rounded down to divide the stack evenly),
// so every slice keeps at least one plane of its own — a thin slice between thick ones stays
// visible — but never finer than total / (kUniformZOversampling · depth): at most that many
// times the slices (then slices thinner than that spacing may blend into their neighbours).
inline constexpr int kUniformZOversampling = 4;
Volume resampledToUniformZ(const Volume& volume);

}  // namespace microvol::pipeline
