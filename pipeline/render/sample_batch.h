#pragma once

// Samples of one ray evaluated kLanes at a time: trilinear values, then (on demand) the
// central-difference gradients, in SIMD lanes. Internal to pipeline/render.
//
// Lanes are independent: a sample's value and gradient depend only on its own position, never on
// which other samples share its batch, so batching cannot change an image (with or without
// empty-space skipping, for any thread count). Samples whose 4×4 neighbourhood in x and y leaves
// the grid take the clamped scalar path of Sampler; in z the sampler's plane table repeats the
// edge slices (samplerPlanes), so the vector path clamps there itself.

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "pipeline/render/sampler.h"

namespace microvol::pipeline::render_detail {

// The lane vectors are 32 bytes: a helper left out of line passes them through memory, so the
// small ones are always inlined.
#define MICROVOL_LANES_INLINE [[gnu::always_inline]] inline

constexpr int kLanes = 8;
// GCC/Clang vector extensions: portable (AVX on a v3 build, pairs of SSE2 or NEON registers
// otherwise) without intrinsics.
using FloatN = float __attribute__((vector_size(4 * kLanes)));
using IntN = std::int32_t __attribute__((vector_size(4 * kLanes)));
using UintN = std::uint32_t __attribute__((vector_size(4 * kLanes)));

// Whether every lane of a mask (lanes 0 or all ones) is set, and whether any is: the halves
// combined, then pairs within a half (cheap in-lane shuffles, not cross-lane permutes).
using Int4 = std::int32_t __attribute__((vector_size(16)));
MICROVOL_LANES_INLINE bool allLanes(const IntN& mask) {
    static_assert(kLanes == 8);
    Int4 v = __builtin_shufflevector(mask, mask, 0, 1, 2, 3) &
             __builtin_shufflevector(mask, mask, 4, 5, 6, 7);
    v &= __builtin_shufflevector(v, v, 2, 3, 0, 1);
    v &= __builtin_shufflevector(v, v, 1, 0, 3, 2);
    return v[0] != 0;
}
MICROVOL_LANES_INLINE bool anyLane(const IntN& mask) {
    Int4 v = __builtin_shufflevector(mask, mask, 0, 1, 2, 3) |
             __builtin_shufflevector(mask, mask, 4, 5, 6, 7);
    v |= __builtin_shufflevector(v, v, 2, 3, 0, 1);
    v |= __builtin_shufflevector(v, v, 1, 0, 3, 2);
    return v[0] != 0;
}

// Four floats (an RGBA entry, say), loaded whole.
using Float4 = float __attribute__((vector_size(16)));

// Eight 4-vectors as four 8-lane vectors: lane l of c[j] is component j of q[l].
MICROVOL_LANES_INLINE void transposeQuads(const Float4 (&q)[kLanes], FloatN (&c)[4]) {
    static_assert(kLanes == 8);
    // Pairs (q[l], q[l + 4]) in the two halves, then the 4×4 transpose within each half.
    const FloatN m0 = __builtin_shufflevector(q[0], q[4], 0, 1, 2, 3, 4, 5, 6, 7);
    const FloatN m1 = __builtin_shufflevector(q[1], q[5], 0, 1, 2, 3, 4, 5, 6, 7);
    const FloatN m2 = __builtin_shufflevector(q[2], q[6], 0, 1, 2, 3, 4, 5, 6, 7);
    const FloatN m3 = __builtin_shufflevector(q[3], q[7], 0, 1, 2, 3, 4, 5, 6, 7);
    const FloatN t0 = __builtin_shufflevector(m0, m1, 0, 8, 1, 9, 4, 12, 5, 13);
    const FloatN t1 = __builtin_shufflevector(m0, m1, 2, 10, 3, 11, 6, 14, 7, 15);
    const FloatN t2 = __builtin_shufflevector(m2, m3, 0, 8, 1, 9, 4, 12, 5, 13);
    const FloatN t3 = __builtin_shufflevector(m2, m3, 2, 10, 3, 11, 6, 14, 7, 15);
    c[0] = __builtin_shufflevector(t0, t2, 0, 1, 8, 9, 4, 5, 12, 13);
    c[1] = __builtin_shufflevector(t0, t2, 2, 3, 10, 11, 6, 7, 14, 15);
    c[2] = __builtin_shufflevector(t1, t3, 0, 1, 8, 9, 4, 5, 12, 13);
    c[3] = __builtin_shufflevector(t1, t3, 2, 3, 10, 11, 6, 7, 14, 15);
}

MICROVOL_LANES_INLINE FloatN lerpN(const FloatN& a, const FloatN& b, const FloatN& w) {
    return a + w * (b - a);
}
MICROVOL_LANES_INLINE FloatN splat(float v) {
    return FloatN{} + v;
}
// A vector from a per-lane function, built in registers: writing lanes one by one through
// memory and reading the vector back stalls store forwarding.
template <typename Vector, typename LaneFunction>
MICROVOL_LANES_INLINE Vector laneWise(LaneFunction&& f) {
    static_assert(kLanes == 8);
    return Vector{f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)};
}

