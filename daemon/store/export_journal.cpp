#include "daemon/store/export_journal.h"

#include <unistd.h>

#include <fstream>
#include <system_error>

#include <fmt/format.h>

#include "pipeline/io/atomic_file.h"

namespace microvol::daemon {

namespace fs = std::filesystem;

namespace {

// What the export of `store` itself made: scratch directories beside the store, and temporary
// files of unfinished chunk writes inside it. Symbolic links are never followed.
void removeDebrisOf(const fs::path& store, std::vector<fs::path>& removed) {
    std::error_code ec;
    const std::string name = store.filename().string();
    for (auto it = fs::directory_iterator(store.parent_path(), ec); !ec && it != fs::end(it);
         it.increment(ec)) {
        if (pipeline::isTemporaryName(it->path().filename().string(), name)) {
            std::error_code removeError;
            fs::remove_all(it->path(), removeError);
            removed.push_back(it->path());
        }
    }
    if (fs::is_symlink(store, ec) || !fs::is_directory(store, ec)) {
        return;
    }
    for (auto it = fs::recursive_directory_iterator(store, ec); !ec && it != fs::end(it);
         it.increment(ec)) {
        if (it->is_regular_file() && pipeline::isTemporaryName(it->path().filename().string())) {
            std::error_code removeError;
            fs::remove(it->path(), removeError);
            removed.push_back(it->path());
        }
    }
}

}  // namespace

ExportJournal::ExportJournal(fs::path dataDir)
    : dataDir_(std::move(dataDir)), records_(dataDir_ / "journal" / "exports") {}

ExportJournal::Entry::~Entry() {
    std::error_code ec;
    fs::remove(record_, ec);
}

Result<fs::path> ExportJournal::scratchDirectory() const {
    const fs::path dir = dataDir_ / "tmp";
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) {
        return fail(ErrorCode::Io, "{}: cannot create: {}", dir.string(), ec.message());
    }
    return dir;
}

Result<std::unique_ptr<ExportJournal::Entry>> ExportJournal::begin(const fs::path& store) {
    std::error_code ec;
    fs::create_directories(records_, ec);
    if (ec) {
        return fail(ErrorCode::Io, "{}: cannot create: {}", records_.string(), ec.message());
    }
    const fs::path record = records_ / fmt::format("{}-{}.path", ::getpid(), ++counter_);
    if (auto ok = pipeline::writeTextFile(record, store.string() + "\n"); !ok) {
        return tl::unexpected(ok.error().withContext("export journal"));
    }
    return std::make_unique<Entry>(record);
}

Result<std::vector<fs::path>> ExportJournal::recover() const {
    std::vector<fs::path> removed;
    std::error_code ec;
    if (fs::is_directory(records_, ec)) {
        for (auto it = fs::directory_iterator(records_, ec); !ec && it != fs::end(it);
             it.increment(ec)) {
            if (pipeline::isTemporaryName(it->path().filename().string())) {
                fs::remove(it->path(), ec);  // a record whose write never finished: no export
                continue;                    // started from it
            }
            std::ifstream in(it->path());
            std::string line;
            std::getline(in, line);
            const fs::path store = line;
            if (in && store.is_absolute() && store.has_filename()) {
                removeDebrisOf(store, removed);
            }
            std::error_code removeError;
            fs::remove(it->path(), removeError);
        }
        if (ec) {
            return fail(ErrorCode::Io, "{}: cannot read the export journal: {}", records_.string(),
                        ec.message());
        }
    }
    const fs::path scratch = dataDir_ / "tmp";
    for (auto it = fs::directory_iterator(scratch, ec); !ec && it != fs::end(it);
         it.increment(ec)) {
        std::error_code removeError;
        fs::remove_all(it->path(), removeError);
        removed.push_back(it->path());
    }
    return removed;
}

}  // namespace microvol::daemon
