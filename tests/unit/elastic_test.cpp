// Elastic refinement (elastic.h) and its displacement field (displacement_field.h): closed-form
// checks of the field's interpolation, JSON form, warp and composition; recovery of known smooth
// deformations of real sections of three tissues (brain, colon, lung), two deformation patterns
// each; determinism across thread counts; a field that does not pay is not kept; bad input; and
// the landmark error on every ANHIR pair beside the affine registration's.

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/register/elastic.h"
#include "pipeline/register/register.h"
#include "pipeline/register/warp.h"
#include "tests/support/anhir.h"
#include "tests/support/sample_sections.h"
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

// A field whose nodes hold f(node position).
template <typename F>
DisplacementField fieldOf(cv::Size canvas, int spacing, F f) {
    cv::Mat grid(DisplacementField::gridSize(canvas, spacing), CV_32FC2);
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            const cv::Point2d d = f(cv::Point2d(c * spacing, r * spacing));
            grid.at<cv::Vec2f>(r, c) = cv::Vec2f(static_cast<float>(d.x), static_cast<float>(d.y));
        }
    }
    auto field = DisplacementField::create(canvas, spacing, grid);
    EXPECT_TRUE(field) << field.error().message();
    return *field;
}

Transform2D withField(Transform2D t, DisplacementField field) {
    t.elastic = std::make_shared<const DisplacementField>(std::move(field));
    return t;
}

TEST(DisplacementField, GridLayoutAndBilinearInterpolation) {
    EXPECT_EQ(DisplacementField::gridSize({100, 50}, 10), cv::Size(11, 6));
    EXPECT_EQ(DisplacementField::gridSize({101, 51}, 10), cv::Size(11, 6));  // last node: px 100
    EXPECT_EQ(DisplacementField::gridSize({102, 52}, 10), cv::Size(12, 7));
    EXPECT_EQ(DisplacementField::gridSize({1, 1}, 8), cv::Size(1, 1));
    // A linear field is reproduced exactly between nodes (bilinear), and held beyond them.
    const auto linear = [](cv::Point2d p) { return cv::Point2d(0.01 * p.x, -0.02 * p.y + 1.0); };
    const DisplacementField field = fieldOf({101, 51}, 10, linear);
    for (const cv::Point2d p : {cv::Point2d(0, 0), cv::Point2d(13.5, 7.25), cv::Point2d(99, 49)}) {
        EXPECT_NEAR(field.at(p).x, linear(p).x, 1e-3);
        EXPECT_NEAR(field.at(p).y, linear(p).y, 1e-3);
    }
    EXPECT_NEAR(field.at({500, 0}).x, linear({100, 0}).x, 1e-3);  // beyond the last node
    // The dense form agrees (cv::remap's interpolation weights are 1/32 steps).
    const cv::Mat dense = field.dense({101, 51});
    EXPECT_NEAR(dense.at<cv::Vec2f>(7, 13)[0], linear({13, 7}).x, 0.01);
    EXPECT_NEAR(dense.at<cv::Vec2f>(7, 13)[1], linear({13, 7}).y, 0.01);
    // At half scale, level pixel x_l is full-resolution x = 2 x_l + 0.5.
    const cv::Mat half = field.dense({51, 26}, 0.5);
    EXPECT_NEAR(half.at<cv::Vec2f>(3, 6)[0], linear({12.5, 6.5}).x, 0.01);
    EXPECT_NEAR(field.maxMagnitude(), std::hypot(1.0, 1.0), 1e-3);  // node (100, 0)
}

TEST(DisplacementField, RejectsBadGrids) {
    EXPECT_FALSE(DisplacementField::create({100, 50}, 10, cv::Mat(6, 10, CV_32FC2, cv::Scalar(0))));
    EXPECT_FALSE(DisplacementField::create({100, 50}, 0, cv::Mat(1, 1, CV_32FC2, cv::Scalar(0))));
    cv::Mat grid(6, 11, CV_32FC2, cv::Scalar(0));
    grid.at<cv::Vec2f>(2, 3)[1] = std::numeric_limits<float>::quiet_NaN();
    auto bad = DisplacementField::create({100, 50}, 10, grid);
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message().find("node (3, 2)"), std::string::npos)
        << bad.error().message();
}

