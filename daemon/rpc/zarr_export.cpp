// ExportZarr: a session's volume as an OME-Zarr store on the daemon's host, and, live, kept up
// to date as slices join the volume. One thread per export follows the session's volume events:
// within one build of the stack (session_processor.h) new slices are appended to the store and
// the recent slices the stack solve moved are rewritten in place; the first store, and the store
// after a rebuild, are written beside the path and put in place whole. A cancelled export stops
// between slices; each export is journalled (export_journal.h), so what a crash leaves is
// removed at the next start. Progress messages are coalesced (a slow reader gets the latest
// state, not a backlog).

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "daemon/rpc/microvol_service.h"
#include "daemon/rpc/newest_volume.h"
#include "daemon/rpc/status.h"
#include "pipeline/core/limits.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/atomic_file.h"

namespace microvol::daemon {

namespace {

namespace fs = std::filesystem;

std::atomic<int> zarrExports{0};

// The store and what of the session's volume it holds.
class ZarrFollower {
  public:
    ZarrFollower(fs::path path, pipeline::OmeZarrOptions options, CancelCheck cancelled)
        : path_(std::move(path)), options_(options), cancelled_(std::move(cancelled)) {}

    // Brings the store up to `snapshot`; returns whether it had to be rewritten.
    Result<bool> update(const VolumeSnapshot& snapshot) {
        const pipeline::Volume& v = *snapshot.volume;
        const bool rebuilt = !writer_ || snapshot.build != build_ ||
                             snapshot.slices < static_cast<std::uint64_t>(writer_->depth()) ||
                             pipeline::labelChannelsOf(v) != writer_->labelChannels();
        if (rebuilt) {
            // Every store, the first and each rebuild, is written in a new private directory
            // beside the path (mkdtemp) and put in place complete (installDirectory): a reader
            // never sees a half-written store, and a crash leaves only the hidden directory
            // (removed at the next start, export_journal.h).
            auto scratch = pipeline::tempDirectoryFor(path_);
            if (!scratch) {
                return tl::unexpected(scratch.error());
            }
            const fs::path target = *scratch / "store";
            std::error_code ec;
            const auto discardScratch = [&] { fs::remove_all(*scratch, ec); };
            auto created = pipeline::OmeZarrWriter::create(
                target, v.width(), v.height(), v.bits(), v.spacingXUm(), v.spacingYUm(),
                path_.filename().string(), options_, pipeline::labelChannelsOf(v));
            if (!created) {
                discardScratch();
                return tl::unexpected(created.error());
            }
            if (auto ok = appendFrom(*created, v, 0); !ok) {
                discardScratch();
                return tl::unexpected(ok.error());
            }
            const bool swap = writer_.has_value();
            auto installed = pipeline::installDirectory(target, path_, swap);
            discardScratch();
            if (!installed) {
                return tl::unexpected(installed.error());
            }
            created->relocate(path_);
            writer_.emplace(std::move(*created));
            build_ = snapshot.build;
            version_ = snapshot.version;
            return swap;
        }
        // The slices the stack solve moved since the version held, then the new ones.
        for (int z = 0; z < writer_->depth(); ++z) {
            if (snapshot.sliceVersions[static_cast<std::size_t>(z)] > version_) {
                if (auto ok = writer_->replace(z, v.slice(z), pipeline::labelPlanesOf(v, z)); !ok) {
                    return tl::unexpected(ok.error());
                }
            }
        }
        if (auto ok = appendFrom(*writer_, v, writer_->depth()); !ok) {
            return tl::unexpected(ok.error());
        }
        version_ = snapshot.version;
        return false;
    }

    std::uint64_t slices() const {
        return writer_ ? static_cast<std::uint64_t>(writer_->depth()) : 0;
    }

  private:
    // Cancellation is looked at between slices: a slice is written whole (its chunks, then the
    // shapes that make it visible), so a cancelled export leaves a store of the slices before.
    Status appendFrom(pipeline::OmeZarrWriter& writer, const pipeline::Volume& v, int first) {
        for (int z = first; z < v.depth(); ++z) {
            if (auto ok = checkCancelled(cancelled_, "the store update"); !ok) {
                return ok;
            }
            if (auto ok = writer.append(v.slice(z), v.thicknessesUm()[static_cast<std::size_t>(z)],
                                        pipeline::labelPlanesOf(v, z));
                !ok) {
                return ok;
            }
        }
        return {};
    }

