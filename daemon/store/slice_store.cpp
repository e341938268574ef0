#include "daemon/store/slice_store.h"

#include "daemon/parameters/processing_json.h"
#include "daemon/store/catalog.h"

#include <sqlite3.h>

#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "pipeline/core/limits.h"
#include "pipeline/core/pixel_format.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"

namespace microvol::daemon {

namespace {

namespace fs = std::filesystem;

// Schema migrations: entry v brings a catalog from version v to v + 1. Add, never edit.
constexpr const char* kMigrations[] = {
    R"sql(
    CREATE TABLE sessions (
        id INTEGER PRIMARY KEY,
        specimen TEXT NOT NULL,
        stain TEXT NOT NULL,
        magnification REAL NOT NULL,
        pixel_size_um REAL NOT NULL CHECK (pixel_size_um > 0),
        default_thickness_um REAL NOT NULL CHECK (default_thickness_um > 0),
        camera_uri TEXT NOT NULL
    );
    CREATE TABLE slices (
        id INTEGER PRIMARY KEY,
        session_id INTEGER NOT NULL REFERENCES sessions (id),
        slice_index INTEGER NOT NULL CHECK (slice_index >= 0),
        thickness_um REAL NOT NULL CHECK (thickness_um > 0),
        pixel_size_um REAL NOT NULL CHECK (pixel_size_um > 0),
        capture_time_ns INTEGER NOT NULL,
        camera_id TEXT NOT NULL,
        exposure_us REAL NOT NULL,
        gain_db REAL NOT NULL,
        bit_depth INTEGER NOT NULL,
        sequence INTEGER NOT NULL,
        file TEXT NOT NULL,
        status TEXT NOT NULL,
        notes TEXT NOT NULL,
        UNIQUE (session_id, slice_index)
    );
    )sql",
    // 2: registration results with their provenance, one row per registered slice.
    R"sql(
    CREATE TABLE transforms (
        slice_id INTEGER PRIMARY KEY REFERENCES slices (id),
        to_previous TEXT NOT NULL,
        provenance TEXT NOT NULL,
        score REAL NOT NULL,
        needs_review INTEGER NOT NULL,
        updated_ns INTEGER NOT NULL
    );
    )sql",
    // 3: slices an expert left out of the volume.
    R"sql(
    ALTER TABLE slices ADD COLUMN excluded INTEGER NOT NULL DEFAULT 0;
    )sql",
    // 4: the session's processing parameters, as JSON.
    R"sql(
    ALTER TABLE sessions ADD COLUMN processing TEXT NOT NULL DEFAULT '{}';
    )sql",
    // 5: an expert's tissue-zone outlines per slice (GeoJSON text or a label PNG) and the table.
    R"sql(
    CREATE TABLE zones (
        slice_id INTEGER PRIMARY KEY REFERENCES slices (id),
        kind TEXT NOT NULL CHECK (kind IN ('geojson', 'labels')),
        regions BLOB NOT NULL,
        table_json TEXT NOT NULL,
        updated_ns INTEGER NOT NULL
    );
    )sql",
    // 6: where each slice's thickness and pixel size came from (slice_metadata.h).
    R"sql(
    ALTER TABLE slices ADD COLUMN thickness_source TEXT NOT NULL DEFAULT 'unknown';
    ALTER TABLE slices ADD COLUMN pixel_size_source TEXT NOT NULL DEFAULT 'unknown';
    )sql",
    // 7: where each slice's tissue zones came from in the live chain.
    R"sql(
    ALTER TABLE slices ADD COLUMN zones_source TEXT NOT NULL DEFAULT '';
    )sql",
    // 8: what the session asks of its camera, as JSON.
    R"sql(
    ALTER TABLE sessions ADD COLUMN camera_settings TEXT NOT NULL DEFAULT '{}';
    )sql",
    // 9: the live volume's pairwise registrations, with the processing parameters (JSON) they
    // were made with: reused after a restart instead of registering every slice again.
    R"sql(
    CREATE TABLE registrations (
        moving_id INTEGER NOT NULL REFERENCES slices (id),
        reference_id INTEGER NOT NULL REFERENCES slices (id),
        processing TEXT NOT NULL,
        transform TEXT NOT NULL,
        PRIMARY KEY (moving_id, reference_id)
    );
    )sql",
};
static_assert(std::size(kMigrations) == SliceStore::kSchemaVersion);

