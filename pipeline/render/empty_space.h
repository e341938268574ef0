#pragma once

// Empty-space skipping for the ray caster. Internal to pipeline/render.
//
// The volume is cut into blocks: 8 × 8 voxels in x and y and, in z, the power of two (1 to 8
// slices) that makes a block about as deep in µm as it is wide, so that thick sections do not
// make blocks tall slabs that are mostly glass. A sample belongs to the block of its cell (the
// floor of its clamped index position, as the samplers find it).
//
// Once per volume, BlockRanges records each block's gray range over the voxels its samples
// read: the 2×2×2 cell for the value (density, Drebin) or the 4×4×4 neighbourhood for value and
// gradient (Levoy), widened by one voxel on every side so that a sample whose rounded position
// strays across a block face is still covered. Once per classifier, SkipField gives each block
// the chessboard distance in blocks to the nearest block of the other kind — one that can hold a
// visible sample, or one that cannot — so the cube of blocks within that distance minus one is
// all of one kind: a ray jumps through such a cube of transparent blocks, and evaluates every
// sample in a cube of visible ones without looking at the blocks again.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "pipeline/volume/volume.h"

namespace microvol::pipeline::render_detail {

struct BlockGrid {
    std::array<int, 3> shift{};  // log2 of the block size in voxels, per axis
    std::array<int, 3> count{};  // blocks per axis

    std::size_t size() const {
        return static_cast<std::size_t>(count[0]) * static_cast<std::size_t>(count[1]) *
               static_cast<std::size_t>(count[2]);
    }
    std::size_t index(int bx, int by, int bz) const {
        return static_cast<std::size_t>(bx) +
               static_cast<std::size_t>(count[0]) *
                   (static_cast<std::size_t>(by) +
                    static_cast<std::size_t>(count[1]) * static_cast<std::size_t>(bz));
    }
};

// Which voxels a block's range covers: those its samples' values read, or values and gradients.
enum class Footprint { Value, Gradient };

// Block data is kept per block layer (the blocks of one z), each layer a shared, immutable
// allocation: the ranges and skip fields of a later version of a growing stack share the layers
// it did not change (writing fresh copies of large arrays costs page faults that outweigh the
// computation).
class BlockRanges {
  public:
    // `volume` must have uniform z spacing (the renderer's resampled copy otherwise).
    explicit BlockRanges(const Volume& volume);
    // The same ranges, computed again only where `volume` differs from the volume `previous` was
    // made for: unchanged[z] says slice z holds the same samples in both (z < previous depth).
    // Block layers whose voxels all lie in unchanged slices are shared with `previous`;
    // everything is computed when its grid is not reusableFor(volume).
    BlockRanges(const Volume& volume, const BlockRanges& previous,
                const std::vector<bool>& unchanged);
    // Whether these ranges' layers can serve `volume` (same width, height, sample size and
    // block shape).
    bool reusableFor(const Volume& volume) const;

    const BlockGrid& grid() const { return grid_; }
    // The first block layer (z) computed anew rather than shared with the previous ranges (the
    // layer count when none was; 0 without previous ranges).
    int firstRecomputedLayer() const { return firstRecomputed_; }
    // Gray range of block i (BlockGrid::index) on the 0-255 scale: floor of its minimum, ceiling
    // of its maximum.
    std::uint8_t lo(Footprint f, std::size_t i) const { return layer(i).lo[index(f)][i % plane()]; }
    std::uint8_t hi(Footprint f, std::size_t i) const { return layer(i).hi[index(f)][i % plane()]; }

  private:
    struct Layer {
        std::array<std::vector<std::uint8_t>, 2> lo;  // by footprint, x fastest
        std::array<std::vector<std::uint8_t>, 2> hi;
    };
    BlockRanges() = default;
    static std::size_t index(Footprint f) { return f == Footprint::Value ? 0 : 1; }
    std::size_t plane() const {
        return static_cast<std::size_t>(grid_.count[0]) * static_cast<std::size_t>(grid_.count[1]);
    }
    const Layer& layer(std::size_t i) const { return *layers_[i / plane()]; }
    void initGrid(const Volume& volume);
    // Computes the layers `recompute` marks, sharing the others with `previous`.
    template <typename T>
    void compute(const Volume& volume, const BlockRanges* previous,
                 const std::vector<bool>& recompute);

    BlockGrid grid_;
    int bits_ = 8;
    int depth_ = 0;  // slices
    int firstRecomputed_ = 0;
    std::vector<std::shared_ptr<const Layer>> layers_;
};

// Which gray ranges can hold a visible sample under one classifier: entry lo · 256 + hi (for
// lo <= hi) is 1 if some sample whose voxels all lie in [lo, hi] can have non-zero opacity.
// Must be monotone: a range that contains a visible range is visible.
using RangeVisibility = std::vector<std::uint8_t>;

class SkipField {
  public:
    // Distances are capped here: a block deep inside a region says kMaxDistance.
    static constexpr int kMaxDistance = 24;

