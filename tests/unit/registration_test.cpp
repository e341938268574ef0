// Automatic registration on real sections: the documented convention, recovery of known affine
// transforms (corner error), determinism, expert correction, and landmark error on the ANHIR
// lung-lesion-3 sections (target registration error before and after).

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "pipeline/register/register.h"
#include "pipeline/register/warp.h"
#include "tests/support/anhir.h"
#include "tests/support/mat_helpers.h"
#include "tests/support/sample_sections.h"
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

cv::Mat section(const std::string& number) {
    cv::Mat image = microvol::testing::sampleSection(number);
    EXPECT_FALSE(image.empty()) << number;
    return image;
}

// The moving image a camera would see if the section lay so that `movingToRef` maps it onto the
// reference: moving(p) = reference(T(p)).
cv::Mat movedCopy(const cv::Mat& reference, const Transform2D& movingToRef) {
    cv::Mat moving;
    cv::warpAffine(reference, moving, cv::Mat(movingToRef.matrix()), reference.size(),
                   cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                   cv::Scalar::all(255));
    return moving;
}

double cornerRms(const Transform2D& estimate, const Transform2D& truth, cv::Size size) {
    const cv::Point2d corners[] = {{0, 0},
                                   {size.width - 1.0, 0},
                                   {0, size.height - 1.0},
                                   {size.width - 1.0, size.height - 1.0}};
    double sum = 0;
    for (const auto& c : corners) {
        const cv::Point2d d = estimate.apply(c) - truth.apply(c);
        sum += d.dot(d);
    }
    return std::sqrt(sum / 4.0);
}

TEST(Registration, KnownTranslationOfARealImageGivesPositiveTxTy) {
    const cv::Mat reference = section("064");
    // The moving slice's content sits 5 px left of and 3 px above its place in the reference:
    // moving(x, y) = reference(x + 5, y + 3), so a moving point maps to the reference at +5, +3.
    const cv::Mat moving = movedCopy(reference, Transform2D::translation(5, 3));
    RegistrationParams p;
    p.model = TransformModel::Translation;
    auto t = registerSlices(reference, moving, p);
    ASSERT_TRUE(t) << t.error().message();
    EXPECT_NEAR(t->params().tx, 5.0, 0.1);
    EXPECT_NEAR(t->params().ty, 3.0, 0.1);
    EXPECT_FALSE(t->needsReview);
    EXPECT_EQ(t->provenance, Provenance::Automatic);
}

struct RecoveryCase {
    const char* section;
    std::uint64_t seed;
};
// The case as test output names it, not its bytes.
void PrintTo(const RecoveryCase& c, std::ostream* out) {
    *out << "section " << c.section << " seed " << c.seed;
}

class Recovery : public ::testing::TestWithParam<RecoveryCase> {};

TEST_P(Recovery, RandomAffineIsRecoveredWithinHalfAPixelAtTheCorners) {
    const cv::Mat reference = section(GetParam().section);
    cv::RNG rng(GetParam().seed);
    const cv::Point2d centre((reference.cols - 1) / 2.0, (reference.rows - 1) / 2.0);
    TransformParams p;
    p.rotationDeg = rng.uniform(-30.0, 30.0);
    p.scaleX = rng.uniform(0.9, 1.1);
    p.scaleY = rng.uniform(0.9, 1.1);
    p.skew = rng.uniform(-0.05, 0.05);
    const double shift = 0.15 * reference.cols;
    // About the image centre, then shifted: T(x) = L (x - c) + c + s.
    const Transform2D linear = Transform2D::fromParams(p);
    const cv::Point2d lc = linear.apply(centre);
    p.tx = centre.x - lc.x + rng.uniform(-shift, shift);
    p.ty = centre.y - lc.y + rng.uniform(-shift, shift);
    const Transform2D truth = Transform2D::fromParams(p);

    auto estimate = registerSlices(reference, movedCopy(reference, truth));
    ASSERT_TRUE(estimate) << estimate.error().message();
    const double rms = cornerRms(*estimate, truth, reference.size());
    EXPECT_LT(rms, 0.5) << "rotation " << p.rotationDeg << " scale " << p.scaleX << "/" << p.scaleY
                        << " skew " << p.skew << " shift " << p.tx << "," << p.ty;
    EXPECT_FALSE(estimate->needsReview) << "score " << estimate->score;
}

INSTANTIATE_TEST_SUITE_P(RealSections, Recovery,
                         ::testing::Values(RecoveryCase{"044", 1}, RecoveryCase{"064", 2},
                                           RecoveryCase{"089", 3}, RecoveryCase{"109", 4},
                                           RecoveryCase{"129", 5}, RecoveryCase{"164", 6}),
                         [](const auto& instance) {
                             return std::string("s") + instance.param.section + "_seed" +
                                    std::to_string(instance.param.seed);
                         });