// Lane l of the result is the product of v's lanes 0 .. l − 1 (lane 0: 1), by a log-step scan.
MICROVOL_LANES_INLINE FloatN exclusiveProduct(const FloatN& v) {
    static_assert(kLanes == 8);
    const FloatN one = splat(1.0f);
    // Shifted up by 1, 2 and 4 lanes with ones shifted in: inclusive products, then shifted once.
    FloatN p = v * __builtin_shufflevector(one, v, 0, 8, 9, 10, 11, 12, 13, 14);
    p *= __builtin_shufflevector(one, p, 0, 1, 8, 9, 10, 11, 12, 13);
    p *= __builtin_shufflevector(one, p, 0, 1, 2, 3, 8, 9, 10, 11);
    return __builtin_shufflevector(one, p, 0, 8, 9, 10, 11, 12, 13, 14);
}

// The sum and the minimum of a vector's lanes (halves combined first, as allLanes does).
MICROVOL_LANES_INLINE float laneSum(const FloatN& v) {
    Float4 h =
        __builtin_shufflevector(v, v, 0, 1, 2, 3) + __builtin_shufflevector(v, v, 4, 5, 6, 7);
    h += __builtin_shufflevector(h, h, 2, 3, 0, 1);
    h += __builtin_shufflevector(h, h, 1, 0, 3, 2);
    return h[0];
}
MICROVOL_LANES_INLINE float laneMin(const FloatN& v) {
    const Float4 lo = __builtin_shufflevector(v, v, 0, 1, 2, 3);
    const Float4 hi = __builtin_shufflevector(v, v, 4, 5, 6, 7);
    Float4 h = lo < hi ? lo : hi;
    Float4 s = __builtin_shufflevector(h, h, 2, 3, 0, 1);
    h = h < s ? h : s;
    s = __builtin_shufflevector(h, h, 1, 0, 3, 2);
    h = h < s ? h : s;
    return h[0];
}

// Up to kLanes samples of one ray in ray order: index-space position origin + k · step for
// lattice indices k.
struct SampleBatch {
    float origin[3];
    float step[3];
    int count = 0;
    std::array<long, kLanes> k{};
    bool consecutive = true;  // k[l] = k[0] + l: lanes need no per-lane conversion

