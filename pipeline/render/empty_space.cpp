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

BlockRanges::BlockRanges(const Volume& volume) {
    grid_.shift = {kBlockShiftXY, kBlockShiftXY, zShift(volume)};
    const int n[3] = {volume.width(), volume.height(), volume.depth()};
    for (int a = 0; a < 3; ++a) {
        grid_.count[static_cast<std::size_t>(a)] =
            (n[a] + (1 << grid_.shift[static_cast<std::size_t>(a)]) - 1) >>
            grid_.shift[static_cast<std::size_t>(a)];
    }
    if (volume.bits() == 16) {
        compute<std::uint16_t>(volume);
    } else {
        compute<std::uint8_t>(volume);
    }
}

template <typename T>
void BlockRanges::compute(const Volume& volume) {
    const T* data = reinterpret_cast<const T*>(volume.data());
    const int n[3] = {volume.width(), volume.height(), volume.depth()};
    const std::size_t nx = static_cast<std::size_t>(n[0]);
    const std::size_t ny = static_cast<std::size_t>(n[1]);
    const std::size_t bx = static_cast<std::size_t>(grid_.count[0]);
    const std::size_t by = static_cast<std::size_t>(grid_.count[1]);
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
    // Per slice: the x and y passes; sliceLo[f][(z · by + block y) · bx + block x].
    std::array<std::vector<T>, 2> sliceLo;
    std::array<std::vector<T>, 2> sliceHi;
    for (int f = 0; f < 2; ++f) {
        sliceLo[f].resize(static_cast<std::size_t>(n[2]) * by * bx);
        sliceHi[f].resize(sliceLo[f].size());
    }
    tbb::parallel_for(0, n[2], [&](int z) {
        std::vector<T> rowLo(ny * bx);
        std::vector<T> rowHi(ny * bx);
        for (int f = 0; f < 2; ++f) {
            for (std::size_t y = 0; y < ny; ++y) {
                const T* row = data + (static_cast<std::size_t>(z) * ny + y) * nx;
                for (std::size_t b = 0; b < bx; ++b) {
                    std::size_t first = 0;
                    std::size_t last = 0;
                    span(0, b, kFootprints[f], first, last);
                    const auto [lo, hi] = std::minmax_element(row + first, row + last + 1);
                    rowLo[y * bx + b] = *lo;
                    rowHi[y * bx + b] = *hi;
                }
            }
            for (std::size_t b = 0; b < by; ++b) {
                std::size_t first = 0;
                std::size_t last = 0;
                span(1, b, kFootprints[f], first, last);
                T* lo = sliceLo[f].data() + (static_cast<std::size_t>(z) * by + b) * bx;
                T* hi = sliceHi[f].data() + (static_cast<std::size_t>(z) * by + b) * bx;
                std::copy_n(rowLo.data() + first * bx, bx, lo);
                std::copy_n(rowHi.data() + first * bx, bx, hi);
                for (std::size_t y = first + 1; y <= last; ++y) {
                    for (std::size_t i = 0; i < bx; ++i) {
                        lo[i] = std::min(lo[i], rowLo[y * bx + i]);
                        hi[i] = std::max(hi[i], rowHi[y * bx + i]);
                    }
                }
            }
        }
    });
    // The z pass, and gray levels on the 0-255 scale (16-bit: 65535 / 257 = 255).
    const std::size_t plane = by * bx;
    const auto toLevel = [](unsigned v, bool ceiling) {
        if constexpr (sizeof(T) == 1) {
            return static_cast<std::uint8_t>(v);
        } else {
            return static_cast<std::uint8_t>(ceiling ? (v + 256u) / 257u : v / 257u);
        }
    };
    for (int f = 0; f < 2; ++f) {
        Ranges& out = kFootprints[f] == Footprint::Value ? value_ : gradient_;
        out.lo.resize(grid_.size());
        out.hi.resize(grid_.size());
        for (std::size_t bz = 0; bz < static_cast<std::size_t>(grid_.count[2]); ++bz) {
            std::size_t first = 0;
            std::size_t last = 0;
            span(2, bz, kFootprints[f], first, last);
            for (std::size_t i = 0; i < plane; ++i) {
                T lo = sliceLo[f][first * plane + i];
                T hi = sliceHi[f][first * plane + i];
                for (std::size_t z = first + 1; z <= last; ++z) {
                    lo = std::min(lo, sliceLo[f][z * plane + i]);
                    hi = std::max(hi, sliceHi[f][z * plane + i]);
                }
                out.lo[bz * plane + i] = toLevel(lo, false);
                out.hi[bz * plane + i] = toLevel(hi, true);
            }
        }
    }
}

SkipField::SkipField(const BlockRanges& ranges, Footprint footprint,
                     const RangeVisibility& visible) {
    const BlockGrid& g = ranges.grid();
    const std::size_t size = g.size();
    visible_.resize(size);
    for (std::size_t i = 0; i < size; ++i) {
        const std::size_t range =
            static_cast<std::size_t>(ranges.lo(footprint, i)) * 256 + ranges.hi(footprint, i);
        visible_[i] = visible[range];
    }
    distance_.assign(size, static_cast<std::uint8_t>(kMaxDistance));
    // For each kind, from the blocks of the other kind: after d dilations `reached` marks the
    // blocks within chessboard distance d of one; those newly marked are at distance d.
    std::vector<std::uint8_t> reached(size);
    std::vector<std::uint8_t> next(size);
    std::vector<std::uint8_t> scratch(size);
    for (const int kind : {0, 1}) {
        for (std::size_t i = 0; i < size; ++i) {
            reached[i] = visible_[i] != kind ? 1 : 0;
        }
        for (int d = 1; d < kMaxDistance; ++d) {
            dilate(g, reached, next, scratch);
            bool grew = false;
            for (std::size_t i = 0; i < size; ++i) {
                if (next[i] != 0 && reached[i] == 0) {
                    distance_[i] = static_cast<std::uint8_t>(d);
                    grew = true;
                }
            }
            if (!grew) {
                break;
            }
            reached.swap(next);
        }
    }
}

}  // namespace microvol::pipeline::render_detail