TEST(Registration, DeterministicAcrossRunsAndThreadCounts) {
    const cv::Mat reference = section("074");
    const cv::Mat moving = section("079");
    const int threads = cv::getNumThreads();
    cv::setNumThreads(1);
    auto one = registerSlices(reference, moving);
    cv::setNumThreads(std::max(2, threads));
    auto two = registerSlices(reference, moving);
    auto again = registerSlices(reference, moving);
    cv::setNumThreads(threads);
    ASSERT_TRUE(one && two && again);
    for (int i = 0; i < 6; ++i) {
        EXPECT_EQ(one->matrix().val[i], two->matrix().val[i]);
        EXPECT_EQ(two->matrix().val[i], again->matrix().val[i]);
    }
    EXPECT_EQ(one->score, two->score);
}

TEST(Registration, DissimilarSlicesAreFlaggedForReview) {
    // A section against a blank slide: nothing to align, so the result must not pass silently.
    const cv::Mat reference = section("074");
    const cv::Mat blank(reference.size(), reference.type(), cv::Scalar::all(255));
    cv::Mat noise(reference.size(), CV_8UC3);
    cv::RNG(9).fill(noise, cv::RNG::UNIFORM, 0, 256);
    for (const cv::Mat& moving : {noise}) {
        auto t = registerSlices(reference, moving);
        ASSERT_TRUE(t);
        EXPECT_TRUE(t->needsReview) << "score " << t->score;
    }
    auto blankResult = registerSlices(reference, blank);
    ASSERT_TRUE(blankResult);
    EXPECT_TRUE(blankResult->needsReview);
}

TEST(Registration, ExpertNudgeIsManualAndRescored) {
    const cv::Mat reference = section("084");
    const cv::Mat moving = movedCopy(reference, Transform2D::translation(4, -2));
    auto automatic = registerSlices(reference, moving);
    ASSERT_TRUE(automatic);
    const Transform2D nudged = nudge(*automatic, {.rotationDeg = 3.0, .tx = 6.0});
    EXPECT_EQ(nudged.provenance, Provenance::Manual);
    EXPECT_NEAR(nudged.params().rotationDeg, automatic->params().rotationDeg + 3.0, 1e-9);
    EXPECT_NEAR(nudged.params().tx, automatic->params().tx + 6.0, 1e-9);
    auto good = alignmentScore(reference, moving, *automatic);
    auto worse = alignmentScore(reference, moving, nudged);
    ASSERT_TRUE(good && worse);
    EXPECT_NEAR(*good, automatic->score, 1e-9);
    EXPECT_GT(*good, *worse + 0.05);
    // Starting from the expert's transform, the automatic refinement comes back.
    auto refined = registerSlices(reference, moving, {}, &nudged);
    ASSERT_TRUE(refined);
    EXPECT_LT(cornerRms(*refined, *automatic, reference.size()), 0.5);
}

TEST(Registration, ValidatesParameters) {
    const cv::Mat image = section("084");
    RegistrationParams p;
    p.workingSide = 10;
    auto r = registerSlices(image, image, p);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message(), "registration: working side must be within 64..4096 px, got 10");
    p = {};
    p.rotationStepDeg = 0;
    EXPECT_FALSE(registerSlices(image, image, p));
    EXPECT_FALSE(registerSlices(image, cv::Mat(), {}));
    const Transform2D singular(cv::Matx23d(0, 0, 0, 0, 0, 0));
    EXPECT_FALSE(registerSlices(image, image, {}, &singular));
}

// --- ANHIR landmarks ---

double meanError(const std::vector<cv::Point2d>& reference, const std::vector<cv::Point2d>& moving,
                 const Transform2D& t) {
    double sum = 0;
    for (std::size_t i = 0; i < reference.size(); ++i) {
        sum += cv::norm(t.apply(moving[i]) - reference[i]);
    }
    return sum / static_cast<double>(reference.size());
}

