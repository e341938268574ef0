#include "pipeline/io/section_file.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <optional>

#include <fmt/core.h>

#include "pipeline/io/image_file.h"
#include "pipeline/io/image_integrity.h"
#include "pipeline/io/whole_slide.h"

namespace microvol::pipeline {

namespace {

SectionImage fromSlide(SlideSection slide) {
    const SlideInfo& info = slide.info;
    std::string origin = fmt::format("{} slide", info.vendor.empty() ? "whole" : info.vendor);
    if (info.objective > 0) {
        origin += fmt::format(", {:g}x objective", info.objective);
    }
    if (info.hasPixelSize()) {
        origin += fmt::format(", scanned at {:.4g} µm/px", info.pixelWidthUm);
    }
    origin += fmt::format(", level {} of {}", slide.level, info.levels.size());
    return SectionImage{std::move(slide.image), slide.pixelSizeUm, std::move(origin)};
}

// The section of `path` when it is a whole slide (read at `pixelSizeUm`); nullopt otherwise.
std::optional<Result<SectionImage>> slideSection(const std::filesystem::path& path,
                                                 double pixelSizeUm, const std::string& name) {
    auto slide = readIfWholeSlide(path, pixelSizeUm, name);
    if (!slide) {
        return std::nullopt;
    }
    if (!*slide) {
        return Result<SectionImage>(tl::unexpected(slide->error()));
    }
    return Result<SectionImage>(fromSlide(std::move(**slide)));
}

// An upload held in an anonymous memory file, so that OpenSlide, which reads only named
// files, can open it by its /proc path without the bytes touching a disk.
class MemoryFile {
  public:
    static Result<MemoryFile> hold(std::string_view bytes, const std::string& name) {
        MemoryFile file(memfd_create("microvol-upload", MFD_CLOEXEC));
        if (file.fd_ < 0) {
            return fail(ErrorCode::ResourceExhausted, "{}: cannot hold the upload: {}", name,
                        std::strerror(errno));
        }
        for (std::size_t done = 0; done < bytes.size();) {
            const ssize_t n = ::write(file.fd_, bytes.data() + done, bytes.size() - done);
            if (n < 0 && errno == EINTR) {
                continue;
            }
            if (n <= 0) {
                return fail(ErrorCode::ResourceExhausted, "{}: cannot hold the upload: {}", name,
                            std::strerror(errno));
            }
            done += static_cast<std::size_t>(n);
        }
        return file;
    }
    MemoryFile(MemoryFile&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}
    MemoryFile& operator=(MemoryFile&&) = delete;
    ~MemoryFile() {
        if (fd_ >= 0) {
            ::close(fd_);
        }
    }
    std::filesystem::path path() const { return fmt::format("/proc/self/fd/{}", fd_); }

  private:
    explicit MemoryFile(int fd) : fd_(fd) {}
    int fd_;
};

}  // namespace

Result<SectionImage> readSection(const std::filesystem::path& path, int page, double pixelSizeUm) {
    if (auto slide = slideSection(path, pixelSizeUm, path.string())) {
        return std::move(*slide);
    }
    auto image = readImage(path, page);
    if (!image) {
        return tl::unexpected(image.error());
    }
    return SectionImage{std::move(*image), 0, {}};
}

Result<SectionImage> decodeSection(std::string_view bytes, const std::string& name,
                                   double pixelSizeUm) {
    if (sniffFormat(bytes) == EncodedFormat::Tiff) {
        auto file = MemoryFile::hold(bytes, name);
        if (!file) {
            return tl::unexpected(file.error());
        }
        if (auto slide = slideSection(file->path(), pixelSizeUm, name)) {
            return std::move(*slide);
        }
    }
    auto image = decodeImage(bytes, name);
    if (!image) {
        return tl::unexpected(image.error());
    }
    return SectionImage{std::move(*image), 0, {}};
}

Result<int> countSections(const std::filesystem::path& path) {
    if (isWholeSlide(path)) {
        return 1;
    }
    return countPages(path);
}

}  // namespace microvol::pipeline