    bool full() const { return count == kLanes; }
    void clear() {
        count = 0;
        consecutive = true;
    }
    void add(long lattice) {
        consecutive =
            consecutive && (count == 0 || lattice == k[static_cast<std::size_t>(count - 1)] + 1);
        k[static_cast<std::size_t>(count++)] = lattice;
    }
    // Appends lattice samples first, first + 1, ... (n of them; room must remain).
    void append(long first, int n) {
        consecutive =
            consecutive && (count == 0 || first == k[static_cast<std::size_t>(count - 1)] + 1);
        for (int i = 0; i < n; ++i) {
            k[static_cast<std::size_t>(count++)] = first + i;
        }
    }
    // Unused lanes repeat the last sample, so every lane holds a valid position.
    void pad() {
        for (auto i = static_cast<std::size_t>(count); i < kLanes; ++i) {
            k[i] = k[static_cast<std::size_t>(count - 1)];
        }
    }
    // Coordinate a (0 = x, 1 = y, 2 = z) of one sample; positions() gives every lane's with the
    // same arithmetic.
    float position(int a, int lane) const {
        return origin[a] + static_cast<float>(k[static_cast<std::size_t>(lane)]) * step[a];
    }
    MICROVOL_LANES_INLINE FloatN positions(int a) const { return origin[a] + lattice() * step[a]; }
    // Every lane's k as a float (exact: lattice indices stay far below 2^24).
    MICROVOL_LANES_INLINE FloatN lattice() const {
        if (consecutive) {
            const FloatN lane{0, 1, 2, 3, 4, 5, 6, 7};
            const float last = static_cast<float>(count - 1);
            return static_cast<float>(k[0]) + (lane < last ? lane : splat(last));
        }
        return laneWise<FloatN>(
            [&](int l) { return static_cast<float>(k[static_cast<std::size_t>(l)]); });
    }
};

template <typename T>
class BatchProbe {
  public:
    // `batch` must be padded. Computes every lane's value.
    MICROVOL_LANES_INLINE BatchProbe(const Sampler<T>& s, const SampleBatch& batch) : s_(s) {
        const FloatN x = clampN(batch.positions(0), static_cast<float>(s.nx - 1));
        const FloatN y = clampN(batch.positions(1), static_cast<float>(s.ny - 1));
        const FloatN z = clampN(batch.positions(2), static_cast<float>(s.nz - 1));
        const IntN x0 = __builtin_convertvector(x, IntN);  // >= 0: truncation is floor
        const IntN y0 = __builtin_convertvector(y, IntN);
        const IntN z0 = __builtin_convertvector(z, IntN);
        fx_ = x - __builtin_convertvector(x0, FloatN);
        fy_ = y - __builtin_convertvector(y0, FloatN);
        fz_ = z - __builtin_convertvector(z0, FloatN);
        const IntN interior = (x0 >= 1) & (x0 + 2 < s.nx) & (y0 >= 1) & (y0 + 2 < s.ny);
        int firstInterior = 0;
        interiorCount_ = kLanes;
        if (!allLanes(interior)) {
            firstInterior = -1;
            interiorCount_ = 0;
            for (int l = 0; l < kLanes; ++l) {
                interior_[l] = interior[l] != 0;
                if (interior_[l]) {
                    firstInterior = firstInterior < 0 ? l : firstInterior;
                    ++interiorCount_;
                } else {
                    border_[l] = {x0[l], y0[l], z0[l], fx_[l], fy_[l], fz_[l]};
                }
            }
        }
        // Each lane's row (y0) from x0 − 1 in its slices z0 and z0 + 1; border lanes read an
        // interior lane's instead (valid memory, results replaced by the scalar path).
        IntN inPlane = (x0 - 1) + y0 * static_cast<std::int32_t>(s.strideY);
        IntN slice = z0;
        if (interiorCount_ < kLanes && firstInterior >= 0) {
            inPlane = interior != 0 ? inPlane : IntN{} + inPlane[firstInterior];
            slice = interior != 0 ? slice : IntN{} + slice[firstInterior];
        }
        inPlane_ = inPlane;
        slice_ = slice;
        if (interiorCount_ > 0) {
            const std::ptrdiff_t sy = static_cast<std::ptrdiff_t>(s.strideY);
            rowsIn(0);
            rowsIn(1);
            loadRow(0, 0, centre_[0]);
            loadRow(0, sy, centre_[1]);
            loadRow(1, 0, centre_[2]);
            loadRow(1, sy, centre_[3]);
            for (int r = 0; r < 4; ++r) {
                centreLerp_[r] = lerpX(centre_[r]);
            }
            value_ = lerpN(lerpN(centreLerp_[0], centreLerp_[1], fy_),
                           lerpN(centreLerp_[2], centreLerp_[3], fy_), fz_) *
                     s.scale;
        }
        if (interiorCount_ < kLanes) {
            value_ = laneWise<FloatN>(
                [&](int l) { return interior_[l] ? value_[l] : s.trilinear(border_[l]); });
        }
    }

