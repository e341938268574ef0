#pragma once

// Files that appear complete or not at all: write to tempPathFor(path), then commitFile moves it
// into place. A crash leaves at most a hidden temporary file, never a half-written target.

#include <filesystem>
#include <string_view>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

// A hidden temporary name beside `path` (same directory, so the rename is atomic). Fails with Io
// when the directory does not exist.
Result<std::filesystem::path> tempPathFor(const std::filesystem::path& path);

// fsync the temporary file, rename it over `path`, fsync the directory. On failure the
// temporary file is removed.
Status commitFile(const std::filesystem::path& temp, const std::filesystem::path& path);

// Writes a whole file, text or bytes, atomically (temporary file, fsync, rename).
Status writeTextFile(const std::filesystem::path& path, std::string_view text);

// Like writeTextFile without the fsyncs: readers see the whole file or none, but it may not be
// on disk yet. For many small files that syncFileSystem then makes durable at once.
Status writeFileUnsynced(const std::filesystem::path& path, std::string_view bytes);
// syncfs(2) on the file system holding `path`: everything written there reaches the disk.
Status syncFileSystem(const std::filesystem::path& path);

}  // namespace microvol::pipeline
