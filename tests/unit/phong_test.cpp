// Phong's specular power against std::pow: integer exponents (repeated multiplication) and
// fractional ones (the interpolated table), on normals near the mirror direction.

#include "pipeline/render/phong.h"

#include <cmath>

#include <gtest/gtest.h>
#include <glm/geometric.hpp>

namespace {

using namespace microvol::pipeline;
using render_detail::FloatN;
using render_detail::kLanes;
using render_detail::Phong;

TEST(Phong, SpecularPowerMatchesPowForIntegerAndFractionalExponents) {
    const glm::vec3 light = glm::normalize(glm::vec3(0.3f, 0.2f, 1.0f));
    const glm::vec3 viewer(0.0f, 0.0f, 1.0f);
    for (const double exponent : {1.0, 20.0, 2.5, 7.25, 63.5}) {
        ShadingParams p;
        p.ambient = 0;
        p.diffuse = 0;
        p.specular = 1;
        p.exponent = exponent;
        p.gradientThreshold = 0;
        const Phong phong(p, light);
        // Normals tilted away from the half vector by growing amounts; gradients point inward.
        FloatN gx;
        FloatN gy;
        FloatN gz;
        glm::vec3 normals[kLanes];
        const glm::vec3 half = glm::normalize(light + viewer);
        for (int l = 0; l < kLanes; ++l) {
            normals[l] =
                glm::normalize(half + glm::vec3(0.015f, -0.01f, 0.0f) * static_cast<float>(l));
            gx[l] = -40.0f * normals[l].x;
            gy[l] = -40.0f * normals[l].y;
            gz[l] = -40.0f * normals[l].z;
        }
        FloatN r{};
        FloatN g{};
        FloatN b{};
        phong.apply(r, g, b, gx, gy, gz, viewer, FloatN{} + 1.0f);
        for (int l = 0; l < kLanes; ++l) {
            const glm::vec3 n = normals[l];
            const glm::vec3 reflected = 2.0f * glm::dot(n, light) * n - light;
            const double expected =
                std::pow(static_cast<double>(glm::dot(reflected, viewer)), exponent);
            ASSERT_GT(expected, 1e-3) << "lane " << l << " below the highlight cutoff";
            // The table's bound is 3e-5; float rounding of the normal adds a little.
            EXPECT_NEAR(r[l], expected, 1e-4) << "exponent " << exponent << " lane " << l;
            EXPECT_EQ(r[l], g[l]);
            EXPECT_EQ(r[l], b[l]);
        }
    }
}

TEST(Phong, MatchesTheTextbookModelWithAnExplicitTwoSidedNormal) {
    // apply() works from dot products of the gradient; here the reference forms the normal
    // n = −g / |g|, flips it to face the viewer, reflects the light about it and evaluates
    // eq. 5-6 in double. Gradients in every octant, of both orientations, some below the
    // threshold (lit as facing the light, no highlight).
    const glm::vec3 light = glm::normalize(glm::vec3(0.3f, -0.4f, 1.0f));
    const glm::vec3 viewer = glm::normalize(glm::vec3(-0.2f, 0.1f, 1.0f));
    ShadingParams p;
    p.gradientThreshold = 0.5;
    const Phong phong(p, light);
    const float incident = 0.8f;
    int lit = 0;
    int highlighted = 0;
    for (int batch = 0; batch < 64; ++batch) {
        FloatN gx;
        FloatN gy;
        FloatN gz;
        for (int l = 0; l < kLanes; ++l) {
            const int i = batch * kLanes + l;
            // A deterministic spread of directions and lengths (0.05 .. 40 gray levels/voxel).
            const double a = 0.37 * i;
            const double b = 0.23 * i + 0.5;
            const double length = 0.05 + 40.0 * ((i * 7919) % 101) / 100.0;
            gx[l] = static_cast<float>(length * std::cos(a) * std::sin(b));
            gy[l] = static_cast<float>(length * std::sin(a) * std::sin(b));
            gz[l] = static_cast<float>(length * std::cos(b));
        }
        const FloatN base = FloatN{} + 0.5f;
        FloatN r = base;
        FloatN g = base;
        FloatN bl = base;
        phong.apply(r, g, bl, gx, gy, gz, viewer, FloatN{} + incident);
        for (int l = 0; l < kLanes; ++l) {
            const glm::dvec3 grad(gx[l], gy[l], gz[l]);
            const glm::dvec3 L(light);
            const glm::dvec3 V(viewer);
            double expected = 0.5 * (p.ambient + p.diffuse * incident);
            if (glm::length(grad) >= p.gradientThreshold) {
                glm::dvec3 n = -grad / glm::length(grad);
                if (glm::dot(n, V) < 0) {
                    n = -n;
                }
                const double nl = glm::dot(n, L);
                const double rv = glm::dot(2.0 * nl * n - L, V);
                expected = 0.5 * (p.ambient + p.diffuse * incident * std::max(nl, 0.0)) +
                           (rv > 0 ? p.specular * incident * std::pow(rv, p.exponent) : 0.0);
                ++lit;
                highlighted += rv > 0.5 ? 1 : 0;
            }
            // Highlights below (R·V)^n = 1e-4 are left out by design; float rounding adds little.
            const double tolerance = p.specular * incident * 1e-4 + 5e-6;
            EXPECT_NEAR(r[l], expected, tolerance) << "batch " << batch << " lane " << l;
            EXPECT_EQ(r[l], g[l]);
            EXPECT_EQ(r[l], bl[l]);
        }
    }
    EXPECT_GT(lit, 400);         // most gradients are above the threshold
    EXPECT_GT(highlighted, 10);  // and some catch the highlight
}

}  // namespace
