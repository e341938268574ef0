#pragma once

// OME-Zarr (NGFF 0.4 on Zarr v2) volumes, written slice by slice so a store can grow while
// sections are captured. Layout of the store (a directory):
//     .zgroup, .zattrs        the multiscales metadata: axes z, y, x in micrometer; one dataset
//                             per pyramid level with its scale (and the half-pixel translation
//                             of the downsampled levels); per-slice thicknesses under "microvol"
//     0/, 1/, ...             the levels: level k halves x and y k times (area averaging); z is
//                             never downsampled (sections are already thick)
//     k/.zarray               shape [z, y, x], chunks [1, c, c], uint8 or uint16, blosc zstd
//     k/z/y/x                 one chunk ("/" dimension separator)
// One slice per z chunk, so appending a slice writes only new chunks. Every file is written to a
// temporary name and renamed into place, and a level's shape grows only after its chunks are
// there (and on disk: one syncfs per slice), so a reader at any moment, or after a crash, sees
// a consistent volume of the slices appended so far.
// The z scale is the mean thickness (NGFF has one scale per axis); the thickness of each slice
// is kept under .zattrs "microvol".

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

struct OmeZarrOptions {
    int chunk = 256;           // chunk side in x and y, 16..4096; also where the pyramid stops
    int compressionLevel = 5;  // zstd level for blosc, 1..9
};

Status validate(const OmeZarrOptions& options);

class OmeZarrWriter {
  public:
    // Starts a store at `path`, which must not exist yet. `name` goes into the metadata.
    static Result<OmeZarrWriter> create(const std::filesystem::path& path, int width, int height,
                                        int bits, double spacingXUm, double spacingYUm,
                                        const std::string& name, OmeZarrOptions options = {});

    // Appends one section (CV_8UC1 or CV_16UC1 of the store's size and depth) of the given
    // thickness, all pyramid levels included. Errors: InvalidArgument (wrong size, type or
    // thickness), Io.
    Status append(const cv::Mat& slice, double thicknessUm);

    // Rewrites slice `z` (< depth()) with new pixels, all levels (a live volume whose stack solve
    // moved a recent slice). Each chunk is replaced whole; a reader meanwhile may see some of
    // the slice's chunks old and some new, never a broken chunk. Errors as append, OutOfRange.
    Status replace(int z, const cv::Mat& slice);

    // The store was renamed to `path` (a rebuilt store swapped in); later appends go there.
    void relocate(std::filesystem::path path) { path_ = std::move(path); }

    int depth() const { return static_cast<int>(thicknesses_.size()); }
    int levels() const { return static_cast<int>(levelSizes_.size()); }
    const std::filesystem::path& path() const { return path_; }

  private:
    OmeZarrWriter() = default;
    Status writeArrayMetadata(int level) const;
    Status writeGroupMetadata() const;
    Status checkSlice(int z, const cv::Mat& slice) const;
    Status writeSlice(int z, const cv::Mat& slice) const;  // every level's chunks, synced
    Status writeChunks(int level, int z, const cv::Mat& image) const;

    std::filesystem::path path_;
    std::string name_;
    int bits_ = 8;
    double spacingX_ = 1;
    double spacingY_ = 1;
    OmeZarrOptions options_;
    std::vector<cv::Size> levelSizes_;
    std::vector<double> thicknesses_;
};

// The whole volume as a new store at `path` (written beside it and renamed into place; an
// existing store at `path` is replaced). `progress`, if given, is told each slice written.
Status writeOmeZarr(const std::filesystem::path& path, const Volume& volume,
                    OmeZarrOptions options = {},
                    const std::function<void(int written, int total)>& progress = {});

}  // namespace microvol::pipeline
