// The stack solve (stack_alignment.h) on synthetic stacks with known truth: every slice's true
// placement G_i is a small random affine; pairwise "registrations" are the exact relative
// transforms G_r^-1 G_m plus noise, with outliers and biases injected. The solve must recover G_i
// in slice 0's frame without drift, ignore one wrong pair, and not shrink.

#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/register/stack_alignment.h"

namespace microvol::pipeline {
namespace {

const cv::Size kSize(1000, 800);

double cornerError(const Transform2D& a, const Transform2D& b) {
    double worst = 0;
    for (const cv::Point2d c :
         {cv::Point2d(0, 0), cv::Point2d(999, 0), cv::Point2d(0, 799), cv::Point2d(999, 799)}) {
        worst = std::max(worst, cv::norm(a.apply(c) - b.apply(c)));
    }
    return worst;
}

Transform2D randomPlacement(cv::RNG& rng) {
    TransformParams p;
    p.rotationDeg = rng.uniform(-3.0, 3.0);
    p.scaleX = rng.uniform(0.99, 1.01);
    p.scaleY = rng.uniform(0.99, 1.01);
    p.skew = rng.uniform(-0.01, 0.01);
    p.tx = rng.uniform(-15.0, 15.0);
    p.ty = rng.uniform(-15.0, 15.0);
    return Transform2D::fromParams(p);
}

// Relative transform m -> r from the placements, perturbed by `noise` px-ish at the corners.
Transform2D measured(const std::vector<Transform2D>& truth, int m, int r, cv::RNG& rng,
                     double noise) {
    Transform2D t =
        truth[static_cast<std::size_t>(r)].inverse()->compose(truth[static_cast<std::size_t>(m)]);
    TransformParams d;
    d.rotationDeg = rng.gaussian(noise * 0.05);
    d.tx = rng.gaussian(noise);
    d.ty = rng.gaussian(noise);
    Transform2D out = Transform2D::fromParams(d).compose(t);
    out.score = 0.9;
    return out;
}

struct Stack {
    std::vector<Transform2D> truth;  // [i]: slice i into the common frame, truth[0] = identity
};

Stack makeStack(int n, std::uint64_t seed) {
    cv::RNG rng(seed);
    Stack s;
    s.truth.push_back(Transform2D());
    for (int i = 1; i < n; ++i) {
        s.truth.push_back(randomPlacement(rng));
    }
    return s;
}

TEST(StackAlignment, RecoversPlacementsWithoutDriftAndIgnoresOneWrongPair) {
    for (std::uint64_t seed : {1u, 2u, 3u}) {
        const int n = 60;
        const Stack stack = makeStack(n, seed);
        cv::RNG rng(seed + 100);
        StackAlignmentParams params;
        params.preserveArea = false;  // the truth has real (small) area changes
        StackAligner aligner(kSize, params);
        const int outlierSlice = 30;
        double chainError = 0;
        std::vector<Transform2D> chain{Transform2D()};
        for (int i = 0; i < n; ++i) {
            std::vector<StackLink> links;
            for (int k = 1; k <= params.neighbours && k <= i; ++k) {
                Transform2D t = measured(stack.truth, i, i - k, rng, 0.3);
                if (i == outlierSlice && k == 1) {
                    // Wrong but not flagged: 40 px and 4° off.
                    TransformParams off;
                    off.rotationDeg = 4;
                    off.tx = 40;
                    t = Transform2D::fromParams(off).compose(t);
                }
                if (k == 1 && i > 0) {
                    chain.push_back(chain.back().compose(t));  // what composing pairs gives
                }
                links.push_back({i, i - k, t});
            }
            ASSERT_TRUE(aligner.add(links));
        }
        double worst = 0;
        for (int i = 0; i < n; ++i) {
            const auto k = static_cast<std::size_t>(i);
            worst = std::max(worst, cornerError(aligner.toFirst()[k], stack.truth[k]));
            chainError = std::max(chainError, cornerError(chain[k], stack.truth[k]));
        }
        std::cout << "[ STACK    ] seed " << seed << ": worst corner error " << worst
                  << " px, composed pairs " << chainError << " px\n";
        EXPECT_LT(worst, 8.0) << "seed " << seed << " (composed pairs: " << chainError << " px)";
        EXPECT_GT(chainError, 40.0) << "the outlier must hurt a plain chain";
        // No drift: the last slices are no worse placed than the middle ones.
        EXPECT_LT(cornerError(aligner.toFirst().back(), stack.truth.back()), 8.0);
    }
}

TEST(StackAlignment, ABiasedScaleDoesNotShrinkTheStack) {
    // Every pair measured 1.5 % too small (a systematic bias of the registration): composed along
    // 100 slices that is 0.985^99 = 0.22 in scale. The rigid pull and the area constraint keep
    // the stack's mean scale within 1 ± 2 %.
    const int n = 100;
    StackAligner aligner(kSize, {});
    std::vector<Transform2D> chain{Transform2D()};
    TransformParams biased;
    biased.scaleX = biased.scaleY = 0.985;
    const cv::Point2d centre(499.5, 399.5);
    const Transform2D scale = Transform2D::fromParams(biased);
    const cv::Point2d sc = scale.apply(centre);
    biased.tx = centre.x - sc.x;
    biased.ty = centre.y - sc.y;
    Transform2D pair = Transform2D::fromParams(biased);
    pair.score = 0.9;
    double meanScale = 0;
    for (int i = 0; i < n; ++i) {
        std::vector<StackLink> links;
        for (int k = 1; k <= 2 && k <= i; ++k) {
            links.push_back({i, i - k, k == 1 ? pair : pair.compose(pair)});
        }
        ASSERT_TRUE(aligner.add(links));
        const auto p = aligner.toFirst().back().params();
        meanScale += std::sqrt(std::abs(p.scaleX * p.scaleY)) / n;
    }
    EXPECT_NEAR(meanScale, 1.0, 0.02);
    const auto last = aligner.toFirst().back().params();
    EXPECT_NEAR(std::sqrt(std::abs(last.scaleX * last.scaleY)), 1.0, 0.02);
}

TEST(StackAlignment, FlaggedLinksStandInOnlyWhenNothingElseIsThere) {
    StackAligner aligner(kSize, {});
    ASSERT_TRUE(aligner.add({}));
    Transform2D good = Transform2D::translation(5, 0);
    good.score = 0.9;
    ASSERT_TRUE(aligner.add({{1, 0, good}}));
    Transform2D bad = Transform2D::translation(300, 0);
    bad.needsReview = true;
    bad.score = 0.2;
    Transform2D fine = Transform2D::translation(5, 0);
    fine.score = 0.8;
    // Slice 2: the flagged link to 1 is left out, the accepted one to 0 places it.
    ASSERT_TRUE(aligner.add({{2, 1, bad}, {2, 0, fine}}));
    EXPECT_NEAR(aligner.toFirst()[2].params().tx, 5.0, 0.5);
    EXPECT_FALSE(aligner.unsupported(2));
    // Slice 3: only flagged links: the best one stands in, and the slice is marked.
    ASSERT_TRUE(aligner.add({{3, 2, bad}}));
    EXPECT_TRUE(aligner.unsupported(3));
    EXPECT_TRUE(aligner.toFirst()[3].needsReview);
    // Slice 4: nothing at all: placed where slice 3 lies.
    ASSERT_TRUE(aligner.add({}));
    EXPECT_LT(cornerError(aligner.toFirst()[4], aligner.toFirst()[3]), 1e-6);
    // A link that does not end at the new slice is an error naming it.
    auto wrong = aligner.add({{7, 0, good}});
    ASSERT_FALSE(wrong);
    EXPECT_EQ(wrong.error().message(),
              "stack: link 7 -> 0 does not join slice 5 to an earlier slice");
}

TEST(StackAlignment, AnExpertsLinkHoldsAndTheNeighboursFollowIt) {
    // Slice 2's automatic links say "5 px right"; the expert says 40 px right of slice 1 and
    // 1.04 in scale. The slice lies exactly where the expert put it over slice 1 (the area
    // constraint does not undo the expert's scale), and slice 3, registered to 2 and 1, follows.
    StackAligner aligner(kSize, {});
    ASSERT_TRUE(aligner.add({}));
    Transform2D step = Transform2D::translation(5, 0);
    step.score = 0.9;
    ASSERT_TRUE(aligner.add({{1, 0, step}}));
    TransformParams p;
    p.scaleX = p.scaleY = 1.04;
    p.tx = 40;
    Transform2D expert = Transform2D::fromParams(p);
    expert.provenance = Provenance::Manual;
    ASSERT_TRUE(aligner.add({{2, 1, expert}, {2, 0, step.compose(step)}}));
    const Transform2D placed = aligner.toFirst()[1].compose(expert);
    EXPECT_LT(cornerError(aligner.toFirst()[2], placed), 1e-6);
    EXPECT_EQ(aligner.toFirst()[2].provenance, Provenance::Manual);
    EXPECT_FALSE(aligner.unsupported(2));
    Transform2D onTwo;  // slice 3 lies on slice 2
    onTwo.score = 0.9;
    Transform2D onOne = expert;
    onOne.provenance = Provenance::Automatic;
    onOne.score = 0.9;
    ASSERT_TRUE(aligner.add({{3, 2, onTwo}, {3, 1, onOne}}));
    // Its links agree with the expert's placement: its centre lands on slice 2's centre (its
    // own scale is brought back to 1 by the area constraint; only an expert's slice keeps one).
    const cv::Point2d centre(499.5, 399.5);
    EXPECT_LT(cv::norm(aligner.toFirst()[3].apply(centre) - aligner.toFirst()[2].apply(centre)),
              1.0);
    EXPECT_EQ(aligner.toFirst()[3].provenance, Provenance::Automatic);
    // A slice given no link at all is stacked as captured, not flagged.
    ASSERT_TRUE(aligner.add({}));
    EXPECT_FALSE(aligner.unsupported(4));
}

TEST(StackAlignment, AnAlignedStackStaysPut) {
    StackAligner aligner(kSize, {});
    for (int i = 0; i < 20; ++i) {
        std::vector<StackLink> links;
        for (int k = 1; k <= 2 && k <= i; ++k) {
            Transform2D identity;
            identity.score = 0.95;
            links.push_back({i, i - k, identity});
        }
        ASSERT_TRUE(aligner.add(links));
    }
    for (const auto& t : aligner.toFirst()) {
        EXPECT_LT(cornerError(t, Transform2D()), 1e-6);
    }
}

TEST(StackAlignment, ValidatesParameters) {
    StackAlignmentParams p;
    p.neighbours = 0;
    EXPECT_EQ(validate(p).error().message(), "stack: neighbours must be within 1..5, got 0");
    p = {};
    p.window = 100;
    EXPECT_FALSE(validate(p));
    EXPECT_TRUE(validate(StackAlignmentParams{}));
}

}  // namespace
}  // namespace microvol::pipeline
