#include "pipeline/render/empty_space.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

namespace microvol::pipeline::render_detail {

namespace {

constexpr int kBlockShiftXY = 3;

// Voxels a block's range covers beyond its own cells, per side (see empty_space.h): the cell's
// upper neighbour (value) or the 4×4×4 neighbourhood (gradient), plus one voxel of margin.
int marginBefore(Footprint f) {
    return f == Footprint::Value ? 1 : 2;
}
int marginAfter(Footprint f) {
    return marginBefore(f) + 1;
}

// z blocks about as deep in µm as 8 voxels are wide: 2^shift slices, shift in [0, 3].
int zShift(const Volume& v) {
    const double ratio =
        (1 << kBlockShiftXY) * std::min(v.spacingXUm(), v.spacingYUm()) / v.meanThicknessUm();
    return std::clamp(static_cast<int>(std::lround(std::log2(std::max(ratio, 1e-6)))), 0,
                      kBlockShiftXY);
}

// out = the maximum of `in` over each element's 3×3×3 neighbourhood in the grid (separable).
void dilate(const BlockGrid& g, const std::vector<std::uint8_t>& in, std::vector<std::uint8_t>& out,
            std::vector<std::uint8_t>& scratch) {
    const std::size_t nx = static_cast<std::size_t>(g.count[0]);
    const std::size_t ny = static_cast<std::size_t>(g.count[1]);
    const std::size_t nz = static_cast<std::size_t>(g.count[2]);
    // x: within each row.
    for (std::size_t row = 0; row < ny * nz; ++row) {
        const std::uint8_t* p = in.data() + row * nx;
        std::uint8_t* q = scratch.data() + row * nx;
        for (std::size_t x = 0; x < nx; ++x) {
            const std::uint8_t left = x > 0 ? p[x - 1] : 0;
            const std::uint8_t right = x + 1 < nx ? p[x + 1] : 0;
            q[x] = std::max({left, p[x], right});
        }
    }
    // y, then z: whole rows (or slices) against their neighbours, elementwise.
    const auto pass = [](const std::vector<std::uint8_t>& from, std::vector<std::uint8_t>& to,
                         std::size_t lines, std::size_t length, std::size_t groups) {
        for (std::size_t group = 0; group < groups; ++group) {
            for (std::size_t line = 0; line < lines; ++line) {
                const std::uint8_t* centre = from.data() + (group * lines + line) * length;
                const std::uint8_t* before = line > 0 ? centre - length : centre;
                const std::uint8_t* after = line + 1 < lines ? centre + length : centre;
                std::uint8_t* q = to.data() + (group * lines + line) * length;
                for (std::size_t i = 0; i < length; ++i) {
                    q[i] = std::max({before[i], centre[i], after[i]});
                }
            }
        }
    };
    pass(scratch, out, ny, nx, nz);
    pass(out, scratch, nz, nx * ny, 1);
    out.swap(scratch);
}

}  // namespace

void BlockRanges::initGrid(const Volume& volume) {
    grid_.shift = {kBlockShiftXY, kBlockShiftXY, zShift(volume)};
    const int n[3] = {volume.width(), volume.height(), volume.depth()};
    for (int a = 0; a < 3; ++a) {
        grid_.count[static_cast<std::size_t>(a)] =
            (n[a] + (1 << grid_.shift[static_cast<std::size_t>(a)]) - 1) >>
            grid_.shift[static_cast<std::size_t>(a)];
    }
    bits_ = volume.bits();
    depth_ = volume.depth();
}

BlockRanges::BlockRanges(const Volume& volume) {
    initGrid(volume);
    const std::vector<bool> all(static_cast<std::size_t>(grid_.count[2]), true);
    if (volume.bits() == 16) {
        compute<std::uint16_t>(volume, nullptr, all);
    } else {
        compute<std::uint8_t>(volume, nullptr, all);
    }
}

bool BlockRanges::reusableFor(const Volume& volume) const {
    BlockRanges probe;
    probe.initGrid(volume);
    return probe.bits_ == bits_ && probe.grid_.shift == grid_.shift &&
           probe.grid_.count[0] == grid_.count[0] && probe.grid_.count[1] == grid_.count[1];
}

BlockRanges::BlockRanges(const Volume& volume, const BlockRanges& previous,
                         const std::vector<bool>& unchanged) {
    initGrid(volume);
    const bool reuse = previous.reusableFor(volume);
    // A layer is shared when every voxel its ranges cover (the wider, gradient footprint) lies
    // in a slice both volumes share: then its span is the same in both, none clipped differently
    // at the previous volume's last slice.
    std::vector<bool> recompute(static_cast<std::size_t>(grid_.count[2]), true);
    firstRecomputed_ = grid_.count[2];
    const long size = 1L << grid_.shift[2];
    for (int bz = 0; bz < grid_.count[2]; ++bz) {
        const long first = std::max(0L, bz * size - marginBefore(Footprint::Gradient));
        const long last =
            std::min<long>(depth_ - 1, bz * size + size - 1 + marginAfter(Footprint::Gradient));
        bool same = reuse && last < previous.depth_;
        for (long z = first; same && z <= last; ++z) {
            same = static_cast<std::size_t>(z) < unchanged.size() &&
                   unchanged[static_cast<std::size_t>(z)];
        }
        recompute[static_cast<std::size_t>(bz)] = !same;
        if (!same) {
            firstRecomputed_ = std::min(firstRecomputed_, bz);
        }
    }
    if (volume.bits() == 16) {
        compute<std::uint16_t>(volume, &previous, recompute);
    } else {
        compute<std::uint8_t>(volume, &previous, recompute);
    }
}

template <typename T>
void BlockRanges::compute(const Volume& volume, const BlockRanges* previous,
                          const std::vector<bool>& recompute) {
    const int n[3] = {volume.width(), volume.height(), volume.depth()};
    const std::size_t nx = static_cast<std::size_t>(n[0]);
    const std::size_t bx = static_cast<std::size_t>(grid_.count[0]);
    const std::size_t by = static_cast<std::size_t>(grid_.count[1]);
    const std::size_t layers = static_cast<std::size_t>(grid_.count[2]);
    // Voxels [first, last] along `axis` that block `b`'s range covers.
    const auto span = [&](int axis, std::size_t b, Footprint f, std::size_t& first,
                          std::size_t& last) {
        const long size = 1L << grid_.shift[static_cast<std::size_t>(axis)];
        const long start = static_cast<long>(b) * size;
        first = static_cast<std::size_t>(std::max(0L, start - marginBefore(f)));
        last = static_cast<std::size_t>(
            std::min<long>(n[axis] - 1, start + size - 1 + marginAfter(f)));
    };
    constexpr Footprint kFootprints[2] = {Footprint::Value, Footprint::Gradient};
    // The slices the computed layers read, each given a slot in the per-slice passes.
    std::vector<int> slot(static_cast<std::size_t>(n[2]), -1);
    std::vector<int> slices;
    std::vector<std::size_t> computed;
    for (std::size_t bz = 0; bz < layers; ++bz) {
        if (!recompute[bz]) {
            continue;
        }
        computed.push_back(bz);
        std::size_t first = 0;
        std::size_t last = 0;
        span(2, bz, Footprint::Gradient, first, last);
        for (std::size_t z = first; z <= last; ++z) {
            if (slot[z] < 0) {
                slot[z] = static_cast<int>(slices.size());
                slices.push_back(static_cast<int>(z));
            }
        }
    }
    // Per slice read: the x and y passes; sliceLo[f][(slot · by + block y) · bx + block x].
    std::array<std::vector<T>, 2> sliceLo;
    std::array<std::vector<T>, 2> sliceHi;
    for (int f = 0; f < 2; ++f) {
        sliceLo[f].resize(slices.size() * by * bx);
        sliceHi[f].resize(sliceLo[f].size());
    }
    tbb::parallel_for(std::size_t{0}, slices.size(), [&](std::size_t s) {
        const int z = slices[s];
        const T* plane = reinterpret_cast<const T*>(volume.slice(z).data);
        // The y pass first, over whole rows (contiguous, so the compiler vectorises it), then the
        // x pass over the one row it leaves per block row: extremes do not depend on the order.
        std::vector<T> columnLo(nx);
        std::vector<T> columnHi(nx);
        for (int f = 0; f < 2; ++f) {
            for (std::size_t b = 0; b < by; ++b) {
                std::size_t first = 0;
                std::size_t last = 0;
                span(1, b, kFootprints[f], first, last);
                std::copy_n(plane + first * nx, nx, columnLo.data());
                std::copy_n(plane + first * nx, nx, columnHi.data());
                // Locals, not the captures: 8-bit stores may alias anything, and a bound read
                // through a reference at every step keeps the loop scalar.
                const std::size_t width = nx;
                T* __restrict columnLow = columnLo.data();
                T* __restrict columnHigh = columnHi.data();
                for (std::size_t y = first + 1; y <= last; ++y) {
                    const T* __restrict row = plane + y * width;
                    for (std::size_t x = 0; x < width; ++x) {
                        columnLow[x] = std::min(columnLow[x], row[x]);
                        columnHigh[x] = std::max(columnHigh[x], row[x]);
                    }
                }
                T* lo = sliceLo[f].data() + (s * by + b) * bx;
                T* hi = sliceHi[f].data() + (s * by + b) * bx;
                for (std::size_t block = 0; block < bx; ++block) {
                    span(0, block, kFootprints[f], first, last);
                    lo[block] = *std::min_element(columnLo.begin() + static_cast<long>(first),
                                                  columnLo.begin() + static_cast<long>(last) + 1);
                    hi[block] = *std::max_element(columnHi.begin() + static_cast<long>(first),
                                                  columnHi.begin() + static_cast<long>(last) + 1);
                }
            }
        }
    });
    // The z pass of each computed layer, and gray levels on the 0-255 scale (16-bit: 65535 /
    // 257 = 255); the other layers are shared with the previous ranges.
    const std::size_t plane = by * bx;
    const auto toLevel = [](unsigned v, bool ceiling) {
        if constexpr (sizeof(T) == 1) {
            return static_cast<std::uint8_t>(v);
        } else {
            return static_cast<std::uint8_t>(ceiling ? (v + 256u) / 257u : v / 257u);
        }
    };
    layers_.assign(layers, nullptr);
    for (std::size_t bz = 0; bz < layers; ++bz) {
        if (!recompute[bz]) {
            layers_[bz] = previous->layers_[bz];
        }
    }
    tbb::parallel_for(std::size_t{0}, computed.size(), [&](std::size_t c) {
        const std::size_t bz = computed[c];
        auto layer = std::make_shared<Layer>();
        for (int f = 0; f < 2; ++f) {
            std::size_t first = 0;
            std::size_t last = 0;
            span(2, bz, kFootprints[f], first, last);
            auto& outLo = layer->lo[static_cast<std::size_t>(f)];
            auto& outHi = layer->hi[static_cast<std::size_t>(f)];
            outLo.resize(plane);
            outHi.resize(plane);
            for (std::size_t i = 0; i < plane; ++i) {
                const auto at = [&](std::size_t z) {
                    return static_cast<std::size_t>(slot[z]) * plane + i;
                };
                T lo = sliceLo[f][at(first)];
                T hi = sliceHi[f][at(first)];
                for (std::size_t z = first + 1; z <= last; ++z) {
                    lo = std::min(lo, sliceLo[f][at(z)]);
                    hi = std::max(hi, sliceHi[f][at(z)]);
                }
                outLo[i] = toLevel(lo, false);
                outHi[i] = toLevel(hi, true);
            }
        }
        layers_[bz] = std::move(layer);
    });
}

SkipField::SkipField(const BlockRanges& ranges, Footprint footprint,
                     const RangeVisibility& visible) {
    computeFrom(ranges, footprint, visible, nullptr, 0);
}

SkipField::SkipField(const BlockRanges& ranges, Footprint footprint, const RangeVisibility& visible,
                     const SkipField& previous) {
    computeFrom(ranges, footprint, visible, &previous, ranges.firstRecomputedLayer());
}

void SkipField::computeFrom(const BlockRanges& ranges, Footprint footprint,
                            const RangeVisibility& visible, const SkipField* previous, int from) {
    const BlockGrid& g = ranges.grid();
    countX_ = g.count[0];
    const std::size_t plane =
        static_cast<std::size_t>(g.count[0]) * static_cast<std::size_t>(g.count[1]);
    // Distances of layers [distanceFrom, count) depend on the layers kMaxDistance − 1 around
    // them: computed on the sub-grid that starts that far below; those below are shared.
    const int distanceFrom = std::max(0, from - (kMaxDistance - 1));
    const int lowest = std::max(0, distanceFrom - (kMaxDistance - 1));
    layers_.assign(static_cast<std::size_t>(g.count[2]), nullptr);
    for (int bz = 0; bz < distanceFrom; ++bz) {
        layers_[static_cast<std::size_t>(bz)] = previous->layers_[static_cast<std::size_t>(bz)];
    }
    BlockGrid sub = g;
    sub.count[2] = g.count[2] - lowest;
    const std::size_t size = sub.size();
    // The sub-grid's visibility: from the previous field below `from` (its ranges are the
    // same there), from the ranges above.
    std::vector<std::uint8_t> visibleSub(size);
    for (int bz = lowest; bz < g.count[2]; ++bz) {
        std::uint8_t* out = visibleSub.data() + static_cast<std::size_t>(bz - lowest) * plane;
        if (bz < from) {
            const auto& before = previous->layers_[static_cast<std::size_t>(bz)]->visible;
            std::copy(before.begin(), before.end(), out);
            continue;
        }
        const std::size_t first = static_cast<std::size_t>(bz) * plane;
        for (std::size_t i = 0; i < plane; ++i) {
            const std::size_t range =
                static_cast<std::size_t>(ranges.lo(footprint, first + i)) * 256 +
                ranges.hi(footprint, first + i);
            out[i] = visible[range];
        }
    }
    std::vector<std::uint8_t> distance(size, static_cast<std::uint8_t>(kMaxDistance));
    // For each kind, from the blocks of the other kind: after d dilations `reached` marks the
    // blocks within chessboard distance d of one; those newly marked are at distance d.
    std::vector<std::uint8_t> reached(size);
    std::vector<std::uint8_t> next(size);
    std::vector<std::uint8_t> scratch(size);
    for (const int kind : {0, 1}) {
        for (std::size_t i = 0; i < size; ++i) {
            reached[i] = visibleSub[i] != kind ? 1 : 0;
        }
        for (int d = 1; d < kMaxDistance; ++d) {
            dilate(sub, reached, next, scratch);
            bool grew = false;
            for (std::size_t i = 0; i < size; ++i) {
                if (next[i] != 0 && reached[i] == 0) {
                    distance[i] = static_cast<std::uint8_t>(d);
                    grew = true;
                }
            }
            if (!grew) {
                break;
            }
            reached.swap(next);
        }
    }
    for (int bz = distanceFrom; bz < g.count[2]; ++bz) {
        const auto begin =
            static_cast<std::ptrdiff_t>(static_cast<std::size_t>(bz - lowest) * plane);
        const auto end = begin + static_cast<std::ptrdiff_t>(plane);
        auto layer = std::make_shared<Layer>();
        layer->visible.assign(visibleSub.begin() + begin, visibleSub.begin() + end);
        layer->distance.assign(distance.begin() + begin, distance.begin() + end);
        layers_[static_cast<std::size_t>(bz)] = std::move(layer);
    }
    visibleOf_.clear();
    distanceOf_.clear();
    for (const auto& layer : layers_) {
        visibleOf_.push_back(layer->visible.data());
        distanceOf_.push_back(layer->distance.data());
    }
}

}  // namespace microvol::pipeline::render_detail
