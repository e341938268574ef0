#pragma once

// The live volume of one session (issue: processing queue). Committed slices are queued in index
// order; one worker per session runs the 2D chain on each (the next queued slice's read and
// chained on another thread while the worker stacks the current one), registers, zones and stacks
// it with the series builder the offline build uses too (pipeline/build/series_builder.h: each
// slice registered to its two predecessors, the last slices solved together in the first slice's
// frame), warps the slices whose transforms changed and publishes a new volume version. The volume
// grows while sectioning continues. Each version is an immutable snapshot: renders and exports hold
// a shared_ptr to the one they started with while the next is built. A rebuild (after an edit)
// publishes once, when it has been through every slice queued for it, so no reader sees a
// partly rebuilt stack in place of the complete one; the rebuild at start-up, which replaces
// nothing, publishes what it holds once a second. The slices a solve moves are warped when a
// version is published or when they leave the solve's window, so a rebuild warps each slice
// once.
//
// The frame is the first slice's (a middle slice would move as the stack grows); a new slice
// re-solves only the window of the stack solve (the last 8 slices), so its cost is bounded and
// an older slice is never warped again. An expert's transform (provenance manual, SetTransform)
// replaces the slice's automatic registrations and holds in the solve. Pairwise registrations are
// kept (by slice ids, for the processing parameters they were made with) and stored with each
// slice's result, so a rebuild after an edit, or the rebuild at start-up, re-solves and re-warps
// without registering the unchanged pairs again. Versions share the slices they have in common
// (live_stack.h): publishing one costs the slices that changed, not the stack. A slice that cannot
// be processed (unreadable, another size or format than the first, no room in the volume memory
// budget even at the coarsest level) is marked failed in the store and left out; registration
// continues from the last good slice. A full file system (NoSpace: the store cannot record the
// result) is not the slice's fault: processing pauses on that slice and retries it (after 1 s, then
// doubling up to kNoSpaceRetryMax) until space is freed, with one "error" event when it pauses.
// Every stored slice is queued again at start-up (the volume is rebuilt from the stored slices and
// registrations): processing resumes after a crash. A rebuild reads a slice's placed planes from
// disk where they were kept with the same parameters (plane_cache.h) instead of making them
// again, as long as the solve gives the transform they were placed by — or, after an edit, takes
// them from the volume it replaces (held in memory, shared, not copied), so that an edit reads
// nothing it did not change.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "daemon/session/event_bus.h"
#include "daemon/session/live_stack.h"
#include "daemon/session/plane_cache.h"
#include "daemon/store/slice_store.h"
#include "pipeline/build/series_builder.h"
#include "pipeline/core/bounded_queue.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"
#include "pipeline/stages/slice_chain.h"
#include "pipeline/volume/volume.h"

namespace microvol::daemon {

// The longest wait between two retries of a slice while the disk is full.
inline constexpr std::chrono::seconds kNoSpaceRetryMax{30};
// How often a rebuild that replaces no volume (the one at start-up) publishes the part it holds.
inline constexpr std::chrono::seconds kGrowingRebuildPublish{1};

struct ProcessingCounters {
    std::uint64_t queued = 0;     // accepted into the queue
    std::uint64_t processed = 0;  // in the volume
    std::uint64_t failed = 0;     // left out (see the slice's status)
    std::uint64_t rejected = 0;   // not queued: the queue was full (processed at next start)
    // Of `processed`: placed for good with planes read from disk (plane_cache.h), and with the
    // planes the volume held before a rebuild (an edit's: nothing unchanged is read again).
    std::uint64_t placedFromDisk = 0;
    std::uint64_t placedFromMemory = 0;
    std::string paused;  // why processing waits (a full disk); empty while it runs
};

class SessionProcessor {
  public:
    // `store`, `events` and `memory` (the live volumes' budget; null: unbounded) must outlive
    // the processor.
    SessionProcessor(SliceStore& store, EventBus& events, SessionRecord session,
                     std::size_t queueCapacity, VolumeMemory* memory = nullptr);
    // Finishes the slice in hand, abandons the rest of the queue (they stay "captured" in the
    // store and are processed at the next start), joins the worker.
    ~SessionProcessor();
    SessionProcessor(const SessionProcessor&) = delete;
    SessionProcessor& operator=(const SessionProcessor&) = delete;

