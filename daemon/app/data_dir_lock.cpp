#include "daemon/app/data_dir_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <string>
#include <system_error>

#include <fmt/core.h>

namespace microvol::daemon {

namespace {

std::string errnoText(int error) {
    return std::generic_category().message(error);
}

}  // namespace

Result<DataDirLock> DataDirLock::acquire(const std::filesystem::path& dataDir) {
    std::error_code ec;
    std::filesystem::create_directories(dataDir, ec);
    if (ec) {
        return fail(ErrorCode::Io, "data directory {}: cannot create: {}", dataDir.string(),
                    ec.message());
    }
    const std::filesystem::path file = dataDir / "microvold.lock";
    const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0600);
    if (fd < 0) {
        return fail(ErrorCode::Io, "{}: cannot open: {}", file.string(), errnoText(errno));
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
        const int error = errno;
        char holder[32] = {};
        const ssize_t n = ::pread(fd, holder, sizeof holder - 1, 0);
        ::close(fd);
        if (error == EWOULDBLOCK) {
            std::string pid = n > 0 ? std::string(holder, static_cast<std::size_t>(n)) : "";
            pid.erase(pid.find_last_not_of(" \n") + 1);
            return fail(ErrorCode::FailedPrecondition,
                        "data directory {} is in use by another microvold{}", dataDir.string(),
                        pid.empty() ? "" : " (pid " + pid + ")");
        }
        return fail(ErrorCode::Io, "{}: cannot lock: {}", file.string(), errnoText(error));
    }
    const std::string pid = fmt::format("{}\n", ::getpid());
    if (::ftruncate(fd, 0) != 0 ||
        ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
        const int error = errno;
        ::close(fd);
        return fail(ErrorCode::Io, "{}: cannot write the pid: {}", file.string(), errnoText(error));
    }
    return DataDirLock(fd);
}

DataDirLock::~DataDirLock() {
    if (fd_ >= 0) {
        ::close(fd_);  // releases the lock; the file stays (removing it would race a successor)
    }
}

}  // namespace microvol::daemon
