#pragma once

// Phong illumination (eq. 5-6) resolved once per frame: the light in world coordinates and
// how (R·V)^n is computed. Internal to pipeline/render.

#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vec3.hpp>

#include "pipeline/render/renderer.h"
#include "pipeline/render/sample_batch.h"

namespace microvol::pipeline::render_detail {

class Phong {
  public:
    // `light`: unit vector toward the light, world coordinates.
    Phong(const ShadingParams& p, const glm::vec3& light)
        : ka_(static_cast<float>(p.ambient)),
          kd_(static_cast<float>(p.diffuse)),
          ks_(static_cast<float>(p.specular)),
          threshold_(static_cast<float>(p.gradientThreshold)),
          light_(light) {
        // (R·V)^n < 1e-4 below the cutoff: no highlight there. An integer exponent (the usual
        // case) is applied by repeated multiplication; any other comes from a table over
        // (cutoff, 1] interpolated linearly, whose spacing h makes the error at most n² h² / 8:
        // h = (1 − cutoff) / (64 n) keeps that below 3e-5 (1/100 of a gray level) for any n.
        const double n = p.exponent;
        cutoff_ = n > 0 ? static_cast<float>(std::pow(1e-4, 1.0 / n)) : 0.0f;
        if (n == std::floor(n)) {
            integerExponent_ = static_cast<unsigned>(n);
        } else {
            const int intervals =
                std::max(16, static_cast<int>(std::ceil(64.0 * n * (1.0 - cutoff_))));
            perUnit_ = static_cast<float>(intervals) / (1.0f - cutoff_);
            power_.resize(static_cast<std::size_t>(intervals) + 2);
            for (std::size_t i = 0; i < power_.size(); ++i) {
                const double rv = std::min(1.0, cutoff_ + static_cast<double>(i) / perUnit_);
                power_[i] = static_cast<float>(std::pow(rv, n));
            }
        }
    }

    // Lights the colours (r, g, b) of a batch of samples with gradients (gx, gy, gz) (gray
    // levels per voxel); `viewer` is the unit vector toward the viewer, `incident` the light
    // reaching each sample (Ii, attenuated). Below the gradient threshold a sample is lit as if
    // facing the light, without highlight.
    MICROVOL_LANES_INLINE void apply(FloatN& r, FloatN& g, FloatN& b, const FloatN& gx,
                                     const FloatN& gy, const FloatN& gz, const glm::vec3& viewer,
                                     const FloatN& incident) const {
        // With n = ±g / |g| (the sign making n face the viewer) only dot products of the gradient
        // are needed: n·L = ±(g·L) / |g| and R·V = 2 (n·L)(n·V) − L·V = 2 (g·L)(g·V) / |g|² − L·V,
        // where the signs cancel. No normal vector is formed: fewer operations and a shorter
        // chain from the gradient to the colour.
        const FloatN squared = gx * gx + gy * gy + gz * gz;
        const FloatN gl = gx * light_.x + gy * light_.y + gz * light_.z;
        const FloatN gv = gx * viewer.x + gy * viewer.y + gz * viewer.z;
        const IntN useNormal = (squared >= threshold_ * threshold_) & (squared > 0.0f);
        const FloatN safe = useNormal != 0 ? squared : splat(1.0f);
        const FloatN inverseLength =
            splat(1.0f) / laneWise<FloatN>([&](int l) { return std::sqrt(safe[l]); });
        // n = −g / |g| faces the viewer unless g·V > 0, where it is flipped (two-sided).
        const FloatN glScaled = gl * inverseLength;
        const FloatN nl = gv > 0.0f ? glScaled : -glScaled;
        const FloatN facing = useNormal != 0 ? (nl > 0.0f ? nl : splat(0.0f)) : splat(1.0f);
        const FloatN lit = ka_ + kd_ * incident * facing;
        const FloatN rv =
            2.0f * (gl * gv) * (inverseLength * inverseLength) - lightDotViewer(viewer);
        const IntN shines = (useNormal != 0) & (rv > cutoff_);
        const FloatN highlight = shines != 0 ? ks_ * incident * power(rv) : splat(0.0f);
        r = r * lit + highlight;
        g = g * lit + highlight;
        b = b * lit + highlight;
    }

  private:
    float lightDotViewer(const glm::vec3& viewer) const {
        return light_.x * viewer.x + light_.y * viewer.y + light_.z * viewer.z;
    }

    // rv^n for lanes with rv in (cutoff, 1] (others get a value to be masked off).
    MICROVOL_LANES_INLINE FloatN power(const FloatN& rv) const {
        if (power_.empty()) {
            FloatN result = splat(1.0f);
            FloatN square = rv;
            for (unsigned e = integerExponent_; e != 0; e >>= 1) {
                if ((e & 1u) != 0) {
                    result *= square;
                }
                square *= square;
            }
            return result;
        }
        const FloatN offset = rv - cutoff_;
        const FloatN x =
            (offset < 0.0f ? splat(0.0f)
                           : (offset > 1.0f - cutoff_ ? splat(1.0f - cutoff_) : offset)) *
            perUnit_;
        IntN i = __builtin_convertvector(x, IntN);
        const int lastInterval = static_cast<int>(power_.size()) - 2;
        i = i > lastInterval ? IntN{} + lastInterval : i;
        const FloatN w = x - __builtin_convertvector(i, FloatN);
        const FloatN below =
            laneWise<FloatN>([&](int l) { return power_[static_cast<std::size_t>(i[l])]; });
        const FloatN above =
            laneWise<FloatN>([&](int l) { return power_[static_cast<std::size_t>(i[l]) + 1]; });
        return below + w * (above - below);
    }

    float ka_;
    float kd_;
    float ks_;
    float threshold_;
    glm::vec3 light_;
    float cutoff_ = 0;
    float perUnit_ = 1;
    unsigned integerExponent_ = 0;
    std::vector<float> power_;  // fractional exponents
};

}  // namespace microvol::pipeline::render_detail
