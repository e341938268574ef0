#pragma once

// One microvold per data directory: an exclusive flock(2) on <data_dir>/microvold.lock, held for
// the daemon's life (the kernel drops it when the process dies, SIGKILL included, so a crash
// never leaves a stale lock). The file holds the holder's pid, for the error a second daemon
// prints. Only the holder touches the store and the socket.

#include <sys/types.h>

#include <filesystem>

#include "pipeline/core/error.h"

namespace microvol::daemon {

class DataDirLock {
  public:
    // Creates the directory if needed (0750 before the umask). Errors: FailedPrecondition
    // ("data directory D is in use by microvold pid N"), Io.
    static Result<DataDirLock> acquire(const std::filesystem::path& dataDir);

    DataDirLock(DataDirLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
    DataDirLock& operator=(DataDirLock&&) = delete;
    DataDirLock(const DataDirLock&) = delete;
    DataDirLock& operator=(const DataDirLock&) = delete;
    ~DataDirLock();

  private:
    explicit DataDirLock(int fd) : fd_(fd) {}
    int fd_ = -1;
};

}  // namespace microvol::daemon