TEST(Registration, AnhirLandmarkErrorDropsOnConsecutiveSections) {
    const auto pairs = microvol::testing::anhirConsecutivePairs();
    ASSERT_EQ(pairs.size(), 4u);
    double before = 0;
    double after = 0;
    for (const auto& pair : pairs) {
        auto ref = readImage(pair.referenceImage);
        auto mov = readImage(pair.movingImage);
        ASSERT_TRUE(ref && mov);
        ASSERT_EQ(pair.referencePoints.size(), pair.movingPoints.size());
        ASSERT_GE(pair.referencePoints.size(), 50u);
        auto t = registerSlices(*ref, *mov);
        ASSERT_TRUE(t) << t.error().message();
        const double pairBefore = meanError(pair.referencePoints, pair.movingPoints, Transform2D());
        const double pairAfter = meanError(pair.referencePoints, pair.movingPoints, *t);
        std::cout << "[ TRE      ] " << pair.movingName << " -> " << pair.referenceName << ": "
                  << pairBefore << " px -> " << pairAfter << " px (score " << t->score << ")\n";
        EXPECT_LT(pairAfter, 0.5 * pairBefore);
        before += pairBefore;
        after += pairAfter;
    }
    before /= static_cast<double>(pairs.size());
    after /= static_cast<double>(pairs.size());
    std::cout << "[ TRE      ] mean: " << before << " px -> " << after << " px\n";
    EXPECT_LT(after, 0.2 * before);
}

}  // namespace
}  // namespace microvol::pipeline

// --- robustness (issue 14) ---

