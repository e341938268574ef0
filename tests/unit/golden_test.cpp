// Golden images: every classifier, flat, shaded, and shaded with distance attenuation (eq. 7
// attenuates the incident light, so it acts only with shading), on a small procedural volume. The
// analytic tests (render_test.cpp) establish correctness; these catch any unintended change of the
// pictures. A failing comparison writes the actual image to <build>/golden-actual/ for inspection;
// MICROVOL_UPDATE_GOLDEN=1 rewrites tests/golden/ (look at the images before committing them).

#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/render/renderer.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

// A cell-like phantom: a light cytoplasm ellipsoid with a dark nucleus and a brighter rim, on
// glass, slices twice as thick as the pixels.
Volume phantom() {
    auto v = Volume::create(48, 40, std::vector<double>(24, 2.0), 8, 1.0, 1.0);
    for (int z = 0; z < v->depth(); ++z) {
        cv::Mat s = v->slice(z);
        for (int y = 0; y < s.rows; ++y) {
            for (int x = 0; x < s.cols; ++x) {
                const double dx = (x - 23.5) / 20.0;
                const double dy = (y - 19.5) / 16.0;
                const double dz = (z - 11.5) / 10.0;
                const double cell = std::sqrt(dx * dx + dy * dy + dz * dz);
                const double nx = (x - 27.0) / 7.0;
                const double ny = (y - 17.0) / 6.0;
                const double nz = (z - 12.0) / 4.0;
                const double nucleus = std::sqrt(nx * nx + ny * ny + nz * nz);
                double value = 250;
                if (cell < 1.0) {
                    value = cell > 0.85 ? 170 : 100 + 20 * std::sin(x * 0.7) * std::cos(y * 0.5);
                }
                if (nucleus < 1.0) {
                    value = 15 + 20 * nucleus;
                }
                s.at<std::uint8_t>(y, x) = cv::saturate_cast<std::uint8_t>(value);
            }
        }
    }
    return *v;
}

struct GoldenCase {
    ClassifierKind classifier;
    bool shading;
    bool attenuation;
};

std::string nameOf(const GoldenCase& c) {
    return std::string(classifierName(c.classifier)) + (c.shading ? "_shaded" : "_flat") +
           (c.attenuation ? "_attenuated" : "");
}

// The case as test output names it, not its bytes.
void PrintTo(const GoldenCase& c, std::ostream* out) {
    *out << nameOf(c);
}

class Golden : public ::testing::TestWithParam<GoldenCase> {};

TEST_P(Golden, RenderMatchesTheGoldenImage) {
    static const Volume volume = phantom();
    static const VolumeRenderer renderer(volume);
    RenderParams p;
    p.width = 96;
    p.height = 96;
    p.camera.azimuthDeg = 30;
    p.camera.elevationDeg = 20;
    p.classifier.kind = GetParam().classifier;
    p.classifier.density.expConstant = 60;
    p.classifier.levoy.surfaces = {{60, 0.9, 1.5, {0.95, 0.85, 0.6}},
                                   {140, 0.3, 1.5, {0.6, 0.7, 0.9}}};
    p.shading.enabled = GetParam().shading;
    p.attenuation.enabled = GetParam().attenuation;
    p.attenuation.constant = 2000;
    auto image = renderer.render(p);
    ASSERT_TRUE(image) << image.error().message();

    const std::string name = nameOf(GetParam()) + ".png";
    const fs::path golden = fs::path(MICROVOL_GOLDEN_DIR) / name;
    if (std::getenv("MICROVOL_UPDATE_GOLDEN") != nullptr) {
        ASSERT_TRUE(writeImage(golden, *image));
        GTEST_SKIP() << "rewrote " << golden;
    }
    ASSERT_TRUE(fs::exists(golden)) << golden << " is missing; run with MICROVOL_UPDATE_GOLDEN=1";
    // Golden files hold RGBA (PNG): read with alpha, as the renderer makes it.
    const cv::Mat bgra = cv::imread(golden.string(), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(bgra.type(), CV_8UC4) << golden << ": not an RGBA PNG";
    cv::Mat expected;
    cv::cvtColor(bgra, expected, cv::COLOR_BGRA2RGBA);
    ASSERT_EQ(expected.size(), image->size()) << golden;
    cv::Mat diff;
    cv::absdiff(*image, expected, diff);
    // As OpenImageIO's testsuite compares: a few samples may differ a little (other compilers,
    // FMA), none may differ much. Colour and alpha alike.
    constexpr int kFail = 2;       // gray levels a sample may differ by
    constexpr int kHardFail = 24;  // gray levels no sample may differ by
    const int off = cv::countNonZero(diff.reshape(1) > kFail);
    double worst = 0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
    const bool same = off <= static_cast<int>(diff.total() * 4 / 500) && worst <= kHardFail;
    if (!same) {
        const fs::path actualDir = fs::path(MICROVOL_BINARY_DIR) / "golden-actual";
        fs::create_directories(actualDir);
        (void)writeImage(actualDir / name, *image);
    }
    EXPECT_TRUE(same) << off << " samples differ by more than " << kFail << ", the worst by "
                      << worst << " (at most " << kHardFail << "); actual image written to "
                      << MICROVOL_BINARY_DIR << "/golden-actual/" << name;
    cv::Mat actualRgb;
    cv::cvtColor(*image, actualRgb, cv::COLOR_RGBA2RGB);
    // Something was drawn.
    double maxValue = 0;
    cv::minMaxLoc(actualRgb.reshape(1), nullptr, &maxValue);
    EXPECT_GT(maxValue, 40);
}

INSTANTIATE_TEST_SUITE_P(Classifiers, Golden,
                         ::testing::Values(GoldenCase{ClassifierKind::Density, false, false},
                                           GoldenCase{ClassifierKind::Density, true, false},
                                           GoldenCase{ClassifierKind::Density, true, true},
                                           GoldenCase{ClassifierKind::Levoy, false, false},
                                           GoldenCase{ClassifierKind::Levoy, true, false},
                                           GoldenCase{ClassifierKind::Levoy, true, true},
                                           GoldenCase{ClassifierKind::Drebin, false, false},
                                           GoldenCase{ClassifierKind::Drebin, true, false},
                                           GoldenCase{ClassifierKind::Drebin, true, true}),
                         [](const auto& instance) { return nameOf(instance.param); });

}  // namespace
}  // namespace microvol::pipeline
