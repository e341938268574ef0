// The series builder (pipeline/build/series_builder.h), what the offline build and the live volume
// both stack with, on real sections moved by known small motions. Checks against independent
// computations: its transforms are registerSeries' (the registrar over the same images), every
// slice is placed once, by its final transform, exactly as placeOnCanvas places it; zones are the
// slice's own outlines, else the previous slice's carried through the registration (carryLabels),
// else none; add() changes nothing until commit().

#include <map>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/build/series_builder.h"
#include "pipeline/register/warp.h"
#include "pipeline/stages/zones.h"
#include "tests/support/sample_sections.h"

namespace microvol::pipeline {
namespace {

// Slice i: the section moved by a small motion of its own, with camera noise; through the chain.
struct Made {
    PreparedSlice prepared;
    ProcessedSlice processed;
};
// `count` slices of bundled section `number`; empty when it cannot be read or chained.
std::vector<Made> madeSeries(const char* number, int count, const SliceChainParams& chain) {
    const cv::Mat base = microvol::testing::sampleSection(number);
    std::vector<Made> out;
    if (base.empty()) {
        return out;
    }
    cv::RNG rng(7);
    for (int i = 0; i < count; ++i) {
        TransformParams p;
        p.rotationDeg = rng.uniform(-3.0, 3.0);
        p.tx = rng.uniform(-8.0, 8.0);
        p.ty = rng.uniform(-8.0, 8.0);
        cv::Mat moved;
        cv::warpAffine(base, moved, cv::Mat(Transform2D::fromParams(p).matrix()), base.size(),
                       cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT,
                       cv::Scalar::all(255));
        cv::Mat noise(base.size(), base.type());
        cv::RNG(100 + static_cast<std::uint64_t>(i)).fill(noise, cv::RNG::NORMAL, 0, 3);
        cv::add(moved, noise, moved);
        auto prepared = prepareSlice(moved, chain, i);
        auto processed = prepared ? finishSlice(*prepared, chain, i) : Result<ProcessedSlice>();
        if (!processed) {
            return {};
        }
        out.push_back({std::move(*prepared), std::move(*processed)});
    }
    return out;
}

SeriesBuilder::Slice sliceOf(const Made& made, int index, const SliceChainParams& chain) {
    SeriesBuilder::Slice slice;
    slice.index = index;
    slice.prepared = &made.prepared;
    slice.processed = &made.processed;
    slice.chain = &chain;
    return slice;
}

double maxDifference(const cv::Mat& a, const cv::Mat& b) {
    if (a.size() != b.size() || a.type() != b.type()) {
        return 1e9;
    }
    return cv::norm(a, b, cv::NORM_INF);
}

TEST(SeriesBuilder, RegistersAsTheRegistrarAndPlacesEverySliceOnceByItsFinalTransform) {
    const SliceChainParams chain;
    const auto series = madeSeries("139", 12, chain);
    ASSERT_EQ(series.size(), 12U);
    const cv::Size size = series[0].processed.image.size();
    SeriesBuilder builder({});
    std::map<std::size_t, int> placements;
    std::map<std::size_t, PlacedPlanes> planes;
    const auto placed = [&](std::size_t i, Result<PlacedPlanes> p) {
        ASSERT_TRUE(p) << p.error().message();
        ++placements[i];
        planes[i] = std::move(*p);
    };
    for (int i = 0; i < 12; ++i) {
        auto added = builder.add(sliceOf(series[static_cast<std::size_t>(i)], i, chain));
        ASSERT_TRUE(added) << added.error().message();
        builder.commit(std::move(*added));
        // As the live volume does: the slice leaving the solve's window is placed for good.
        if (builder.size() > builder.windowKeep()) {
            const std::size_t leaving = builder.size() - builder.windowKeep() - 1;
            builder.placeStale(leaving + 1, {}, placed);
            builder.release(leaving);
        }
    }
    builder.placeStale(builder.size(), {}, placed);

    std::vector<cv::Mat> images;
    for (const auto& made : series) {
        images.push_back(made.processed.image);
    }
    auto reference = registerSeries(images, {}, ReferenceChoice{ReferenceChoice::Kind::First});
    ASSERT_TRUE(reference) << reference.error().message();
    ASSERT_EQ(builder.toFirst().size(), 12U);
    const StackParams canvas{size, 1.0};
    for (std::size_t i = 0; i < 12; ++i) {
        EXPECT_EQ(toJson(builder.toFirst()[i]), toJson(reference->toReference[i])) << i;
        EXPECT_EQ(placements[i], 1) << "slice " << i << " placed more than once";
        EXPECT_EQ(builder.placedWith(i), toJson(builder.toFirst()[i])) << i;
        auto expected = placeOnCanvas(
            {series[i].processed.image, series[i].processed.mask, {}, 0, builder.toFirst()[i]},
            canvas);
        ASSERT_TRUE(expected);
        EXPECT_EQ(maxDifference(planes[i].image, expected->image), 0) << i;
    }
    // Nothing is stale any more: placing again places nothing.
    builder.placeStale(builder.size(), {}, placed);
    for (std::size_t i = 0; i < 12; ++i) {
        EXPECT_EQ(placements[i], 1) << i;
    }
}

TEST(SeriesBuilder, ZonesAreTheSlicesOwnElseThePreviousSlicesCarriedElseNone) {
    const SliceChainParams chain;
    const auto series = madeSeries("064", 4, chain);
    ASSERT_EQ(series.size(), 4U);
    const cv::Size size = series[0].processed.image.size();
    SeriesBuilder::Params params;
    params.zones = true;
    SeriesBuilder builder(params);
    auto table = zoneTableOrTable1("", 8);
    ASSERT_TRUE(table);
    // Slice 1's outlines: one zone over the middle of the section.
    cv::Mat own = cv::Mat::zeros(size, CV_8UC1);
    cv::rectangle(own, cv::Rect(size.width / 4, size.height / 4, size.width / 2, size.height / 2),
                  cv::Scalar(table->zones.front().label), cv::FILLED);
    cv::Mat previous;  // the zones slice i - 1 carries on, in its frame
    const std::vector<std::string> sources{"", "own", "slice 1", "slice 1"};
    for (int i = 0; i < 4; ++i) {
        auto slice = sliceOf(series[static_cast<std::size_t>(i)], i, chain);
        if (i == 1) {
            slice.ownZones = ZoneInput{own, *table};
        }
        auto added = builder.add(slice);
        ASSERT_TRUE(added) << added.error().message();
        EXPECT_EQ(added->zonesSource, sources[static_cast<std::size_t>(i)]) << i;
        cv::Mat expected;
        if (i == 0) {
            expected = cv::Mat::zeros(size, CV_8UC1);
        } else if (i == 1) {
            expected = own;
        } else {
            // Independently: the previous slice's zones carried through the two transforms.
            const auto& toFirst = added->toFirst();
            auto carried = carryLabels(previous, toFirst[static_cast<std::size_t>(i) - 1],
                                       toFirst[static_cast<std::size_t>(i)], size);
            ASSERT_TRUE(carried);
            expected = *carried;
            EXPECT_GT(cv::countNonZero(expected), size.area() / 8)
                << i;  // not carried off the canvas
        }
        auto channel = zoneChannel(expected);
        ASSERT_TRUE(channel);
        EXPECT_EQ(maxDifference(added->unplaced.zones, *channel), 0) << i;
        // The slice finished again with those zones (mapped gray levels, nuclei merged after).
        const ZoneInput zones{expected, *table};
        auto finished = finishSlice(series[static_cast<std::size_t>(i)].prepared, chain, i, &zones);
        ASSERT_TRUE(finished);
        EXPECT_EQ(maxDifference(added->unplaced.image, finished->image), 0) << i;
        if (i > 0) {
            previous = expected;
        }
        builder.commit(std::move(*added));
    }
}

// A slice added already placed (planes kept by an earlier build) that the solve gives another
// transform: made again through `remake`, left standing while it says "not now", and kept as it
// is, reported once, when making it again fails.
TEST(SeriesBuilder, APlacedSliceTheSolveMovesIsMadeAgainOrKept) {
    const SliceChainParams chain;
    const auto series = madeSeries("064", 2, chain);
    ASSERT_EQ(series.size(), 2U);
    const cv::Size size = series[0].processed.image.size();
    const PlacedPlanes kept{
        cv::Mat(size, series[1].processed.image.type(), cv::Scalar::all(9)), {}, {}};
    for (const std::string outcome : {"made", "not now", "failed"}) {
        SeriesBuilder builder({});
        auto first = builder.add(sliceOf(series[0], 0, chain));
        ASSERT_TRUE(first);
        builder.commit(std::move(*first));
        SeriesBuilder::Slice placedSlice;
        placedSlice.index = 1;
        placedSlice.placed = &kept;
        placedSlice.placedWith = "an earlier transform";
        placedSlice.known = {Transform2D::translation(2, 3)};
        auto second = builder.add(placedSlice);
        ASSERT_TRUE(second) << second.error().message();
        EXPECT_EQ(maxDifference(second->unplaced.image, kept.image), 0);
        builder.commit(std::move(*second));

        int remakes = 0;
        std::vector<Result<PlacedPlanes>> placedOne;
        const auto remake = [&](std::size_t i) -> Result<std::optional<ProcessedSlice>> {
            EXPECT_EQ(i, 1U);
            ++remakes;
            if (outcome == "failed") {
                return fail(ErrorCode::DataLoss, "slice 1: its pixels are gone");
            }
            if (outcome == "not now") {
                return std::nullopt;
            }
            return std::optional(series[1].processed);
        };
        const auto placed = [&](std::size_t i, Result<PlacedPlanes> planes) {
            if (i == 1) {
                placedOne.push_back(std::move(planes));
            }
        };
        builder.placeStale(2, remake, placed);
        builder.placeStale(2, remake, placed);
        if (outcome == "made") {
            EXPECT_EQ(remakes, 1);
            ASSERT_EQ(placedOne.size(), 1U);
            ASSERT_TRUE(placedOne[0]);
            auto expected = placeOnCanvas(
                {series[1].processed.image, {}, {}, 0, builder.toFirst()[1]}, {size, 1.0});
            ASSERT_TRUE(expected);
            EXPECT_EQ(maxDifference(placedOne[0]->image, expected->image), 0);
            EXPECT_EQ(builder.placedWith(1), toJson(builder.toFirst()[1]));
        } else if (outcome == "not now") {
            EXPECT_EQ(remakes, 2) << "tried again by the next call";
            EXPECT_TRUE(placedOne.empty());
            EXPECT_EQ(builder.placedWith(1), "an earlier transform");
        } else {
            EXPECT_EQ(remakes, 1) << "a failure is not retried";
            ASSERT_EQ(placedOne.size(), 1U);
            ASSERT_FALSE(placedOne[0]);
            EXPECT_NE(placedOne[0].error().message().find("gone"), std::string::npos);
        }
    }
}

TEST(SeriesBuilder, AddChangesNothingUntilCommittedAndBadSlicesAreNamed) {
    const SliceChainParams chain;
    const auto series = madeSeries("064", 2, chain);
    ASSERT_EQ(series.size(), 2U);
    SeriesBuilder builder({});
    auto first = builder.add(sliceOf(series[0], 0, chain));
    ASSERT_TRUE(first);
    EXPECT_EQ(builder.size(), 0U);
    builder.commit(std::move(*first));
    EXPECT_EQ(builder.size(), 1U);
    ASSERT_TRUE(builder.add(sliceOf(series[1], 1, chain)));
    EXPECT_EQ(builder.size(), 1U);  // not committed

    Made small;
    cv::resize(series[1].prepared.enhanced, small.prepared.enhanced, {}, 0.5, 0.5);
    small.processed.image = small.prepared.enhanced;
    auto refused = builder.add(sliceOf(small, 5, chain));
    ASSERT_FALSE(refused);
    EXPECT_NE(refused.error().message().find("slice 5"), std::string::npos)
        << refused.error().message();
    EXPECT_EQ(builder.size(), 1U);
    SeriesBuilder::Slice incomplete;
    incomplete.index = 3;
    EXPECT_FALSE(builder.add(incomplete));
}

}  // namespace
}  // namespace microvol::pipeline
