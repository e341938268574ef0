#pragma once

// Voxel access for the ray caster: trilinear samples and central-difference gradients of a
// volume's density, in gray levels on the 0-255 scale, at index positions (voxel centres at
// integers). Internal to pipeline/render.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/volume/volume.h"

namespace microvol::pipeline::render_detail {

struct Vec3f {
    float x;
    float y;
    float z;
};

inline float lerp(float a, float b, float w) {
    return a + w * (b - a);
}

// A voxel by its slice and its offset within the slice's plane (x + y · width).
struct VoxelIndex {
    int z;
    std::size_t offset;
};

// Every slice's plane of one channel, by z (the volume's planes are separate allocations: see
// volume.h).
template <typename T>
std::vector<const T*> planePointers(const std::vector<cv::Mat>& planes) {
    std::vector<const T*> pointers;
    pointers.reserve(planes.size());
    for (const cv::Mat& plane : planes) {
        pointers.push_back(reinterpret_cast<const T*>(plane.data));
    }
    return pointers;
}

// The density planes as a Sampler reads them: planePointers with the edge slices repeated, once
// below and twice above (table[0] and table[1] are slice 0, table[nz + 1] and table[nz + 2]
// slice nz - 1). Sampler::planes points at table[1], so slices z0 - 1 .. z0 + 2 of any cell are
// in the table and clamp to the edge in z as the scalar path's indices do: no sample takes the
// scalar path for z alone (the first and last sections are often all tissue).
template <typename T>
std::vector<const T*> samplerPlanes(const std::vector<cv::Mat>& planes) {
    std::vector<const T*> table = planePointers<T>(planes);
    if (!table.empty()) {
        table.insert(table.begin(), table.front());
        table.push_back(table.back());
        table.push_back(table.back());
    }
    return table;
}

template <typename T>
struct Sampler {
    const T* const* planes;  // [z]: slice z's samples, x fastest; [-1], [nz], [nz + 1]: the edges
    int nx;
    int ny;
    int nz;
    std::size_t strideY;
    float scale;  // 1 for 8-bit, 1/257 for 16-bit
    // Gradient scaling per axis: 1 / (2 · spacing_axis / smallest spacing).
    float gradientScale[3];

    // A grid cell (clamped to the grid): its lower corner and the fractions of the position.
    // BatchProbe (sample_batch.h) computes them for a batch of samples at once.
    struct Cell {
        int x0;
        int y0;
        int z0;
        float fx;
        float fy;
        float fz;
    };

    const T* at(int x, int y, int z) const {
        return planes[z] + static_cast<std::size_t>(x) + static_cast<std::size_t>(y) * strideY;
    }

    // The voxel nearest to (x, y, z), clamped to the grid.
    VoxelIndex nearest(float x, float y, float z) const {
        const auto clampRound = [](float v, int n) {
            return std::clamp(static_cast<int>(std::lround(v)), 0, n - 1);
        };
        return {clampRound(z, nz), static_cast<std::size_t>(clampRound(x, nx)) +
                                       static_cast<std::size_t>(clampRound(y, ny)) * strideY};
    }

    // Trilinear sample, clamp-to-edge.
    float trilinear(const Cell& c) const {
        const int x1 = std::min(c.x0 + 1, nx - 1);
        const int y1 = std::min(c.y0 + 1, ny - 1);
        const int z1 = std::min(c.z0 + 1, nz - 1);
        const auto row = [&](int y, int z) {
            return lerp(static_cast<float>(*at(c.x0, y, z)), static_cast<float>(*at(x1, y, z)),
                        c.fx);
        };
        return lerp(lerp(row(c.y0, c.z0), row(y1, c.z0), c.fy),
                    lerp(row(c.y0, z1), row(y1, z1), c.fy), c.fz) *
               scale;
    }

    // Central differences of the trilinear field, f(p + e_a) − f(p − e_a) per axis (the
    // per-voxel central differences of eq. 3, trilinearly interpolated), from the 2×2×2 cell
    // around p and its 24 face neighbours, clamp-to-edge; identical to six full trilinear
    // samples wherever p ± e_a stays inside the grid.
    Vec3f gradient(const Cell& c) const {
        const int xs[4] = {std::max(c.x0 - 1, 0), c.x0, std::min(c.x0 + 1, nx - 1),
                           std::min(c.x0 + 2, nx - 1)};
        const int ys[4] = {std::max(c.y0 - 1, 0), c.y0, std::min(c.y0 + 1, ny - 1),
                           std::min(c.y0 + 2, ny - 1)};
        const int zs[4] = {std::max(c.z0 - 1, 0), c.z0, std::min(c.z0 + 1, nz - 1),
                           std::min(c.z0 + 2, nz - 1)};
        const auto v = [&](int i, int j, int k) {
            return static_cast<float>(*at(xs[i], ys[j], zs[k]));
        };
        // Difference along x in each of the four (y, z) rows of the cell, then blended in y, z.
        const auto dx = [&](int j, int k) {
            return lerp(v(2, j, k), v(3, j, k), c.fx) - lerp(v(0, j, k), v(1, j, k), c.fx);
        };
        const auto dy = [&](int i, int k) {
            return lerp(v(i, 2, k), v(i, 3, k), c.fy) - lerp(v(i, 0, k), v(i, 1, k), c.fy);
        };
        const auto dz = [&](int i, int j) {
            return lerp(v(i, j, 2), v(i, j, 3), c.fz) - lerp(v(i, j, 0), v(i, j, 1), c.fz);
        };
        const float gx = lerp(lerp(dx(1, 1), dx(2, 1), c.fy), lerp(dx(1, 2), dx(2, 2), c.fy), c.fz);
        const float gy = lerp(lerp(dy(1, 1), dy(2, 1), c.fx), lerp(dy(1, 2), dy(2, 2), c.fx), c.fz);
        const float gz = lerp(lerp(dz(1, 1), dz(2, 1), c.fx), lerp(dz(1, 2), dz(2, 2), c.fx), c.fy);
        return scaled(gx, gy, gz);
    }

    Vec3f scaled(float gx, float gy, float gz) const {
        return {gx * scale * gradientScale[0], gy * scale * gradientScale[1],
                gz * scale * gradientScale[2]};
    }
};

// `planes`: samplerPlanes of v's density (kept alive by the caller).
template <typename T>
Sampler<T> makeSampler(const Volume& v, const std::vector<const T*>& planes) {
    Sampler<T> s{planes.data() + 1,
                 v.width(),
                 v.height(),
                 v.depth(),
                 static_cast<std::size_t>(v.width()),
                 v.bits() == 16 ? 1.0f / 257.0f : 1.0f,
                 {}};
    const double smallest = std::min({v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm()});
    const double spacing[3] = {v.spacingXUm(), v.spacingYUm(), v.meanThicknessUm()};
    for (int a = 0; a < 3; ++a) {
        s.gradientScale[a] = static_cast<float>(1.0 / (2.0 * spacing[a] / smallest));
    }
    return s;
}

}  // namespace microvol::pipeline::render_detail