    // Queues a committed slice (in index order). False when the queue is full.
    bool enqueue(const SliceRecord& slice);
    // Queues a restart: slices queued after it build the volume again from its first slice, with
    // `session`'s (possibly new) processing parameters (after an edit, an exclusion, a new order,
    // a manual transform, new parameters). `slices`: how many are queued for the rebuild. The
    // current snapshot stays the newest until the rebuild has been through all of them (a slice
    // that fails counts): readers never see a partly rebuilt stack. With no slice to rebuild
    // from, the volume is empty (null) afterwards.
    bool enqueueRestart(const SessionRecord& session, std::size_t slices);
    // Queues a thickness change of slice `sliceId` (already stored): the volume is re-stacked
    // with it when the worker reaches it — no slice is read, registered or warped again — as a
    // new build (followers rewrite). A slice not in the volume then changes nothing here (it is
    // processed, with its stored thickness, when queued). False when the queue is full.
    bool enqueueThickness(std::int64_t sliceId, double thicknessUm);
    // The newest volume, or null before the first slice is processed.
    std::shared_ptr<const VolumeSnapshot> snapshot() const;
    ProcessingCounters counters() const;

  private:
    // A slice read and through the 2D chain: how process() starts. The worker has the next
    // queued slice's made on another thread while it registers and stacks the current one.
    struct Chained {
        pipeline::PreparedSlice prepared;
        pipeline::ProcessedSlice processed;
    };
    // The next slice made ahead of its turn on another thread: read and through the 2D chain,
    // or its placed planes read from disk (plane_cache.h).
    struct Ahead {
        std::future<Result<Chained>> chained;
        std::future<std::optional<PlaneCache::Entry>> planes;
    };
    Result<Chained> chainSlice(const SliceRecord& slice,
                               const pipeline::SliceChainParams& chain) const;
    void run();
    // `ahead`: the slice's Chained made ahead of its turn (taken; invalid: made here).
    void process(const SliceRecord& slice, Ahead* ahead = nullptr);
    // The slice's own zone outlines as the session maps them, if it has any.
    Result<std::optional<pipeline::ZoneInput>> ownZones(
        const SliceRecord& slice, const pipeline::PreparedSlice& prepared) const;
    // Segmentation without a threshold: Otsu's suggestion on this (the series' first) slice,
    // recorded in the session's processing and used from now on.
    Status fixThreshold(const cv::Mat& raw, int index);
    // Marks the slice failed and leaves it out, or, for NoSpace, sets pausedBy_ instead.
    void fail(const SliceRecord& slice, const Error& error);
    // process() until the slice is through or no longer paused by a full disk; false when the
    // processor is stopping meanwhile.
    bool processRetrying(const SliceRecord& slice, Ahead* ahead);
    void publishVolume();
    // Whether a slice with `pendingAfter` more slices of the rebuild after it may take its
    // placed planes from disk (plane_cache.h).
    bool mayReadPlanes(std::size_t pendingAfter) const;
    // The slices the solve may still move, the newest included: the window and one.
    std::size_t windowKeep() const;
    // The plane cache's key for the current processing.
    std::string planeKey() const;
    // Slice i leaves the window: its placed planes are written to disk (where worth it).
    void keepPlanes(std::size_t i);
    // Before a restart replaces the stack: its placed slices' planes join held_, to be taken by
    // the rebuild instead of reading them from disk.
    void holdPlanes();
    // Slice `sliceId`'s held planes, if held (taken: a slice is stacked once per rebuild).
    // `onDisk`: whether its file holds the same planes.
    std::optional<PlaneCache::Entry> takeHeld(std::int64_t sliceId, bool& onDisk);
    // The registrar's images of the new slice's neighbours, chained again where their planes
    // were read from disk.
    Status holdNeighbourImages();
    // Warps the slices of the stack the solve moved, up to `end` (exclusive), with their current
    // transforms into the first slice's frame (SeriesBuilder::placeStale; their planes as
    // changed in the next version).
    void placeStale(std::size_t end);

