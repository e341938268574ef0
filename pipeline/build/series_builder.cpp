#include "pipeline/build/series_builder.h"

#include <algorithm>

#include <fmt/format.h>

#include "pipeline/register/warp.h"
#include "pipeline/stages/zones.h"

namespace microvol::pipeline {

SeriesBuilder::SeriesBuilder(Params params)
    : params_(std::move(params)), registrar_(params_.registration) {}

std::size_t SeriesBuilder::windowKeep() const {
    return static_cast<std::size_t>(params_.registration.stack.window) + 1;
}

Status SeriesBuilder::restoreImage(std::size_t i, const cv::Mat& image) {
    return registrar_.restoreImage(i, image);
}

Result<SeriesBuilder::Pending> SeriesBuilder::add(const Slice& slice) const {
    const auto named = [&](const Error& error) {
        return tl::unexpected(error.withContext(fmt::format("slice {}", slice.index)));
    };
    const bool made = slice.placed == nullptr;
    if (made &&
        (slice.prepared == nullptr || slice.processed == nullptr || slice.chain == nullptr)) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: the builder needs the chain's result or placed planes", slice.index);
    }
    if (!made && slice.ownZones) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: placed planes cannot take zones (they are carried through images)",
                    slice.index);
    }
    Pending out;
    out.registrar_ = registrar_;  // registered on a copy: add() changes nothing
    auto added =
        made
            ? out.registrar_.add(slice.processed->image, slice.expertToPrevious, slice.known)
            : out.registrar_.addWithoutImage(slice.placed->image.size(), slice.placed->image.type(),
                                             slice.expertToPrevious, slice.known);
    if (!added) {
        return named(added.error());
    }
    out.added = std::move(*added);
    const auto& toFirst = out.registrar_.toFirst();
    const std::size_t n = registrar_.size();  // the new slice's place in the series
    // The moved slices and the new one are warped later (placeStale): their transforms are
    // checked here, so that the slice that made them fails, not the warp.
    for (auto i = static_cast<std::size_t>(out.added.firstChanged); i <= n; ++i) {
        if (auto inverse = toFirst[i].affine().inverse(); !inverse) {
            return named(inverse.error().withContext("warp"));
        }
    }
    out.zoneLabels_ = zoneLabels_;
    out.zoneTable_ = zoneTable_;
    out.zoneOrigin_ = zoneOrigin_;
    if (!made) {
        out.unplaced = *slice.placed;
        out.placedWith_ = slice.placedWith;
        return out;
    }
    out.hasSources_ = true;
    const cv::Mat& image = slice.processed->image;
    out.unplaced = {image, slice.processed->mask, {}};
    if (!params_.zones) {
        return out;
    }
    std::optional<ZoneInput> zones = slice.ownZones;
    if (zones) {
        out.zonesSource = "own";
        out.zoneOrigin_ = slice.index;
    } else if (n > 0 && !zoneLabels_.empty()) {
        // Slice n - 1's zones in slice n's frame, through the first slice's.
        auto carried = carryLabels(zoneLabels_, toFirst[n - 1], toFirst[n], image.size());
        if (!carried) {
            return named(carried.error());
        }
        zones = ZoneInput{std::move(*carried), zoneTable_};
        out.zonesSource = fmt::format("slice {}", zoneOrigin_);
    }
    const bool none = !zones;
    if (none) {
        // No zones yet: finished through an empty zone map all the same (zones map gray levels;
        // one volume has one pixel format).
        auto table = zoneTableOrTable1(params_.zoneTableJson,
                                       slice.prepared->enhanced.depth() == CV_16U ? 16 : 8);
        if (!table) {
            return named(table.error().withContext("zones: table"));
        }
        zones = ZoneInput{cv::Mat::zeros(image.size(), CV_8UC1), *table};
    }
    auto finished = finishSlice(*slice.prepared, *slice.chain, slice.index, &*zones);
    if (!finished) {
        return tl::unexpected(finished.error());
    }
    auto channel = zoneChannel(zones->labels);
    if (!channel) {
        return named(channel.error());
    }
    out.unplaced = {finished->image, slice.processed->mask, std::move(*channel)};
    if (!none) {
        out.zoneLabels_ = zones->labels;
        out.zoneTable_ = zones->table;
    }
    return out;
}

void SeriesBuilder::commit(Pending&& pending) {
    firstStale_ = std::min(firstStale_, static_cast<std::size_t>(pending.added.firstChanged));
    registrar_ = std::move(pending.registrar_);
    if (sources_.empty()) {
        canvas_ = pending.unplaced.image.size();  // every slice's: SeriesRegistrar::accepts
    }
    sources_.push_back(pending.hasSources_ ? std::move(pending.unplaced) : PlacedPlanes{});
    placedWith_.push_back(std::move(pending.placedWith_));
    if (pending.hasSources_) {
        zoneLabels_ = std::move(pending.zoneLabels_);
        zoneTable_ = std::move(pending.zoneTable_);
        zoneOrigin_ = pending.zoneOrigin_;
    }
}

void SeriesBuilder::placeStale(std::size_t end, const Remake& remake, const Placed& placed) {
    const auto& toFirst = registrar_.toFirst();
    end = std::min(end, toFirst.size());
    // The first slice's canvas; pixel size and thickness are not read by the placement.
    const StackParams canvas{canvas_, 1.0};
    std::size_t firstLeft = end;  // the first slice left standing as it is (remake: nullopt)
    for (std::size_t i = firstStale_; i < end; ++i) {
        std::string placement = toJson(toFirst[i]);
        if (placement == placedWith_[i]) {
            continue;  // placed by the transform the solve gives it
        }
        if (sources_[i].image.empty()) {
            // Added placed, and the solve gives another transform: made again from its source.
            auto remade = remake ? remake(i) : Result<std::optional<ProcessedSlice>>();
            if (!remade) {
                placed(i, tl::unexpected(remade.error()));  // it keeps its planes, for good
                continue;
            }
            if (!*remade) {
                firstLeft = std::min(firstLeft, i);  // not now: tried again by the next call
                continue;
            }
            sources_[i] = {(*remade)->image, (*remade)->mask, {}};
        }
        auto planes = placeOnCanvas(
            {sources_[i].image, sources_[i].nuclei, sources_[i].zones, 0, toFirst[i]}, canvas);
        if (planes) {
            placedWith_[i] = std::move(placement);
        }
        placed(i, std::move(planes));
    }
    firstStale_ = std::max(firstStale_, firstLeft);
}

void SeriesBuilder::release(std::size_t i) {
    if (!params_.keepAll) {
        sources_[i] = {};
    }
}

StackSlice SeriesBuilder::stackSlice(std::size_t i) const {
    const PlacedPlanes& s = sources_.at(i);
    return {s.image, s.nuclei, s.zones, 0, {}};
}

}  // namespace microvol::pipeline