    fs::path path_;
    pipeline::OmeZarrOptions options_;
    CancelCheck cancelled_;
    std::optional<pipeline::OmeZarrWriter> writer_;
    std::uint64_t build_ = 0;
    std::uint64_t version_ = 0;  // the snapshot the store holds
};

class ZarrExportWriter final : public grpc::ServerWriteReactor<v1::ExportZarrProgress> {
  public:
    ZarrExportWriter(const ServiceParts& parts, v1::ExportZarrRequest request,
                     pipeline::OmeZarrOptions options, std::unique_ptr<ExportJournal::Entry> record)
        : parts_(parts),
          request_(std::move(request)),
          record_(std::move(record)),
          follower_(request_.path(), options, [this] { return stopRequested(); }) {
        subscription_ = parts_.events.subscribe([this](const DaemonEvent& e) {
            if (e.kind == EventKind::Stopping) {
                std::lock_guard lock(wakeMutex_);
                daemonStopping_ = stopping_ = true;
                wake_.notify_one();
            } else if (e.session == request_.session_id() && e.kind == EventKind::VolumeVersion) {
                std::lock_guard lock(wakeMutex_);
                ++volumeEvents_;
                wake_.notify_one();
            }
        });
        thread_ = std::thread([this] { follow(); });
    }

    void OnWriteDone(bool ok) override {
        std::lock_guard lock(mutex_);
        writing_ = false;
        if (!ok) {
            // The stream is broken (cancelled, the client gone, the server shutting down):
            // nothing more is sent, but the call must still finish once the export's thread has
            // stopped — if that thread already posted its status while this write was in flight,
            // finishing is up to here, or the server waits for the call forever at shutdown.
            broken_ = true;
            pending_.reset();
            stop();
        }
        writeNextLocked();
    }

    void OnCancel() override { stop(); }

    void OnDone() override {
        stop();
        thread_.join();
        --zarrExports;
        delete this;
    }

  private:
    void stop() {
        std::lock_guard lock(wakeMutex_);
        stopping_ = true;
        wake_.notify_one();
    }
    bool stopRequested() {
        std::lock_guard lock(wakeMutex_);
        return stopping_;
    }
    // How a stopped export ends: UNAVAILABLE when the daemon stops (the client may come back
    // and export again), CANCELLED when the client cancelled.
    grpc::Status stoppedStatus() {
        std::lock_guard lock(wakeMutex_);
        return daemonStopping_ ? grpc::Status(grpc::StatusCode::UNAVAILABLE,
                                              "export: microvold is stopping; the store holds the "
                                              "slices exported so far")
                               : grpc::Status(grpc::StatusCode::CANCELLED, "export: cancelled");
    }

    // On the export's thread: update the store at every new volume version until done.
    void follow() {
        std::uint64_t seenEvents = 0;
        std::uint64_t exportedVersion = 0;
        grpc::Status status = grpc::Status::OK;
        while (true) {
            auto snapshot = newestVolume(parts_.store, parts_.sessions, request_.session_id());
            if (!snapshot && snapshot.error().code() != ErrorCode::FailedPrecondition) {
                status = toGrpcStatus(snapshot.error());
                break;
            }
            if (snapshot && (*snapshot)->version != exportedVersion) {
                const auto start = std::chrono::steady_clock::now();
                auto rewritten = follower_.update(**snapshot);
                if (!rewritten) {
                    // Cancelled (stopped mid-update) maps to CANCELLED like every other code
                    // (status.cpp), unless the daemon is the one stopping.
                    status = rewritten.error().code() == ErrorCode::Cancelled
                                 ? stoppedStatus()
                                 : toGrpcStatus(rewritten.error().withContext("export"));
                    break;
                }
                exportedVersion = (*snapshot)->version;
                v1::ExportZarrProgress progress;
                progress.set_slices(follower_.slices());
                progress.set_volume_version(exportedVersion);
                progress.set_volume_level((*snapshot)->level);
                progress.set_rewritten(*rewritten);
                progress.set_append_ms(std::chrono::duration<double, std::milli>(
                                           std::chrono::steady_clock::now() - start)
                                           .count());
                post(progress);
                const std::uint64_t until = request_.until_slices();
                if (!request_.live() || (until > 0 && follower_.slices() >= until)) {
                    break;
                }
            } else if (!snapshot && !request_.live()) {
                status = toGrpcStatus(snapshot.error());
                break;
            }
            std::unique_lock lock(wakeMutex_);
            wake_.wait(lock, [&] { return stopping_ || volumeEvents_ != seenEvents; });
            if (stopping_) {
                lock.unlock();
                status = stoppedStatus();
                break;
            }
            seenEvents = volumeEvents_;
        }
        parts_.events.unsubscribe(subscription_);
        std::lock_guard lock(mutex_);
        finishing_ = status;
        writeNextLocked();
    }

