#pragma once

// The safe slice store (DESIGN.md "Store"): a SQLite catalog (WAL) of sessions and slices in
// <data_dir>/catalog.sqlite, and each slice's pixels as captured in
// <data_dir>/sessions/<session>/raw/NNNN.tif (bit depth preserved, the metadata also in the TIFF's
// ImageDescription as JSON). A slice is committed by writing its file first (temporary file,
// fsync, rename) and then inserting its row in one transaction: a crash at any point leaves
// either no slice or a complete one, and a committed slice is never lost. Temporary files a crash
// left behind are removed when the store opens. Thread-safe: writes go through one connection
// behind a mutex, reads through a second (read-only) one behind its own, so that a read never
// waits for a write or its sync (WAL: it sees the last committed state).

#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "daemon/parameters/camera_settings.h"
#include "daemon/parameters/processing_parameters.h"
#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/limits.h"
#include "pipeline/core/slice_metadata.h"

struct sqlite3;

namespace microvol::daemon {

struct SessionRecord {
    std::int64_t id = 0;
    std::string specimen;
    std::string stain;
    double magnification = 0;       // objective, e.g. 20 (x)
    double pixelSizeUm = 0;         // > 0
    double defaultThicknessUm = 0;  // > 0
    std::string cameraUri;
    ProcessingParameters processing;
    CameraSettings camera;
};

// A pairwise registration the live volume made: slice `movingId` to the earlier slice
// `referenceId` (pipeline::toJson of the transform).
struct RegistrationLink {
    std::int64_t movingId = 0;
    std::int64_t referenceId = 0;
    std::string transformJson;
};

// What processing found for one slice: its registration to the slice before it.
struct ProcessingResult {
    std::string toPreviousJson;  // pipeline::toJson of the transform
    std::string provenance;      // "automatic" or "manual"
    double score = 0;
    bool needsReview = false;
    // Where the slice's zones came from: "" none, "own" (its stored outlines), or "slice N"
    // (carried over from slice N's outlines through the registrations).
    std::string zonesSource;
    // The pairwise registrations made for this slice and the processing parameters they were
    // made with: a restart or a rebuild with the same parameters reuses them instead of
    // registering again.
    std::vector<RegistrationLink> links{};
    ProcessingParameters linksProcessing{};
};

// An expert's zone outlines for one slice, as given: QuPath GeoJSON text or a label PNG.
struct ZoneRecord {
    std::string kind;       // "geojson" or "labels"
    std::string regions;    // the GeoJSON text or the PNG bytes
    std::string tableJson;  // the zone table; empty = the paper's Table 1
};

struct SliceRecord {
    std::int64_t id = 0;
    std::int64_t session = 0;
    SliceMetadata metadata;
    std::filesystem::path file;  // absolute path of the raw TIFF
    std::string status = "captured";
    std::string notes;
    bool excluded = false;    // left out of the volume by an expert
    std::string zonesSource;  // as ProcessingResult::zonesSource, once processed
};

// What an expert may change about a stored slice; unset fields stay as they are.
struct SliceUpdate {
    std::optional<double> thicknessUm;
    std::optional<std::string> notes;
    std::optional<bool> excluded;
};

class SliceStore {
  public:
    // Opens or creates the store (schema migrations applied). Errors: Io, DataLoss (a catalog that
    // is not a microvol catalog — not SQLite, a negative or unreadable schema version — or is
    // newer than this build).
    static Result<std::unique_ptr<SliceStore>> open(const std::filesystem::path& dataDir);
    // The data directory the store was opened in.
    const std::filesystem::path& dataDir() const { return dataDir_; }
    ~SliceStore();

    static constexpr int kSchemaVersion = 9;
    // The catalog's PRAGMA user_version. Errors: DataLoss (it cannot be read).
    Result<int> schemaVersion() const;

    Result<SessionRecord> createSession(const SessionRecord& session);
    Result<SessionRecord> session(std::int64_t id) const;
    // Errors: NotFound, InvalidArgument (validate()).
    Result<SessionRecord> setProcessing(std::int64_t id, const ProcessingParameters& parameters);
    // Errors: NotFound, InvalidArgument (validate()).
    Result<SessionRecord> setCameraSettings(std::int64_t id, const CameraSettings& settings);
    Result<std::vector<SessionRecord>> sessions() const;

    // Validates the metadata, stores the pixels and commits the row, as one step with respect to
    // every other commit (two commits of one index: the second is AlreadyExists and touches no
    // file). Errors name the slice: "slice 12: thickness must be > 0 µm, got -3".
    Result<SliceRecord> commitSlice(std::int64_t session, const SliceMetadata& metadata,
                                    const Frame& frame, const std::string& notes = "");
    // The index a new slice of the session takes: one past the highest stored, 0 for none.
    Result<int> nextIndex(std::int64_t session) const;
    Result<std::vector<SliceRecord>> slices(std::int64_t session) const;
    // One slice by its index. Errors: NotFound naming the session and the index.
    Result<SliceRecord> slice(std::int64_t session, int index) const;
    // Errors: NotFound, InvalidArgument ("slice 3: thickness must be > 0 µm ..."),
    // ResourceExhausted (notes beyond kMaxNotesBytes).
    Result<SliceRecord> updateSlice(std::int64_t session, int index, const SliceUpdate& update);
    // Gives the slices, listed by id, the indices 0..n-1 in that order (one transaction).
    // `order` must list every slice of the session exactly once.
    Status reorderSlices(std::int64_t session, const std::vector<std::int64_t>& order);
    // The stored registration of a slice to the one before it, if any.
    Result<std::optional<ProcessingResult>> transform(std::int64_t sliceId) const;
    // Stores (replaces) a slice's zone outlines; the stored ones, if any.
    Status storeZones(std::int64_t sliceId, const ZoneRecord& zones);
    Result<std::optional<ZoneRecord>> zones(std::int64_t sliceId) const;
    // Stores (replaces) a slice's transform, e.g. an expert's manual one.
    Status storeTransform(std::int64_t sliceId, const ProcessingResult& result);
    // Sets a slice's status ("processed", "failed: <reason>") and, with a result, stores its
    // transform and its pairwise registrations (replacing those of the same pair), in one
    // transaction.
    Status recordProcessed(std::int64_t sliceId, const std::string& status,
                           const std::optional<ProcessingResult>& result);
    // The pairwise registrations stored for a session's slices that were made with
    // `processing` (recordProcessed).
    Result<std::vector<RegistrationLink>> registrations(
        std::int64_t session, const ProcessingParameters& processing) const;
    // The stored pixels of a slice as captured.
    Result<Frame> readSlicePixels(const SliceRecord& slice) const;

  private:
    // Sets one JSON column of a session (a name from this file, never from a caller) and
    // returns the session. Errors: NotFound, the catalog's.
    Result<SessionRecord> updateSessionJson(std::int64_t id, const char* column,
                                            const std::string& json);
    SliceStore(std::filesystem::path dataDir, sqlite3* db);

    // The read connection, locked for as long as the pair lives.
    std::pair<std::unique_lock<std::mutex>, sqlite3*> reading() const;

    std::filesystem::path dataDir_;
    sqlite3* db_;                   // writes (and the commit's index check)
    mutable std::mutex mutex_;      // db_
    sqlite3* reader_ = nullptr;     // reads
    mutable std::mutex readMutex_;  // reader_
    // Held across a commit's index check, file write and insert (mutex_ is released during the
    // file write, so that reads are not held up by it).
    std::mutex commitMutex_;
};

}  // namespace microvol::daemon
