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
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

cv::Mat section(const std::string& number) {
    auto image = readImage(microvol::testing::sampleSeriesDir() /
                           ("641_2002_2568_NM01_s" + number + ".png"));
    EXPECT_TRUE(image) << number;
    return image ? *image : cv::Mat();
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
