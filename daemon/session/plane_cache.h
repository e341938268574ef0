#pragma once

// A session's placed planes kept on disk (issue 18: a restart within seconds). What a slice
// contributes to the live volume — its planes warped into the first slice's frame — costs a
// decode of its stored TIFF, the 2D chain and a warp to make; a restart made them all again
// although nothing they depend on changed. Each slice's planes, once the stack solve can no
// longer move it, are written here with what they depend on (a key: the program's version, the
// session's processing parameters, the canvas) and the transform that placed them; a rebuild
// whose key matches reads them instead, and keeps them where the solve gives the same transform.
//
// Derived data only: the slice store stays the record. A file is written beside its place and
// renamed (a reader sees it whole or not at all) without fsync, and carries a checksum of its
// contents, so a file a crash or a disk error damaged is found and ignored (the planes are made
// again); a file of another key is ignored likewise and overwritten later. Disabled (reads
// nothing, writes nothing) when made with an empty directory. Thread-safe (no state).
//
// File: "MVPLANES", format version, key, transform (JSON), three planes (image, nuclei, zones:
// rows, cols, OpenCV type, pixels; empty = 0 rows), the XXH3 64-bit hash of everything before it.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "daemon/session/live_stack.h"

namespace microvol::daemon {

// Planes are kept only while the data directory's file system has this much room left: captures
// come first.
inline constexpr std::uintmax_t kPlaneCacheFreeSpace = std::uintmax_t{1} << 30;

class PlaneCache {
  public:
    PlaneCache() = default;
    explicit PlaneCache(std::filesystem::path dir) : dir_(std::move(dir)) {}

    struct Entry {
        PlacedSlice planes;       // full resolution, in the first slice's frame
        std::string toFirstJson;  // the transform that placed them (pipeline::toJson)
    };

    bool enabled() const { return !dir_.empty(); }
    // The entry of slice `sliceId` made under `key`; none when there is none, when it was made
    // under another key, or when it is damaged.
    std::optional<Entry> read(std::int64_t sliceId, const std::string& key) const;
    // Best effort: a failure (a full disk) is logged and leaves no file; nothing is written
    // while less than kPlaneCacheFreeSpace is left.
    void write(std::int64_t sliceId, const std::string& key, const Entry& entry) const;
    // Removes the files of every slice but `kept` (the slices a finished rebuild stacked): those
    // of excluded, failed or removed slices, which no rebuild reads. Best effort, like write.
    void removeAllBut(const std::vector<std::int64_t>& kept) const;
    // The file of slice `sliceId` (for tests).
    std::filesystem::path fileOf(std::int64_t sliceId) const;

  private:
    std::filesystem::path dir_;
};

}  // namespace microvol::daemon