    const FloatN& value() const { return value_; }

    // Every lane's gradient, gray levels per voxel of the smallest spacing.
    MICROVOL_LANES_INLINE void gradient(FloatN& gx, FloatN& gy, FloatN& gz) const {
        if (interiorCount_ > 0) {
            const std::ptrdiff_t sy = static_cast<std::ptrdiff_t>(s_.strideY);
            rowsIn(-1);
            rowsIn(2);
            const auto& l = centreLerp_;
            // x: differences along each centre row.
            FloatN dx[4];
            for (int r = 0; r < 4; ++r) {
                const auto& c = centre_[r].c;
                dx[r] = lerpN(c[2], c[3], fx_) - lerpN(c[0], c[1], fx_);
            }
            gx = lerpN(lerpN(dx[0], dx[1], fy_), lerpN(dx[2], dx[3], fy_), fz_);
            // y: rows (y0−1, z0), (y0+2, z0), (y0−1, z0+1), (y0+2, z0+1).
            const FloatN m0 = lerpRow(0, -sy);
            const FloatN m1 = lerpRow(0, 2 * sy);
            const FloatN m2 = lerpRow(1, -sy);
            const FloatN m3 = lerpRow(1, 2 * sy);
            gy = lerpN(lerpN(l[1], m1, fy_) - lerpN(m0, l[0], fy_),
                       lerpN(l[3], m3, fy_) - lerpN(m2, l[2], fy_), fz_);
            // z: rows (y0, z0−1), (y0+1, z0−1), (y0, z0+2), (y0+1, z0+2).
            const FloatN n0 = lerpRow(-1, 0);
            const FloatN n1 = lerpRow(-1, sy);
            const FloatN n2 = lerpRow(2, 0);
            const FloatN n3 = lerpRow(2, sy);
            gz = lerpN(lerpN(l[2], n2, fz_) - lerpN(n0, l[0], fz_),
                       lerpN(l[3], n3, fz_) - lerpN(n1, l[1], fz_), fy_);
            const float k = s_.scale;
            gx *= k * s_.gradientScale[0];
            gy *= k * s_.gradientScale[1];
            gz *= k * s_.gradientScale[2];
        }
        if (interiorCount_ < kLanes) {
            std::array<Vec3f, kLanes> g;
            for (int l = 0; l < kLanes; ++l) {
                g[l] = interior_[l] ? Vec3f{gx[l], gy[l], gz[l]} : s_.gradient(border_[l]);
            }
            gx = laneWise<FloatN>([&](int l) { return g[l].x; });
            gy = laneWise<FloatN>([&](int l) { return g[l].y; });
            gz = laneWise<FloatN>([&](int l) { return g[l].z; });
        }
    }

  private:
    // Voxels x0−1 .. x0+2 of one row per lane: column i holds voxel x0−1+i.
    struct Row {
        FloatN c[4];
    };

    MICROVOL_LANES_INLINE static FloatN clampN(const FloatN& v, float hi) {
        const FloatN lo = v < 0.0f ? splat(0.0f) : v;
        return lo > hi ? splat(hi) : lo;
    }

    // Each lane's row start (x0 − 1, y0) in its slice z0 + dz, for dz in −1 .. 2 (mutable: the
    // gradient's slices are found when it is asked for).
    MICROVOL_LANES_INLINE void rowsIn(int dz) const {
        auto& rows = rows_[static_cast<std::size_t>(dz + 1)];
        for (int l = 0; l < kLanes; ++l) {
            rows[static_cast<std::size_t>(l)] = s_.planes[slice_[l] + dz] + inPlane_[l];
        }
    }