std::string metadataJson(const SliceMetadata& m) {
    return nlohmann::json{{"microvol_slice", 1},
                          {"index", m.index},
                          {"thickness_um", m.thicknessUm},
                          {"thickness_source", m.thicknessSource},
                          {"pixel_size_um", m.pixelSizeUm},
                          {"pixel_size_source", m.pixelSizeSource},
                          {"capture_time_ns", std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                  m.captureTime.time_since_epoch())
                                                  .count()},
                          {"camera", m.cameraId},
                          {"exposure_us", m.exposureUs},
                          {"gain_db", m.gainDb},
                          {"bit_depth", m.bitDepth},
                          {"sequence", m.sequence}}
        .dump();
}

// The columns sessionFrom reads, in its order.
constexpr const char* kSessionColumns =
    "id, specimen, stain, magnification, pixel_size_um, default_thickness_um, camera_uri, "
    "processing, camera_settings";

SessionRecord sessionFrom(const Statement& s) {
    SessionRecord r{s.integer(0), s.text(1), s.text(2), s.real(3), s.real(4),
                    s.real(5),    s.text(6), {},        {}};
    r.processing = processingFromJson(s.text(7));
    r.camera = cameraSettingsFromJson(s.text(8));
    return r;
}

}  // namespace

SliceStore::SliceStore(fs::path dataDir, sqlite3* db) : dataDir_(std::move(dataDir)), db_(db) {}

SliceStore::~SliceStore() {
    sqlite3_close(reader_);
    sqlite3_close(db_);
}

std::pair<std::unique_lock<std::mutex>, sqlite3*> SliceStore::reading() const {
    return {std::unique_lock(readMutex_), reader_};
}

