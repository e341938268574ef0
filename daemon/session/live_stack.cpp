#include "daemon/session/live_stack.h"

#include "pipeline/io/image.h"

namespace microvol::daemon {

namespace {
using pipeline::operator+;  // histograms (std::array: not found by argument lookup)
using pipeline::operator-;
}  // namespace

void LiveStack::replace(std::size_t i, const PlacedSlice& slice, std::uint64_t version) {
    const cv::Mat density = pipeline::grayOf(slice.image);
    const pipeline::GrayHistogram histogram = pipeline::grayHistogram(density);
    histogram_ = histogram_ - histograms_[i] + histogram;
    histograms_[i] = histogram;
    density_[i] = density;
    if (!colour_.empty()) {
        colour_[i] = slice.image;
    }
    nuclei_[i] = slice.nuclei;
    zones_[i] = slice.zones;
    sliceVersions_[i] = version;
}

void LiveStack::setThickness(std::size_t i, double thicknessUm, std::uint64_t version) {
    thicknesses_[i] = thicknessUm;
    sliceVersions_[i] = version;
}

void LiveStack::append(const PlacedSlice& slice, double thicknessUm, std::uint64_t version) {
    const cv::Mat density = pipeline::grayOf(slice.image);
    histograms_.push_back(pipeline::grayHistogram(density));
    histogram_ = histogram_ + histograms_.back();
    density_.push_back(density);
    if (slice.image.channels() == 3) {
        colour_.push_back(slice.image);
    }
    nuclei_.push_back(slice.nuclei);
    zones_.push_back(slice.zones);
    thicknesses_.push_back(thicknessUm);
    sliceVersions_.push_back(version);
}

Result<std::shared_ptr<VolumeSnapshot>> LiveStack::snapshot(std::uint64_t version,
                                                            std::uint64_t build, double pixelSizeUm,
                                                            const VolumeSnapshot* previous) const {
    pipeline::Volume::Planes planes;
    planes.density = density_;
    planes.colour = colour_;
    // A label channel is there for every slice or for none (one build, one processing).
    const auto labels = [](const std::vector<cv::Mat>& placed) {
        return placed.empty() || placed.front().empty() ? std::vector<cv::Mat>{} : placed;
    };
    planes.labels[static_cast<std::size_t>(pipeline::LabelChannel::Nuclei)] = labels(nuclei_);
    planes.labels[static_cast<std::size_t>(pipeline::LabelChannel::Zones)] = labels(zones_);
    auto volume =
        pipeline::Volume::fromPlanes(std::move(planes), thicknesses_, pixelSizeUm, pixelSizeUm);
    if (!volume) {
        return tl::unexpected(volume.error());
    }
    auto next = std::make_shared<VolumeSnapshot>();
    next->version = version;
    next->slices = density_.size();
    next->build = build;
    next->sliceVersions = sliceVersions_;
    next->volume = std::make_shared<const pipeline::Volume>(std::move(*volume));
    if (previous != nullptr && previous->build == build && previous->renderer) {
        std::vector<bool> unchanged(std::min<std::size_t>(previous->slices, size()));
        for (std::size_t z = 0; z < unchanged.size(); ++z) {
            unchanged[z] = sliceVersions_[z] <= previous->version;
        }
        next->renderer = std::make_shared<const pipeline::VolumeRenderer>(
            *next->volume, *previous->renderer, std::move(unchanged));
    } else {
        // Nothing to start from (a new build): prepared whole, now.
        next->renderer = std::make_shared<const pipeline::VolumeRenderer>(*next->volume);
    }
    next->tissue = pipeline::tissueLevels(histogram_);
    return next;
}

}  // namespace microvol::daemon
