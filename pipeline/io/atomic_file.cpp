#include "pipeline/io/atomic_file.h"

#include <fcntl.h>
#include <stdio.h>  // renameat2
#include <sys/statvfs.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <system_error>

#include <fmt/format.h>

namespace microvol::pipeline {

namespace {

// Opens `path` read-only and applies `call` (fsync or syncfs) to it.
Status syncWith(const std::filesystem::path& path, int (*call)(int), std::string_view name) {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
        return fail(ErrorCode::Io, "{}: cannot open for {}: {}", path.string(), name,
                    std::generic_category().message(errno));
    }
    const int rc = call(fd);
    const int savedErrno = errno;
    ::close(fd);
    if (rc != 0) {
        return tl::unexpected(
            writeFailure(path, fmt::format("{}: {} failed: {}", path.string(), name,
                                           std::generic_category().message(savedErrno))));
    }
    return {};
}

Status syncPath(const std::filesystem::path& path) {
    return syncWith(path, ::fsync, "fsync");
}

std::filesystem::path directoryOf(const std::filesystem::path& path) {
    return path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
}

// A suffix no other process can guess: the pid keeps processes apart, the random part makes the
// name unpredictable (an attacker cannot plant a symlink under it in advance).
std::string uniqueSuffix() {
    static std::atomic<std::uint64_t> counter{0};
    thread_local std::mt19937_64 random{std::random_device{}()};
    return fmt::format("{}.{}.{:016x}", ::getpid(), counter++, random());
}

}  // namespace

Result<std::filesystem::path> tempPathFor(const std::filesystem::path& path, mode_t mode) {
    const auto dir = directoryOf(path);
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) {
        return fail(ErrorCode::Io, "{}: directory {} does not exist", path.string(), dir.string());
    }
    for (int attempt = 0; attempt < 8; ++attempt) {
        auto temp = dir / fmt::format(".{}.tmp{}", path.filename().string(), uniqueSuffix());
        const int fd =
            ::open(temp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode);
        if (fd >= 0) {
            ::close(fd);
            return temp;
        }
        if (errno != EEXIST) {
            return tl::unexpected(writeFailure(
                path, fmt::format("{}: cannot create a temporary file: {}", path.string(),
                                  std::generic_category().message(errno))));
        }
    }
    return fail(ErrorCode::Io, "{}: no free temporary name", path.string());
}

Status installDirectory(const std::filesystem::path& fresh, const std::filesystem::path& target,
                        bool replace) {
    std::error_code ec;
    const bool exists = std::filesystem::exists(std::filesystem::symlink_status(target, ec));
    if (!exists || !replace) {
        if (::renameat2(AT_FDCWD, fresh.c_str(), AT_FDCWD, target.c_str(), RENAME_NOREPLACE) != 0) {
            const int error = errno;
            return fail(error == EEXIST ? ErrorCode::AlreadyExists : ErrorCode::Io,
                        "{}: cannot move into place: {}", target.string(),
                        std::generic_category().message(error));
        }
        return syncPath(directoryOf(target));
    }
    if (::renameat2(AT_FDCWD, fresh.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) != 0) {
        return fail(ErrorCode::Io, "{}: cannot swap in the new tree: {}", target.string(),
                    std::generic_category().message(errno));
    }
    std::filesystem::remove_all(fresh, ec);  // the old tree
    return syncPath(directoryOf(target));
}

bool isTemporaryName(std::string_view name, std::string_view target) {
    if (!name.starts_with('.')) {
        return false;
    }
    if (target.empty()) {
        return name.find(".tmp") != std::string_view::npos;
    }
    name.remove_prefix(1);
    return name.starts_with(target) && name.substr(target.size()).starts_with(".tmp");
}

Result<std::filesystem::path> tempDirectoryFor(const std::filesystem::path& path) {
    const auto dir = directoryOf(path);
    std::string pattern = (dir / fmt::format(".{}.tmpXXXXXX", path.filename().string())).string();
    if (::mkdtemp(pattern.data()) == nullptr) {
        return fail(ErrorCode::Io, "{}: cannot create a temporary directory: {}", path.string(),
                    std::generic_category().message(errno));
    }
    return std::filesystem::path(pattern);
}

Status commitFile(const std::filesystem::path& temp, const std::filesystem::path& path) {
    std::error_code ec;
    if (auto ok = syncPath(temp); !ok) {
        std::filesystem::remove(temp, ec);
        return ok;
    }
    std::filesystem::rename(temp, path, ec);
    if (ec) {
        std::filesystem::remove(temp, ec);
        return fail(ErrorCode::Io, "{}: cannot move into place: {}", path.string(), ec.message());
    }
    return syncPath(directoryOf(path));
}

namespace {

// The bytes in the temporary file beside `path`; its name, or why not.
Result<std::filesystem::path> writeTemporary(const std::filesystem::path& path,
                                             std::string_view bytes, mode_t mode) {
    auto temp = tempPathFor(path, mode);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    std::ofstream out(*temp, std::ios::binary | std::ios::trunc);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) {
        // Judged before the partial file goes: its removal frees the space that ran out.
        const Error error = writeFailure(path, fmt::format("{}: cannot write", path.string()));
        std::error_code ignored;
        std::filesystem::remove(*temp, ignored);
        return tl::unexpected(error);
    }
    return *temp;
}

}  // namespace

Status writeTextFile(const std::filesystem::path& path, std::string_view text, mode_t mode) {
    auto temp = writeTemporary(path, text, mode);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    return commitFile(*temp, path);
}

Status writeFileUnsynced(const std::filesystem::path& path, std::string_view bytes) {
    auto temp = writeTemporary(path, bytes, kOrdinaryFile);
    if (!temp) {
        return tl::unexpected(temp.error());
    }
    std::error_code ec;
    std::filesystem::rename(*temp, path, ec);
    if (ec) {
        const std::string reason = ec.message();
        std::filesystem::remove(*temp, ec);
        return fail(ErrorCode::Io, "{}: cannot move into place: {}", path.string(), reason);
    }
    return {};
}

Status syncFileSystem(const std::filesystem::path& path) {
    return syncWith(path, ::syncfs, "syncfs");
}

Error writeFailure(const std::filesystem::path& path, const std::string& message) {
    // Full: less than a block group's worth left for unprivileged writers (64 KiB).
    constexpr unsigned long long kFull = 64u << 10;
    const auto dir = std::filesystem::is_directory(path) ? path : directoryOf(path);
    struct statvfs fs {};
    if (::statvfs(dir.c_str(), &fs) == 0) {
        const unsigned long long free = static_cast<unsigned long long>(fs.f_bavail) *
                                        static_cast<unsigned long long>(fs.f_frsize);
        if (free < kFull) {
            return Error(ErrorCode::NoSpace,
                         fmt::format("{}: no space left on the device holding {} ({} bytes free)",
                                     message, dir.string(), free));
        }
    }
    return Error(ErrorCode::Io, message);
}

}  // namespace microvol::pipeline