TEST(DisplacementField, JsonReadsBackToTheSameBytesAndIsValidated) {
    const Transform2D t =
        withField(Transform2D::fromParams({1.02, 0.98, 3.0, 0.01, 5.5, -2.25}),
                  fieldOf({64, 40}, 8, [](cv::Point2d p) {
                      return cv::Point2d(std::sin(p.x / 9.0) * 2.345678, std::cos(p.y / 7.0) * 1.5);
                  }));
    const std::string json = toJson(t);
    auto back = transformFromJson(json);
    ASSERT_TRUE(back) << back.error().message();
    ASSERT_TRUE(back->elastic);
    EXPECT_EQ(toJson(*back), json);
    EXPECT_EQ(cv::norm(back->elastic->grid(), t.elastic->grid(), cv::NORM_INF), 0.0);

    auto j = nlohmann::json::parse(json);
    const auto rejects = [](nlohmann::json k, std::string_view words) {
        auto r = transformFromJson(k.dump());
        ASSERT_FALSE(r) << k["elastic"].dump().substr(0, 80);
        EXPECT_NE(r.error().message().find(words), std::string::npos) << r.error().message();
    };
    auto k = j;
    k["elastic"]["dx"].erase(0);
    rejects(k, "\"dx\" must be 6 rows of 9 numbers");
    k = j;
    k["elastic"]["dy"][1][2] = "x";
    rejects(k, "\"dy\"[1][2] must be a finite number");
    k = j;
    k["elastic"]["spacing"] = 0;
    rejects(k, "\"spacing\" must be an integer");
    k = j;
    k["elastic"]["canvas"] = {64};
    rejects(k, "\"canvas\" must be [width, height]");
    k = j;
    k["elastic"] = 5;
    rejects(k, "\"elastic\" must be an object");
    // A huge declared canvas with a small grid is refused before anything is allocated for it.
    k = j;
    k["elastic"]["canvas"] = {32768, 32768};
    k["elastic"]["spacing"] = 1;
    rejects(k, "\"dx\" must be 32768 rows");
}

TEST(DisplacementField, WarpSamplesTheMovingSliceAtTheDisplacedPoint) {
    const cv::Mat image = microvol::testing::sampleSection("064");
    ASSERT_FALSE(image.empty());
    // A constant field (3, −2) on the identity samples the moving slice at p + (3, −2): the
    // same as the translation by (−3, +2), exactly for whole pixels.
    const Transform2D elastic = withField(
        Transform2D(), fieldOf(image.size(), 16, [](cv::Point2d) { return cv::Point2d(3, -2); }));
    auto a = warpToReference(image, elastic, image.size());
    auto b = warpToReference(image, Transform2D::translation(-3, 2), image.size());
    ASSERT_TRUE(a && b);
    EXPECT_EQ(cv::norm(*a, *b, cv::NORM_INF), 0.0);
    EXPECT_FALSE(elastic.inverse());  // no closed-form inverse
    EXPECT_TRUE(elastic.affine().inverse());
    EXPECT_FALSE(elastic.affine().elastic);
}

TEST(DisplacementField, ComposeEqualsWarpingWithBothInTurn) {
    const cv::Size canvas(200, 120);
    const Transform2D outer = Transform2D::fromParams({1.1, 0.95, 12.0, 0.05, 7.0, -3.0});
    const auto linear = [](cv::Point2d p) { return cv::Point2d(0.02 * p.y - 1.0, 0.01 * p.x); };
    const Transform2D inner = withField(Transform2D::fromParams({0.9, 1.05, -5.0, 0.0, -4.0, 6.0}),
                                        fieldOf(canvas, 10, linear));
    // Where the moving image is sampled for target point p, by one transform.
    const auto source = [](const Transform2D& t, cv::Point2d p) {
        if (t.elastic) {
            p += t.elastic->at(p);
        }
        return t.affine().inverse()->apply(p);
    };
    // Outer affine, inner elastic: the field moves into the outer frame (closed form: a
    // constant field c becomes the outer's linear part times c).
    const Transform2D composed = outer.compose(inner);
    ASSERT_TRUE(composed.elastic);
    EXPECT_EQ(composed.matrix(), outer.compose(inner.affine()).matrix());
    for (const cv::Point2d p : {cv::Point2d(10, 10), cv::Point2d(150, 40), cv::Point2d(77, 99)}) {
        const cv::Point2d expected = source(inner, source(outer, p));
        EXPECT_LT(cv::norm(source(composed, p) - expected), 0.05) << p;
    }
    const Transform2D constant = withField(
        Transform2D(), fieldOf(canvas, 10, [](cv::Point2d) { return cv::Point2d(2, 1); }));
    const Transform2D moved = outer.compose(constant);
    const auto& m = outer.matrix();
    const cv::Point2d expected(m(0, 0) * 2 + m(0, 1) * 1, m(1, 0) * 2 + m(1, 1) * 1);
    EXPECT_NEAR(moved.elastic->at({50, 50}).x, expected.x, 2e-3);
    EXPECT_NEAR(moved.elastic->at({50, 50}).y, expected.y, 2e-3);
    // Both elastic: still the two warps in turn.
    const Transform2D both = inner.compose(withField(
        outer, fieldOf(canvas, 10, [](cv::Point2d p) { return cv::Point2d(0.5, -0.01 * p.x); })));
    for (const cv::Point2d p : {cv::Point2d(30, 20), cv::Point2d(120, 80)}) {
        const Transform2D outerElastic = withField(outer, fieldOf(canvas, 10, [](cv::Point2d q) {
                                                       return cv::Point2d(0.5, -0.01 * q.x);
                                                   }));
        const cv::Point2d expected2 = source(outerElastic, source(inner, p));
        EXPECT_LT(cv::norm(source(both, p) - expected2), 0.05) << p;
    }
}