    // Replaces any progress not yet sent: the newest state is what a reader needs.
    void post(const v1::ExportZarrProgress& progress) {
        std::lock_guard lock(mutex_);
        pending_ = progress;
        writeNextLocked();
    }

    void writeNextLocked() {
        if (writing_ || finished_) {
            return;
        }
        if (pending_ && !broken_) {
            current_ = *pending_;
            pending_.reset();
            writing_ = true;
            StartWrite(&current_);
            return;
        }
        if (finishing_) {
            finished_ = true;
            Finish(*finishing_);
        }
    }

    const ServiceParts& parts_;
    const v1::ExportZarrRequest request_;
    std::unique_ptr<ExportJournal::Entry> record_;  // removed once the export is over
    ZarrFollower follower_;
    std::uint64_t subscription_ = 0;
    std::thread thread_;

    std::mutex wakeMutex_;
    bool daemonStopping_ = false;  // under wakeMutex_: the stop is the daemon's, not the client's
    std::condition_variable wake_;
    std::uint64_t volumeEvents_ = 0;
    bool stopping_ = false;

    // Recursive: a gRPC reaction that ran inline inside StartWrite would lock it again.
    std::recursive_mutex mutex_;
    std::optional<v1::ExportZarrProgress> pending_;
    bool broken_ = false;  // a write failed: only Finish is left to do
    v1::ExportZarrProgress current_;
    std::optional<grpc::Status> finishing_;
    bool writing_ = false;
    bool finished_ = false;
};

// A writer that only reports why the export cannot start.
class RefusedExport final : public grpc::ServerWriteReactor<v1::ExportZarrProgress> {
  public:
    explicit RefusedExport(const Error& error) { Finish(toGrpcStatus(error)); }
    void OnDone() override { delete this; }
};

// The store's path, resolved beneath an export root; refused before anything about the path is
// looked at, so a refusal says nothing about what exists outside the roots.
Result<fs::path> validateRequest(const v1::ExportZarrRequest& r, const PathRoots& roots) {
    if (r.path().empty()) {
        return fail(ErrorCode::InvalidArgument, "export: the OME-Zarr path is empty");
    }
    auto path = roots.resolve(r.path(), "export: the OME-Zarr path");
    if (!path) {
        return path;
    }
    std::error_code ec;
    if (fs::exists(fs::symlink_status(*path, ec))) {
        return fail(ErrorCode::AlreadyExists, "export: {} exists already", r.path());
    }
    if (!fs::is_directory(path->parent_path(), ec)) {
        return fail(ErrorCode::InvalidArgument, "export: directory {} does not exist",
                    path->parent_path().string());
    }
    return path;
}

}  // namespace

grpc::ServerWriteReactor<v1::ExportZarrProgress>* MicrovolService::ExportZarr(
    grpc::CallbackServerContext*, const v1::ExportZarrRequest* request) {
    if (auto session = parts_.store.session(request->session_id()); !session) {
        return new RefusedExport(session.error());
    }
    auto path = validateRequest(*request, parts_.exportRoots);
    if (!path) {
        return new RefusedExport(path.error());
    }
    v1::ExportZarrRequest resolved = *request;
    resolved.set_path(path->string());
    pipeline::OmeZarrOptions options;
    if (request->chunk() != 0) {
        options.chunk = request->chunk();
    }
    if (auto ok = pipeline::validate(options); !ok) {
        return new RefusedExport(ok.error());
    }
    if (++zarrExports > kMaxZarrExports) {
        --zarrExports;
        return new RefusedExport(
            Error(ErrorCode::ResourceExhausted,
                  fmt::format("export: {} OME-Zarr exports are running already; retry later",
                              kMaxZarrExports)));
    }
    auto record = parts_.journal.begin(*path);
    if (!record) {
        --zarrExports;
        return new RefusedExport(record.error().withContext("export"));
    }
    return new ZarrExportWriter(parts_, std::move(resolved), options, std::move(*record));
}

}  // namespace microvol::daemon
