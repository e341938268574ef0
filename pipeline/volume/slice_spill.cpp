#include "pipeline/volume/slice_spill.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <string>
#include <system_error>
#include <utility>

#include <fmt/format.h>

#include "pipeline/io/atomic_file.h"

namespace microvol::pipeline {

namespace {

std::string lastError() {
    return std::generic_category().message(errno);
}

// An unnamed read-write file in `directory`, or -1 with errno set.
int openUnnamed(const std::filesystem::path& directory) {
    const int fd = ::open(directory.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
    if (fd >= 0 || (errno != EOPNOTSUPP && errno != EISDIR)) {
        return fd;
    }
    // No O_TMPFILE on this file system: a file made exclusively and unlinked at once.
    std::string name = (directory / ".microvol-spill.XXXXXX").string();
    const int named = ::mkostemp(name.data(), O_CLOEXEC);
    if (named >= 0) {
        ::unlink(name.c_str());
    }
    return named;
}

std::uint64_t bytesOf(int rows, int cols, int type) {
    return static_cast<std::uint64_t>(rows) * static_cast<std::uint64_t>(cols) *
           static_cast<std::uint64_t>(CV_ELEM_SIZE(type));
}

}  // namespace

Result<SliceSpill> SliceSpill::create(const std::filesystem::path& directory) {
    const int fd = openUnnamed(directory);
    if (fd < 0) {
        return fail(ErrorCode::Io, "{}: cannot make a file to set slices aside in: {}",
                    directory.string(), lastError());
    }
    return SliceSpill(fd, directory);
}

SliceSpill::SliceSpill(int fd, std::filesystem::path directory)
    : fd_(fd), directory_(std::move(directory)) {}

SliceSpill::SliceSpill(SliceSpill&& other) noexcept
    : fd_(std::exchange(other.fd_, -1)),
      directory_(std::move(other.directory_)),
      end_(other.end_),
      bytesHeld_(other.bytesHeld_),
      index_(std::move(other.index_)) {}

SliceSpill& SliceSpill::operator=(SliceSpill&& other) noexcept {
    if (this != &other) {
        if (fd_ >= 0) {
            ::close(fd_);
        }
        fd_ = std::exchange(other.fd_, -1);
        directory_ = std::move(other.directory_);
        end_ = other.end_;
        bytesHeld_ = other.bytesHeld_;
        index_ = std::move(other.index_);
    }
    return *this;
}

SliceSpill::~SliceSpill() {
    if (fd_ >= 0) {
        ::close(fd_);  // unnamed: its space goes back now
    }
}

Status SliceSpill::put(std::size_t key, const StackSlice& slice) {
    if (holds(key)) {
        return fail(ErrorCode::AlreadyExists, "slice {}: already set aside", key);
    }
    Entry entry;
    const std::uint64_t end = end_;
    const std::uint64_t held = bytesHeld_;
    for (auto [plane, out] : {std::pair{&slice.image, &entry.image},
                              {&slice.nuclei, &entry.nuclei},
                              {&slice.zones, &entry.zones}}) {
        auto written = write(*plane);
        if (!written) {  // the planes already written go again: the spill is as it was
            end_ = end;
            bytesHeld_ = held;
            (void)::ftruncate(fd_, static_cast<off_t>(end));
            return tl::unexpected(written.error().withContext(fmt::format("slice {}", key)));
        }
        *out = *written;
    }
    index_.emplace(key, entry);
    return {};
}

Result<SliceSpill::Plane> SliceSpill::write(const cv::Mat& plane) {
    if (plane.empty()) {
        return Plane{};
    }
    const Plane where{end_, plane.rows, plane.cols, plane.type()};
    // Row by row where the plane is a view into a larger image; whole where it is continuous.
    const std::size_t rowBytes = static_cast<std::size_t>(plane.cols) * plane.elemSize();
    const int pieces = plane.isContinuous() ? 1 : plane.rows;
    const std::size_t pieceBytes = plane.isContinuous() ? rowBytes * plane.rows : rowBytes;
    std::uint64_t offset = end_;
    for (int r = 0; r < pieces; ++r) {
        const auto* bytes = reinterpret_cast<const char*>(plane.ptr(r));
        for (std::size_t done = 0; done < pieceBytes;) {
            const ssize_t n =
                ::pwrite(fd_, bytes + done, pieceBytes - done, static_cast<off_t>(offset + done));
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n <= 0) {
                const std::string why = n < 0 ? lastError() : "nothing written";
                return tl::unexpected(writeFailure(
                    directory_,
                    fmt::format("{}: cannot set a slice aside: {}", directory_.string(), why)));
            }
            done += static_cast<std::size_t>(n);
        }
        offset += pieceBytes;
    }
    end_ = offset;
    bytesHeld_ += offset - where.offset;
    return where;
}

Result<cv::Mat> SliceSpill::read(const Plane& plane) const {
    if (plane.rows == 0) {
        return cv::Mat();
    }
    cv::Mat out(plane.rows, plane.cols, plane.type);
    const std::uint64_t total = bytesOf(plane.rows, plane.cols, plane.type);
    auto* bytes = reinterpret_cast<char*>(out.data);
    for (std::uint64_t done = 0; done < total;) {
        const ssize_t n =
            ::pread(fd_, bytes + done, total - done, static_cast<off_t>(plane.offset + done));
        if (n < 0 && errno == EINTR) {
            continue;
        }
        if (n <= 0) {
            return fail(n < 0 ? ErrorCode::Io : ErrorCode::DataLoss,
                        "{}: a slice set aside cannot be read back ({} of {} bytes): {}",
                        directory_.string(), done, total, n < 0 ? lastError() : "end of file");
        }
        done += static_cast<std::uint64_t>(n);
    }
    return out;
}

std::uint64_t SliceSpill::bytesOnDisk() const {
    struct stat info {};
    if (::fstat(fd_, &info) != 0) {
        return 0;
    }
    return static_cast<std::uint64_t>(info.st_blocks) * 512;  // st_blocks: 512-byte units
}

void SliceSpill::giveBack(const Plane& plane) {
    if (plane.rows == 0) {
        return;
    }
    const std::uint64_t bytes = bytesOf(plane.rows, plane.cols, plane.type);
    bytesHeld_ -= bytes;
    // Best effort, the space only: a file system without hole punching keeps it until the end.
    (void)::fallocate(fd_, FALLOC_FL_PUNCH_HOLE | FALLOC_FL_KEEP_SIZE,
                      static_cast<off_t>(plane.offset), static_cast<off_t>(bytes));
}

Result<StackSlice> SliceSpill::take(std::size_t key) {
    const auto found = index_.find(key);
    if (found == index_.end()) {
        return fail(ErrorCode::NotFound, "slice {}: not set aside", key);
    }
    const Entry entry = found->second;
    StackSlice slice;
    for (auto [plane, out] : {std::pair{&entry.image, &slice.image},
                              {&entry.nuclei, &slice.nuclei},
                              {&entry.zones, &slice.zones}}) {
        auto read = this->read(*plane);
        if (!read) {
            return tl::unexpected(read.error().withContext(fmt::format("slice {}", key)));
        }
        *out = std::move(*read);
    }
    index_.erase(found);
    for (const Plane* plane : {&entry.image, &entry.nuclei, &entry.zones}) {
        giveBack(*plane);
    }
    if (index_.empty() && ::ftruncate(fd_, 0) == 0) {
        end_ = 0;  // nothing held: the next slice starts the file again
    }
    return slice;
}

}  // namespace microvol::pipeline