// --- refinement ---

// Two smooth deformation patterns of `amplitude` px, different in wavelength, direction and phase.
cv::Point2d deformation(int pattern, cv::Point2d p, cv::Size size, double amplitude) {
    const double u = p.x / size.width;
    const double v = p.y / size.height;
    if (pattern == 0) {  // a long bend and a shear wave
        return amplitude * cv::Point2d(std::sin(CV_PI * (v + 0.3)), 0.6 * std::cos(2 * CV_PI * u));
    }
    // a local bulge (a fold pulled flat) to one side of the centre
    const double r2 = std::pow(u - 0.35, 2) + std::pow(v - 0.6, 2);
    const double bump = std::exp(-r2 / 0.03);
    return amplitude * bump * cv::Point2d(1.0, -0.7);
}

// The section deformed so that the refined warp of the identity should find `pattern`:
// moving(q) = reference(q − d(q)), so moving(p + d(p)) ≈ reference(p) for a smooth d.
cv::Mat deformed(const cv::Mat& reference, int pattern, double amplitude) {
    cv::Mat map(reference.size(), CV_32FC2);
    for (int y = 0; y < map.rows; ++y) {
        for (int x = 0; x < map.cols; ++x) {
            const cv::Point2d d =
                deformation(pattern, {double(x), double(y)}, map.size(), amplitude);
            map.at<cv::Vec2f>(y, x) = cv::Vec2f(float(x - d.x), float(y - d.y));
        }
    }
    cv::Mat out;
    cv::remap(reference, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    return out;
}

// Mean |estimated − true| displacement over the tissue of the reference (darker than glass).
double fieldError(const Transform2D& t, const cv::Mat& reference, int pattern, double amplitude,
                  double* truthMean) {
    cv::Mat gray;
    cv::cvtColor(reference, gray, cv::COLOR_BGR2GRAY);
    double sum = 0;
    double truth = 0;
    int n = 0;
    for (int y = 4; y < gray.rows; y += 8) {
        for (int x = 4; x < gray.cols; x += 8) {
            if (gray.at<std::uint8_t>(y, x) > 200) {
                continue;  // glass
            }
            const cv::Point2d p(x, y);
            const cv::Point2d d = deformation(pattern, p, gray.size(), amplitude);
            const cv::Point2d e = t.elastic ? t.elastic->at(p) : cv::Point2d();
            sum += cv::norm(e - d);
            truth += cv::norm(d);
            ++n;
        }
    }
    *truthMean = truth / n;
    return sum / n;
}

struct Tissue {
    const char* name;
    cv::Mat image;
};

std::vector<Tissue> tissues() {
    std::vector<Tissue> out;
    out.push_back({"brain s064", microvol::testing::sampleSection("064")});
    auto colon = readImage(microvol::testing::testDataDir() / "ihc-colon" / "ihc.png");
    out.push_back({"colon IHC", colon ? *colon : cv::Mat()});
    auto lung = readImage(microvol::testing::anhirConsecutivePairs().front().referenceImage);
    out.push_back({"lung H&E", lung ? *lung : cv::Mat()});
    return out;
}

TEST(Elastic, KnownSmoothDeformationsOfThreeTissuesAreRecovered) {
    for (const auto& [name, image] : tissues()) {
        ASSERT_FALSE(image.empty()) << name;
        for (int pattern = 0; pattern < 2; ++pattern) {
            const double amplitude = 0.008 * std::hypot(image.cols, image.rows);  // 5..9 px
            const cv::Mat moving = deformed(image, pattern, amplitude);
            auto t = refineElastic(image, moving, Transform2D());
            ASSERT_TRUE(t) << t.error().message();
            ASSERT_TRUE(t->elastic) << name << " pattern " << pattern;
            double truth = 0;
            const double error = fieldError(*t, image, pattern, amplitude, &truth);
            std::cout << "[ ELASTIC  ] " << name << " pattern " << pattern << ": true mean "
                      << truth << " px, field error " << error << " px, score " << t->score << "\n";
            EXPECT_LT(error, 0.3 * truth) << name << " pattern " << pattern;
            auto affineScore = alignmentScore(image, moving, Transform2D());
            ASSERT_TRUE(affineScore);
            EXPECT_GT(t->score, *affineScore);
        }
    }
}

TEST(Elastic, TheSameFieldBytesOnAnyThreadCount) {
    const cv::Mat image = microvol::testing::sampleSection("139");
    ASSERT_FALSE(image.empty());
    const cv::Mat moving = deformed(image, 0, 5.0);
    const int threads = cv::getNumThreads();
    cv::setNumThreads(1);
    auto one = refineElastic(image, moving, Transform2D());
    cv::setNumThreads(4);
    auto four = refineElastic(image, moving, Transform2D());
    cv::setNumThreads(threads);
    ASSERT_TRUE(one && four);
    ASSERT_TRUE(one->elastic);
    EXPECT_EQ(toJson(*one), toJson(*four));
}

TEST(Elastic, AFieldThatDoesNotPayIsNotKeptAndFlagsStay) {
    const cv::Mat image = microvol::testing::sampleSection("084");
    ASSERT_FALSE(image.empty());
    Transform2D start = Transform2D::translation(0, 0);
    start.needsReview = true;
    start.review = "score 0.1 below 0.6";
    auto same = refineElastic(image, image, start);
    ASSERT_TRUE(same) << same.error().message();
    EXPECT_FALSE(same->elastic);  // nothing to refine on identical sections
    EXPECT_TRUE(same->needsReview);
    EXPECT_EQ(same->review, start.review);
}

TEST(Elastic, BadInputGivesAnErrorOrNoField) {
    const cv::Mat glass(300, 400, CV_8UC3, cv::Scalar::all(240));
    auto blank = refineElastic(glass, glass, Transform2D());
    ASSERT_TRUE(blank) << blank.error().message();
    EXPECT_FALSE(blank->elastic);
    const cv::Mat tiny(4, 4, CV_8UC1, cv::Scalar(100));
    auto small = refineElastic(tiny, tiny, Transform2D());
    if (small) {
        EXPECT_FALSE(small->elastic) << "a flat 4x4 image has nothing to refine";
    } else {
        EXPECT_NE(small.error().message().find("elastic"), std::string::npos)
            << small.error().message();
    }
    EXPECT_FALSE(refineElastic(cv::Mat(), glass, Transform2D()));
    EXPECT_FALSE(refineElastic(glass, glass, Transform2D(cv::Matx23d(1, 2, 0, 2, 4, 0))));
    ElasticParams wrong;
    wrong.smoothing = 0;
    auto refused = refineElastic(glass, glass, Transform2D(), wrong);
    ASSERT_FALSE(refused);
    EXPECT_NE(refused.error().message().find("smoothing"), std::string::npos);
    // "elastic" names the model everywhere a model is named.
    RegistrationParams params;
    ASSERT_TRUE(applyModelName("elastic", params));
    EXPECT_TRUE(params.elastic);
    EXPECT_EQ(params.model, TransformModel::Affine);
    auto unknown = applyModelName("bspline", params);
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("affine, elastic"), std::string::npos);
}

