#pragma once

// What the daemon's exports write outside the catalog, and what a crash may leave of it:
//  - <data>/tmp/: streamed exports (Export) written before they are sent; emptied at start.
//  - ExportZarr stores under the export roots. A store appears complete (written beside it in a
//    hidden mkdtemp directory, then moved or exchanged into place, installDirectory), and is
//    updated in place by appends whose unfinished chunk writes are hidden temporary files. Each
//    running export records its store's path in <data>/journal/exports/ before it creates
//    anything, and removes the record when it ends.
// At start, recover() cleans up after a daemon that died: for each record left, the store's
// hidden scratch directories and the temporary files inside it are removed (the store itself is
// complete as of its last version and stays); then the records and <data>/tmp/. Nothing else is
// ever removed: only names the export itself made (pipeline::isTemporaryName for that store).

#include <atomic>
#include <filesystem>
#include <memory>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::daemon {

class ExportJournal {
  public:
    // `dataDir`: the daemon's (locked) data directory.
    explicit ExportJournal(std::filesystem::path dataDir);

    // The directory for the daemon's scratch files (created if missing).
    Result<std::filesystem::path> scratchDirectory() const;

    // One running export's record; destroying it removes the record (the export has ended and
    // removed its own scratch).
    class Entry {
      public:
        explicit Entry(std::filesystem::path record) : record_(std::move(record)) {}
        ~Entry();
        Entry(const Entry&) = delete;
        Entry& operator=(const Entry&) = delete;

      private:
        std::filesystem::path record_;
    };
    // Records that an export will write the store at `store` (absolute). Errors: Io and NoSpace
    // (the record could not be written durably: the export must not start).
    Result<std::unique_ptr<Entry>> begin(const std::filesystem::path& store);

    // Cleans up after a dead daemon (see above); call before any export starts. Returns what it
    // removed, for the log. Errors: Io (the journal cannot be read).
    Result<std::vector<std::filesystem::path>> recover() const;

  private:
    std::filesystem::path dataDir_;
    std::filesystem::path records_;  // <data>/journal/exports
    mutable std::atomic<std::uint64_t> counter_{0};
};

}  // namespace microvol::daemon
