#pragma once

// The one builder of a volume from a series of sections (issue 19): the offline `microvol build`
// and the daemon's live volume (SessionProcessor) both add their slices to a SeriesBuilder, one
// at a time and in order, and stack what it places.
//
// For each slice it takes the 2D chain's result without zones (prepareSlice, finishSlice), and:
//   1. registers it (SeriesRegistrar: its neighbours, the window's stack solve, in the first
//      slice's frame);
//   2. with zones, gives it its zones by the one rule of the series: its own outlines, else its
//      predecessor's zones carried through the registration between the two, else none (labels
//      all 0, so that every slice of a zoned series is finished alike), and finishes it again
//      with them (the zones come before the merge of the nuclei: median, contrast and
//      segmentation are not run again);
//   3. keeps what it stacks (the image, the nuclei mask, the zone labels) while the solve may
//      still move it, and places the slices whose transforms changed on the first slice's canvas
//      when the caller asks (placeStale): when a version is published, and as a slice leaves the
//      window, so a long series warps each slice once.
//
// A caller that places in another frame (the offline build: the reference slice's) takes each
// slice once it and the reference slice have left the window (stackSlice + inFrameOf, then
// release), or keeps every slice to the end (Params::keepAll). Adding is two steps, so that a
// caller can check and record a slice before it joins: add() computes everything and changes
// nothing; commit() makes it part of the series.

#include <cstddef>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/series_registrar.h"
#include "pipeline/register/transform.h"
#include "pipeline/stages/slice_chain.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::pipeline {

class SeriesBuilder {
  public:
    struct Params {
        SeriesRegistrarParams registration;
        // Tissue zones: each slice's own outlines or its predecessor's (above); false: none.
        bool zones = false;
        // The zone table of a slice with neither (zones.h JSON; empty: the paper's Table 1 at the
        // image's depth).
        std::string zoneTableJson;
        // Keep every slice's planes to the end (a caller placing them in a frame of its choice);
        // false: only the slices the solve may still move (windowKeep()).
        bool keepAll = false;
    };
    explicit SeriesBuilder(Params params);

    // One slice to add: made by the chain, or placed already.
    struct Slice {
        int index = 0;  // the slice's index in the series (messages, the zones' source)
        // Made: the chain's halves without zones, and the chain they were made with.
        const PreparedSlice* prepared = nullptr;
        const ProcessedSlice* processed = nullptr;
        const SliceChainParams* chain = nullptr;
        // Or placed already on the first slice's canvas by `placedWith` (toJson of its toFirst,
        // e.g. planes kept on disk by an earlier build): no image, every registration given
        // (SeriesRegistrar::addWithoutImage) and no zones. It stands with these planes until
        // the solve gives it another transform (placeStale's `remake`).
        const PlacedPlanes* placed = nullptr;
        std::string placedWith;
        std::optional<ZoneInput> ownZones;  // with zones: the slice's own outlines
        std::optional<Transform2D> expertToPrevious;
        std::vector<std::optional<Transform2D>> known;  // SeriesRegistrar::add's
    };

    // A slice registered and zoned, not yet part of the series.
    struct Pending {
        SeriesRegistrar::Added added;
        // The slice as it stands in a stack until placed: its image (zoned with zones), nuclei
        // mask and zone labels unwarped, or the planes it was added with.
        PlacedPlanes unplaced;
        std::string zonesSource;  // "own", "slice J" (carried from slice J) or "" (none)
        // The slices' transforms with it: toFirst()'s after commit().
        const std::vector<Transform2D>& toFirst() const { return registrar_.toFirst(); }

      private:
        friend class SeriesBuilder;
        SeriesRegistrar registrar_{SeriesRegistrarParams{}};
        cv::Mat zoneLabels_;  // its zones, carried on to the next slice; empty: none
        ZoneTable zoneTable_;
        int zoneOrigin_ = -1;
        std::string placedWith_;
        bool hasSources_ = false;
    };

    // Whether `image` can be the next slice (SeriesRegistrar::accepts).
    Status accepts(const cv::Mat& image) const { return registrar_.accepts(image); }
    // Registers, zones and checks the slice (every moved slice's transform can be inverted, for
    // its warp); nothing changes. Errors name the slice ("slice N: ...").
    Result<Pending> add(const Slice& slice) const;
    // Makes `pending` (from add() on this builder as it is now) the series' next slice.
    void commit(Pending&& pending);

    std::size_t size() const { return registrar_.size(); }
    // [i] maps slice i into the first slice's frame.
    const std::vector<Transform2D>& toFirst() const { return registrar_.toFirst(); }
    // The slices the solve may still move, the newest included: the window and one.
    std::size_t windowKeep() const;
    // Whether slice i's image is held for the registrar, and gives it back where slice i was
    // added placed (SeriesRegistrar::holdsImage, restoreImage).
    bool holdsImage(std::size_t i) const { return registrar_.holdsImage(i); }
    Status restoreImage(std::size_t i, const cv::Mat& image);

    // Places every slice from the first stale one up to `end` (exclusive) whose transform
    // changed since it was placed, on the first slice's canvas, and calls `placed(i, planes)`
    // (an error: the slice keeps what it stood with). A slice added placed, that the solve moved:
    // `remake(i)` gives its chain output again (no zones); nullopt leaves it standing as it is for
    // now (tried again by the next call); an error is passed to `placed` and the slice keeps its
    // planes. Slices before `end` are then placed by their current transforms, but those left
    // standing.
    using Remake = std::function<Result<std::optional<ProcessedSlice>>(std::size_t i)>;
    using Placed = std::function<void(std::size_t i, Result<PlacedPlanes> planes)>;
    void placeStale(std::size_t end, const Remake& remake, const Placed& placed);
    // Slice i leaves the window (without keepAll): its planes are let go.
    void release(std::size_t i);
    // toJson(toFirst) of the transform slice i stands placed by; empty: not placed yet.
    const std::string& placedWith(std::size_t i) const { return placedWith_[i]; }

    // Slice i as it stacks (image, nuclei, zones; thickness and transform unset), while held.
    StackSlice stackSlice(std::size_t i) const;

  private:
    Params params_;
    SeriesRegistrar registrar_;
    // [i] slice i's planes unplaced, as Pending::unplaced; empty where not held (released, or
    // added placed).
    std::vector<PlacedPlanes> sources_;
    std::vector<std::string> placedWith_;
    cv::Size canvas_;  // the first slice's size
    // The slices from this one on may stand placed by another transform than their toFirst.
    std::size_t firstStale_ = 0;
    // The newest zoned slice's labels (its frame), their table and the slice they come from.
    cv::Mat zoneLabels_;
    ZoneTable zoneTable_;
    int zoneOrigin_ = -1;
};

}  // namespace microvol::pipeline
