#pragma once

// OME-TIFF volumes: one TIFF page per plane, the OME-XML metadata in the first page's
// ImageDescription. Written: DimensionOrder XYCZT (a section's channels side by side, so a
// volume is written one section at a time), Type uint8/uint16, SizeX/Y/Z,
// PhysicalSizeX/Y/Z in µm (Z = mean thickness) and one Plane per slice and channel with its
// PositionZ (µm), so slices of different thickness keep their true z. The volume's channels
// (volume.h) are OME channels with Names: "density", then "red", "green", "blue" (volumes of RGB
// sections), "nuclei" and "zones" (the label channels) where the volume has them; all in the
// density's pixel type (labels keep their values); BigTIFF where the planes' bytes could pass
// classic TIFF's 4 GiB. Read: any OME-TIFF of 8- or 16-bit unsigned
// samples and one time point, e.g. from python3-tifffile (`imwrite(..., ome=True,
// metadata={'PhysicalSizeX': ...})`), Bio-Formats or Fiji, Z before or after C; channels are
// taken by name as above, and without a "density" channel the first one is the density
// (unnamed channels are ignored); units nm/µm/mm/m are converted to µm; Plane PositionZ (when
// every plane has one) gives per-slice thickness, else PhysicalSizeZ.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/cancellation.h"
#include "pipeline/core/error.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// Atomic like writeImage: the file appears complete or not at all. `cancelled` is asked before
// each section; a cancelled write is Cancelled and leaves no file.
Status writeOmeTiff(const std::filesystem::path& path, const Volume& volume,
                    const CancelCheck& cancelled = {});

// The same for a volume made one section at a time, never held whole: `section(z)` gives section
// z (z = 0 .. depth − 1, in order) and may let it go once it returns. The file is the one
// writeOmeTiff(Volume) writes for a volume of these sections (but for the TIFF DateTime tag).
struct OmeTiffShape {
    int width = 0;
    int height = 0;
    int bits = 8;  // 8 or 16
    double spacingXUm = 1;
    double spacingYUm = 1;
    std::vector<double> thicknessesUm;  // one per section, known before the first is written
    bool colour = false;                // sections of RGB slices: red, green, blue channels
    std::vector<LabelChannel> labels;   // the label channels every section gives planes of
};
struct OmeTiffSection {
    cv::Mat density;  // CV_8UC1 or CV_16UC1 of the shape's size and bits
    cv::Mat colour;   // CV_8UC3 (R G B) of the shape's size where shape.colour, else empty
    LabelPlanes labels;
};
// Errors: the shape's (as Volume::checkShape), a section not as the shape says (naming it),
// section()'s, Cancelled, Io.
Status writeOmeTiff(const std::filesystem::path& path, const OmeTiffShape& shape,
                    const std::function<Result<OmeTiffSection>(int z)>& section,
                    const CancelCheck& cancelled = {});

// Whether a file of these planes is written as BigTIFF: when their uncompressed bytes, with
// deflate's worst-case growth and room for the directories, could pass classic TIFF's 32-bit
// offsets.
bool needsBigTiff(std::uint64_t planeBytes, std::uint64_t planes);

// Errors: NotFound, DataLoss (not TIFF, truncated, pages disagree), InvalidArgument (no or
// unusable OME-XML, unsupported pixel type, several time points, more than 16 channels, a
// colour or label channel with values above 255), ResourceExhausted (over kMaxVoxels).
Result<Volume> readOmeTiff(const std::filesystem::path& path);

// The same file read a section at a time, never whole (an export of a volume larger than
// memory): the OME-XML is read and checked at open(), each section's pages by readSection().
class OmeTiffReader {
  public:
    // Errors as readOmeTiff's that the metadata shows, and ResourceExhausted for planes over
    // kMaxImageSide a side (not the volume's kMaxVoxels: it is never held whole).
    static Result<OmeTiffReader> open(const std::filesystem::path& path);

    // The volume's shape: size, bits, spacings, thicknesses, and its colour and label channels.
    const OmeTiffShape& shape() const { return shape_; }
    int depth() const { return static_cast<int>(shape_.thicknessesUm.size()); }

    // Section z: density in the volume's type, colour (CV_8UC3) and labels as the shape says.
    // Any z; in z order a file of microvol's (XYCZT) is read front to back. Errors as
    // readOmeTiff's for the pages, OutOfRange.
    Result<OmeTiffSection> readSection(int z);

    OmeTiffReader(OmeTiffReader&&) noexcept;
    OmeTiffReader& operator=(OmeTiffReader&&) noexcept;
    ~OmeTiffReader();

  private:
    struct Input;  // the TIFF decoder (OpenImageIO, kept out of this header)
    OmeTiffReader();
    // Page (z, c) as `type` (the file's, or 8-bit for colours and labels, checked <= 255).
    Result<cv::Mat> readPage(int z, int c, int type);

    std::string where_;
    std::unique_ptr<Input> input_;
    OmeTiffShape shape_;
    bool zFastest_ = true;  // XYZCT: page c * SizeZ + z; else z * SizeC + c
    int sizeC_ = 1;
    std::vector<std::string> names_;  // by channel
    int density_ = 0;                 // the channels holding each role
    std::array<int, 3> colour_{};
    std::array<int, kLabelChannels.size()> labels_{};
};

}  // namespace microvol::pipeline