    SkipField(const BlockRanges& ranges, Footprint footprint, const RangeVisibility& visible);
    // The same field, computed again only where it can differ from `previous` (made with the
    // same footprint and visibility for ranges equal to these below block layer
    // ranges.firstRecomputedLayer(), and with at least that many layers): a block's distance
    // depends only on the blocks within kMaxDistance − 1 of it, so the layers further than that
    // below the first recomputed one are shared with `previous`.
    SkipField(const BlockRanges& ranges, Footprint footprint, const RangeVisibility& visible,
              const SkipField& previous);

    // Whether block (bx, by, bz) can hold a visible sample.
    bool visible(int bx, int by, int bz) const {
        return visibleOf_[static_cast<std::size_t>(bz)][offset(bx, by)] != 0;
    }
    // Chessboard distance (>= 1, capped) from the block to the nearest block of the other kind.
    int distance(int bx, int by, int bz) const {
        return distanceOf_[static_cast<std::size_t>(bz)][offset(bx, by)];
    }

  private:
    struct Layer {
        std::vector<std::uint8_t> visible;  // x fastest
        std::vector<std::uint8_t> distance;
    };
    std::size_t offset(int bx, int by) const {
        return static_cast<std::size_t>(bx) +
               static_cast<std::size_t>(countX_) * static_cast<std::size_t>(by);
    }
    // Layers [from, count) made from the ranges, those below `from` shared with `previous`
    // (which may be null when from is 0).
    void computeFrom(const BlockRanges& ranges, Footprint footprint, const RangeVisibility& visible,
                     const SkipField* previous, int from);

    int countX_ = 0;
    std::vector<std::shared_ptr<const Layer>> layers_;
    // [bz]: layer bz's visible and distance bytes. A ray's walk looks a block up at every step,
    // and each step waits for the one before: two loads here instead of four through layers_.
    std::vector<const std::uint8_t*> visibleOf_;
    std::vector<const std::uint8_t*> distanceOf_;
};

// One ray's walk over the block grid, in lattice units: sample k lies at origin + k · step
// (index space). Finds a sample's block and the last sample inside a cube of blocks.
class BlockWalk {
  public:
    // `origin`, `step`: the ray in index space, as the samplers compute positions (float) and in
    // double for the exits; `size`: the volume's voxels per axis.
    BlockWalk(const BlockGrid& grid, const std::array<int, 3>& size, const float (&origin)[3],
              const float (&step)[3], const double (&originExact)[3], const double (&stepExact)[3])
        : grid_(grid) {
        for (std::size_t a = 0; a < 3; ++a) {
            last_[a] = static_cast<float>(size[a] - 1);
            origin_[a] = origin[a];
            step_[a] = step[a];
            originExact_[a] = originExact[a];
            inverseStep_[a] = std::abs(stepExact[a]) > 1e-12 ? 1.0 / stepExact[a] : 0.0;
        }
    }

    // Block of sample k: its position clamped to the grid and truncated, as the samplers do.
    std::array<int, 3> blockOf(long k) const {
        std::array<int, 3> b;
        for (std::size_t a = 0; a < 3; ++a) {
            const float p =
                std::clamp(origin_[a] + static_cast<float>(k) * step_[a], 0.0f, last_[a]);
            b[a] = static_cast<int>(p) >> grid_.shift[a];
        }
        return b;
    }

    // The last lattice index (at most `limit`) whose exact position lies in the cube of blocks
    // within `radius` of block b; the grid's outer faces extend to infinity.
    long lastInside(const std::array<int, 3>& b, int radius, long limit) const {
        double exit = static_cast<double>(limit) + 1;
        for (std::size_t a = 0; a < 3; ++a) {
            if (inverseStep_[a] > 0 && b[a] + radius + 1 < grid_.count[a]) {
                const double face = static_cast<double>((b[a] + radius + 1) << grid_.shift[a]);
                exit = std::min(exit, (face - originExact_[a]) * inverseStep_[a]);
            } else if (inverseStep_[a] < 0 && b[a] - radius > 0) {
                const double face = static_cast<double>((b[a] - radius) << grid_.shift[a]);
                exit = std::min(exit, (face - originExact_[a]) * inverseStep_[a]);
            }
        }
        // A sample exactly on the exit face belongs to the next block.
        return static_cast<long>(std::ceil(exit)) - 1;
    }

  private:
    const BlockGrid& grid_;
    std::array<float, 3> last_{};
    std::array<float, 3> origin_{};
    std::array<float, 3> step_{};
    std::array<double, 3> originExact_{};
    std::array<double, 3> inverseStep_{};
};

}  // namespace microvol::pipeline::render_detail