Result<std::unique_ptr<SliceStore>> SliceStore::open(const fs::path& dataDir) {
    std::error_code ec;
    fs::create_directories(dataDir / "sessions", ec);
    if (ec) {
        return fail(ErrorCode::Io, "{}: cannot create the data directory: {}", dataDir.string(),
                    ec.message());
    }
    // A crash may have left temporary files of unfinished writes: they were never slices.
    for (auto it = fs::recursive_directory_iterator(dataDir / "sessions", ec);
         !ec && it != fs::end(it); it.increment(ec)) {
        const std::string name = it->path().filename().string();
        if (it->is_regular_file() && pipeline::isTemporaryName(name)) {
            fs::remove(it->path(), ec);
        }
    }
    sqlite3* db = nullptr;
    const fs::path catalog = dataDir / "catalog.sqlite";
    if (sqlite3_open_v2(catalog.c_str(), &db,
                        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX,
                        nullptr) != SQLITE_OK) {
        const std::string message = db != nullptr ? sqlite3_errmsg(db) : "out of memory";
        sqlite3_close(db);
        return fail(ErrorCode::Io, "{}: cannot open: {}", catalog.string(), message);
    }
    std::unique_ptr<SliceStore> store(new SliceStore(dataDir, db));
    sqlite3_busy_timeout(db, 5000);
    // WAL with full sync: a committed transaction survives a crash or power loss.
    for (const char* pragma :
         {"PRAGMA journal_mode=WAL;", "PRAGMA synchronous=FULL;", "PRAGMA foreign_keys=ON;"}) {
        if (auto ok = exec(db, pragma, pragma); !ok) {
            return fail(ErrorCode::DataLoss, "{}: not a usable SQLite catalog: {}",
                        catalog.string(), ok.error().message());
        }
    }
    auto read = store->schemaVersion();
    if (!read) {
        return tl::unexpected(read.error().withContext(catalog.string()));
    }
    const int version = *read;
    if (version > kSchemaVersion) {
        return fail(ErrorCode::DataLoss, "{}: schema version {} is newer than this microvol ({})",
                    catalog.string(), version, kSchemaVersion);
    }
    if (version < 0) {
        return fail(ErrorCode::DataLoss,
                    "{}: schema version {} is not one microvol writes (0..{}): not its catalog",
                    catalog.string(), version, kSchemaVersion);
    }
    for (int v = version; v < kSchemaVersion; ++v) {
        const std::string migration = fmt::format(
            "BEGIN IMMEDIATE; {} PRAGMA user_version = {}; COMMIT;", kMigrations[v], v + 1);
        if (auto ok = exec(db, migration.c_str(), fmt::format("migration to version {}", v + 1));
            !ok) {
            exec(db, "ROLLBACK;", "rollback");
            return tl::unexpected(ok.error());
        }
    }
    // Reads on a connection of their own: in WAL mode a reader sees the last commit and never
    // waits for a writer, so a gRPC thread listing sessions is not held up by a commit's sync.
    if (sqlite3_open_v2(catalog.c_str(), &store->reader_,
                        SQLITE_OPEN_READONLY | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
        return fail(ErrorCode::Io, "{}: cannot open for reading: {}", catalog.string(),
                    store->reader_ != nullptr ? sqlite3_errmsg(store->reader_) : "out of memory");
    }
    sqlite3_busy_timeout(store->reader_, 5000);
    return store;
}

Result<int> SliceStore::schemaVersion() const {
    std::lock_guard lock(mutex_);  // the writer's connection: open() asks before the reader's
    Statement s(db_, "PRAGMA user_version;");
    if (!s.ok() || s.step() != SQLITE_ROW) {
        return fail(ErrorCode::DataLoss, "cannot read the schema version: {}", catalogMessage(db_));
    }
    return static_cast<int>(s.integer(0));
}

Result<SessionRecord> SliceStore::createSession(const SessionRecord& r) {
    if (!(r.pixelSizeUm > 0) || r.pixelSizeUm > 1000) {
        return fail(ErrorCode::InvalidArgument, "session: pixel size must be > 0 µm, got {}",
                    r.pixelSizeUm);
    }
    if (!(r.defaultThicknessUm > 0) || r.defaultThicknessUm > kMaxThicknessUm) {
        return fail(ErrorCode::InvalidArgument, "session: default thickness must be > 0 µm, got {}",
                    r.defaultThicknessUm);
    }
    if (auto ok = validate(r.processing); !ok) {
        return tl::unexpected(ok.error());
    }
    if (!(r.magnification >= 0)) {
        return fail(ErrorCode::InvalidArgument, "session: magnification must be >= 0, got {}",
                    r.magnification);
    }
    // Listed with every session: one huge string would make `session list` fail for everyone.
    for (const auto& [name, value] :
         {std::pair{"specimen", &r.specimen}, std::pair{"stain", &r.stain},
          std::pair{"camera URI", &r.cameraUri}}) {
        if (value->size() > kMaxSessionTextBytes) {
            return fail(ErrorCode::InvalidArgument, "session: {} must be at most {} bytes, got {}",
                        name, kMaxSessionTextBytes, value->size());
        }
    }
    if (auto ok = validate(r.camera); !ok) {
        return tl::unexpected(ok.error());
    }
    std::lock_guard lock(mutex_);
    Statement s(db_,
                "INSERT INTO sessions (specimen, stain, magnification, pixel_size_um, "
                "default_thickness_um, camera_uri, processing, camera_settings) "
                "VALUES (?, ?, ?, ?, ?, ?, ?, ?);");
    s.bind(1, r.specimen).bind(2, r.stain).bind(3, r.magnification).bind(4, r.pixelSizeUm);
    s.bind(5, r.defaultThicknessUm).bind(6, r.cameraUri).bind(7, processingJson(r.processing));
    s.bind(8, cameraSettingsJson(r.camera));
    if (s.step() != SQLITE_DONE) {
        return fail(catalogErrorCode(db_), "session: cannot store: {}", catalogMessage(db_));
    }
    SessionRecord out = r;
    out.id = sqlite3_last_insert_rowid(db_);
    return out;
}

Result<SessionRecord> SliceStore::setProcessing(std::int64_t id,
                                                const ProcessingParameters& parameters) {
    if (auto ok = validate(parameters); !ok) {
        return tl::unexpected(ok.error());
    }
    return updateSessionJson(id, "processing", processingJson(parameters));
}

Result<SessionRecord> SliceStore::setCameraSettings(std::int64_t id,
                                                    const CameraSettings& settings) {
    if (auto ok = validate(settings); !ok) {
        return tl::unexpected(ok.error());
    }
    return updateSessionJson(id, "camera_settings", cameraSettingsJson(settings));
}

Result<SessionRecord> SliceStore::updateSessionJson(std::int64_t id, const char* column,
                                                    const std::string& json) {
    {
        std::lock_guard lock(mutex_);
        Statement u(db_, fmt::format("UPDATE sessions SET {} = ? WHERE id = ?;", column).c_str());
        u.bind(1, json).bind(2, id);
        if (u.step() != SQLITE_DONE) {
            return fail(catalogErrorCode(db_), "session {}: cannot update: {}", id,
                        catalogMessage(db_));
        }
        if (sqlite3_changes(db_) == 0) {
            return fail(ErrorCode::NotFound, "session {}: not found", id);
        }
    }
    return session(id);
}

Result<SessionRecord> SliceStore::session(std::int64_t id) const {
    const auto [lock, db] = reading();
    Statement s(db, fmt::format("SELECT {} FROM sessions WHERE id = ?;", kSessionColumns).c_str());
    s.bind(1, id);
    if (s.step() != SQLITE_ROW) {
        return fail(ErrorCode::NotFound, "session {}: not found", id);
    }
    return sessionFrom(s);
}

Result<std::vector<SessionRecord>> SliceStore::sessions() const {
    const auto [lock, db] = reading();
    Statement s(db, fmt::format("SELECT {} FROM sessions ORDER BY id;", kSessionColumns).c_str());
    std::vector<SessionRecord> out;
    while (s.step() == SQLITE_ROW) {
        out.push_back(sessionFrom(s));
    }
    return out;
}

Result<SliceRecord> SliceStore::commitSlice(std::int64_t sessionId, const SliceMetadata& m,
                                            const Frame& frame, const std::string& notes) {
    if (auto ok = validate(m); !ok) {
        return tl::unexpected(ok.error());
    }
    if (m.bitDepth > frame.significantBits()) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: bit depth {} exceeds the frame's {} bits", m.index, m.bitDepth,
                    frame.significantBits());
    }
    if (auto s = session(sessionId); !s) {
        return tl::unexpected(s.error().withContext(fmt::format("slice {}", m.index)));
    }
    // Without it, a second commit of a taken index would replace the committed slice's file and
    // then, its insert refused, delete it.
    std::lock_guard commit(commitMutex_);
    {
        std::lock_guard lock(mutex_);
        Statement taken(db_, "SELECT 1 FROM slices WHERE session_id = ? AND slice_index = ?;");
        taken.bind(1, sessionId).bind(2, static_cast<std::int64_t>(m.index));
        if (taken.step() == SQLITE_ROW) {
            return fail(ErrorCode::AlreadyExists, "slice {}: session {} already has a slice {}",
                        m.index, sessionId, m.index);
        }
    }
    // Pixels first (atomic, durable), then the row: the row never points at a missing file.
    const fs::path rawDir = dataDir_ / "sessions" / std::to_string(sessionId) / "raw";
    std::error_code ec;
    fs::create_directories(rawDir, ec);
    const fs::path file = rawDir / fmt::format("{:04}.tif", m.index);
    if (auto ok = pipeline::writeImage(file, pipeline::viewOf(frame), metadataJson(m)); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", m.index)));
    }
    std::lock_guard lock(mutex_);
    Statement insert(db_,
                     "INSERT INTO slices (session_id, slice_index, thickness_um, pixel_size_um, "
                     "capture_time_ns, camera_id, exposure_us, gain_db, bit_depth, sequence, "
                     "file, status, notes, thickness_source, pixel_size_source) "
                     "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, 'captured', ?, ?, ?);");
    insert.bind(1, sessionId).bind(2, static_cast<std::int64_t>(m.index)).bind(3, m.thicknessUm);
    insert.bind(4, m.pixelSizeUm)
        .bind(5, static_cast<std::int64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                               m.captureTime.time_since_epoch())
                                               .count()));
    insert.bind(6, m.cameraId)
        .bind(7, m.exposureUs)
        .bind(8, m.gainDb)
        .bind(9, static_cast<std::int64_t>(m.bitDepth));
    insert.bind(10, static_cast<std::int64_t>(m.sequence)).bind(11, file.string()).bind(12, notes);
    insert.bind(13, m.thicknessSource).bind(14, m.pixelSizeSource);
    if (insert.step() != SQLITE_DONE) {
        const std::string message = catalogMessage(db_);
        const ErrorCode code = catalogErrorCode(db_);
        fs::remove(file, ec);
        return fail(code, "slice {}: cannot commit: {}", m.index, message);
    }
    SliceRecord record;
    record.id = sqlite3_last_insert_rowid(db_);
    record.session = sessionId;
    record.metadata = m;
    record.file = file;
    record.notes = notes;
    return record;
}

