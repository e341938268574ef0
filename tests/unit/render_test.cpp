// Renderer correctness against closed-form results (OpenVKL's order: analytic volumes first).

#include "pipeline/render/renderer.h"

#include <atomic>
#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image.h"
#include "tests/support/mat_helpers.h"
#include "tests/support/reference_render.h"

namespace microvol::pipeline {
namespace {

Volume uniformVolume(int n, int depth, std::uint8_t value, double dz = 1.0) {
    auto v =
        Volume::create(n, n, std::vector<double>(static_cast<std::size_t>(depth), dz), 8, 1.0, 1.0);
    EXPECT_TRUE(v);
    for (int z = 0; z < depth; ++z) {
        v->slice(z).setTo(cv::Scalar(value));
    }
    return *v;
}

RenderParams plain(int size) {
    RenderParams p;
    p.width = size;
    p.height = size;
    p.shading.enabled = false;
    p.background = {0, 0, 0, 0};
    p.terminationTransmittance = 0;
    return p;
}

double alphaOf(const cv::Mat& image, int x, int y) {
    return image.at<cv::Vec4b>(y, x)[3] / 255.0;
}

TEST(Render, UniformSlabCompositesToOneMinusTransmittanceToTheN) {
    const Volume v = uniformVolume(20, 20, 50);
    RenderParams p = plain(1);
    p.classifier.density.expConstant = 200;  // a moderate opacity at f = 50
    p.classifier.density.opacityScale = 0.1;
    const double alpha = classifyDensity(p.classifier.density, 50).a;
    ASSERT_GT(alpha, 0.02);
    ASSERT_LT(alpha, 0.2);
    for (double step : {1.0, 0.5, 0.25}) {
        p.stepVoxels = step;
        RenderStats stats;
        auto image = VolumeRenderer(v).render(p, &stats);
        ASSERT_TRUE(image) << image.error().message();
        // The central ray crosses 20 voxels: 20 / step samples on the lattice.
        EXPECT_EQ(stats.samples, static_cast<std::uint64_t>(std::lround(20 / step)));
        const double n = static_cast<double>(stats.samples);
        const double corrected = 1.0 - std::pow(1.0 - alpha, step);
        const double expected = 1.0 - std::pow(1.0 - corrected, n);
        EXPECT_NEAR(alphaOf(*image, 0, 0), expected, 0.5 / 255 + 1e-6) << "step " << step;
        // Opacity correction makes the result independent of the step.
        EXPECT_NEAR(expected, 1.0 - std::pow(1.0 - alpha, 20.0), 1e-9);
    }
}

TEST(Render, RayStopsAfterTheSampleThatTakesItBelowTheTerminationTransmittance) {
    // Thresholds between (1 − α)^(m − 1) and (1 − α)^m stop the ray after exactly m samples,
    // wherever m falls in a batch of lanes: its alpha is 1 − (1 − α)^m, one more sample would
    // add about 6 gray levels.
    const Volume v = uniformVolume(20, 20, 50);
    RenderParams p = plain(1);
    p.classifier.density.expConstant = 200;
    p.classifier.density.opacityScale = 0.1;
    const double alpha = classifyDensity(p.classifier.density, 50).a;
    ASSERT_GT(alpha, 0.02);
    for (int m = 1; m <= 17; ++m) {
        p.terminationTransmittance = std::pow(1.0 - alpha, m - 0.5);
        RenderStats stats;
        auto image = VolumeRenderer(v).render(p, &stats);
        ASSERT_TRUE(image) << image.error().message();
        EXPECT_NEAR(alphaOf(*image, 0, 0), 1.0 - std::pow(1.0 - alpha, m), 0.5 / 255 + 1e-6)
            << "stop after " << m;
        // Samples are taken a batch (at most 16) at a time: the batch holding sample m is the
        // last one.
        EXPECT_GE(stats.samples, static_cast<std::uint64_t>(m));
        EXPECT_LT(stats.samples, static_cast<std::uint64_t>(m) + 16) << "stop after " << m;
    }
}

TEST(Render, EmptyVolumeGivesTheBackgroundAndSkipsEverything) {
    const Volume v = uniformVolume(24, 24, 255);  // glass everywhere: transparent
    RenderParams p = plain(32);
    p.background = {0.2, 0.4, 0.6, 1.0};
    p.camera.azimuthDeg = 25;
    p.camera.elevationDeg = 10;
    RenderStats stats;
    auto image = VolumeRenderer(v).render(p, &stats);
    ASSERT_TRUE(image);
    const cv::Vec4b bg(51, 102, 153, 255);
    for (int y = 0; y < image->rows; ++y) {
        for (int x = 0; x < image->cols; ++x) {
            ASSERT_EQ(image->at<cv::Vec4b>(y, x), bg) << x << "," << y;
        }
    }
    EXPECT_EQ(stats.samples, 0u);
}

// A sphere as a smooth field: gray 128 exactly on the surface, darker inside, lighter outside
// (16 gray levels per voxel), so the trilinear iso-surface at 128 is the analytic sphere.
Volume sphere(int n, double radius) {
    auto v =
        Volume::create(n, n, std::vector<double>(static_cast<std::size_t>(n), 1.0), 8, 1.0, 1.0);
    const double c = (n - 1) / 2.0;
    for (int z = 0; z < n; ++z) {
        cv::Mat s = v->slice(z);
        for (int y = 0; y < n; ++y) {
            for (int x = 0; x < n; ++x) {
                const double r =
                    std::sqrt((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c));
                s.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(
                    std::clamp(std::lround(128 + 16 * (r - radius)), 0L, 255L));
            }
        }
    }
    return *v;
}

// Opaque below gray 128, clear above: a hard iso-surface.
RenderParams hardSurface(int size) {
    RenderParams p = plain(size);
    p.classifier.kind = ClassifierKind::Drebin;
    p.classifier.drebin.materials = {{"inside", 0, 0, 127.9, 128.0, 1.0, {1, 1, 1}}};
    p.stepVoxels = 0.25;
    return p;
}

double silhouetteRadiusPx(const cv::Mat& image) {
    int count = 0;
    for (int y = 0; y < image.rows; ++y) {
        for (int x = 0; x < image.cols; ++x) {
            count += alphaOf(image, x, y) > 0.5 ? 1 : 0;
        }
    }
    return std::sqrt(count / std::numbers::pi);
}

TEST(Render, AThinSliceBetweenThickOnesStaysVisible) {
    // Thicknesses 1, 1 and 10 µm; a dark square in the first slice only. Resampled to the mean
    // thickness (4 µm), slice 0's plane would fall between centres and the square vanish.
    auto v = Volume::create(40, 40, {1, 1, 10}, 8, 1, 1);
    ASSERT_TRUE(v);
    for (int z = 0; z < 3; ++z) {
        v->slice(z).setTo(255);
    }
    v->slice(0)(cv::Rect(15, 15, 10, 10)).setTo(0);
    const VolumeRenderer renderer(*v);
    RenderParams p = plain(64);  // face-on: looking along +z through the stack
    auto image = renderer.render(p);
    ASSERT_TRUE(image) << image.error().message();
    const auto& centre = image->at<cv::Vec4b>(32, 32);
    const auto& corner = image->at<cv::Vec4b>(2, 2);
    EXPECT_GT(centre[0], 20) << "the square of the 1 µm slice is not in the render";
    EXPECT_LT(corner[0], 5) << "glass is transparent";
}

TEST(Render, SphereSilhouetteMatchesItsProjectedRadius) {
    constexpr int kN = 64;
    constexpr double kRadius = 20.0;
    const Volume v = sphere(kN, kRadius);
    const VolumeRenderer renderer(v);
    const double boundingRadius = 0.5 * kN * std::sqrt(3.0);
    RenderParams p = hardSurface(256);
    auto ortho = renderer.render(p);
    ASSERT_TRUE(ortho);
    EXPECT_NEAR(silhouetteRadiusPx(*ortho), kRadius * 128.0 / boundingRadius, 0.75);

    p.camera.projection = Projection::Perspective;
    p.camera.fieldOfViewDeg = 40;
    auto persp = renderer.render(p);
    ASSERT_TRUE(persp);
    const double half = 20.0 * std::numbers::pi / 180.0;
    const double distance = boundingRadius / std::sin(half);  // the bounding sphere fits
    const double expected = std::tan(std::asin(kRadius / distance)) / std::tan(half) * 128.0;
    EXPECT_NEAR(silhouetteRadiusPx(*persp), expected, 0.75);
    // Zoom 2 doubles the ortho radius.
    p.camera.projection = Projection::Orthographic;
    p.camera.zoom = 2;
    auto zoomed = renderer.render(p);
    ASSERT_TRUE(zoomed);
    EXPECT_NEAR(silhouetteRadiusPx(*zoomed), 2 * kRadius * 128.0 / boundingRadius, 1.0);
}

cv::Rect opaqueBox(const cv::Mat& image) {
    cv::Mat mask(image.size(), CV_8U);
    for (int y = 0; y < image.rows; ++y) {
        for (int x = 0; x < image.cols; ++x) {
            mask.at<std::uint8_t>(y, x) = alphaOf(image, x, y) > 0.5 ? 255 : 0;
        }
    }
    return cv::boundingRect(mask);
}

TEST(Render, AnisotropicSpacingStretchesTheImage) {
    // A dense cube of 16³ voxels, slices three times as thick as the pixels are wide: seen from
    // the side it is three times as wide (z) as it is high (y).
    const Volume v = uniformVolume(16, 16, 0, 3.0);
    RenderParams p = hardSurface(200);
    p.camera.azimuthDeg = 90;
    auto image = VolumeRenderer(v).render(p);
    ASSERT_TRUE(image);
    const cv::Rect box = opaqueBox(*image);
    EXPECT_NEAR(static_cast<double>(box.width) / box.height, 3.0, 0.1);
    p.camera.azimuthDeg = 0;  // face-on: square
    auto face = VolumeRenderer(v).render(p);
    ASSERT_TRUE(face);
    const cv::Rect faceBox = opaqueBox(*face);
    EXPECT_NEAR(static_cast<double>(faceBox.width) / faceBox.height, 1.0, 0.05);
}

TEST(Render, GradientOfALinearRampIsExact) {
    // f = 2x + 3y + 5z gray levels per voxel; z slices twice the pixel size, so per unit length
    // (one pixel) the z gradient is 2.5.
    auto v = Volume::create(12, 12, std::vector<double>(10, 2.0), 8, 1.0, 1.0);
    ASSERT_TRUE(v);
    for (int z = 0; z < 10; ++z) {
        for (int y = 0; y < 12; ++y) {
            for (int x = 0; x < 12; ++x) {
                v->slice(z).at<std::uint8_t>(y, x) =
                    static_cast<std::uint8_t>(2 * x + 3 * y + 5 * z);
            }
        }
    }
    const auto g = volumeGradient(*v, 5.3, 6.7, 4.2);
    EXPECT_NEAR(g[0], 2.0, 1e-4);
    EXPECT_NEAR(g[1], 3.0, 1e-4);
    EXPECT_NEAR(g[2], 2.5, 1e-4);
}

// Random voxels of `bits` (8 or 16), 1.5 µm pixels and 3 µm sections (z spacing ratio 2).
Result<Volume> randomVolume(int width, int height, int depth, int bits, cv::RNG& rng) {
    auto v = Volume::create(
        width, height, std::vector<double>(static_cast<std::size_t>(depth), 3.0), bits, 1.5, 1.5);
    for (int z = 0; v && z < depth; ++z) {
        rng.fill(v->slice(z), cv::RNG::UNIFORM, 0, bits == 8 ? 256 : 65536);
    }
    return v;
}

// A voxel's gray level on the renderer's 0-255 scale.
double grayAt(const Volume& v, int x, int y, int z) {
    return v.bits() == 8 ? v.slice(z).at<std::uint8_t>(y, x)
                         : v.slice(z).at<std::uint16_t>(y, x) / 257.0;
}

TEST(Render, GradientIsTheCentralDifferenceOfTrilinearSamples) {
    // Random 8- and 16-bit voxels; positions anywhere p ± 1 stays inside the grid, so both the
    // vectorised interior path and the clamped border path (cells next to the last voxel) are
    // hit. Reference: (f(p + e) − f(p − e)) / (2 · spacing ratio) with f a plain trilinear
    // interpolation written here.
    for (int bits : {8, 16}) {
        cv::RNG rng(11);
        auto v = randomVolume(11, 9, 8, bits, rng);
        ASSERT_TRUE(v);
        const auto voxel = [&](int x, int y, int z) { return grayAt(*v, x, y, z); };
        const auto trilinear = [&](double x, double y, double z) {
            const int x0 = static_cast<int>(std::floor(x));
            const int y0 = static_cast<int>(std::floor(y));
            const int z0 = static_cast<int>(std::floor(z));
            double sum = 0;
            for (int c = 0; c < 8; ++c) {
                const int dx = c & 1;
                const int dy = (c >> 1) & 1;
                const int dz = c >> 2;
                const double w = (dx != 0 ? x - x0 : 1 - (x - x0)) *
                                 (dy != 0 ? y - y0 : 1 - (y - y0)) *
                                 (dz != 0 ? z - z0 : 1 - (z - z0));
                if (w > 0) {
                    sum += w * voxel(x0 + dx, y0 + dy, z0 + dz);
                }
            }
            return sum;
        };
        const double ratio[3] = {1.0, 1.0, 2.0};  // spacing / smallest spacing (1.5, 1.5, 3)
        for (int i = 0; i < 300; ++i) {
            const double p[3] = {rng.uniform(1.0, v->width() - 2.0),
                                 rng.uniform(1.0, v->height() - 2.0),
                                 rng.uniform(1.0, v->depth() - 2.0)};
            const auto g = volumeGradient(*v, p[0], p[1], p[2]);
            for (int a = 0; a < 3; ++a) {
                double plus[3] = {p[0], p[1], p[2]};
                double minus[3] = {p[0], p[1], p[2]};
                plus[a] += 1;
                minus[a] -= 1;
                const double expected = (trilinear(plus[0], plus[1], plus[2]) -
                                         trilinear(minus[0], minus[1], minus[2])) /
                                        (2 * ratio[a]);
                EXPECT_NEAR(g[a], expected, 2e-3 * (1 + std::abs(expected)))
                    << bits << "-bit, axis " << a << " at " << p[0] << ", " << p[1] << ", " << p[2];
            }
        }
    }
}

TEST(Render, GradientAtTheFirstAndLastSlicesClampsToTheEdge) {
    // Samples between the first two and the last two slices (and on the first and last), away
    // from the x and y borders: the vector path reads the slices beyond the edge through the
    // sampler's padded plane table (samplerPlanes). Reference, written here in double: the
    // per-voxel central differences with the neighbour's index clamped to the grid, blended
    // trilinearly over the sample's cell (its upper corner clamped too), over 2 · spacing ratio;
    // and the value, a trilinear sample of the clamped cell.
    for (int bits : {8, 16}) {
        cv::RNG rng(23);
        auto v = randomVolume(12, 10, 6, bits, rng);
        ASSERT_TRUE(v);
        const int n[3] = {v->width(), v->height(), v->depth()};
        const auto voxel = [&](int x, int y, int z) { return grayAt(*v, x, y, z); };
        const auto clamped = [&](int i, int a) { return std::clamp(i, 0, n[a] - 1); };
        const auto difference = [&](const int(&c)[3], int a) {
            int plus[3] = {c[0], c[1], c[2]};
            int minus[3] = {c[0], c[1], c[2]};
            plus[a] = clamped(c[a] + 1, a);
            minus[a] = clamped(c[a] - 1, a);
            return voxel(plus[0], plus[1], plus[2]) - voxel(minus[0], minus[1], minus[2]);
        };
        const double ratio[3] = {1.0, 1.0, 2.0};  // spacing / smallest spacing (1.5, 1.5, 3)
        std::vector<double> zs = {0.0, n[2] - 1.0};
        for (int i = 0; i < 100; ++i) {
            zs.push_back(rng.uniform(0.0, 1.0));
            zs.push_back(rng.uniform(n[2] - 2.0, n[2] - 1.0));
        }
        for (const double z : zs) {
            const double p[3] = {rng.uniform(1.0, n[0] - 3.0), rng.uniform(1.0, n[1] - 3.0), z};
            const int base[3] = {static_cast<int>(p[0]), static_cast<int>(p[1]),
                                 static_cast<int>(p[2])};
            double expected[3] = {0, 0, 0};
            double value = 0;
            for (int c = 0; c < 8; ++c) {
                const int d[3] = {c & 1, (c >> 1) & 1, c >> 2};
                double w = 1;
                int corner[3];
                for (int a = 0; a < 3; ++a) {
                    const double f = p[a] - base[a];
                    w *= d[a] != 0 ? f : 1 - f;
                    corner[a] = clamped(base[a] + d[a], a);
                }
                value += w * voxel(corner[0], corner[1], corner[2]);
                for (int a = 0; a < 3; ++a) {
                    expected[a] += w * difference(corner, a) / (2 * ratio[a]);
                }
            }
            const auto g = volumeGradient(*v, p[0], p[1], p[2]);
            for (int a = 0; a < 3; ++a) {
                EXPECT_NEAR(g[a], expected[a], 2e-3 * (1 + std::abs(expected[a])))
                    << bits << "-bit, axis " << a << " at " << p[0] << ", " << p[1] << ", " << z;
            }
            EXPECT_NEAR(volumeValue(*v, p[0], p[1], p[2]), value, 2e-3 * (1 + value))
                << bits << "-bit at " << p[0] << ", " << p[1] << ", " << z;
        }
    }
}

Volume texturedVolume() {
    auto v = Volume::create(40, 36, std::vector<double>(20, 2.0), 8, 1.0, 1.0);
    cv::RNG rng(7);
    for (int z = 0; z < 20; ++z) {
        cv::Mat s = v->slice(z);
        s.setTo(cv::Scalar(255));
        cv::circle(s, cv::Point(20, 18), 14 - std::abs(z - 10) / 2, cv::Scalar(120), cv::FILLED);
        cv::circle(s, cv::Point(16 + z % 5, 15), 4, cv::Scalar(10), cv::FILLED);
        cv::Mat noise(s.size(), CV_8U);
        rng.fill(noise, cv::RNG::UNIFORM, 0, 20);
        cv::subtract(s, noise, s);
    }
    return *v;
}

// A view of texturedVolume() with every stage on (shading, attenuation), for `kind`.
RenderParams texturedView(ClassifierKind kind) {
    RenderParams p;
    p.width = 70;
    p.height = 50;
    p.camera.azimuthDeg = 35;
    p.camera.elevationDeg = 20;
    p.classifier.kind = kind;
    p.classifier.levoy.surfaces.front().value = 100;
    p.attenuation.enabled = true;
    p.attenuation.constant = 500;
    return p;
}

TEST(Render, IdenticalBytesForAnyThreadCountAndWithOrWithoutSkipping) {
    const Volume v = texturedVolume();
    const VolumeRenderer renderer(v);
    for (ClassifierKind kind :
         {ClassifierKind::Density, ClassifierKind::Levoy, ClassifierKind::Drebin}) {
        const RenderParams p = texturedView(kind);
        RenderSchedule schedule;
        schedule.threads = 1;
        auto one = renderer.render(p, nullptr, {}, schedule);
        ASSERT_TRUE(one);
        cv::Mat alpha;
        cv::extractChannel(*one, alpha, 3);
        EXPECT_GT(cv::countNonZero(alpha), 100) << "nothing rendered";
        for (int threads : {2, 8}) {
            schedule.threads = threads;
            auto many = renderer.render(p, nullptr, {}, schedule);
            ASSERT_TRUE(many);
            EXPECT_EQ(microvol::testing::countDifferences(*one, *many), 0)
                << classifierName(kind) << " threads " << threads;
        }
        schedule.emptySpaceSkipping = false;
        auto unskipped = renderer.render(p, nullptr, {}, schedule);
        ASSERT_TRUE(unskipped);
        EXPECT_EQ(microvol::testing::countDifferences(*one, *unskipped), 0) << classifierName(kind);
    }
}

TEST(Render, BaselineAndAvx2BuildsGiveTheSameImage) {
    // The ray loop is built for the baseline ISA and for AVX2/FMA; on a CPU with AVX2 this
    // compares the two. Fused multiply-adds round differently, so equal within one gray level.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
    const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
    const bool avx2 = false;  // the renderer has no AVX2 build here
#endif
    if (!avx2) {
        GTEST_SKIP() << "no AVX2/FMA on this CPU (or build): both calls would take the baseline "
                        "build, nothing to compare";
    }
    const Volume v = texturedVolume();
    const VolumeRenderer renderer(v);
    for (ClassifierKind kind :
         {ClassifierKind::Density, ClassifierKind::Levoy, ClassifierKind::Drebin}) {
        const RenderParams p = texturedView(kind);
        auto wide = renderer.render(p);
        RenderSchedule baselineBuild;
        baselineBuild.wideVectors = false;
        auto baseline = renderer.render(p, nullptr, {}, baselineBuild);
        ASSERT_TRUE(wide);
        ASSERT_TRUE(baseline);
        cv::Mat diff;
        cv::absdiff(*wide, *baseline, diff);
        double worst = 0;
        cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
        EXPECT_LE(worst, 1.0) << classifierName(kind);
        cv::Mat alpha;
        cv::extractChannel(*baseline, alpha, 3);
        EXPECT_GT(cv::countNonZero(alpha), 100) << "nothing rendered";
    }
}

TEST(Render, PreviewHasTheRequestedSizeAndTakesFewerSamples) {
    const Volume v = texturedVolume();
    const VolumeRenderer renderer(v);
    RenderParams p;
    p.width = 64;
    p.height = 48;
    RenderStats full;
    RenderStats quick;
    ASSERT_TRUE(renderer.render(p, &full));
    p.preview = true;
    auto preview = renderer.render(p, &quick);
    ASSERT_TRUE(preview);
    EXPECT_EQ(preview->size(), cv::Size(64, 48));
    EXPECT_LT(quick.samples * 4, full.samples);
}

// Purpose: a render stops once its caller says so. The question is asked per tile; answering
// "cancelled" at the fifth question fails the render with Cancelled before most tiles ran, and a
// caller that never cancels gets the same image as one without the question.
TEST(Render, StopsWhenCancelledAndIsUnchangedOtherwise) {
    const Volume v = texturedVolume();
    const VolumeRenderer renderer(v);
    RenderParams p;
    p.width = 256;
    p.height = 256;  // 256 tiles
    RenderSchedule oneThread;
    oneThread.threads = 1;  // the questions come in tile order
    std::atomic<int> asked{0};
    const auto stopped = renderer.render(
        p, nullptr, [&] { return ++asked >= 5; }, oneThread);
    ASSERT_FALSE(stopped);
    EXPECT_EQ(stopped.error().code(), ErrorCode::Cancelled);
    EXPECT_LT(asked.load(), 64) << "tiles kept running after the cancellation";
    std::atomic<int> patient{0};
    auto kept = renderer.render(
        p, nullptr, [&] { return ++patient < 0; }, oneThread);
    auto plain = renderer.render(p);
    ASSERT_TRUE(kept && plain);
    EXPECT_EQ(patient.load(), 256);
    EXPECT_TRUE(microvol::testing::sameImage(*kept, *plain));
}

TEST(Render, ValidatesParameters) {
    const Volume v = uniformVolume(4, 4, 100);
    const VolumeRenderer renderer(v);
    const auto message = [&](auto mutate) {
        RenderParams p;
        mutate(p);
        auto r = renderer.render(p);
        return r ? std::string("accepted") : r.error().message();
    };
    EXPECT_EQ(message([](RenderParams& p) { p.width = 0; }),
              "render: image size must be within 1..8192 px, got 0x512");
    EXPECT_EQ(message([](RenderParams& p) { p.stepVoxels = 0; }),
              "render: step must be within [0.05, 16] voxels, got 0");
    EXPECT_NE(message([](RenderParams& p) { p.camera.zoom = -1; }).find("zoom"), std::string::npos);
    EXPECT_NE(message([](RenderParams& p) {
                  p.classifier.density.lSup = 10;
                  p.classifier.density.lInf = 20;
              }).find("L_sup must be > L_inf"),
              std::string::npos);
    EXPECT_NE(message([](RenderParams& p) {
                  p.classifier.kind = ClassifierKind::Levoy;
                  p.classifier.levoy.surfaces.clear();
              }).find("1..16 iso-surfaces"),
              std::string::npos);
    EXPECT_NE(message([](RenderParams& p) {
                  p.shading.lightDirection = {0, 0, 0};
              }).find("light"),
              std::string::npos);
    EXPECT_EQ(message([](RenderParams& p) {
                  p.width = 8;
                  p.height = 8;
              }),
              "accepted");
    RenderSchedule tooMany;
    tooMany.threads = 300;
    RenderParams small;
    small.width = small.height = 8;
    auto r = renderer.render(small, nullptr, {}, tooMany);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message(), "render: threads must be within 0..256, got 300");
}

// Smooth tissue: dark Gaussian blobs on glass, no texture finer than a few voxels, so that the
// renderer's interpolated tables and the reference's exact formulas see nearly the same levels.
Volume blobVolume(int bits) {
    auto v = Volume::create(48, 40, std::vector<double>(14, 3.0), bits, 1.0, 1.0);
    EXPECT_TRUE(v);
    const double centres[3][3] = {{16, 14, 5}, {32, 24, 8}, {22, 30, 3}};
    for (int z = 0; z < v->depth(); ++z) {
        cv::Mat plane = v->slice(z);
        for (int y = 0; y < v->height(); ++y) {
            for (int x = 0; x < v->width(); ++x) {
                double density = 0;
                for (const auto& c : centres) {
                    const double d2 = (x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) +
                                      9.0 * (z - c[2]) * (z - c[2]);  // z in 3 µm slices
                    density += std::exp(-d2 / 60.0);
                }
                const double gray = 250.0 * (1.0 - std::min(1.0, density));  // dense is dark
                if (bits == 16) {
                    plane.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(gray * 257.0);
                } else {
                    plane.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(std::lround(gray));
                }
            }
        }
    }
    return *v;
}

// Purpose: the renderer (interpolated classification tables, 8-lane SIMD batches, empty-space
// skipping, vectorised compositing, Phong from dot products of the gradient) makes the image a
// plain one-ray-at-a-time caster in double precision makes from the classifier's formulas and
// the textbook Phong model (tests/support/reference_render.h): every classifier, ortho and
// perspective, two steps, shading on and off, a light off the view axis, 8- and 16-bit.
// Example failure: a lane composited out of order, a sample dropped or doubled at a batch edge,
// the opacity corrected for the wrong step, a ray stopped one sample early or late, a normal
// flipped the wrong way, a 16-bit volume scaled wrongly. Allowed: one level in any channel
// (float against double, and the tables' interpolation; seen: at most one, in one pixel of a
// few views) and a mean of 0.01 levels — a classification half a gray level off already exceeds
// both (worst 2, mean 0.06). Writing it found one rule to state: in the outer half voxel the
// gradient is the edge voxel's (the position is clamped first), not the difference across the
// clamped field.
TEST(Render, MatchesAPlainReferenceRayCaster) {
    for (const int bits : {8, 16}) {
        const Volume v = blobVolume(bits);
        const VolumeRenderer renderer(v);
        for (const ClassifierKind kind :
             {ClassifierKind::Density, ClassifierKind::Drebin, ClassifierKind::Levoy}) {
            for (const bool perspective : {false, true}) {
                for (const double step : {1.0, 0.6}) {
                    const bool shaded = step == 1.0 || kind == ClassifierKind::Levoy;
                    RenderParams p;
                    p.width = 64;
                    p.height = 56;
                    p.camera.azimuthDeg = perspective ? -50 : 30;
                    p.camera.elevationDeg = perspective ? 35 : 20;
                    p.camera.zoom = perspective ? 1.3 : 1.0;
                    p.camera.projection =
                        perspective ? Projection::Perspective : Projection::Orthographic;
                    p.classifier.kind = kind;
                    p.classifier.density.expConstant = 200;  // semi-transparent tissue
                    p.classifier.density.opacityScale = 0.5;
                    p.classifier.levoy.surfaces.front().value = 150;  // the blobs' flanks
                    p.shading.enabled = shaded;
                    if (perspective) {
                        p.shading.lightDirection = {0.4, -0.3, -1.0};  // not a headlight
                    }
                    p.stepVoxels = step;
                    auto image = renderer.render(p);
                    ASSERT_TRUE(image) << image.error().message();
                    const cv::Mat expected = microvol::testing::referenceRender(v, p);
                    cv::Mat diff;
                    cv::absdiff(*image, expected, diff);
                    double worst = 0;
                    cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
                    const cv::Scalar mean = cv::mean(diff);
                    const std::string what =
                        fmt::format("{}-bit {} {} step {} shading {}", bits, classifierName(kind),
                                    perspective ? "perspective" : "ortho", step, shaded);
                    EXPECT_LE(worst, 1) << what;
                    EXPECT_LT((mean[0] + mean[1] + mean[2] + mean[3]) / 4, 0.01) << what;
                    cv::Mat red;  // over the black background: > 0 where tissue was hit
                    cv::extractChannel(expected, red, 0);
                    EXPECT_GT(cv::countNonZero(red), 200) << what << ": the view shows tissue";
                }
            }
        }
    }
}

TEST(Classifiers, PaperFormulas) {
    DensityParams d;                                 // L_inf 20, L_sup 200, L 120, constant 10
    EXPECT_FLOAT_EQ(classifyDensity(d, 0).a, 1.0f);  // segmented nuclei marked 0
    EXPECT_FLOAT_EQ(classifyDensity(d, 1).a, 1.0f);
    EXPECT_NEAR(classifyDensity(d, 21).a, (200 - 21) / 180.0 * std::exp(-441.0 / 600.0), 1e-6);
    EXPECT_NEAR(std::exp(-441.0 / 600.0), 0.48, 0.01);  // the text's "opacity 0.5"
    EXPECT_FLOAT_EQ(classifyDensity(d, 200).a, 0.0f);

    LevoyParams l;
    l.surfaces = {{100, 0.8, 2.0, {1, 1, 1}}};
    l.gradientThreshold = 0.5;
    EXPECT_NEAR(classifyLevoy(l, 100, 10).a, 0.8, 1e-6);
    EXPECT_NEAR(classifyLevoy(l, 110, 10).a, 0.8 * (1 - 10.0 / 20.0), 1e-6);
    EXPECT_FLOAT_EQ(classifyLevoy(l, 130, 10).a, 0.0f);
    EXPECT_FLOAT_EQ(classifyLevoy(l, 100, 0.2).a, 0.0f);  // below the gradient threshold
    l.surfaces.push_back({110, 0.5, 2.0, {0, 0, 0}});
    EXPECT_NEAR(classifyLevoy(l, 110, 10).a, 1 - (1 - 0.4) * (1 - 0.5), 1e-6);

    const auto materials = drebinPaperMaterials();
    EXPECT_NEAR(classifyDrebin(materials, 10).a, 0.9, 1e-6);  // nucleus only
    // Halfway along the nucleus/cytoplasm ramp: half of each.
    EXPECT_NEAR(classifyDrebin(materials, 40).a, 0.5 * 0.9 + 0.5 * 0.06, 1e-6);
    EXPECT_FLOAT_EQ(classifyDrebin(materials, 250).a, 0.0f);  // air
    EXPECT_NEAR(correctOpacity(0.5, 2.0), 0.75, 1e-12);
}

}  // namespace
}  // namespace microvol::pipeline