    // Columns First .. First + Count − 1 of each lane's row in slice z0 + dz, `dy` voxels (whole
    // rows) from (x0 − 1, y0), written to out[0 .. Count − 1]. Written in place: returning rows
    // as aggregates made GCC copy them through integer registers.
    template <int First, int Count>
    MICROVOL_LANES_INLINE void columns(int dz, std::ptrdiff_t dy, FloatN* out) const {
        const auto& rows = rows_[static_cast<std::size_t>(dz + 1)];
        if constexpr (sizeof(T) == 1) {
            static_assert(std::endian::native == std::endian::little, "byte i is bits 8i..8i+7");
            // Scalar loads into lanes: faster than vpgatherdd on the AMD Zen cores measured.
            const UintN packed = laneWise<UintN>([&](int l) {
                std::uint32_t v;
                std::memcpy(&v, rows[static_cast<std::size_t>(l)] + dy, sizeof v);
                return v;
            });
            // Byte i of each lane moved to the lane's low byte, the rest zero (indices >= 32
            // pick from `zero`): one byte shuffle per column instead of a shift and a mask.
#if defined(__clang__)
            // Clang (the fuzz build) has no variable-mask shuffle: the same bytes by shift and
            // mask.
            for (int i = 0; i < Count; ++i) {
                const UintN column = (packed >> (8 * (First + i))) & 0xFFu;
                out[i] = __builtin_convertvector(reinterpret_cast<const IntN&>(column), FloatN);
            }
#else
            using Bytes = std::uint8_t __attribute__((vector_size(4 * kLanes)));
            const Bytes bytes = reinterpret_cast<const Bytes&>(packed);
            const Bytes zero{};
            for (int i = 0; i < Count; ++i) {
                Bytes mask;
                for (int j = 0; j < 4 * kLanes; ++j) {
                    mask[j] = static_cast<std::uint8_t>(j % 4 == 0 ? j + First + i : 32);
                }
                const Bytes column = __builtin_shuffle(bytes, zero, mask);
                out[i] = __builtin_convertvector(reinterpret_cast<const IntN&>(column), FloatN);
            }
#endif
        } else {
            for (int i = 0; i < Count; ++i) {
                out[i] = laneWise<FloatN>([&](int l) {
                    return static_cast<float>(rows[static_cast<std::size_t>(l)][dy + First + i]);
                });
            }
        }
    }
    // The whole row (x0 − 1 .. x0 + 2).
    MICROVOL_LANES_INLINE void loadRow(int dz, std::ptrdiff_t dy, Row& out) const {
        columns<0, 4>(dz, dy, out.c);
    }
    // The row interpolated at each lane's x.
    MICROVOL_LANES_INLINE FloatN lerpRow(int dz, std::ptrdiff_t dy) const {
        FloatN c[2];
        columns<1, 2>(dz, dy, c);
        return lerpN(c[0], c[1], fx_);
    }
    MICROVOL_LANES_INLINE FloatN lerpX(const Row& r) const {
        return lerpN(r.c[1], r.c[2], fx_);
    }

    const Sampler<T>& s_;
    FloatN fx_;
    FloatN fy_;
    FloatN fz_;
    // Filled before use; no initialisers: zeroing a kilobyte per batch costs more than a sample.
    std::array<bool, kLanes> interior_;
    std::array<typename Sampler<T>::Cell, kLanes> border_;  // cells of the border lanes
    IntN inPlane_;  // each lane's offset of (x0 − 1, y0) in its slices' planes
    IntN slice_;    // each lane's z0
    // rows_[dz + 1][l]: lane l's (x0 − 1, y0) in slice z0 + dz (rowsIn).
    mutable std::array<std::array<const T*, kLanes>, 4> rows_;
    int interiorCount_;
    std::array<Row, 4> centre_;  // rows (y0, z0), (y0+1, z0), (y0, z0+1), (y0+1, z0+1)
    std::array<FloatN, 4> centreLerp_;
    FloatN value_;
};

}  // namespace microvol::pipeline::render_detail