    SliceStore& store_;
    EventBus& events_;
    VolumeMemory* const memory_;
    SessionRecord session_;  // the worker's; replaced by a restart
    pipeline::SliceChainParams chain_;
    pipeline::SeriesRegistrarParams registration_;

    struct WorkItem {
        std::optional<SessionRecord> restart;  // set: a restart with these parameters
        std::size_t rebuildSlices = 0;         // with a restart: the slices queued for it
        SliceRecord slice;
        std::optional<double> thicknessUm;  // set: slice.id's new thickness (enqueueThickness)
    };
    // A thickness change in the stack (enqueueThickness).
    void restack(std::int64_t sliceId, double thicknessUm);
    // After a slice of the current build was processed (`added`) or failed: publishes the
    // volume, unless a rebuild is still behind the snapshot it is to replace.
    void sliceDone(bool added);
    void applyParameters();
    // links_ from the registrations the store holds for `linksFor_`.
    void loadLinks();
    BoundedQueue<WorkItem> queue_;
    std::atomic<bool> stopping_{false};
    std::mutex stopMutex_;  // with stopped_: wakes a retry wait at shutdown
    std::condition_variable stopped_;
    std::optional<Error> pausedBy_;  // the worker's: the full disk the current slice waits for

    // The worker's own state.
    // The series as registered, zoned and placed: the one builder of the offline build too
    // (pipeline/build/series_builder.h). It keeps what the slices the solve may still move are
    // placed from.
    pipeline::SeriesBuilder builder_{pipeline::SeriesBuilder::Params{}};
    // The slices in the first slice's frame, what every version is published from.
    LiveStack stack_;
    std::vector<std::int64_t> sliceIds_;  // the store's id of each slice of the volume
    // Placed planes on disk (plane_cache.h), and per slice: its store record (to make it again),
    // its full-resolution placed planes while it is within the window (written to disk as it
    // leaves, with the transform they were placed by: SeriesBuilder::placedWith), whether its
    // planes on disk are the ones it stands with, and whether it stands with planes read from
    // disk (not made again).
    PlaneCache planeCache_;
    std::vector<SliceRecord> records_;
    std::vector<PlacedSlice> lastPlaced_;
    std::vector<bool> onDisk_;
    enum class PlanesFrom { Made, Disk, Memory };
    std::vector<PlanesFrom> planesFrom_;
    // The placed planes of the stack a restart replaced, by slice id (holdPlanes), while the
    // rebuild has the same plane key: it takes them where it would read the same from disk.
    // Shared with the versions published before (no copy); let go when the rebuild ends.
    struct Held {
        PlaneCache::Entry entry;
        bool onDisk = false;
    };
    std::map<std::int64_t, Held> held_;
    bool planesMoved_ = false;  // this build found planes on disk placed by another transform
    double pixelSizeUm_ = 0;    // the first slice's: every slice of the volume must share it
    // Pairwise registrations made so far, by (moving, reference) slice id, valid for the
    // processing parameters `linksFor_`: a rebuild with the same parameters reuses them, and
    // they are stored with each slice's result, so that a restart does too.
    std::map<std::pair<std::int64_t, std::int64_t>, pipeline::Transform2D> links_;
    std::optional<ProcessingParameters> linksFor_;  // none until the first parameters apply
    std::uint64_t nextVersion_ = 1;
    std::uint64_t build_ = 0;
    std::size_t rebuildPending_ = 0;  // slices the rebuild in progress has still to go through
    bool growingRebuild_ = false;     // the rebuild in progress replaces no volume
    std::chrono::steady_clock::time_point lastPublish_{};

    mutable std::mutex mutex_;  // guards snapshot_ and counters_
    std::shared_ptr<const VolumeSnapshot> snapshot_;
    ProcessingCounters counters_;
    std::thread worker_;
};

}  // namespace microvol::daemon
