#pragma once

// OME-Zarr (NGFF 0.4 on Zarr v2) volumes, written slice by slice so a store can grow while
// sections are captured. Layout of the store (a directory):
//     .zgroup, .zattrs        the multiscales metadata: axes z, y, x in micrometer; one dataset
//                             per pyramid level with its scale (and the half-pixel translation
//                             of the downsampled levels); an "omero" block (the density channel,
//                             its window, gray); per-slice thicknesses under "microvol"
//     0/, 1/, ...             the density levels: level k halves x and y k times (area
//                             averaging); z is never downsampled (sections are already thick)
//     k/.zarray               shape [z, y, x], chunks [1, c, c], uint8 or uint16, blosc zstd
//     k/z/y/x                 one chunk ("/" dimension separator)
//     labels/.zattrs          NGFF labels group: {"labels": ["nuclei", "zones"]} (the volume's
//                             label channels, volume.h)
//     labels/<name>/          one multiscale uint8 image per label channel, same levels (every
//                             second pixel: labels are categories, never averaged), with
//                             "image-label": its label values' colours (label_colours.h) and
//                             source "../../"
// One slice per z chunk, so appending a slice writes only new chunks. Every file is written to a
// temporary name and renamed into place, and a level's shape grows only after its chunks are
// there (and on disk: one syncfs per slice), so a reader at any moment, or after a crash, sees
// a consistent volume of the slices appended so far.
// The z scale is the mean thickness (NGFF has one scale per axis); the thickness of each slice
// is kept under .zattrs "microvol".

#include <array>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/core/progress.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

struct OmeZarrOptions {
    int chunk = 256;           // chunk side in x and y, 16..4096; also where the pyramid stops
    int compressionLevel = 5;  // zstd level for blosc, 1..9
};

Status validate(const OmeZarrOptions& options);

class OmeZarrWriter {
  public:
    // Starts a store at `path`, which must not exist yet. `name` goes into the metadata;
    // `labels`: the label channels the store holds (the labels group; none: no group).
    static Result<OmeZarrWriter> create(const std::filesystem::path& path, int width, int height,
                                        int bits, double spacingXUm, double spacingYUm,
                                        const std::string& name, OmeZarrOptions options = {},
                                        std::vector<LabelChannel> labels = {});

    // Appends one section (CV_8UC1 or CV_16UC1 of the store's size and depth) of the given
    // thickness, with its label planes, all pyramid levels included. Errors: InvalidArgument
    // (wrong size, type or thickness; label planes missing or not the store's), Io.
    Status append(const cv::Mat& slice, double thicknessUm, const LabelPlanes& labels = {});

    // Rewrites slice `z` (< depth()) with new pixels, all levels (a live volume whose stack solve
    // moved a recent slice). Each chunk is replaced whole; a reader meanwhile may see some of
    // the slice's chunks old and some new, never a broken chunk. Errors as append, OutOfRange.
    Status replace(int z, const cv::Mat& slice, const LabelPlanes& labels = {});

    // The store was renamed to `path` (a rebuilt store swapped in); later appends go there.
    void relocate(std::filesystem::path path) { path_ = std::move(path); }

    int depth() const { return static_cast<int>(thicknesses_.size()); }
    int levels() const { return static_cast<int>(levelSizes_.size()); }
    const std::filesystem::path& path() const { return path_; }

    const std::vector<LabelChannel>& labelChannels() const { return labels_; }

  private:
    OmeZarrWriter() = default;
    std::filesystem::path levelDir(std::optional<LabelChannel> channel, int level) const;
    Status writeArrayMetadata(int level) const;  // the density's and every label channel's
    Status writeGroupMetadata() const;
    Status checkSlice(int z, const cv::Mat& slice, const LabelPlanes& labels) const;
    // Every level's chunks of the slice and its labels, synced.
    Status writeSlice(int z, const cv::Mat& slice, const LabelPlanes& labels);
    Status writeChunks(const std::filesystem::path& levelDir, int z, const cv::Mat& image) const;

    std::filesystem::path path_;
    std::string name_;
    int bits_ = 8;
    double spacingX_ = 1;
    double spacingY_ = 1;
    OmeZarrOptions options_;
    std::vector<cv::Size> levelSizes_;
    std::vector<double> thicknesses_;
    std::vector<LabelChannel> labels_;
    // [channel][value]: the label values written so far (their colours go into the metadata).
    std::array<std::array<bool, 256>, kLabelChannels.size()> seen_{};
};

// Whether `path` is a directory (not a symlink) holding an OME-Zarr image: .zgroup and a
// .zattrs with multiscales.
bool isOmeZarrStore(const std::filesystem::path& path);

// The whole volume, its label channels included, as a new store at `path` (written in a new
// private directory beside it and renamed into place). An existing OME-Zarr store at `path` is
// replaced; anything else there is left alone (AlreadyExists). `progress`, if given, is told each
// slice written.
Status writeOmeZarr(const std::filesystem::path& path, const Volume& volume,
                    OmeZarrOptions options = {}, const StepProgress& progress = {});

// The same for a volume made one slice at a time, never held whole: `slice(z)` gives section z
// (z = 0 .. depth − 1, in order). The store is the one writeOmeZarr(Volume) writes for a volume
// of these slices, byte for byte.
struct ZarrVolumeShape {
    int width = 0;
    int height = 0;
    int bits = 8;  // 8 or 16
    double spacingXUm = 1;
    double spacingYUm = 1;
    int depth = 0;
    std::vector<LabelChannel> labels;  // the label channels every slice gives planes of
};
struct ZarrSection {
    cv::Mat density;  // CV_8UC1 or CV_16UC1 of the shape's size and bits
    double thicknessUm = 0;
    LabelPlanes labels;
};
Status writeOmeZarr(const std::filesystem::path& path, const ZarrVolumeShape& shape,
                    const std::function<Result<ZarrSection>(int z)>& slice,
                    OmeZarrOptions options = {}, const StepProgress& progress = {});

}  // namespace microvol::pipeline
