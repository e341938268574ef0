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

}  // namespace