namespace microvol::pipeline {
namespace {

double bestAffineError(const microvol::testing::AnhirPair& pair) {
    return meanError(pair.referencePoints, pair.movingPoints,
                     microvol::testing::bestAffineOfLandmarks(pair));
}

TEST(Registration, EveryAnhirStainPairComesCloseToTheBestAffine) {
    // All 20 ordered pairs of five stains (H&E, CD31, proSPC, Cc10, Ki67), the cross-stain case
    // the old correlation-only search lost (pairs at 300+ px).
    double sum = 0;
    double worstRelative = 0;
    const auto pairs = microvol::testing::anhirAllPairs();
    ASSERT_EQ(pairs.size(), 20u);
    for (const auto& pair : pairs) {
        auto ref = readImage(pair.referenceImage);
        auto mov = readImage(pair.movingImage);
        ASSERT_TRUE(ref && mov);
        auto t = registerSlices(*ref, *mov);
        ASSERT_TRUE(t) << t.error().message();
        const double error = meanError(pair.referencePoints, pair.movingPoints, *t);
        const double bound = bestAffineError(pair);
        std::cout << "[ TRE      ] " << pair.movingName << " -> " << pair.referenceName << ": "
                  << error << " px (best affine " << bound << " px, score " << t->score
                  << (t->needsReview ? ", needs review: " + t->review : "") << ")\n";
        EXPECT_LT(error, 1.5 * bound + 2.0) << pair.movingName << " -> " << pair.referenceName;
        EXPECT_FALSE(t->mirrored());
        EXPECT_LT(std::abs(t->params().rotationDeg), 30.0);
        sum += error;
        worstRelative = std::max(worstRelative, error / std::hypot(ref->cols, ref->rows));
    }
    std::cout << "[ TRE      ] all pairs: mean " << sum / 20.0 << " px, worst "
              << 100 * worstRelative << " % of the diagonal\n";
    EXPECT_LT(worstRelative, 0.02);
}

TEST(Registration, AMirroredSectionIsDetectedAndRecovered) {
    const cv::Mat reference = section("089");
    // The section turned over and a little turned and shifted: T maps it back.
    const cv::Point2d centre((reference.cols - 1) / 2.0, (reference.rows - 1) / 2.0);
    TransformParams p;
    p.rotationDeg = 12;
    p.scaleY = -1;
    const Transform2D linear = Transform2D::fromParams(p);
    const cv::Point2d lc = linear.apply(centre);
    p.tx = centre.x - lc.x + 20;
    p.ty = centre.y - lc.y - 15;
    const Transform2D truth = Transform2D::fromParams(p);
    ASSERT_TRUE(truth.mirrored());
    auto t = registerSlices(reference, movedCopy(reference, truth));
    ASSERT_TRUE(t) << t.error().message();
    EXPECT_TRUE(t->mirrored());
    EXPECT_LT(cornerRms(*t, truth, reference.size()), 1.0);
    EXPECT_FALSE(t->needsReview) << t->review;
    EXPECT_NE(toJson(*t).find("\"mirrored\":true"), std::string::npos);
    // Told not to consider it, the search cannot return a mirror.
    RegistrationParams upright;
    upright.considerMirror = false;
    auto u = registerSlices(reference, movedCopy(reference, truth), upright);
    ASSERT_TRUE(u);
    EXPECT_FALSE(u->mirrored());
}

TEST(Registration, UprightNeighboursAreNeverTurnedOver) {
    // Consecutive real sections: none may come back turned by more than 90° or mirrored.
    const char* numbers[] = {"039", "044", "049", "054", "059", "064", "069", "074", "079"};
    for (std::size_t i = 1; i < std::size(numbers); ++i) {
        auto t = registerSlices(section(numbers[i - 1]), section(numbers[i]));
        ASSERT_TRUE(t);
        EXPECT_LT(std::abs(t->params().rotationDeg), 90.0) << numbers[i];
        EXPECT_FALSE(t->mirrored()) << numbers[i];
    }
}

TEST(Registration, AnImplausibleStretchIsNotAcceptedAsAffine) {
    // The moving section squashed to 60 % in y (no real section deforms so): the affine fit is
    // outside the bounds, so a simpler model is kept and the pair is flagged with the reason.
    const cv::Mat reference = section("064");
    const cv::Point2d centre((reference.cols - 1) / 2.0, (reference.rows - 1) / 2.0);
    TransformParams p;
    p.scaleY = 1.0 / 0.6;
    const Transform2D linear = Transform2D::fromParams(p);
    const cv::Point2d lc = linear.apply(centre);
    p.tx = centre.x - lc.x;
    p.ty = centre.y - lc.y;
    auto t = registerSlices(reference, movedCopy(reference, Transform2D::fromParams(p)));
    ASSERT_TRUE(t);
    EXPECT_NE(t->model, TransformModel::Affine);
    EXPECT_TRUE(implausibility(*t, {}).empty());
    EXPECT_TRUE(t->needsReview) << "score " << t->score;
    EXPECT_NE(t->review.find("implausible"), std::string::npos) << t->review;
}

TEST(Registration, PlausibilityBoundsNameTheRuleBroken) {
    TransformParams p;
    p.scaleX = 0.62;
    p.scaleY = 0.45;
    p.skew = 0.83;
    EXPECT_EQ(implausibility(Transform2D::fromParams(p), {}), "scale_x 0.620 is outside 0.8..1.25");
    p = {};
    p.scaleY = -1.1;  // mirrored, within bounds
    p.scaleX = 0.98;
    EXPECT_EQ(implausibility(Transform2D::fromParams(p), {}), "");
    p.skew = 0.3;
    EXPECT_EQ(implausibility(Transform2D::fromParams(p), {}), "skew 0.300 exceeds ±0.15");
    p = {};
    p.scaleX = 1.2;
    p.scaleY = 0.9;
    EXPECT_EQ(implausibility(Transform2D::fromParams(p), {}), "anisotropy 1.333 exceeds 1.15");
    RegistrationParams bad;
    bad.bounds.minScale = 0;
    EXPECT_FALSE(validate(bad));
}

TEST(Registration, AnAlignedPairStaysPut) {
    // Two exposures of the same section (independent camera noise): nothing to improve, so the
    // transform stays within 0.5 px of the identity at every corner.
    for (const char* number : {"064", "129"}) {
        const cv::Mat base = section(number);
        cv::Mat a = base.clone();
        cv::Mat b = base.clone();
        cv::Mat noise(base.size(), base.type());
        cv::RNG rng(11);
        rng.fill(noise, cv::RNG::NORMAL, 0, 4);
        cv::add(a, noise, a);
        rng.fill(noise, cv::RNG::NORMAL, 0, 4);
        cv::add(b, noise, b);
        auto t = registerSlices(a, b);
        ASSERT_TRUE(t);
        EXPECT_LT(cornerRms(*t, Transform2D(), base.size()), 0.5) << number;
    }
    // A full-field ANHIR section against itself with noise, the case where the tissue covers
    // the image and there is no glass to anchor the outline.
    auto full = readImage(microvol::testing::anhirConsecutivePairs().front().referenceImage);
    ASSERT_TRUE(full);
    cv::Mat noisy = full->clone();
    cv::Mat noise(full->size(), full->type());
    cv::RNG(12).fill(noise, cv::RNG::NORMAL, 0, 4);
    cv::add(noisy, noise, noisy);
    auto t = registerSlices(*full, noisy);
    ASSERT_TRUE(t);
    EXPECT_LT(cornerRms(*t, Transform2D(), full->size()), 0.5);
}

TEST(Registration, BadInputGivesAClearErrorOrAFlag) {
    const cv::Mat image = section("084");
    auto tiny = registerSlices(image, cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(200)));
    ASSERT_FALSE(tiny);
    EXPECT_EQ(tiny.error().message(), "registration: moving image is 8x8 px, needs at least 16x16");
    // Glass only on both sides: nothing to align, flagged, no crash.
    const cv::Mat glass(image.size(), image.type(), cv::Scalar::all(240));
    auto blank = registerSlices(glass, glass);
    ASSERT_TRUE(blank);
    EXPECT_TRUE(blank->needsReview);
    // Two unrelated real images (a lung section against a brain section).
    auto lung = readImage(microvol::testing::anhirConsecutivePairs().front().referenceImage);
    ASSERT_TRUE(lung);
    auto unrelated = registerSlices(image, *lung);
    ASSERT_TRUE(unrelated);
    EXPECT_TRUE(unrelated->needsReview) << "score " << unrelated->score;
}

}  // namespace
}  // namespace microvol::pipeline
