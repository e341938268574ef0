#pragma once

// The live volume's slices, placed in the first slice's frame, and the versions published from
// them (issue 18). Every slice is kept as planes (its density, its colours for RGB sections, its
// nuclei and zone labels) that published volume versions share: a slice the stack solve moves
// gets new planes, and no plane is written after it joined the stack (pipeline/volume/volume.h).
// Publishing a version therefore costs a reference per slice, not the voxels; its renderer is
// prepared from the previous version's for the slices that changed (VolumeRenderer), and its
// tissue levels come from a running histogram. Old versions are freed with the last render or
// export that holds one. Used by the session's one processing worker only (not thread-safe);
// the snapshots it makes are immutable and may be read from any thread.
//
// Bounded memory: the stack's planes are a share of the daemon's volume memory budget
// (volume_memory.h). When the next slice does not fit, the whole stack goes down a resolution
// level — every plane halved in x and y (density and colours averaged over each 2×2, labels
// the nearest) — and so does every slice after it; z keeps every section. Full resolution stays
// in the slice store. Each level is made from the one above, so a stack that reached level L
// slice by slice holds the same planes as one built at level L from the start. A stack that does
// not fit even at kMaxVolumeLevel takes no more slices.

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "daemon/session/volume_memory.h"
#include "pipeline/core/error.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"
#include "pipeline/volume/slice_stack.h"
#include "pipeline/volume/volume.h"

namespace microvol::daemon {

struct VolumeSnapshot {
    std::uint64_t version = 0;  // increases with every snapshot published, rebuilds included
    std::uint64_t slices = 0;   // slices in this volume
    // Which build of the stack: it grows by appended slices within one build; a rebuild (an
    // edit the volume depends on) starts a new one from the first slice.
    std::uint64_t build = 0;
    // [z]: the version in which slice z last changed (within this build). The stack solve
    // re-places the last few slices when one arrives; followers (a live OME-Zarr export)
    // rewrite the slices changed since the version they hold.
    std::vector<std::uint64_t> sliceVersions;
    std::shared_ptr<const pipeline::Volume> volume;
    // Prepared once per version, from the previous version's renderer for the slices that
    // changed.
    std::shared_ptr<const pipeline::VolumeRenderer> renderer;
    // The volume's tissue and glass levels, for renders that set no classifier (none: no tissue
    // distinct from glass).
    std::optional<pipeline::TissueLevels> tissue;
    // The resolution level of the volume: 0 full, L: each side halved L times (the memory
    // budget); its spacing says the same in µm.
    int level = 0;
};

// One slice as it enters the stack, already in the first slice's frame: the planes
// pipeline::placeOnCanvas makes (the offline build's placement too), the image in the stack's
// one format (Mono8, Mono16 or RGB8), nuclei and zones empty when the session has none.
using PlacedSlice = pipeline::PlacedPlanes;

class LiveStack {
  public:
    // Unbounded (no budget), or a share of `memory` (which must outlive the stack).
    LiveStack() = default;
    explicit LiveStack(VolumeMemory* memory) : lease_(memory) {}

    std::size_t size() const { return density_.size(); }
    bool empty() const { return density_.empty(); }
    // The first slice's size at full resolution: the frame slices are placed in; empty stack:
    // 0×0.
    cv::Size canvas() const { return canvas_; }
    // The resolution level the planes are held at (0: full).
    int level() const { return level_; }
    // The memory the planes take, and the next slice's once makeRoom() reserved it.
    std::uint64_t bytes() const { return lease_.held(); }

    // Reserves the memory of `next` (full resolution, canvas() size, the stack's formats) as the
    // next slice, going down as many levels as that takes (level() tells): the budget's, and
    // the volume's voxel limit (kMaxVoxels). Called again before the slice is appended, it
    // reserves nothing more. Errors: ResourceExhausted when the stack with it does not fit even
    // at kMaxVolumeLevel — nothing changes then.
    Status makeRoom(const PlacedSlice& next);
    // Slice `i` (< size()) placed again (full resolution), changed in version `version`.
    void replace(std::size_t i, const PlacedSlice& slice, std::uint64_t version);
    // Slice `i`'s thickness changed in version `version` (the slices above it move along z).
    void setThickness(std::size_t i, double thicknessUm, std::uint64_t version);
    // Slice `i`'s planes as they were given to append() or replace() (full resolution; shared,
    // not copied), while the stack holds full resolution; none at a coarser level.
    std::optional<PlacedSlice> fullResolution(std::size_t i) const;
    // A new last slice (full resolution), added in version `version`; makes room for it first
    // unless makeRoom() did (its errors).
    Status append(const PlacedSlice& slice, double thicknessUm, std::uint64_t version);

    // The stack as version `version` of build `build` (pixelSizeUm: the slices' pixel size).
    // Its renderer is made from `previous`'s (the newest published snapshot, or null) when that
    // is of the same build, to be prepared for the changed slices by prepare() or the first
    // render; otherwise it is prepared whole here. The gray levels of the slices that changed
    // since the last snapshot are counted here (a slice placed several times before one is
    // counted once). Errors: a stack the volume's limits refuse.
    Result<std::shared_ptr<VolumeSnapshot>> snapshot(std::uint64_t version, std::uint64_t build,
                                                     double pixelSizeUm,
                                                     const VolumeSnapshot* previous);

  private:
    // The slice at the stack's level: its density plane and the others as PlacedSlice.
    PlacedSlice reduced(const PlacedSlice& slice, cv::Mat& density) const;
    // Every plane brought down to `level` (> level_).
    void reduceTo(int level);
    // Counts the slices not counted yet into histogram_; uncount(i) takes slice i's out of it.
    void countGrayLevels();
    void uncount(std::size_t i);

    MemoryLease lease_;
    cv::Size canvas_;
    int level_ = 0;
    std::vector<cv::Mat> density_;
    std::vector<cv::Mat> colour_;  // RGB sections only
    std::vector<cv::Mat> nuclei_;  // empty Mats without segmentation
    std::vector<cv::Mat> zones_;   // empty Mats without zones
    std::vector<double> thicknesses_;
    std::vector<std::uint64_t> sliceVersions_;
    // Each density plane's gray-level histogram (none: not counted since it changed), and their
    // sum (the volume's, as of the last snapshot).
    std::vector<std::optional<pipeline::GrayHistogram>> histograms_;
    pipeline::GrayHistogram histogram_{};
};

}  // namespace microvol::daemon