Result<int> SliceStore::nextIndex(std::int64_t sessionId) const {
    const auto [lock, db] = reading();
    Statement s(db, "SELECT COALESCE(MAX(slice_index) + 1, 0) FROM slices WHERE session_id = ?;");
    s.bind(1, sessionId);
    if (s.step() != SQLITE_ROW) {
        return fail(catalogErrorCode(db), "session {}: cannot read its slices: {}", sessionId,
                    catalogMessage(db));
    }
    return static_cast<int>(s.integer(0));
}

Result<std::vector<SliceRecord>> SliceStore::slices(std::int64_t sessionId) const {
    const auto [lock, db] = reading();
    Statement s(db,
                "SELECT id, slice_index, thickness_um, pixel_size_um, capture_time_ns, camera_id, "
                "exposure_us, gain_db, bit_depth, sequence, file, status, notes, excluded, "
                "thickness_source, pixel_size_source, zones_source "
                "FROM slices WHERE session_id = ? ORDER BY slice_index;");
    s.bind(1, sessionId);
    std::vector<SliceRecord> out;
    while (s.step() == SQLITE_ROW) {
        SliceRecord r;
        r.id = s.integer(0);
        r.session = sessionId;
        r.metadata.index = static_cast<int>(s.integer(1));
        r.metadata.thicknessUm = s.real(2);
        r.metadata.pixelSizeUm = s.real(3);
        r.metadata.captureTime = std::chrono::system_clock::time_point(
            std::chrono::duration_cast<std::chrono::system_clock::duration>(
                std::chrono::nanoseconds(s.integer(4))));
        r.metadata.cameraId = s.text(5);
        r.metadata.exposureUs = s.real(6);
        r.metadata.gainDb = s.real(7);
        r.metadata.bitDepth = static_cast<int>(s.integer(8));
        r.metadata.sequence = static_cast<std::uint64_t>(s.integer(9));
        r.file = s.text(10);
        r.status = s.text(11);
        r.notes = s.text(12);
        r.excluded = s.integer(13) != 0;
        r.metadata.thicknessSource = s.text(14);
        r.metadata.pixelSizeSource = s.text(15);
        r.zonesSource = s.text(16);
        out.push_back(std::move(r));
    }
    return out;
}

