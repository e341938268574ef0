#include "daemon/session/live_stack.h"

#include <malloc.h>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/limits.h"
#include "pipeline/io/image.h"

namespace microvol::daemon {

namespace {
using pipeline::operator+;  // histograms (std::array: not found by argument lookup)
using pipeline::operator-;

cv::Size halvedSize(cv::Size size) {
    return {(size.width + 1) / 2, (size.height + 1) / 2};
}

cv::Size levelSize(cv::Size full, int level) {
    for (int l = 0; l < level; ++l) {
        full = halvedSize(full);
    }
    return full;
}

// `plane` (at level `from`) at level `to`: halved once per level, each level from the one above
// (so that the planes of a level do not depend on when the stack reached it). Density and
// colours: the mean of each 2×2 (INTER_AREA); labels: the nearest (INTER_NEAREST), categories
// are not averaged.
cv::Mat atLevel(cv::Mat plane, int from, int to, int interpolation) {
    for (int l = from; l < to && !plane.empty(); ++l) {
        cv::Mat half;
        cv::resize(plane, half, halvedSize(plane.size()), 0, 0, interpolation);
        plane = half;
    }
    return plane;
}

// Bytes per pixel of a slice's planes in the stack: density (8- or 16-bit), colours, labels.
std::uint64_t bytesPerPixel(const PlacedSlice& slice) {
    return (slice.image.depth() == CV_16U ? 2u : 1u) + (slice.image.channels() == 3 ? 3u : 0u) +
           (slice.nuclei.empty() ? 0u : 1u) + (slice.zones.empty() ? 0u : 1u);
}
}  // namespace

Status LiveStack::makeRoom(const PlacedSlice& next) {
    const cv::Size full = empty() ? next.image.size() : canvas_;
    const std::uint64_t slices = size() + 1;
    const std::uint64_t perPixel = bytesPerPixel(next);
    for (int level = empty() ? 0 : level_; level <= kMaxVolumeLevel; ++level) {
        const auto voxels = static_cast<std::uint64_t>(levelSize(full, level).area()) * slices;
        if (voxels > kMaxVoxels || !lease_.resize(voxels * perPixel)) {
            continue;
        }
        if (empty()) {
            level_ = level;
        } else if (level > level_) {
            reduceTo(level);
        }
        return {};
    }
    const cv::Size coarsest = levelSize(full, kMaxVolumeLevel);
    return fail(ErrorCode::ResourceExhausted,
                "the live volume is full: {} slices of {}x{} px need {} MiB even at 1/{} "
                "resolution ({}x{} px), and the live volumes' memory budget leaves it {} MiB "
                "(volume_memory_mbytes; other sessions' volumes share it)",
                slices, full.width, full.height,
                (static_cast<std::uint64_t>(coarsest.area()) * slices * perPixel) >> 20,
                1 << kMaxVolumeLevel, coarsest.width, coarsest.height, lease_.room() >> 20);
}

void LiveStack::reduceTo(int level) {
    for (std::size_t z = 0; z < size(); ++z) {
        density_[z] = atLevel(density_[z], level_, level, cv::INTER_AREA);
        if (!colour_.empty()) {
            colour_[z] = atLevel(colour_[z], level_, level, cv::INTER_AREA);
        }
        nuclei_[z] = atLevel(nuclei_[z], level_, level, cv::INTER_NEAREST);
        zones_[z] = atLevel(zones_[z], level_, level, cv::INTER_NEAREST);
        uncount(z);
    }
    level_ = level;
    // The finer planes (those no published version holds) are free now; glibc keeps freed
    // blocks of this size in the heap unless asked to give their pages back.
    ::malloc_trim(0);
}

PlacedSlice LiveStack::reduced(const PlacedSlice& slice, cv::Mat& density) const {
    // The density from the full-resolution gray (as the planes of the levels above were made).
    density = atLevel(pipeline::grayOf(slice.image), 0, level_, cv::INTER_AREA);
    return {
        slice.image.channels() == 3 ? atLevel(slice.image, 0, level_, cv::INTER_AREA) : cv::Mat(),
        atLevel(slice.nuclei, 0, level_, cv::INTER_NEAREST),
        atLevel(slice.zones, 0, level_, cv::INTER_NEAREST)};
}

void LiveStack::replace(std::size_t i, const PlacedSlice& slice, std::uint64_t version) {
    cv::Mat density;
    PlacedSlice planes = reduced(slice, density);
    uncount(i);
    density_[i] = density;
    if (!colour_.empty()) {
        colour_[i] = planes.image;
    }
    nuclei_[i] = planes.nuclei;
    zones_[i] = planes.zones;
    sliceVersions_[i] = version;
}

std::optional<PlacedSlice> LiveStack::fullResolution(std::size_t i) const {
    if (level_ != 0) {
        return std::nullopt;
    }
    // At full resolution reduced() keeps the planes given, and the density of a gray slice is
    // its image.
    return PlacedSlice{colour_.empty() ? density_[i] : colour_[i], nuclei_[i], zones_[i]};
}

void LiveStack::setThickness(std::size_t i, double thicknessUm, std::uint64_t version) {
    thicknesses_[i] = thicknessUm;
    sliceVersions_[i] = version;
}

Status LiveStack::append(const PlacedSlice& slice, double thicknessUm, std::uint64_t version) {
    if (auto room = makeRoom(slice); !room) {
        return room;
    }
    if (empty()) {
        canvas_ = slice.image.size();
    }
    cv::Mat density;
    PlacedSlice planes = reduced(slice, density);
    histograms_.emplace_back();
    density_.push_back(density);
    if (!planes.image.empty()) {
        colour_.push_back(planes.image);
    }
    nuclei_.push_back(planes.nuclei);
    zones_.push_back(planes.zones);
    thicknesses_.push_back(thicknessUm);
    sliceVersions_.push_back(version);
    return {};
}

void LiveStack::countGrayLevels() {
    for (std::size_t z = 0; z < size(); ++z) {
        if (!histograms_[z]) {
            histograms_[z] = pipeline::grayHistogram(density_[z]);
            histogram_ = histogram_ + *histograms_[z];
        }
    }
}

void LiveStack::uncount(std::size_t i) {
    if (histograms_[i]) {
        histogram_ = histogram_ - *histograms_[i];
        histograms_[i].reset();
    }
}

Result<std::shared_ptr<VolumeSnapshot>> LiveStack::snapshot(std::uint64_t version,
                                                            std::uint64_t build, double pixelSizeUm,
                                                            const VolumeSnapshot* previous) {
    countGrayLevels();
    pipeline::Volume::Planes planes;
    planes.density = density_;
    planes.colour = colour_;
    // A label channel is there for every slice or for none (one build, one processing).
    const auto labels = [](const std::vector<cv::Mat>& placed) {
        return placed.empty() || placed.front().empty() ? std::vector<cv::Mat>{} : placed;
    };
    planes.labels[static_cast<std::size_t>(pipeline::LabelChannel::Nuclei)] = labels(nuclei_);
    planes.labels[static_cast<std::size_t>(pipeline::LabelChannel::Zones)] = labels(zones_);
    // A reduced level covers the same specimen with fewer, larger pixels.
    const cv::Size grid = density_.empty() ? canvas_ : density_.front().size();
    const double spacingX = pixelSizeUm * canvas_.width / std::max(grid.width, 1);
    const double spacingY = pixelSizeUm * canvas_.height / std::max(grid.height, 1);
    auto volume = pipeline::Volume::fromPlanes(std::move(planes), thicknesses_, spacingX, spacingY);
    if (!volume) {
        return tl::unexpected(volume.error());
    }
    auto next = std::make_shared<VolumeSnapshot>();
    next->version = version;
    next->slices = density_.size();
    next->build = build;
    next->level = level_;
    next->sliceVersions = sliceVersions_;
    next->volume = std::make_shared<const pipeline::Volume>(std::move(*volume));
    if (previous != nullptr && previous->build == build && previous->level == level_ &&
        previous->renderer) {
        std::vector<bool> unchanged(std::min<std::size_t>(previous->slices, size()));
        for (std::size_t z = 0; z < unchanged.size(); ++z) {
            unchanged[z] = sliceVersions_[z] <= previous->version;
        }
        next->renderer = std::make_shared<const pipeline::VolumeRenderer>(
            *next->volume, *previous->renderer, std::move(unchanged));
    } else {
        // Nothing to start from (a new build, a new level): prepared whole, now.
        next->renderer = std::make_shared<const pipeline::VolumeRenderer>(*next->volume);
    }
    next->tissue = pipeline::tissueLevels(histogram_);
    return next;
}

}  // namespace microvol::daemon
