#include "pipeline/register/transform.h"

#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace microvol::pipeline {
namespace {

double maxAbsDiff(const cv::Matx23d& a, const cv::Matx23d& b) {
    double m = 0;
    for (int i = 0; i < 6; ++i) {
        m = std::max(m, std::abs(a.val[i] - b.val[i]));
    }
    return m;
}

TEST(Transform, DecompositionRoundTripsWithin1e9) {
    cv::RNG rng(42);
    for (int i = 0; i < 1000; ++i) {
        TransformParams p;
        p.scaleX = rng.uniform(0.5, 2.0);
        p.scaleY = rng.uniform(0.5, 2.0) * (i % 10 == 0 ? -1.0 : 1.0);  // some mirrored
        p.rotationDeg = rng.uniform(-179.0, 179.0);
        p.skew = rng.uniform(-0.5, 0.5);
        p.tx = rng.uniform(-500.0, 500.0);
        p.ty = rng.uniform(-500.0, 500.0);
        const Transform2D t = Transform2D::fromParams(p);
        const TransformParams back = t.params();
        EXPECT_NEAR(back.scaleX, p.scaleX, 1e-9);
        EXPECT_NEAR(back.scaleY, p.scaleY, 1e-9);
        EXPECT_NEAR(back.rotationDeg, p.rotationDeg, 1e-9);
        EXPECT_NEAR(back.skew, p.skew, 1e-9);
        EXPECT_NEAR(back.tx, p.tx, 1e-9);
        EXPECT_NEAR(back.ty, p.ty, 1e-9);
        EXPECT_LT(maxAbsDiff(Transform2D::fromParams(back).matrix(), t.matrix()), 1e-9);
    }
}

TEST(Transform, KnownParametersGiveTheDocumentedMatrix) {
    // 90° turns x toward y: the point (1, 0) lands on (0, 1) (y down: clockwise on screen).
    const auto rot = Transform2D::fromParams({1, 1, 90, 0, 0, 0});
    const cv::Point2d p = rot.apply({1, 0});
    EXPECT_NEAR(p.x, 0, 1e-12);
    EXPECT_NEAR(p.y, 1, 1e-12);
    // Skew k shears x by k*y before scaling: (0, 1) -> (sx * k, sy).
    const auto sheared = Transform2D::fromParams({2, 3, 0, 0.25, 10, 20});
    const cv::Point2d q = sheared.apply({0, 1});
    EXPECT_NEAR(q.x, 2 * 0.25 + 10, 1e-12);
    EXPECT_NEAR(q.y, 3 + 20, 1e-12);
}

TEST(Transform, ComposeAndInverse) {
    const auto a = Transform2D::fromParams({1.1, 0.9, 20, 0.05, 3, -4});
    const auto b = Transform2D::fromParams({0.95, 1.02, -7, -0.02, -12, 8});
    const cv::Point2d p(17.5, -3.25);
    const cv::Point2d viaCompose = a.compose(b).apply(p);
    const cv::Point2d viaSteps = a.apply(b.apply(p));
    EXPECT_NEAR(viaCompose.x, viaSteps.x, 1e-9);
    EXPECT_NEAR(viaCompose.y, viaSteps.y, 1e-9);
    auto inv = a.inverse();
    ASSERT_TRUE(inv);
    EXPECT_LT(maxAbsDiff(a.compose(*inv).matrix(), cv::Matx23d(1, 0, 0, 0, 1, 0)), 1e-12);
    EXPECT_FALSE(Transform2D(cv::Matx23d(1, 2, 0, 2, 4, 0)).inverse());
}

TEST(Transform, ReferenceIndexOfAStack) {
    EXPECT_EQ(*referenceIndex({ReferenceChoice::Kind::First}, 5), 0);
    EXPECT_EQ(*referenceIndex({ReferenceChoice::Kind::Middle}, 5), 2);
    EXPECT_EQ(*referenceIndex({ReferenceChoice::Kind::Middle}, 4), 1);
    EXPECT_EQ(*referenceIndex({ReferenceChoice::Kind::Index, 4}, 5), 4);
    auto bad = referenceIndex({ReferenceChoice::Kind::Index, 5}, 5);
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().message(), "stack: reference slice 5 is outside 0..4");
}

TEST(Transform, JsonRoundTripAndValidation) {
    auto t = Transform2D::fromParams({1.05, 0.97, 12.5, 0.01, 40, -25}, TransformModel::Similarity);
    t.score = 0.83;
    t.provenance = Provenance::Manual;
    const std::string text = toJson(t);
    const auto j = nlohmann::json::parse(text);
    for (const char* key : {"model", "matrix", "scale_x", "scale_y", "rotation_deg", "skew", "tx",
                            "ty", "score", "provenance", "needs_review"}) {
        EXPECT_TRUE(j.contains(key)) << key;
    }
    EXPECT_EQ(j["model"], "similarity");
    EXPECT_NEAR(j["rotation_deg"].get<double>(), 12.5, 1e-9);
    auto back = transformFromJson(text);
    ASSERT_TRUE(back) << back.error().message();
    EXPECT_LT(maxAbsDiff(back->matrix(), t.matrix()), 1e-12);
    EXPECT_EQ(back->model, TransformModel::Similarity);
    EXPECT_EQ(back->provenance, Provenance::Manual);
    EXPECT_DOUBLE_EQ(back->score, 0.83);

    EXPECT_FALSE(transformFromJson("{"));
    EXPECT_FALSE(transformFromJson(R"({"matrix": [[1, 0], [0, 1]]})"));
    EXPECT_FALSE(transformFromJson(R"({"matrix": [[1, 0, "x"], [0, 1, 0]]})"));
    EXPECT_FALSE(transformFromJson(R"({"matrix": [[0, 0, 0], [0, 0, 0]]})"));  // singular
    auto model = transformFromJson(R"({"matrix": [[1, 0, 0], [0, 1, 0]], "model": "elastic"})");
    ASSERT_FALSE(model);
    EXPECT_NE(model.error().message().find("translation, rigid, similarity, affine"),
              std::string::npos);
}

}  // namespace
}  // namespace microvol::pipeline
