// Register-and-stack on real sections (series_registrar.h), with known truth: each slice of a
// synthetic stack is one real section moved by a known small transform G_i (slice i's pixel p
// shows the section's pixel G_i p), with its own camera noise, so slice i's transform into
// slice 0 is G_0^-1 G_i. Checks: an aligned stack stays put, small random motions plus one torn
// section are recovered without drift, reused registrations give the same transforms, an
// expert's transform replaces the automatic ones, slices added without their images (registrations
// given) stack the same, bad input is an error that changes nothing, and
// elastic fields refine each slice onto its neighbour without accumulating along the stack.

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/register/series_registrar.h"
#include "pipeline/register/warp.h"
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

// Adds `images` to `registrar`; each slice's registrations as add() made them, in the form its
// `known` takes (fewer entries than images: an add failed).
std::vector<std::vector<std::optional<Transform2D>>> addAll(SeriesRegistrar& registrar,
                                                            const std::vector<cv::Mat>& images) {
    std::vector<std::vector<std::optional<Transform2D>>> links;
    for (const auto& image : images) {
        auto added = registrar.add(image);
        if (!added) {
            break;
        }
        std::vector<std::optional<Transform2D>> known;
        for (const auto& link : added->links) {
            known.emplace_back(link.transform);
        }
        links.push_back(known);
    }
    return links;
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
    const auto cached = addAll(first, images);
    ASSERT_EQ(cached.size(), images.size());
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

// Slices added without their images (a restart whose placed planes are on disk) with the
// registrations made before: the same transforms bit for bit; what needs an image is refused
// with its reason until the image is given back.
TEST(SeriesRegistrar, SlicesAddedWithoutTheirImagesGiveTheSameStack) {
    const cv::Mat base = microvol::testing::sampleSection("139");
    cv::RNG rng(11);
    std::vector<cv::Mat> images;
    for (int i = 0; i < 12; ++i) {
        images.push_back(shot(base, i == 0 ? Transform2D() : motion(rng, base.size()),
                              300 + static_cast<unsigned>(i)));
    }
    SeriesRegistrar first({});
    const auto cached = addAll(first, images);
    ASSERT_EQ(cached.size(), images.size());
    SeriesRegistrar again({});
    for (std::size_t i = 0; i < images.size(); ++i) {
        auto added = again.addWithoutImage(base.size(), base.type(), std::nullopt, cached[i]);
        ASSERT_TRUE(added) << added.error().message();
        EXPECT_FALSE(again.holdsImage(i));
    }
    for (std::size_t i = 0; i < images.size(); ++i) {
        EXPECT_EQ(again.toFirst()[i].matrix(), first.toFirst()[i].matrix()) << "slice " << i;
    }
    // Without every registration given, another size, or elastic: refused, nothing changed.
    const auto size = again.size();
    auto unknown = again.addWithoutImage(base.size(), base.type(), std::nullopt, {});
    ASSERT_FALSE(unknown);
    EXPECT_EQ(unknown.error().code(), ErrorCode::InvalidArgument);
    EXPECT_FALSE(again.addWithoutImage({base.cols + 1, base.rows}, base.type(), std::nullopt,
                                       cached.back()));
    SeriesRegistrarParams elastic;
    elastic.registration.elastic = true;
    EXPECT_FALSE(
        SeriesRegistrar(elastic).addWithoutImage(base.size(), base.type(), std::nullopt, {}));
    EXPECT_EQ(again.size(), size);
    // A new slice registered against neighbours whose images are not held: refused with the
    // reason; once they are given back it registers as the first registrar did.
    const cv::Mat next = shot(base, motion(rng, base.size()), 400);
    auto blind = again.add(next);
    ASSERT_FALSE(blind);
    EXPECT_EQ(blind.error().code(), ErrorCode::FailedPrecondition);
    EXPECT_NE(blind.error().message().find("not held"), std::string::npos)
        << blind.error().message();
    for (std::size_t i = images.size() - 2; i < images.size(); ++i) {
        ASSERT_TRUE(again.restoreImage(i, images[i]));
    }
    EXPECT_FALSE(again.restoreImage(0, images[0])) << "slice 0 is out of the window";
    auto seen = again.add(next);
    ASSERT_TRUE(seen) << seen.error().message();
    ASSERT_TRUE(first.add(next));
    EXPECT_EQ(again.toFirst().back().matrix(), first.toFirst().back().matrix());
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

// A random smooth deformation of up to `amplitude` px: a 5 x 4 grid of random displacements
// interpolated bicubically over the image (another generator than elastic_test's patterns).
cv::Mat randomlyDeformed(const cv::Mat& base, double amplitude, std::uint64_t seed) {
    cv::Mat coarse(4, 5, CV_32FC2);
    cv::RNG(seed).fill(coarse, cv::RNG::UNIFORM, -amplitude, amplitude);
    cv::Mat field;
    cv::resize(coarse, field, base.size(), 0, 0, cv::INTER_CUBIC);
    cv::Mat map(base.size(), CV_32FC2);
    for (int y = 0; y < map.rows; ++y) {
        for (int x = 0; x < map.cols; ++x) {
            const auto d = field.at<cv::Vec2f>(y, x);
            map.at<cv::Vec2f>(y, x) =
                cv::Vec2f(static_cast<float>(x) + d[0], static_cast<float>(y) + d[1]);
        }
    }
    cv::Mat out;
    cv::remap(base, out, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    return out;
}

// Mean |a − b| of two BGR images where either shows tissue (gray < 200).
double tissueDifference(const cv::Mat& a, const cv::Mat& b) {
    cv::Mat ga;
    cv::Mat gb;
    cv::cvtColor(a, ga, cv::COLOR_BGR2GRAY);
    cv::cvtColor(b, gb, cv::COLOR_BGR2GRAY);
    cv::Mat diff;
    cv::absdiff(ga, gb, diff);
    return cv::mean(diff, (ga < 200) | (gb < 200))[0];
}

TEST(SeriesRegistrar, ElasticFieldsRefineEachSliceOntoItsNeighbourWithoutAccumulating) {
    const cv::Mat base = microvol::testing::sampleSection("109");
    ASSERT_FALSE(base.empty());
    const double amplitude = 4.0;
    std::vector<cv::Mat> slices;
    for (int i = 0; i < 7; ++i) {
        slices.push_back(randomlyDeformed(base, amplitude, 300 + static_cast<unsigned>(i)));
    }
    SeriesRegistrarParams affineOnly;
    SeriesRegistrarParams elastic;
    elastic.registration.elastic = true;
    SeriesRegistrar plain(affineOnly);
    SeriesRegistrar refined(elastic);
    for (const auto& slice : slices) {
        ASSERT_TRUE(plain.add(slice));
        auto added = refined.add(slice);
        ASSERT_TRUE(added) << added.error().message();
        EXPECT_EQ(added->elasticToPrevious.has_value(), refined.size() > 1);
    }
    EXPECT_FALSE(refined.toFirst()[0].elastic);
    for (std::size_t i = 1; i < slices.size(); ++i) {
        const auto& t = refined.toFirst()[i];
        ASSERT_TRUE(t.elastic) << "slice " << i;
        // The field joins the slice to its neighbour's affine placement: it is bounded by the
        // two slices' own deformations (each up to sqrt(2) x amplitude), whatever the stack length.
        EXPECT_LT(t.elastic->maxMagnitude(), 2 * std::sqrt(2.0) * amplitude + 1.0) << "slice " << i;
        // ...and it closes most of the gap to the neighbour that the affine leaves.
        const cv::Mat neighbour =
            *warpToReference(slices[i - 1], refined.toFirst()[i - 1].affine(), base.size());
        const double withField =
            tissueDifference(*warpToReference(slices[i], t, base.size()), neighbour);
        const double without =
            tissueDifference(*warpToReference(slices[i], plain.toFirst()[i], base.size()),
                             *warpToReference(slices[i - 1], plain.toFirst()[i - 1], base.size()));
        std::cout << "[ ELASTIC  ] slice " << i << ": |field| <= " << t.elastic->maxMagnitude()
                  << " px, gray difference to the neighbour " << without << " -> " << withField
                  << "\n";
        EXPECT_LT(withField, 0.7 * without) << "slice " << i;
    }
    // The offline path carries the same fields in its pairwise and stacked transforms.
    auto series =
        registerSeries(slices, elastic.registration, ReferenceChoice{ReferenceChoice::Kind::First});
    ASSERT_TRUE(series) << series.error().message();
    for (std::size_t i = 1; i < slices.size(); ++i) {
        ASSERT_TRUE(series->toPrevious[i].elastic) << "slice " << i;
        ASSERT_TRUE(series->toReference[i].elastic) << "slice " << i;
        EXPECT_EQ(cv::norm(series->toReference[i].elastic->grid(),
                           refined.toFirst()[i].elastic->grid(), cv::NORM_INF),
                  0.0);
    }
    // An expert's placement is what was approved: no field on it.
    auto expert = refined.add(slices[0], Transform2D::translation(1, 1));
    ASSERT_TRUE(expert);
    EXPECT_FALSE(expert->elasticToPrevious);
    EXPECT_FALSE(refined.toFirst().back().elastic);
}

}  // namespace
}  // namespace microvol::pipeline