Result<SliceRecord> SliceStore::slice(std::int64_t sessionId, int index) const {
    auto all = slices(sessionId);
    if (!all) {
        return tl::unexpected(all.error());
    }
    for (auto& r : *all) {
        if (r.metadata.index == index) {
            return r;
        }
    }
    if (auto s = session(sessionId); !s) {
        return tl::unexpected(s.error());
    }
    return fail(ErrorCode::NotFound, "slice {}: session {} has no slice {} ({} slices)", index,
                sessionId, index, all->size());
}

Result<SliceRecord> SliceStore::updateSlice(std::int64_t sessionId, int index,
                                            const SliceUpdate& update) {
    auto current = slice(sessionId, index);
    if (!current) {
        return current;
    }
    if (update.notes && update.notes->size() > kMaxNotesBytes) {
        return fail(ErrorCode::ResourceExhausted, "slice {}: notes: at most {} bytes, got {}",
                    index, kMaxNotesBytes, update.notes->size());
    }
    SliceRecord r = *current;
    if (update.thicknessUm) {
        r.metadata.thicknessUm = *update.thicknessUm;
        r.metadata.thicknessSource = "edit";
    }
    r.notes = update.notes.value_or(r.notes);
    r.excluded = update.excluded.value_or(r.excluded);
    if (auto ok = validate(r.metadata); !ok) {  // the same rules as at capture
        return tl::unexpected(ok.error());
    }
    std::lock_guard lock(mutex_);
    Statement u(db_,
                "UPDATE slices SET thickness_um = ?, notes = ?, excluded = ?, thickness_source = ? "
                "WHERE id = ?;");
    u.bind(1, r.metadata.thicknessUm).bind(2, r.notes);
    u.bind(3, std::int64_t{r.excluded ? 1 : 0}).bind(4, r.metadata.thicknessSource).bind(5, r.id);
    if (u.step() != SQLITE_DONE) {
        return fail(catalogErrorCode(db_), "slice {}: cannot update: {}", index,
                    catalogMessage(db_));
    }
    return r;
}

