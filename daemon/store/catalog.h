#pragma once

// The slice store's SQLite helpers (internal to microvol_store): a prepared statement that
// finalises itself, and how a catalog failure becomes an Error — a full disk NoSpace (the
// daemon answers RESOURCE_EXHAUSTED, processing retries once space returns), anything else Io,
// in words that name the full device.

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>

#include "pipeline/core/error.h"

namespace microvol::daemon {

// A prepared statement that finalises itself.
class Statement {
  public:
    Statement(sqlite3* db, const char* sql) { sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr); }
    ~Statement() { sqlite3_finalize(stmt_); }
    Statement(const Statement&) = delete;
    Statement& operator=(const Statement&) = delete;
    bool ok() const { return stmt_ != nullptr; }
    Statement& bind(int i, std::int64_t v) {
        sqlite3_bind_int64(stmt_, i, v);
        return *this;
    }
    Statement& bind(int i, double v) {
        sqlite3_bind_double(stmt_, i, v);
        return *this;
    }
    Statement& bind(int i, const std::string& v) {
        sqlite3_bind_text(stmt_, i, v.c_str(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    Statement& bindBlob(int i, const std::string& v) {
        sqlite3_bind_blob(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT);
        return *this;
    }
    int step() { return sqlite3_step(stmt_); }
    std::int64_t integer(int column) const { return sqlite3_column_int64(stmt_, column); }
    double real(int column) const { return sqlite3_column_double(stmt_, column); }
    std::string blob(int column) const {
        const auto* data = static_cast<const char*>(sqlite3_column_blob(stmt_, column));
        return data != nullptr
                   ? std::string(data,
                                 static_cast<std::size_t>(sqlite3_column_bytes(stmt_, column)))
                   : std::string();
    }
    std::string text(int column) const {
        const auto* t = sqlite3_column_text(stmt_, column);
        return t != nullptr ? reinterpret_cast<const char*>(t) : "";
    }

  private:
    sqlite3_stmt* stmt_ = nullptr;
};

ErrorCode catalogErrorCode(sqlite3* db);
// SQLite's words for the last failure (or `text`), a full disk said as the image writers say it.
std::string catalogMessage(sqlite3* db, const char* text = nullptr);
// Runs `sql` (statements without results); errors name `what`.
Status exec(sqlite3* db, const char* sql, std::string_view what);

}  // namespace microvol::daemon
