#include "pipeline/io/image_integrity.h"

#include <tiffio.h>

#include <algorithm>
#include <cstring>
#include <string>

namespace microvol::pipeline {

namespace {

// libtiff over bytes in memory (read-only).
struct MemoryTiff {
    std::string_view bytes;
    toff_t position = 0;
};

tmsize_t readMemory(thandle_t handle, void* buffer, tmsize_t size) {
    auto* m = static_cast<MemoryTiff*>(handle);
    const toff_t available = m->position < m->bytes.size() ? m->bytes.size() - m->position : 0;
    const auto n = static_cast<tmsize_t>(std::min<toff_t>(available, static_cast<toff_t>(size)));
    std::memcpy(buffer, m->bytes.data() + m->position, static_cast<std::size_t>(n));
    m->position += static_cast<toff_t>(n);
    return n;
}
tmsize_t writeNothing(thandle_t, void*, tmsize_t) {
    return 0;
}
toff_t seekMemory(thandle_t handle, toff_t offset, int whence) {
    auto* m = static_cast<MemoryTiff*>(handle);
    const toff_t base = whence == SEEK_CUR ? m->position : whence == SEEK_END ? m->bytes.size() : 0;
    m->position = base + offset;
    return m->position;
}
int closeNothing(thandle_t) {
    return 0;
}
toff_t sizeOfMemory(thandle_t handle) {
    return static_cast<MemoryTiff*>(handle)->bytes.size();
}
int mapNothing(thandle_t, void**, toff_t*) {
    return 0;
}
void unmapNothing(thandle_t, void*, toff_t) {}

// libtiff's own messages go nowhere: the verdict is this module's error.
void quiet(const char*, const char*, va_list) {}

Status checkTiff(std::string_view bytes, std::string_view what) {
    TIFFSetErrorHandler(quiet);
    TIFFSetWarningHandler(quiet);
    MemoryTiff memory{bytes};
    TIFF* tiff = TIFFClientOpen("memory", "rm", &memory, readMemory, writeNothing, seekMemory,
                                closeNothing, sizeOfMemory, mapNothing, unmapNothing);
    if (tiff == nullptr) {
        return fail(ErrorCode::DataLoss,
                    "{}: not a readable TIFF (its header or first directory "
                    "is damaged)",
                    what);
    }
    Status verdict;
    int page = 0;
    do {
        const bool tiled = TIFFIsTiled(tiff) != 0;
        const uint32_t parts = tiled ? TIFFNumberOfTiles(tiff) : TIFFNumberOfStrips(tiff);
        uint64_t* offsets = nullptr;
        uint64_t* counts = nullptr;
        const bool found =
            TIFFGetField(tiff, tiled ? TIFFTAG_TILEOFFSETS : TIFFTAG_STRIPOFFSETS, &offsets) &&
            TIFFGetField(tiff, tiled ? TIFFTAG_TILEBYTECOUNTS : TIFFTAG_STRIPBYTECOUNTS, &counts);
        if (!found || offsets == nullptr || counts == nullptr) {
            verdict = fail(ErrorCode::DataLoss, "{}: page {} has no {} offsets", what, page,
                           tiled ? "tile" : "strip");
            break;
        }
        for (uint32_t k = 0; k < parts; ++k) {
            const uint64_t end = offsets[k] + counts[k];
            if (end < offsets[k] || end > bytes.size()) {
                verdict = fail(ErrorCode::DataLoss,
                               "{}: page {} {} {} ends at byte {}, past the end of the file ({} "
                               "bytes): the file is truncated",
                               what, page, tiled ? "tile" : "strip", k, end, bytes.size());
                break;
            }
        }
        ++page;
    } while (verdict && TIFFReadDirectory(tiff) == 1);
    TIFFClose(tiff);
    return verdict;
}

}  // namespace

EncodedFormat sniffFormat(std::string_view bytes) {
    if (bytes.starts_with(std::string_view("II*\0", 4)) ||
        bytes.starts_with(std::string_view("MM\0*", 4)) ||
        bytes.starts_with(std::string_view("II+\0", 4)) ||
        bytes.starts_with(std::string_view("MM\0+", 4))) {
        return EncodedFormat::Tiff;
    }
    if (bytes.starts_with("\x89PNG\r\n\x1a\n")) {
        return EncodedFormat::Png;
    }
    if (bytes.starts_with("\xFF\xD8\xFF")) {
        return EncodedFormat::Jpeg;
    }
    return EncodedFormat::Other;
}

Status checkComplete(std::string_view bytes, std::string_view what) {
    switch (sniffFormat(bytes)) {
        case EncodedFormat::Tiff:
            return checkTiff(bytes, what);
        case EncodedFormat::Jpeg:
        case EncodedFormat::Png: {
            // The closing marker (JPEG's end of image, PNG's IEND chunk with its fixed CRC) within
            // the last KiB: some writers pad after it; a truncated file has lost it.
            const bool jpeg = sniffFormat(bytes) == EncodedFormat::Jpeg;
            const std::string_view marker =
                jpeg ? std::string_view("\xFF\xD9") : std::string_view("IEND\xAE\x42\x60\x82");
            const std::string_view tail =
                bytes.substr(bytes.size() - std::min<std::size_t>(bytes.size(), 1024));
            if (tail.find(marker) == std::string_view::npos) {
                return fail(ErrorCode::DataLoss, "{}: the {} data has no {}: the file is truncated",
                            what, jpeg ? "JPEG" : "PNG",
                            jpeg ? "end-of-image marker" : "closing IEND chunk");
            }
            return {};
        }
        case EncodedFormat::Other:
            break;
    }
    return {};
}

}  // namespace microvol::pipeline
