#include "daemon/web/zarr_files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>

#include "pipeline/io/atomic_file.h"

namespace microvol::daemon {

namespace {

constexpr off_t kMaxFileBytes = off_t{256} << 20;

Error notServed(const std::filesystem::path& path) {
    return Error{ErrorCode::NotFound,
                 "no OME-Zarr store file '" + path.string() + "' beneath the export roots"};
}

}  // namespace

Result<std::string> readZarrFile(const PathRoots& roots, const std::filesystem::path& hostPath) {
    auto resolved = roots.resolve(hostPath, "store file");
    if (!resolved) {
        return tl::unexpected(notServed(hostPath));
    }
    bool inStore = false;
    for (const auto& part : *resolved) {
        const std::string name = part.string();
        inStore = inStore || (name.size() > 5 && name.ends_with(".zarr"));
        if (pipeline::isTemporaryName(name)) {
            return tl::unexpected(notServed(hostPath));
        }
    }
    if (!inStore || resolved->filename().string().ends_with(".zarr")) {
        return tl::unexpected(notServed(hostPath));
    }
    const int fd = ::open(resolved->c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) {
        return tl::unexpected(notServed(hostPath));
    }
    struct stat info {};
    if (::fstat(fd, &info) != 0 || !S_ISREG(info.st_mode) || info.st_size > kMaxFileBytes) {
        ::close(fd);
        return tl::unexpected(notServed(hostPath));
    }
    std::string bytes(static_cast<std::size_t>(info.st_size), '\0');
    std::size_t done = 0;
    while (done < bytes.size()) {
        const ssize_t n = ::read(fd, bytes.data() + done, bytes.size() - done);
        if (n <= 0) {
            ::close(fd);
            return fail(ErrorCode::Io, "store file '{}': read failed", hostPath.string());
        }
        done += static_cast<std::size_t>(n);
    }
    ::close(fd);
    return bytes;
}

std::string_view zarrContentType(const std::filesystem::path& file) {
    const std::string name = file.filename().string();
    const bool metadata = name == ".zattrs" || name == ".zarray" || name == ".zgroup" ||
                          name == ".zmetadata" || name == "zarr.json";
    return metadata ? "application/json" : "application/octet-stream";
}

}  // namespace microvol::daemon
