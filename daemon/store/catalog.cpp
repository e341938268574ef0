#include "daemon/store/catalog.h"

#include <filesystem>

#include <fmt/format.h>

namespace microvol::daemon {

// A full disk is NoSpace (the daemon answers RESOURCE_EXHAUSTED; processing retries once space
// returns), any other catalog failure Io.
ErrorCode catalogErrorCode(sqlite3* db) {
    return sqlite3_errcode(db) == SQLITE_FULL ? ErrorCode::NoSpace : ErrorCode::Io;
}

// SQLite's words for the last failure, a full disk said as the image writers say it.
std::string catalogMessage(sqlite3* db, const char* text) {
    const std::string words = text != nullptr ? text : sqlite3_errmsg(db);
    if (sqlite3_errcode(db) != SQLITE_FULL) {
        return words;
    }
    const char* file = sqlite3_db_filename(db, "main");
    return fmt::format(
        "no space left on the device holding {} ({})",
        file != nullptr ? std::filesystem::path(file).parent_path().string() : "the catalog",
        words);
}

Status exec(sqlite3* db, const char* sql, std::string_view what) {
    char* message = nullptr;
    if (sqlite3_exec(db, sql, nullptr, nullptr, &message) != SQLITE_OK) {
        const std::string text = catalogMessage(db, message);
        sqlite3_free(message);
        return fail(catalogErrorCode(db), "catalog: {}: {}", what, text);
    }
    return {};
}

}  // namespace microvol::daemon
