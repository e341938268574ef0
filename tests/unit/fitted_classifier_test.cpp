// Classifiers fitted to the volume (fitted_classifier.h) and the classifier's JSON form
// (classifier_json.h): the tissue levels of a histogram with known modes (closed form), the
// fitted density reaching α = 0.5 at the tissue median (eq. 2), the JSON form read back for every
// kind and refused with the field named; and renders with no classifier parameter showing the
// tissue of every bundled data set and of synthetic series of other sizes, seeds and depths —
// where the paper's defaults leave them nearly black.

#include <filesystem>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/file_list.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/render/classifier_json.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"
#include "pipeline/volume/slice_stack.h"
#include "tests/support/anhir.h"
#include "tests/support/test_data.h"
#include "tests/tools/synthetic_volume.h"

namespace microvol::pipeline {
namespace {

// Counts of two Gaussian modes: tissue N(tissueMean, tissueSigma) holding `tissueShare` of
// `total` voxels, glass N(235, 5) the rest.
GrayHistogram twoModes(double tissueMean, double tissueSigma, double tissueShare, double total) {
    GrayHistogram h{};
    const auto add = [&](double mean, double sigma, double count) {
        for (int level = 0; level < 256; ++level) {
            const double lo = (level - 0.5 - mean) / (sigma * std::sqrt(2.0));
            const double hi = (level + 0.5 - mean) / (sigma * std::sqrt(2.0));
            h[static_cast<std::size_t>(level)] += count * 0.5 * (std::erf(hi) - std::erf(lo));
        }
    };
    add(tissueMean, tissueSigma, tissueShare * total);
    add(235, 5, (1 - tissueShare) * total);
    return h;
}

TEST(FittedClassifier, TissueLevelsOfTwoKnownModes) {
    for (const double share : {0.1, 0.3, 0.6}) {
        auto levels = tissueLevels(twoModes(100, 15, share, 1e7));
        ASSERT_TRUE(levels) << share;
        EXPECT_GT(levels->glass, 100 + 2 * 15) << share;  // between the modes
        EXPECT_LT(levels->glass, 235 - 2 * 5) << share;
        EXPECT_NEAR(levels->median, 100, 2) << share;
        EXPECT_NEAR(levels->darkest, 100 - 2.326 * 15, 3) << share;  // 1st percentile
        EXPECT_NEAR(levels->tissueFraction, share, 0.01) << share;
    }
    EXPECT_FALSE(tissueLevels(GrayHistogram{}));                 // empty
    EXPECT_FALSE(tissueLevels(twoModes(100, 15, 0.0001, 1e7)));  // glass only
}

TEST(FittedClassifier, DensityIsHalfOpaqueAtTheTissueMedian) {
    const TissueLevels levels{60, 140, 210, 0.3};
    const auto p = fittedClassifier(ClassifierKind::Density, levels);
    EXPECT_EQ(p.kind, ClassifierKind::Density);
    EXPECT_DOUBLE_EQ(p.density.lInf, 60);
    EXPECT_DOUBLE_EQ(p.density.lSup, 210);
    // eq. 2 at f = L: exp(−L² / (k L / 2)) = 0.5
    const double alpha = std::exp(-140.0 * 140.0 / (p.density.expConstant * p.density.l / 2.0));
    EXPECT_NEAR(alpha, 0.5, 1e-9);
    EXPECT_EQ(classifyDensity(p.density, 215).a, 0.0f);  // glass is clear
    EXPECT_TRUE(validate(p));
    const auto levoy = fittedClassifier(ClassifierKind::Levoy, levels);
    EXPECT_DOUBLE_EQ(levoy.levoy.surfaces.front().value, 175);  // half-way median -> glass
    const auto drebin = fittedClassifier(ClassifierKind::Drebin, levels);
    ASSERT_EQ(drebin.drebin.materials.size(), 4u);
    EXPECT_DOUBLE_EQ(drebin.drebin.materials.front().a, 0);   // everything darker: nucleus
    EXPECT_DOUBLE_EQ(drebin.drebin.materials.back().b, 210);  // air from the glass level
    EXPECT_TRUE(validate(drebin));
}

TEST(ClassifierJson, EveryKindReadsBackAndBadFieldsAreNamed) {
    ClassifierParams levoy;
    levoy.kind = ClassifierKind::Levoy;
    levoy.levoy.surfaces = {IsoSurface{80, 0.5, 1.5, {1, 0, 0}},
                            IsoSurface{170, 0.3, 2, {0, 0, 1}}};
    levoy.levoy.gradientThreshold = 0.75;
    for (const ClassifierParams& p :
         {fittedClassifier(ClassifierKind::Density, {50, 120, 200, 0.2}), levoy,
          fittedClassifier(ClassifierKind::Drebin, {50, 120, 200, 0.2})}) {
        const std::string json = toJson(p);
        auto back = classifierFromJson(json);
        ASSERT_TRUE(back) << back.error().message();
        EXPECT_EQ(toJson(*back), json);
    }
    auto two = classifierFromJson(toJson(levoy));
    ASSERT_TRUE(two);
    EXPECT_EQ(two->levoy.surfaces.size(), 2u);
    // Absent fields keep the defaults.
    auto minimal = classifierFromJson(R"({"kind": "density", "density": {"l": 150}})");
    ASSERT_TRUE(minimal) << minimal.error().message();
    EXPECT_DOUBLE_EQ(minimal->density.l, 150);
    EXPECT_DOUBLE_EQ(minimal->density.lSup, DensityParams{}.lSup);
    const std::pair<std::string, std::string> bad[] = {
        {R"({"kind": "mip"})", "classifier 'mip' is unknown"},
        {R"({"density": {}})", "\"kind\" must be one of"},
        {R"({"kind": "density", "density": {"l_sup": "x"}})", "density.l_sup must be a finite"},
        {R"({"kind": "levoy", "levoy": {"surfaces": [{"colour": [1, 2]}]}})",
         "levoy.surfaces[0].colour must be [r, g, b]"},
        {R"({"kind": "drebin", "drebin": {"materials": 5}})", "drebin.materials must be a"},
        {R"({"kind": "density", "density": {"l_inf": 250, "l_sup": 10}})", "density classifier"},
        {std::string(100000, '['), "nests deeper than 64"},
        {"{", "malformed JSON"},
    };
    for (const auto& [text, words] : bad) {
        auto r = classifierFromJson(text);
        ASSERT_FALSE(r) << text.substr(0, 60);
        EXPECT_NE(r.error().message().find(words), std::string::npos) << r.error().message();
    }
}

// --- renders that show unseen data ---

// A volume of raw sections stacked as they are (no registration: visibility does not need it),
// each on the first one's canvas.
Volume stacked(const std::vector<cv::Mat>& images, double thicknessUm) {
    const StackParams params{images.front().size(), 2.0};
    Volume::Planes planes;
    for (const auto& image : images) {
        auto placed = placeOnCanvas({image, {}, {}, thicknessUm, {}}, params);
        EXPECT_TRUE(placed) << placed.error().message();
        planes.density.push_back(grayOf(placed->image));
        if (placed->image.type() == CV_8UC3) {
            planes.colour.push_back(placed->image);
        }
    }
    auto volume =
        Volume::fromPlanes(std::move(planes), std::vector<double>(images.size(), thicknessUm),
                           params.pixelSizeUm, params.pixelSizeUm);
    EXPECT_TRUE(volume) << volume.error().message();
    return std::move(*volume);
}

double luminance(const cv::Vec4b& p) {
    return 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
}

// Of the pixels where the view passes through tissue (an opaque white render of every level
// below the glass split: the tissue's footprint), the fraction `classifier` shows at luminance
// >= 10 of 255 over the black background. 10 is well above the background's 0 and below the
// faintest tissue a person picks out on a monitor (~4 % of full scale).
double visibleShare(const VolumeRenderer& renderer, const ClassifierParams& classifier,
                    double glass) {
    RenderParams p;
    p.width = 160;
    p.height = 120;
    p.camera.elevationDeg = 20;
    p.camera.azimuthDeg = 25;
    RenderParams footprint = p;
    footprint.shading.enabled = false;
    footprint.classifier.kind = ClassifierKind::Density;
    footprint.classifier.density = {
        std::max(0.0, glass - 1.0), glass, 120, 1e9, 1.0, {1, 1, 1}, {1, 1, 1}};
    p.classifier = classifier;
    auto mask = renderer.render(footprint);
    auto image = renderer.render(p);
    EXPECT_TRUE(mask && image);
    int inside = 0;
    int shown = 0;
    for (int y = 0; y < image->rows; ++y) {
        for (int x = 0; x < image->cols; ++x) {
            if (luminance(mask->at<cv::Vec4b>(y, x)) < 128) {
                continue;
            }
            ++inside;
            shown += luminance(image->at<cv::Vec4b>(y, x)) >= 10 ? 1 : 0;
        }
    }
    EXPECT_GT(inside, 100) << "the tissue's footprint is (nearly) empty";
    return inside == 0 ? 0.0 : static_cast<double>(shown) / inside;
}

struct DataSet {
    std::string name;
    Volume volume;
};

std::vector<DataSet> dataSets() {
    std::vector<DataSet> out;
    std::vector<cv::Mat> brain;
    const auto files = expandSliceInputs({microvol::testing::sampleSeriesDir()});
    EXPECT_TRUE(files);
    for (const auto& f : *files) {
        brain.push_back(*readImage(f));
    }
    out.push_back({"DeepSlice brain, 35 sections", stacked(brain, 50)});
    std::vector<cv::Mat> lung;
    for (const auto& pair : microvol::testing::anhirConsecutivePairs()) {
        if (lung.empty()) {
            lung.push_back(*readImage(pair.referenceImage));
        }
        lung.push_back(*readImage(pair.movingImage));
    }
    out.push_back({"ANHIR lung, 5 stains", stacked(lung, 4)});
    const cv::Mat colon = *readImage(microvol::testing::ihcImagePath());
    out.push_back({"IHC colon, one section", stacked({colon}, 5)});
    // Synthetic series the defaults were not chosen on: other sizes, seeds, depths, 16-bit.
    int seed = 11;
    for (const auto& [w, h, d] : {std::tuple{320, 240, 20}, std::tuple{200, 300, 60}}) {
        microvol::testing::SyntheticVolumeOptions o;
        o.width = w;
        o.height = h;
        o.depth = d;
        o.nuclei = w * h / 2000;
        o.seed = static_cast<std::uint64_t>(seed++);
        out.push_back({fmt::format("synthetic {}x{}x{}", w, h, d),
                       microvol::testing::makeSyntheticVolume(o)});
    }
    return out;
}

TEST(FittedClassifier, DefaultRendersShowTheTissueOfUnseenData) {
    for (auto& [name, volume] : dataSets()) {
        const VolumeRenderer renderer(volume);
        auto levels = tissueLevels(grayHistogram(volume));
        ASSERT_TRUE(levels) << name;
        for (const auto kind :
             {ClassifierKind::Density, ClassifierKind::Levoy, ClassifierKind::Drebin}) {
            ClassifierParams paper;
            paper.kind = kind;
            const double fitted =
                visibleShare(renderer, fittedClassifier(kind, *levels), levels->glass);
            const double defaults = visibleShare(renderer, paper, levels->glass);
            std::cout << "[ VISIBLE  ] " << name << ", " << classifierName(kind)
                      << ": fitted shows " << 100 * fitted << " % of the tissue, the paper's "
                      << "defaults " << 100 * defaults << " %\n";
            // Levoy draws one surface (the outline): its footprint share is smaller by nature.
            EXPECT_GE(fitted, kind == ClassifierKind::Levoy ? 0.3 : 0.6)
                << name << ", " << classifierName(kind);
        }
    }
}

}  // namespace
}  // namespace microvol::pipeline