Status SliceStore::reorderSlices(std::int64_t sessionId, const std::vector<std::int64_t>& order) {
    auto all = slices(sessionId);
    if (!all) {
        return tl::unexpected(all.error());
    }
    std::vector<std::int64_t> ids;
    for (const auto& r : *all) {
        ids.push_back(r.id);
    }
    std::vector<std::int64_t> given = order;
    std::sort(ids.begin(), ids.end());
    std::sort(given.begin(), given.end());
    if (ids != given) {
        return fail(ErrorCode::InvalidArgument,
                    "session {}: a new order must list each of its {} slice ids exactly once, "
                    "got {} ids",
                    sessionId, ids.size(), order.size());
    }
    std::lock_guard lock(mutex_);
    if (auto ok = exec(db_, "BEGIN IMMEDIATE;", "begin"); !ok) {
        return ok;
    }
    // Through indices no slice has, so that UNIQUE (session, index) holds at every step.
    constexpr std::int64_t kAside = 1 << 30;
    Statement aside(db_, "UPDATE slices SET slice_index = slice_index + ? WHERE session_id = ?;");
    aside.bind(1, kAside).bind(2, sessionId);
    bool ok = aside.step() == SQLITE_DONE;
    for (std::size_t k = 0; ok && k < order.size(); ++k) {
        Statement place(db_, "UPDATE slices SET slice_index = ? WHERE id = ?;");
        place.bind(1, static_cast<std::int64_t>(k)).bind(2, order[k]);
        ok = place.step() == SQLITE_DONE;
    }
    if (!ok) {
        const std::string message = catalogMessage(db_);
        const ErrorCode code = catalogErrorCode(db_);
        exec(db_, "ROLLBACK;", "rollback");
        return fail(code, "session {}: cannot reorder: {}", sessionId, message);
    }
    return exec(db_, "COMMIT;", "commit");
}

Status SliceStore::storeZones(std::int64_t sliceId, const ZoneRecord& zones) {
    std::lock_guard lock(mutex_);
    Statement upsert(db_,
                     "INSERT OR REPLACE INTO zones (slice_id, kind, regions, table_json, "
                     "updated_ns) VALUES (?, ?, ?, ?, ?);");
    upsert.bind(1, sliceId).bind(2, zones.kind).bindBlob(3, zones.regions);
    upsert.bind(4, zones.tableJson);
    upsert.bind(5,
                static_cast<std::int64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                              std::chrono::system_clock::now().time_since_epoch())
                                              .count()));
    if (upsert.step() != SQLITE_DONE) {
        return fail(catalogErrorCode(db_), "slice id {}: cannot store its zones: {}", sliceId,
                    catalogMessage(db_));
    }
    return {};
}

Result<std::optional<ZoneRecord>> SliceStore::zones(std::int64_t sliceId) const {
    const auto [lock, db] = reading();
    Statement s(db, "SELECT kind, regions, table_json FROM zones WHERE slice_id = ?;");
    s.bind(1, sliceId);
    if (s.step() != SQLITE_ROW) {
        return std::optional<ZoneRecord>{};
    }
    return std::optional<ZoneRecord>(ZoneRecord{s.text(0), s.blob(1), s.text(2)});
}

Result<std::optional<ProcessingResult>> SliceStore::transform(std::int64_t sliceId) const {
    const auto [lock, db] = reading();
    Statement s(db,
                "SELECT to_previous, provenance, score, needs_review FROM transforms "
                "WHERE slice_id = ?;");
    s.bind(1, sliceId);
    if (s.step() != SQLITE_ROW) {
        return std::optional<ProcessingResult>{};
    }
    return std::optional<ProcessingResult>(
        ProcessingResult{s.text(0), s.text(1), s.real(2), s.integer(3) != 0, ""});
}

Status SliceStore::storeTransform(std::int64_t sliceId, const ProcessingResult& result) {
    std::lock_guard lock(mutex_);
    Statement upsert(db_,
                     "INSERT OR REPLACE INTO transforms (slice_id, to_previous, provenance, "
                     "score, needs_review, updated_ns) VALUES (?, ?, ?, ?, ?, ?);");
    upsert.bind(1, sliceId).bind(2, result.toPreviousJson).bind(3, result.provenance);
    upsert.bind(4, result.score).bind(5, std::int64_t{result.needsReview ? 1 : 0});
    upsert.bind(6,
                static_cast<std::int64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                              std::chrono::system_clock::now().time_since_epoch())
                                              .count()));
    if (upsert.step() != SQLITE_DONE) {
        return fail(catalogErrorCode(db_), "slice id {}: cannot store its transform: {}", sliceId,
                    catalogMessage(db_));
    }
    return {};
}

