#include "daemon/session/session_processor.h"

#include <algorithm>
#include <filesystem>

#include <fmt/format.h>

#include "daemon/parameters/processing_json.h"
#include "daemon/parameters/processing_pipeline.h"
#include "daemon/session/zone_labels.h"
#include "microvol/version.h"
#include "pipeline/core/limits.h"
#include "pipeline/core/logging.h"
#include "pipeline/io/image.h"

namespace microvol::daemon {

void SessionProcessor::applyParameters() {
    chain_ = chainParamsOf(session_.processing);
    registration_ = registrarParamsOf(session_.processing);
    if (!linksFor_ || !(session_.processing == *linksFor_)) {
        // Made with another chain or other registration rules: those stored for these
        // parameters instead (a restart, or parameters set back).
        links_.clear();
        linksFor_ = session_.processing;
        loadLinks();
    }
    pipeline::SeriesBuilder::Params builder;
    builder.registration = registration_;
    if (session_.processing.zones) {
        builder.zones = true;
        builder.zoneTableJson = session_.processing.zones->tableJson;
    }
    builder_ = pipeline::SeriesBuilder(builder);
    stack_ = LiveStack(memory_);
    sliceIds_.clear();
    records_.clear();
    lastPlaced_.clear();
    onDisk_.clear();
    planesFrom_.clear();
    planesMoved_ = false;
    pixelSizeUm_ = 0;
}

void SessionProcessor::loadLinks() {
    auto stored = store_.registrations(session_.id, *linksFor_);
    if (!stored) {
        log::get("processing")
            ->warn("session {}: stored registrations not read ({}); slices are registered again",
                   session_.id, stored.error().message());
        return;
    }
    for (const auto& link : *stored) {
        auto transform = pipeline::transformFromJson(link.transformJson);
        if (!transform) {
            log::get("processing")
                ->warn("session {}: stored registration of slice id {} to {} ignored: {}",
                       session_.id, link.movingId, link.referenceId, transform.error().message());
            continue;
        }
        links_[{link.movingId, link.referenceId}] = *transform;
    }
}

SessionProcessor::SessionProcessor(SliceStore& store, EventBus& events, SessionRecord session,
                                   std::size_t queueCapacity, VolumeMemory* memory)
    : store_(store),
      events_(events),
      memory_(memory),
      session_(std::move(session)),
      queue_(queueCapacity),
      planeCache_(store_.dataDir() / "sessions" / std::to_string(session_.id) / "placed") {
    applyParameters();
    worker_ = std::thread([this] { run(); });
}

SessionProcessor::~SessionProcessor() {
    {
        std::lock_guard lock(stopMutex_);
        stopping_ = true;
    }
    stopped_.notify_all();
    queue_.close();
    worker_.join();
}

bool SessionProcessor::enqueueRestart(const SessionRecord& session, std::size_t slices) {
    return queue_.push(WorkItem{session, slices, {}, std::nullopt});
}

bool SessionProcessor::enqueueThickness(std::int64_t sliceId, double thicknessUm) {
    SliceRecord slice;
    slice.id = sliceId;
    return queue_.push(WorkItem{std::nullopt, 0, slice, thicknessUm});
}

bool SessionProcessor::enqueue(const SliceRecord& slice) {
    const bool queued = queue_.push(WorkItem{std::nullopt, 0, slice, std::nullopt});
    std::lock_guard lock(mutex_);
    ++(queued ? counters_.queued : counters_.rejected);
    return queued;
}

std::shared_ptr<const VolumeSnapshot> SessionProcessor::snapshot() const {
    std::lock_guard lock(mutex_);
    return snapshot_;
}

ProcessingCounters SessionProcessor::counters() const {
    std::lock_guard lock(mutex_);
    return counters_;
}

void SessionProcessor::run() {
    std::optional<WorkItem> next;  // popped ahead of its turn
    Ahead nextAhead;               // its reading and 2D chain (or planes), started early
    while (true) {
        std::optional<WorkItem> item = next ? std::exchange(next, std::nullopt) : queue_.pop();
        Ahead ahead = std::move(nextAhead);
        if (!item || stopping_) {
            break;  // the rest stays "captured" and is processed at the next start
        }
        if (item->restart) {
            const std::string madeUnder = planeKey();
            holdPlanes();
            session_ = *item->restart;
            applyParameters();
            if (planeKey() != madeUnder || !mayReadPlanes(windowKeep()) ||
                item->rebuildSlices == 0) {
                held_.clear();  // other planes now, none to be read, or nothing to rebuild
            }
            ++build_;
            rebuildPending_ = item->rebuildSlices;
            growingRebuild_ = snapshot() == nullptr;
            std::lock_guard lock(mutex_);
            counters_.processed = 0;  // "queued" stays cumulative: the re-queued slices count
            counters_.failed = 0;
            counters_.placedFromDisk = 0;
            counters_.placedFromMemory = 0;
            if (rebuildPending_ == 0) {
                snapshot_.reset();  // nothing left to build from
            }
            continue;
        }
        if (item->thicknessUm) {
            restack(item->slice.id, *item->thicknessUm);
            continue;
        }
        // The next slice's reading and 2D chain on another core while this one is registered
        // and stacked (a rebuild or a backlog: the queue holds it already), or its placed planes
        // read from disk where they are likely there. Not while this slice may still fix the
        // segmentation threshold: the chain would change under it.
        next = queue_.tryPop();
        const auto& segmentation = session_.processing.segmentation;
        if (next && !next->restart && !next->thicknessUm &&
            !(segmentation && !segmentation->threshold)) {
            const bool mayRead = mayReadPlanes(rebuildPending_ > 1 ? rebuildPending_ - 2 : 0);
            if (mayRead && held_.count(next->slice.id) != 0) {
                // Taken from the stack the rebuild replaces, when its turn comes.
            } else if (mayRead && std::filesystem::exists(planeCache_.fileOf(next->slice.id))) {
                nextAhead.planes =
                    std::async(std::launch::async, [this, id = next->slice.id, key = planeKey()] {
                        return planeCache_.read(id, key);
                    });
            } else {
                nextAhead.chained =
                    std::async(std::launch::async, [this, slice = next->slice, chain = chain_] {
                        return chainSlice(slice, chain);
                    });
            }
        }
        if (!processRetrying(item->slice, &ahead)) {
            break;  // stopping while the disk is full: the slice stays "captured"
        }
    }
}

Result<SessionProcessor::Chained> SessionProcessor::chainSlice(
    const SliceRecord& slice, const pipeline::SliceChainParams& chain) const {
    const int index = slice.metadata.index;
    auto frame = store_.readSlicePixels(slice);
    if (!frame) {
        return tl::unexpected(frame.error());
    }
    auto prepared = pipeline::prepareSlice(pipeline::viewOf(*frame), chain, index);
    if (!prepared) {
        return tl::unexpected(prepared.error());
    }
    auto processed = pipeline::finishSlice(*prepared, chain, index);
    if (!processed) {
        return tl::unexpected(processed.error());
    }
    return Chained{std::move(*prepared), std::move(*processed)};
}

bool SessionProcessor::processRetrying(const SliceRecord& slice, Ahead* ahead) {
    auto wait = std::chrono::seconds(1);
    process(slice, ahead);
    if (!pausedBy_) {
        return true;
    }
    const std::string reason = pausedBy_->message();
    {
        std::lock_guard lock(mutex_);
        counters_.paused = reason;
    }
    log::get("processing")
        ->warn("session {} slice {}: paused: {}", session_.id, slice.metadata.index, reason);
    events_.publish(makeEvent(EventKind::Error, session_.id, slice.metadata.index,
                              fmt::format("processing paused: {}; retried until space is freed "
                                          "(the slice is stored)",
                                          reason)));
    while (pausedBy_) {
        {
            std::unique_lock lock(stopMutex_);
            if (stopped_.wait_for(lock, wait, [this] { return stopping_.load(); })) {
                return false;
            }
        }
        wait = std::min(wait * 2, std::chrono::seconds(kNoSpaceRetryMax));
        pausedBy_.reset();
        process(slice);
    }
    {
        std::lock_guard lock(mutex_);
        counters_.paused.clear();
    }
    log::get("processing")
        ->info("session {} slice {}: space is back, processing resumed", session_.id,
               slice.metadata.index);
    return true;
}

void SessionProcessor::fail(const SliceRecord& slice, const Error& error) {
    if (error.code() == ErrorCode::NoSpace) {
        pausedBy_ = error;  // not the slice's fault: retried (processRetrying)
        return;
    }
    log::get("processing")
        ->warn("session {} slice {}: {}", session_.id, slice.metadata.index, error.message());
    (void)store_.recordProcessed(slice.id, "failed: " + error.message(), std::nullopt);
    {
        std::lock_guard lock(mutex_);
        ++counters_.failed;
    }
    events_.publish(
        makeEvent(EventKind::Error, session_.id, slice.metadata.index, error.message()));
    sliceDone(false);
}

void SessionProcessor::sliceDone(bool added) {
    if (added) {
        std::lock_guard lock(mutex_);
        ++counters_.processed;
    }
    bool rebuilt = false;
    if (rebuildPending_ > 0) {
        if (--rebuildPending_ > 0) {
            // The rebuild holds fewer slices than it will: the current snapshot stays. One that
            // replaces no volume (the rebuild at start-up) is shown as it grows, at most every
            // kGrowingRebuildPublish, rather than at every slice (each version is prepared).
            if (added && growingRebuild_ &&
                std::chrono::steady_clock::now() - lastPublish_ >= kGrowingRebuildPublish) {
                publishVolume();
            }
            return;
        }
        rebuilt = true;
        // The whole session went through: the planes of slices it did not stack (excluded,
        // failed, removed) are read by no rebuild, and those still held are not taken.
        planeCache_.removeAllBut(sliceIds_);
        held_.clear();
    }
    if (!added && !rebuilt) {
        return;  // a failed slice changes nothing
    }
    if (!stack_.empty()) {
        publishVolume();
        return;
    }
    std::lock_guard lock(mutex_);
    snapshot_.reset();  // every slice of the rebuild failed
}

Status SessionProcessor::fixThreshold(const cv::Mat& raw, int index) {
    ProcessingParameters processing = session_.processing;
    auto& segmentation = *processing.segmentation;
    auto otsu = pipeline::suggestSliceThreshold(raw, chain_, segmentation.channel, index);
    if (!otsu) {
        return tl::unexpected(otsu.error());
    }
    segmentation.threshold = *otsu;
    // Recorded, so that the series (this build, a rebuild, a restart) keeps one threshold; used
    // only once recorded (a full disk retries the slice, and with it this).
    if (auto stored = store_.setProcessing(session_.id, processing); !stored) {
        return tl::unexpected(stored.error());
    }
    session_.processing = processing;
    log::get("processing")
        ->info("session {}: segmentation threshold fixed at Otsu's {} (slice {})", session_.id,
               *otsu, index);
    chain_ = chainParamsOf(session_.processing);
    linksFor_ = session_.processing;  // the registrations made so far stay valid: none yet
    return {};
}

bool SessionProcessor::mayReadPlanes(std::size_t pendingAfter) const {
    // A slice whose planes are read must leave the solve's window before the rebuild ends (the
    // registrar then no longer needs its image), be placed by known registrations only (not
    // elastic: fields are refined from images) and have no zones (carried through the images).
    const auto& g = session_.processing.segmentation;
    return planeCache_.enabled() && !planesMoved_ && pendingAfter >= windowKeep() &&
           !registration_.registration.elastic && !session_.processing.zones &&
           !(g && !g->threshold);
}

std::size_t SessionProcessor::windowKeep() const {
    return builder_.windowKeep();
}

std::string SessionProcessor::planeKey() const {
    // What a slice's placed planes depend on besides its pixels and its transform: the program
    // (the chain's and the warp's code) and the session's processing.
    return fmt::format("microvol {} | {}", kVersion, processingJson(session_.processing));
}

void SessionProcessor::process(const SliceRecord& slice, Ahead* ahead) {
    const int index = slice.metadata.index;
    auto stored = store_.transform(slice.id);
    if (!stored) {
        return fail(slice, stored.error());
    }
    std::optional<pipeline::Transform2D> expert;
    if (*stored && (*stored)->provenance == "manual" && !stack_.empty()) {
        auto manual = pipeline::transformFromJson((*stored)->toPreviousJson);
        if (!manual) {
            return fail(slice, manual.error().withContext(fmt::format("slice {}", index)));
        }
        expert = *manual;
    }
    const std::size_t n = stack_.size();
    std::vector<std::optional<pipeline::Transform2D>> known;
    bool allKnown = true;
    for (std::size_t k = 1; k <= n && k <= static_cast<std::size_t>(registration_.stack.neighbours);
         ++k) {
        const auto it = links_.find({slice.id, sliceIds_[n - k]});
        known.push_back(it == links_.end() ? std::nullopt : std::optional(it->second));
        allKnown = allKnown && known.back().has_value();
    }
    // A rebuild's slice whose placed planes are on disk (plane_cache.h) is not read, chained or
    // warped again: its planes stand in the stack as they were placed, and stay unless the
    // solve now gives it another transform (placeStale).
    std::optional<PlaneCache::Entry> kept;
    PlanesFrom keptFrom = PlanesFrom::Disk;
    bool keptOnDisk = true;
    const bool placedByKnown = expert || !registration_.automatic || allKnown;
    const bool mayRead =
        placedByKnown && mayReadPlanes(rebuildPending_ > 0 ? rebuildPending_ - 1 : 0);
    if (ahead != nullptr && ahead->planes.valid()) {
        auto read = ahead->planes.get();
        if (mayRead) {
            kept = std::move(read);
        }
    } else if ((ahead == nullptr || !ahead->chained.valid()) && mayRead) {
        kept = takeHeld(slice.id, keptOnDisk);
        if (kept) {
            keptFrom = PlanesFrom::Memory;
        } else {
            kept = planeCache_.read(slice.id, planeKey());
            keptOnDisk = true;
        }
    }
    if (kept && !stack_.empty() && kept->planes.image.size() != stack_.canvas()) {
        kept.reset();  // made for another first slice's frame
    }
    std::optional<Result<Chained>> made;
    if (kept) {
        // Nothing to make.
    } else if (ahead != nullptr && ahead->chained.valid()) {
        made = ahead->chained.get();
    } else {
        if (session_.processing.segmentation && !session_.processing.segmentation->threshold) {
            auto frame = store_.readSlicePixels(slice);
            if (!frame) {
                return fail(slice, frame.error());
            }
            if (auto ok = fixThreshold(pipeline::viewOf(*frame), index); !ok) {
                return fail(slice, ok.error().withContext("segmentation threshold"));
            }
        }
        made = chainSlice(slice, chain_);
    }
    if (made && !*made) {
        return fail(slice, made->error());
    }
    const pipeline::PreparedSlice* prepared = made ? &(*made)->prepared : nullptr;
    const pipeline::ProcessedSlice* processed = made ? &(*made)->processed : nullptr;
    if (processed != nullptr) {
        if (auto ok = builder_.accepts(processed->image); !ok) {
            return fail(slice, ok.error().withContext(fmt::format("slice {}", index)));
        }
        // Slices read from disk before it may be this slice's neighbours: registering it to
        // them needs their images back.
        if (!placedByKnown) {
            if (auto ok = holdNeighbourImages(); !ok) {
                return fail(slice, ok.error());
            }
        }
    }
    if (!stack_.empty() &&
        std::abs(slice.metadata.pixelSizeUm - pixelSizeUm_) > 1e-6 * pixelSizeUm_) {
        return fail(slice, Error(ErrorCode::InvalidArgument,
                                 fmt::format("slice {}: pixel size {} µm differs from the stack's "
                                             "{} µm (one volume has one pixel size)",
                                             index, slice.metadata.pixelSizeUm, pixelSizeUm_)));
    }
    // The slice for the series builder: made here (with its own outlines, when the session
    // maps zones), or its planes kept.
    pipeline::SeriesBuilder::Slice next;
    next.index = index;
    next.expertToPrevious = expert;
    next.known = known;
    if (kept) {
        next.placed = &kept->planes;
        next.placedWith = kept->toFirstJson;
    } else {
        next.prepared = prepared;
        next.processed = processed;
        next.chain = &chain_;
        if (session_.processing.zones) {
            auto own = ownZones(slice, *prepared);
            if (!own) {
                return fail(slice, own.error());
            }
            next.ownZones = std::move(*own);
        }
    }
    events_.publish(makeEvent(EventKind::Processed, session_.id, index));

    // Registered, zoned and checked (SeriesBuilder::add), part of the series only when the slice
    // is in the volume: a slice that fails later leaves the stack as it was.
    auto added = builder_.add(next);
    if (!added) {
        return fail(slice, added.error());
    }
    // Until placed (SeriesBuilder::placeStale) the new slice stands in the stack as it is (the
    // size and formats of its warped planes), or as its planes from disk were placed.
    const PlacedSlice& unplaced = added->unplaced;
    // Room in the volume (the memory budget, the voxel limit) before the result is stored: a
    // slice that cannot join the stack must not be recorded as in it. Room may take a coarser
    // level: every plane changes, a new build (followers rewrite).
    const int level = stack_.level();
    if (auto room = stack_.makeRoom(unplaced); !room) {
        return fail(slice, room.error().withContext(fmt::format("slice {}", index)));
    }
    if (stack_.level() != level) {
        ++build_;
        log::get("processing")
            ->info(
                "session {} slice {}: the live volume goes down to 1/{} resolution to fit the "
                "volume memory budget ({} MiB for {} slices)",
                session_.id, index, 1 << stack_.level(), stack_.bytes() >> 20, stack_.size() + 1);
    }
    const auto& links = added->added.links;
    ProcessingResult result;
    result.provenance = expert ? "manual" : "automatic";
    result.zonesSource = added->zonesSource;
    if (links.empty()) {
        result.toPreviousJson = pipeline::toJson(pipeline::Transform2D{});
        result.score = 1.0;
    } else {
        // The volume's relation to the previous slice (with elastic, and its field: what the
        // blink comparator shows), with the pairwise registration's review.
        const pipeline::Transform2D& pairwise = links.front().transform;
        result.toPreviousJson = pipeline::toJson(pipeline::toPreviousOf(added->added));
        result.score = pairwise.score;
        result.needsReview = pairwise.needsReview;
        auto registered = makeEvent(EventKind::Registered, session_.id, index,
                                    pairwise.needsReview ? "needs review" : "");
        registered.score = pairwise.score;
        events_.publish(std::move(registered));
    }
    // The pairwise registrations, stored with the slice's result: a restart reuses them.
    for (const auto& link : links) {
        if (link.transform.provenance != pipeline::Provenance::Manual) {
            result.links.push_back({slice.id, sliceIds_[static_cast<std::size_t>(link.reference)],
                                    pipeline::toJson(link.transform)});
        }
    }
    result.linksProcessing = *linksFor_;
    if (auto ok = store_.recordProcessed(slice.id, "processed", result); !ok) {
        return fail(slice, ok.error());
    }
    for (const auto& link : links) {
        if (link.transform.provenance != pipeline::Provenance::Manual) {
            links_[{slice.id, sliceIds_[static_cast<std::size_t>(link.reference)]}] =
                link.transform;
        }
    }
    if (auto appended = stack_.append(unplaced, slice.metadata.thicknessUm, nextVersion_);
        !appended) {
        // Not expected: the room was made above.
        return fail(slice, appended.error().withContext(fmt::format("slice {}", index)));
    }
    builder_.commit(std::move(*added));
    records_.push_back(slice);
    // Planes taken from memory that are not on disk yet are written as the slice leaves the
    // window (keepPlanes), like planes made here.
    lastPlaced_.push_back(kept && keptFrom == PlanesFrom::Memory && !keptOnDisk ? kept->planes
                                                                                : PlacedSlice{});
    onDisk_.push_back(kept && keptOnDisk);
    planesFrom_.push_back(kept ? keptFrom : PlanesFrom::Made);
    sliceIds_.push_back(slice.id);
    // Only the slices the solve may still move are re-warped: the one leaving the window is
    // placed for good, and what it was made from let go.
    const auto keep = windowKeep();
    if (builder_.size() > keep) {
        placeStale(builder_.size() - keep);
        const std::size_t leaving = builder_.size() - keep - 1;
        keepPlanes(leaving);
        if (planesFrom_[leaving] != PlanesFrom::Made) {
            // Placed for good with its planes from disk or from the stack before the rebuild.
            std::lock_guard lock(mutex_);
            ++(planesFrom_[leaving] == PlanesFrom::Disk ? counters_.placedFromDisk
                                                        : counters_.placedFromMemory);
        }
        builder_.release(leaving);
        lastPlaced_[leaving] = {};
    }
    if (pixelSizeUm_ == 0) {
        pixelSizeUm_ = slice.metadata.pixelSizeUm;
    }
    sliceDone(true);
}

Result<std::optional<pipeline::ZoneInput>> SessionProcessor::ownZones(
    const SliceRecord& slice, const pipeline::PreparedSlice& prepared) const {
    auto own = store_.zones(slice.id);
    if (!own) {
        return tl::unexpected(own.error());
    }
    if (!*own) {
        return std::nullopt;
    }
    auto mapped = zoneLabelsOf(**own, prepared.enhanced, session_.processing.zones->tableJson);
    if (!mapped) {
        return tl::unexpected(
            mapped.error().withContext(fmt::format("slice {}", slice.metadata.index)));
    }
    return pipeline::ZoneInput{std::move(mapped->labels), std::move(mapped->table)};
}

void SessionProcessor::keepPlanes(std::size_t i) {
    // Worth keeping where a rebuild could read them (mayReadPlanes' rules but the rebuild's).
    if (onDisk_[i] || lastPlaced_[i].image.empty() || !planeCache_.enabled() ||
        registration_.registration.elastic || session_.processing.zones) {
        return;
    }
    planeCache_.write(sliceIds_[i], planeKey(), {lastPlaced_[i], builder_.placedWith(i)});
    onDisk_[i] = true;
}

void SessionProcessor::holdPlanes() {
    // Added to what an unfinished rebuild has not taken yet (an edit during a rebuild): those
    // planes are still the ones their slices were placed with.
    for (std::size_t i = 0; i < stack_.size(); ++i) {
        // Placed (not standing unplaced since it joined), at full resolution.
        auto planes = stack_.fullResolution(i);
        if (planes && !builder_.placedWith(i).empty()) {
            held_.insert_or_assign(sliceIds_[i],
                                   Held{{std::move(*planes), builder_.placedWith(i)}, onDisk_[i]});
        }
    }
}

std::optional<PlaneCache::Entry> SessionProcessor::takeHeld(std::int64_t sliceId, bool& onDisk) {
    const auto it = held_.find(sliceId);
    if (it == held_.end()) {
        return std::nullopt;
    }
    Held held = std::move(it->second);
    held_.erase(it);
    onDisk = held.onDisk;
    return std::move(held.entry);
}

Status SessionProcessor::holdNeighbourImages() {
    const std::size_t n = stack_.size();
    const auto reach = static_cast<std::size_t>(registration_.stack.neighbours);
    for (std::size_t i = n > reach ? n - reach : 0; i < n; ++i) {
        if (builder_.holdsImage(i)) {
            continue;
        }
        auto chained = chainSlice(records_[i], chain_);
        if (!chained) {
            return tl::unexpected(chained.error().withContext(
                fmt::format("slice {} (its planes were read from disk)", i)));
        }
        if (auto ok = builder_.restoreImage(i, chained->processed.image); !ok) {
            return ok;
        }
    }
    return {};
}

void SessionProcessor::restack(std::int64_t sliceId, double thicknessUm) {
    const auto at = std::find(sliceIds_.begin(), sliceIds_.end(), sliceId);
    if (at == sliceIds_.end()) {
        return;  // not in the volume (failed, excluded, or still to come with its new thickness)
    }
    // Every slice above it moves: a new build, so that followers write the stack again.
    ++build_;
    stack_.setThickness(static_cast<std::size_t>(at - sliceIds_.begin()), thicknessUm,
                        nextVersion_);
    if (rebuildPending_ == 0) {
        publishVolume();
    }
}

void SessionProcessor::placeStale(std::size_t end) {
    const auto remake = [this](std::size_t i) -> Result<std::optional<pipeline::ProcessedSlice>> {
        // Read from disk, and the solve gives another transform: while the slice may still move
        // and a rebuild is under way, its planes from disk stand (the placement it had, which a
        // partial version of the rebuild may show); once it can no longer move, or the rebuild
        // ends, it is made again from the store.
        if (rebuildPending_ > 0 && i + windowKeep() >= stack_.size()) {
            return std::nullopt;
        }
        auto chained = chainSlice(records_[i], chain_);
        if (!chained) {
            return tl::unexpected(chained.error());  // logged by `placed`
        }
        planesFrom_[i] = PlanesFrom::Made;
        // The slices after it are most likely moved too (an edit moves the stack above it): for
        // the rest of this rebuild they are made ahead on the second core, not read.
        planesMoved_ = true;
        return std::optional(std::move(chained->processed));
    };
    const auto placed = [this](std::size_t i, Result<PlacedSlice> planes) {
        if (!planes) {
            // Its pixels not read again, or (not expected: the builder checked the transform) not
            // warped. The slice keeps its planes.
            log::get("processing")
                ->error("session {}: slice {} of the volume not placed: {}", session_.id, i,
                        planes.error().message());
            return;
        }
        lastPlaced_[i] = std::move(*planes);
        onDisk_[i] = false;
        stack_.replace(i, lastPlaced_[i], nextVersion_);
    };
    builder_.placeStale(end, remake, placed);
}

void SessionProcessor::publishVolume() {
    placeStale(stack_.size());
    auto next = stack_.snapshot(nextVersion_, build_, pixelSizeUm_, snapshot().get());
    if (!next) {
        // Not expected (process() checks the limits first); said where a client sees it.
        log::get("processing")
            ->error("session {}: volume: {}", session_.id, next.error().message());
        events_.publish(makeEvent(EventKind::Error, session_.id,
                                  static_cast<int>(stack_.size()) - 1,
                                  "volume not published: " + next.error().message()));
        return;
    }
    ++nextVersion_;
    lastPublish_ = std::chrono::steady_clock::now();
    const std::shared_ptr<const VolumeSnapshot> published = std::move(*next);
    {
        std::lock_guard lock(mutex_);
        snapshot_ = published;
    }
    auto versioned =
        makeEvent(EventKind::VolumeVersion, session_.id, static_cast<int>(stack_.size()) - 1);
    versioned.volumeVersion = published->version;
    versioned.count = published->slices;
    if (published->level > 0) {
        versioned.message =
            fmt::format("1/{} resolution (volume memory budget)", 1 << published->level);
    }
    events_.publish(std::move(versioned));
    // Prepared here rather than by the first render that asks (which would otherwise wait for
    // it): the slices this version changed, not the stack.
    published->renderer->prepare();
}

}  // namespace microvol::daemon
