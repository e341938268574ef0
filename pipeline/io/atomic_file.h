#pragma once

// Files that appear complete or not at all: write to tempPathFor(path), then commitFile moves it
// into place. A crash leaves at most a hidden temporary file, never a half-written target.
// Temporary files are created by tempPathFor itself, exclusively (O_CREAT | O_EXCL |
// O_NOFOLLOW) under a name no other process can predict, so a file or symlink planted beside the
// target is never written through; the rename then replaces the target itself (a symlink at the
// target is replaced, not followed).

#include <sys/types.h>

#include <filesystem>
#include <string>
#include <string_view>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

// Permissions of a new file before the umask: 0666 (the umask decides) for ordinary outputs,
// 0600 for secrets (tokens), whatever the umask.
inline constexpr mode_t kOrdinaryFile = 0666;
inline constexpr mode_t kPrivateFile = 0600;

// A new, empty hidden file beside `path` (same directory, so the rename is atomic) with `mode`,
// for the caller to write by name (OpenImageIO and OpenCV write to names). Fails with Io when the
// directory does not exist or the file cannot be created.
Result<std::filesystem::path> tempPathFor(const std::filesystem::path& path,
                                          mode_t mode = kOrdinaryFile);

// A new, empty hidden directory beside `path` (mkdtemp: exclusive, unpredictable name), for a
// directory tree (an OME-Zarr store) that is renamed into place once complete.
Result<std::filesystem::path> tempDirectoryFor(const std::filesystem::path& path);

// Puts the complete directory tree `fresh` at `target`. Without `replace`, `target` must not
// exist (AlreadyExists; nothing is overwritten). With it, an existing `target` is exchanged with
// `fresh` in one step (renameat2 RENAME_EXCHANGE: at every moment `target` is one complete tree)
// and the old tree, now at `fresh`, is removed. `fresh` and `target` share a file system.
Status installDirectory(const std::filesystem::path& fresh, const std::filesystem::path& target,
                        bool replace);

// Whether `name` (a file name, no directory) is one tempPathFor or tempDirectoryFor makes: for
// any target, or, given `target`, for that one. What a crash leaves of unfinished writes.
bool isTemporaryName(std::string_view name, std::string_view target = {});

// fsync the temporary file, rename it over `path`, fsync the directory. On failure the
// temporary file is removed.
Status commitFile(const std::filesystem::path& temp, const std::filesystem::path& path);

// Writes a whole file, text or bytes, atomically (temporary file, fsync, rename).
Status writeTextFile(const std::filesystem::path& path, std::string_view text,
                     mode_t mode = kOrdinaryFile);

// Like writeTextFile without the fsyncs: readers see the whole file or none, but it may not be
// on disk yet. For many small files that syncFileSystem then makes durable at once.
Status writeFileUnsynced(const std::filesystem::path& path, std::string_view bytes);
// syncfs(2) on the file system holding `path`: everything written there reaches the disk.
Status syncFileSystem(const std::filesystem::path& path);

// The error for a write at `path` that failed with `message`: NoSpace ("... : no space
// left on the device holding DIR (N bytes free)") when that file system is full — what a caller
// can act on, and what the daemon answers as RESOURCE_EXHAUSTED — else Io.
Error writeFailure(const std::filesystem::path& path, const std::string& message);

}  // namespace microvol::pipeline