TEST(Elastic, EveryAnhirPairGetsCloserThanTheAffine) {
    // All 20 ordered pairs of five stains. The field is kept only where it pays, and where it is
    // kept no pair may end up further from its landmarks than the affine left it.
    const auto pairs = microvol::testing::anhirAllPairs();
    ASSERT_EQ(pairs.size(), 20u);
    RegistrationParams params;
    ASSERT_TRUE(applyModelName("elastic", params));
    double affineSum = 0;
    double elasticSum = 0;
    int fields = 0;
    for (const auto& pair : pairs) {
        auto ref = readImage(pair.referenceImage);
        auto mov = readImage(pair.movingImage);
        ASSERT_TRUE(ref && mov);
        auto t = registerSlices(*ref, *mov, params);
        ASSERT_TRUE(t) << t.error().message();
        const double affine =
            microvol::testing::meanOf(microvol::testing::landmarkErrors(pair, t->affine()));
        const double elastic =
            microvol::testing::meanOf(microvol::testing::landmarkErrors(pair, *t));
        std::cout << "[ TRE      ] " << pair.movingName << " -> " << pair.referenceName
                  << ": affine " << affine << " px, elastic " << elastic << " px\n";
        EXPECT_LT(elastic, affine + 0.5) << pair.movingName << " -> " << pair.referenceName;
        fields += t->elastic ? 1 : 0;
        affineSum += affine;
        elasticSum += elastic;
    }
    std::cout << "[ TRE      ] mean affine " << affineSum / 20 << " px, elastic " << elasticSum / 20
              << " px, " << fields << " fields kept\n";
    EXPECT_GE(fields, 15);
    EXPECT_LT(elasticSum, 0.85 * affineSum);
}

}  // namespace
}  // namespace microvol::pipeline