Status SliceStore::recordProcessed(std::int64_t sliceId, const std::string& status,
                                   const std::optional<ProcessingResult>& result) {
    std::lock_guard lock(mutex_);
    if (auto ok = exec(db_, "BEGIN IMMEDIATE;", "begin"); !ok) {
        return ok;
    }
    Statement update(db_, result ? "UPDATE slices SET status = ?, zones_source = ? WHERE id = ?;"
                                 : "UPDATE slices SET status = ? WHERE id = ?;");
    update.bind(1, status);
    if (result) {
        update.bind(2, result->zonesSource).bind(3, sliceId);
    } else {
        update.bind(2, sliceId);
    }
    bool stored = update.step() == SQLITE_DONE && sqlite3_changes(db_) == 1;
    if (stored && result) {
        Statement upsert(db_,
                         "INSERT OR REPLACE INTO transforms (slice_id, to_previous, provenance, "
                         "score, needs_review, updated_ns) VALUES (?, ?, ?, ?, ?, ?);");
        upsert.bind(1, sliceId).bind(2, result->toPreviousJson).bind(3, result->provenance);
        upsert.bind(4, result->score).bind(5, std::int64_t{result->needsReview ? 1 : 0});
        upsert.bind(
            6, static_cast<std::int64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                             std::chrono::system_clock::now().time_since_epoch())
                                             .count()));
        stored = upsert.step() == SQLITE_DONE;
        const std::string processing = processingJson(result->linksProcessing);
        for (std::size_t i = 0; stored && i < result->links.size(); ++i) {
            const RegistrationLink& link = result->links[i];
            Statement insert(db_,
                             "INSERT OR REPLACE INTO registrations (moving_id, reference_id, "
                             "processing, transform) VALUES (?, ?, ?, ?);");
            insert.bind(1, link.movingId).bind(2, link.referenceId).bind(3, processing);
            insert.bind(4, link.transformJson);
            stored = insert.step() == SQLITE_DONE;
        }
    }
    if (!stored) {
        const std::string message = catalogMessage(db_);
        const ErrorCode code =
            catalogErrorCode(db_) == ErrorCode::NoSpace ? ErrorCode::NoSpace : ErrorCode::NotFound;
        exec(db_, "ROLLBACK;", "rollback");
        return fail(code, "slice id {}: cannot record processing: {}", sliceId, message);
    }
    return exec(db_, "COMMIT;", "commit");
}

Result<std::vector<RegistrationLink>> SliceStore::registrations(
    std::int64_t session, const ProcessingParameters& processing) const {
    const auto [lock, db] = reading();
    Statement s(db,
                "SELECT r.moving_id, r.reference_id, r.transform FROM registrations r JOIN slices "
                "m ON m.id = r.moving_id WHERE m.session_id = ? AND r.processing = ?;");
    s.bind(1, session).bind(2, processingJson(processing));
    std::vector<RegistrationLink> links;
    int rc = 0;
    while ((rc = s.step()) == SQLITE_ROW) {
        links.push_back({s.integer(0), s.integer(1), s.text(2)});
    }
    if (rc != SQLITE_DONE) {
        return fail(catalogErrorCode(db), "session {}: cannot read registrations: {}", session,
                    catalogMessage(db));
    }
    return links;
}

Result<Frame> SliceStore::readSlicePixels(const SliceRecord& slice) const {
    auto image = pipeline::readImage(slice.file);
    if (!image) {
        return tl::unexpected(
            image.error().withContext(fmt::format("slice {}", slice.metadata.index)));
    }
    auto frame = Frame::create(pipeline::pixelFormatOf(*image), image->cols, image->rows,
                               slice.metadata.bitDepth);
    if (!frame) {
        return frame;
    }
    image->copyTo(pipeline::viewOf(*frame));
    frame->sequence = slice.metadata.sequence;
    return frame;
}

}  // namespace microvol::daemon
