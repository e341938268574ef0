#pragma once

// Reading OME-Zarr images one pyramid level at a time, so a volume too large for memory at full
// resolution (a batch reconstruction of whole-slide sections, issue 20) is rendered or exported
// from the finest level that fits.
//
// What is read: an NGFF 0.4 multiscale image on Zarr v2 with axes z, y, x (space; micrometer,
// nanometer or millimeter), unsigned 8- or 16-bit samples (either byte order), C order, no
// filters, chunks blosc-compressed (any of blosc's codecs) or uncompressed, "/" or "." as the
// dimension separator, any chunk shape; a missing chunk is the array's fill value. Every level
// has the same depth; x and y spacings come from each level's scale. The stores microvol writes
// (ome_zarr.h) add each slice's thickness ("microvol"."thicknesses_um") and label images
// (labels/nuclei, labels/zones), which are read into the volume's label channels; any other
// store's slices all take the z scale as their thickness. Colour channels (a "c" axis) are not
// read: Unimplemented.
//
// A reader holds only the metadata; readLevel() reads one level's chunks (in parallel) into a
// new Volume, sections() one section at a time. The store must not change while it is read (a
// growing live export may: a level is read at the depth open() saw, and chunks appended later are
// simply not read).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "pipeline/core/error.h"
#include "pipeline/core/progress.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/volume/volume.h"

namespace microvol::pipeline {

// One pyramid level as a volume would hold it.
struct ZarrLevel {
    int width = 0;
    int height = 0;
    double spacingXUm = 0;
    double spacingYUm = 0;
    std::uint64_t memoryBytes = 0;  // the Volume it reads into: density and label channels
};

class OmeZarrReader {
  public:
    // Reads the store's metadata and checks it (every array's shape, type, codec and layout).
    // Errors: NotFound (no such directory), InvalidArgument (not an OME-Zarr image, or one that
    // breaks the rules above), Unimplemented (a layout this reader does not read: its name),
    // DataLoss (metadata that is not JSON).
    static Result<OmeZarrReader> open(const std::filesystem::path& path);

    const std::filesystem::path& path() const { return path_; }
    int depth() const { return static_cast<int>(thicknesses_.size()); }
    int bits() const { return bits_; }
    int levels() const { return static_cast<int>(levels_.size()); }
    const ZarrLevel& level(int k) const { return levels_[static_cast<std::size_t>(k)].shape; }
    const std::vector<double>& thicknessesUm() const { return thicknesses_; }
    const std::vector<LabelChannel>& labelChannels() const { return labelChannels_; }

    // The finest level whose volume takes at most `maxBytes` (and at most kMaxVoxels voxels).
    // ResourceExhausted naming the coarsest level's size when none does.
    Result<int> finestLevelWithin(std::uint64_t maxBytes) const;

    // Level `k` (0 <= k < levels()) as a volume: density, the label channels, the level's
    // spacings, the slices' thicknesses. `progress`, if given, is told each block of slices
    // read. Errors: OutOfRange, ResourceExhausted (over kMaxVoxels), DataLoss (a chunk that
    // does not decompress to its size: the chunk's path), Io.
    Result<Volume> readLevel(int k, const StepProgress& progress = {}) const;

    // Level `k`'s sections one at a time, in order, never the level whole: what an export to a
    // file written a section at a time reads. Each z block of chunks is read once (a store of
    // deeper chunks than one slice is not decompressed again for each of its slices) and let go
    // once the cursor has passed it.
    class SectionCursor {
      public:
        // Section z (0 <= z < depth(), above every earlier call's z): its density, its
        // thickness and the store's label planes. Errors: OutOfRange, and readLevel's (but the
        // voxel limit).
        Result<ZarrSection> read(int z);

      private:
        friend class OmeZarrReader;
        SectionCursor(const OmeZarrReader& reader, int level) : reader_(&reader), level_(level) {}
        struct Block {
            int z0 = 0;
            int z1 = 0;                   // empty until read
            std::vector<cv::Mat> planes;  // [z - z0]
        };
        const OmeZarrReader* reader_;
        int level_;
        int next_ = 0;               // the lowest section read() may be asked for
        std::vector<Block> blocks_;  // by array: the density, then labelChannels()
    };
    // Errors: OutOfRange (no such level), ResourceExhausted (a side over kMaxImageSide).
    Result<SectionCursor> sections(int k) const;

  private:
    // One Zarr array of a level: the density or a label channel's image.
    struct Array {
        std::filesystem::path dir;
        std::vector<int> chunks;  // z, y, x
        int typesize = 1;
        bool bigEndian = false;
        bool blosc = false;
        char separator = '.';
        double fill = 0;
    };
    struct Level {
        ZarrLevel shape;
        Array density;
        std::vector<Array> labels;  // by labelChannels_
    };
    OmeZarrReader() = default;
    // Reads `array`'s chunks for slices [z0, z1) into `planes` (one per slice of the level's
    // size and the array's type).
    Status readBlock(const Array& array, int z0, int z1, std::vector<cv::Mat>& planes) const;

    std::filesystem::path path_;
    int bits_ = 8;
    std::vector<double> thicknesses_;
    std::vector<LabelChannel> labelChannels_;
    std::vector<Level> levels_;
};

}  // namespace microvol::pipeline
