// Register-and-stack on real sections (series_registrar.h), with known truth: each slice of a
// synthetic stack is one real section moved by a known small transform G_i (slice i's pixel p
// shows the section's pixel G_i p), with its own camera noise, so slice i's transform into
// slice 0 is G_0^-1 G_i. Checks: an aligned stack stays put, small random motions plus one torn
// section are recovered without drift, reused registrations give the same transforms, an
// expert's transform replaces the automatic ones, and bad input is an error that changes nothing.

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/register/series_registrar.h"
#include "tests/support/sample_sections.h"

namespace microvol::pipeline {
namespace {

// The section as a camera would see it moved by G, with noise of its own.
cv::Mat shot(const cv::Mat& base, const Transform2D& g, std::uint64_t seed) {
    cv::Mat moved;
    cv::warpAffine(base, moved, cv::Mat(g.matrix()), base.size(),
                   cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                   cv::Scalar::all(255));
    cv::Mat noise(base.size(), base.type());
    cv::RNG(seed).fill(noise, cv::RNG::NORMAL, 0, 3);
    cv::add(moved, noise, moved);
    return moved;
}

double cornerError(const Transform2D& a, const Transform2D& b, cv::Size size) {
    double worst = 0;
    for (const cv::Point2d c :
         {cv::Point2d(0, 0), cv::Point2d(size.width - 1, 0), cv::Point2d(0, size.height - 1),
          cv::Point2d(size.width - 1, size.height - 1)}) {
        worst = std::max(worst, cv::norm(a.apply(c) - b.apply(c)));
    }
    return worst;
}

// A small motion about the image centre with unit area (what the area constraint keeps).
Transform2D motion(cv::RNG& rng, cv::Size size) {
    TransformParams p;
    p.rotationDeg = rng.uniform(-4.0, 4.0);
    const double s = rng.uniform(0.985, 1.015);
    p.scaleX = s;
    p.scaleY = 1.0 / s;
    const Transform2D linear = Transform2D::fromParams(p);
    const cv::Point2d centre((size.width - 1) / 2.0, (size.height - 1) / 2.0);
    const cv::Point2d moved = linear.apply(centre);
    p.tx = centre.x - moved.x + rng.uniform(-12.0, 12.0);
    p.ty = centre.y - moved.y + rng.uniform(-12.0, 12.0);
    return Transform2D::fromParams(p);
}

TEST(SeriesRegistrar, AnAlignedStackStaysPut) {
    const cv::Mat base = microvol::testing::sampleSection("064");
    ASSERT_FALSE(base.empty());
    SeriesRegistrar registrar({});
    for (int i = 0; i < 8; ++i) {
        auto added = registrar.add(shot(base, Transform2D(), 100 + static_cast<unsigned>(i)));
        ASSERT_TRUE(added) << added.error().message();
    }
    for (std::size_t i = 0; i < registrar.size(); ++i) {
        EXPECT_LT(cornerError(registrar.toFirst()[i], Transform2D(), base.size()), 0.5)
            << "slice " << i;
        EXPECT_FALSE(registrar.toFirst()[i].needsReview) << "slice " << i;
    }
}

TEST(SeriesRegistrar, SmallMotionsAndATornSectionAreRecoveredWithoutDrift) {
    for (const char* number : {"064", "139"}) {  // two sections of different shape
        const cv::Mat base = microvol::testing::sampleSection(number);
        cv::RNG rng(7);
        std::vector<Transform2D> truth;
        SeriesRegistrar registrar({});
        const int n = 12;
        const int torn = 6;
        for (int i = 0; i < n; ++i) {
            truth.push_back(i == 0 ? Transform2D() : motion(rng, base.size()));
            cv::Mat image = shot(base, truth.back(), 200 + static_cast<unsigned>(i));
            if (i == torn) {
                // A third of the section missing (torn off when it was cut).
                image(cv::Rect(0, 0, image.cols / 3, image.rows)).setTo(cv::Scalar::all(255));
            }
            auto added = registrar.add(image);
            ASSERT_TRUE(added) << added.error().message();
        }
        // The torn section itself cannot be placed exactly (its registrations stretch to cover
        // the missing third: see bench/README "Registration"), but it must not drag the
        // sections after it: their links to it score low and count little in the solve.
        double worst = 0;
        for (int i = 0; i < n; ++i) {
            const auto k = static_cast<std::size_t>(i);
            const double e = cornerError(registrar.toFirst()[k], truth[k], base.size());
            if (i == torn) {
                std::cout << "[ SERIES   ] s" << number << ": torn section off by " << e << " px\n";
                continue;
            }
            EXPECT_LT(e, 2.0) << number << " slice " << i;
            worst = std::max(worst, e);
        }
        std::cout << "[ SERIES   ] s" << number << ": worst corner error of the others " << worst
                  << " px\n";
        // No drift: the last slice is placed as well as the first ones.
        EXPECT_LT(cornerError(registrar.toFirst().back(), truth.back(), base.size()), 1.0)
            << number;
    }
}

TEST(SeriesRegistrar, ReusedRegistrationsGiveTheSameStack) {
    const cv::Mat base = microvol::testing::sampleSection("084");
    cv::RNG rng(3);
    std::vector<cv::Mat> images;
    for (int i = 0; i < 5; ++i) {
        images.push_back(shot(base, i == 0 ? Transform2D() : motion(rng, base.size()),
                              static_cast<unsigned>(i)));
    }
    SeriesRegistrar first({});
    std::vector<std::vector<std::optional<Transform2D>>> cached;
    for (const auto& image : images) {
        auto added = first.add(image);
        ASSERT_TRUE(added);
        std::vector<std::optional<Transform2D>> known;
        for (const auto& link : added->links) {
            known.emplace_back(link.transform);
        }
        cached.push_back(known);
    }
    // A rebuild from the cached links: nothing registered again, the same transforms. The
    // images given are blank, so a registration, had one run, could not give the same result.
    SeriesRegistrar again({});
    for (std::size_t i = 0; i < images.size(); ++i) {
        cv::Mat blank(base.size(), base.type(), cv::Scalar::all(255));
        ASSERT_TRUE(again.add(blank, std::nullopt, cached[i]));
    }
    for (std::size_t i = 0; i < images.size(); ++i) {
        EXPECT_EQ(again.toFirst()[i].matrix(), first.toFirst()[i].matrix()) << "slice " << i;
    }
    // registerSeries is this registrar over the whole series (reference first: same frame).
    auto series = registerSeries(images, {}, ReferenceChoice{ReferenceChoice::Kind::First});
    ASSERT_TRUE(series);
    for (std::size_t i = 0; i < images.size(); ++i) {
        EXPECT_LT(cornerError(series->toReference[i], first.toFirst()[i], base.size()), 1e-6);
    }
}

TEST(SeriesRegistrar, AnExpertsTransformReplacesTheAutomaticOnes) {
    const cv::Mat base = microvol::testing::sampleSection("064");
    SeriesRegistrar registrar({});
    ASSERT_TRUE(registrar.add(base));
    ASSERT_TRUE(registrar.add(shot(base, Transform2D(), 1)));
    Transform2D expert = Transform2D::translation(30, -10);
    auto added = registrar.add(shot(base, Transform2D(), 2), expert);
    ASSERT_TRUE(added);
    ASSERT_EQ(added->links.size(), 1u);  // no automatic registration made
    EXPECT_EQ(added->links.front().transform.provenance, Provenance::Manual);
    EXPECT_LT(
        cornerError(registrar.toFirst()[2], registrar.toFirst()[1].compose(expert), base.size()),
        1e-6);
    EXPECT_EQ(registrar.toFirst()[2].provenance, Provenance::Manual);

    // Registration off: slices are stacked as captured, unflagged.
    SeriesRegistrarParams off;
    off.automatic = false;
    SeriesRegistrar captured(off);
    ASSERT_TRUE(captured.add(base));
    auto second = captured.add(shot(base, Transform2D::translation(40, 0), 3));
    ASSERT_TRUE(second);
    EXPECT_TRUE(second->links.empty());
    EXPECT_LT(cornerError(captured.toFirst()[1], Transform2D(), base.size()), 1e-9);
    EXPECT_FALSE(captured.toFirst()[1].needsReview);
}

TEST(SeriesRegistrar, BadInputIsAnErrorThatChangesNothing) {
    const cv::Mat base = microvol::testing::sampleSection("064");
    SeriesRegistrar registrar({});
    auto early = registrar.add(base, Transform2D());
    ASSERT_FALSE(early);
    EXPECT_EQ(early.error().message(), "slice 0: an expert's transform needs a previous slice");
    EXPECT_EQ(registrar.size(), 0u);
    ASSERT_TRUE(registrar.add(base));
    cv::Mat smaller;
    cv::resize(base, smaller, cv::Size(base.cols / 2, base.rows / 2));
    auto wrong = registrar.add(smaller);
    ASSERT_FALSE(wrong);
    EXPECT_NE(wrong.error().message().find("does not match the stack's"), std::string::npos)
        << wrong.error().message();
    EXPECT_EQ(registrar.size(), 1u);
    EXPECT_FALSE(registrar.add(cv::Mat()));
    ASSERT_TRUE(registrar.add(base));
    EXPECT_EQ(registrar.size(), 2u);
}

}  // namespace
}  // namespace microvol::pipeline
