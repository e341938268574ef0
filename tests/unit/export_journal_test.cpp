// The export journal: what a daemon that died in the middle of exports leaves is cleaned up at
// the next start, and nothing else is touched.

#include "daemon/store/export_journal.h"

#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include <gtest/gtest.h>

#include "pipeline/io/atomic_file.h"
#include "tests/support/scratch.h"

namespace microvol::daemon {
namespace {

namespace fs = std::filesystem;

// Purpose: a process killed while it exports leaves a scratch directory beside its store, a
// temporary chunk file inside it and a streamed export in tmp/; recover() removes exactly those
// and keeps the store, its chunks, another store's lookalike names and the user's files. Example
// failure: a rebuild directory of a dead export piling up at every crash, or a recovery that
// deletes a store (or a file) the export did not make.
TEST(ExportJournal, RecoveryRemovesWhatADeadExportLeftAndNothingElse) {
    testing::ScratchDir dir("microvol-journal");
    const fs::path data = dir.path() / "data";
    const fs::path exports = dir.path() / "exports";
    fs::create_directories(data);
    fs::create_directories(exports / "live.zarr" / "0");
    std::ofstream(exports / "live.zarr" / ".zgroup") << "{}";
    std::ofstream(exports / "live.zarr" / "0" / "0.0.0") << "chunk";
    std::ofstream(exports / "notes.txt") << "the user's";
    fs::create_directories(exports / ".other.zarr.tmpABCDEF");  // another store's name
    const pid_t child = ::fork();
    if (child == 0) {
        ExportJournal journal(data);
        auto entry = journal.begin(exports / "live.zarr");
        auto scratch = pipeline::tempDirectoryFor(exports / "live.zarr");
        auto chunk = pipeline::tempPathFor(exports / "live.zarr" / "0" / "0.0.1");
        auto streamed = journal.scratchDirectory();
        if (!entry || !scratch || !chunk || !streamed) {
            ::_exit(1);
        }
        std::ofstream(*scratch / "half-written") << "x";
        std::ofstream(*streamed / "session-1-v3.ome.tif") << "x";
        ::_exit(0);  // no destructor runs, nothing is cleaned up: as under SIGKILL
    }
    int status = 0;
    ASSERT_EQ(::waitpid(child, &status, 0), child);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    std::size_t hidden = 0;
    for (const auto& e : fs::directory_iterator(exports)) {
        hidden += pipeline::isTemporaryName(e.path().filename().string(), "live.zarr") ? 1 : 0;
    }
    ASSERT_EQ(hidden, 1u);  // the dead export's rebuild directory

    ExportJournal journal(data);
    auto removed = journal.recover();
    ASSERT_TRUE(removed) << removed.error().message();
    EXPECT_EQ(removed->size(), 3u);  // scratch directory, chunk temporary, streamed export
    for (const auto& e : fs::directory_iterator(exports)) {
        EXPECT_FALSE(pipeline::isTemporaryName(e.path().filename().string(), "live.zarr"))
            << e.path();
    }
    for (const auto& e : fs::recursive_directory_iterator(exports / "live.zarr")) {
        EXPECT_FALSE(pipeline::isTemporaryName(e.path().filename().string())) << e.path();
    }
    EXPECT_TRUE(fs::is_regular_file(exports / "live.zarr" / "0" / "0.0.0"));
    EXPECT_TRUE(fs::is_regular_file(exports / "live.zarr" / ".zgroup"));
    EXPECT_TRUE(fs::is_regular_file(exports / "notes.txt"));
    EXPECT_TRUE(fs::is_directory(exports / ".other.zarr.tmpABCDEF"));
    EXPECT_TRUE(fs::is_empty(data / "tmp"));
    EXPECT_TRUE(fs::is_empty(data / "journal" / "exports"));
    // Nothing left to do the second time.
    auto again = journal.recover();
    ASSERT_TRUE(again);
    EXPECT_TRUE(again->empty());
}

// Purpose: an export that ends normally leaves no record behind. Example failure: records that
// accumulate and make every start scan stores long gone.
TEST(ExportJournal, AFinishedExportRemovesItsRecord) {
    testing::ScratchDir dir("microvol-journal");
    ExportJournal journal(dir.path());
    {
        auto entry = journal.begin(dir.path() / "a.zarr");
        ASSERT_TRUE(entry) << entry.error().message();
        EXPECT_FALSE(fs::is_empty(dir.path() / "journal" / "exports"));
    }
    EXPECT_TRUE(fs::is_empty(dir.path() / "journal" / "exports"));
}

}  // namespace
}  // namespace microvol::daemon
