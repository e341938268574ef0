#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "pipeline/core/error.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/logging.h"
#include "pipeline/core/pixel_format.h"
#include "pipeline/core/slice_metadata.h"

namespace microvol {
namespace {

SliceMetadata goodSlice() {
    SliceMetadata m;
    m.index = 12;
    m.thicknessUm = 5.0;
    m.pixelSizeUm = 0.65;
    m.cameraId = "replay:/data/series";
    m.exposureUs = 8000;
    m.gainDb = 1.5;
    m.bitDepth = 12;
    m.sequence = 41;
    return m;
}

TEST(Error, FailFormatsMessageAndKeepsCode) {
    const Result<int> r = fail(ErrorCode::NotFound, "slice {}: not found", 7);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code(), ErrorCode::NotFound);
    EXPECT_EQ(r.error().message(), "slice 7: not found");
    EXPECT_EQ(errorCodeName(r.error().code()), "not_found");
}

TEST(Error, WithContextPrefixesTheObject) {
    const Error e(ErrorCode::InvalidArgument, "threshold must be within 0..255, got 300");
    const Error outer = e.withContext("slice 3");
    EXPECT_EQ(outer.message(), "slice 3: threshold must be within 0..255, got 300");
    EXPECT_EQ(outer.code(), ErrorCode::InvalidArgument);
}

TEST(PixelFormat, NamesRoundTripAndUnknownNamesListTheValidOnes) {
    for (PixelFormat f : {PixelFormat::Mono8, PixelFormat::Mono16, PixelFormat::RGB8}) {
        auto parsed = parsePixelFormat(pixelFormatName(f));
        ASSERT_TRUE(parsed);
        EXPECT_EQ(*parsed, f);
    }
    auto bad = parsePixelFormat("Mono12p");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message().find("Mono8, Mono16, RGB8"), std::string::npos);
    EXPECT_EQ(bytesPerPixel(PixelFormat::RGB8), 3u);
    EXPECT_EQ(bytesPerPixel(PixelFormat::Mono16), 2u);
    EXPECT_EQ(containerBits(PixelFormat::Mono16), 16);
}

TEST(Frame, CreateSizesBufferAndValidates) {
    auto frame = Frame::create(PixelFormat::Mono16, 640, 480, 12);
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->stride(), 1280u);
    EXPECT_EQ(frame->bytes().size(), 1280u * 480u);
    EXPECT_EQ(frame->significantBits(), 12);
    EXPECT_EQ(frame->row(1) - frame->row(0), 1280);

    EXPECT_EQ(Frame::create(PixelFormat::Mono8, 0, 10).error().code(), ErrorCode::InvalidArgument);
    EXPECT_FALSE(Frame::create(PixelFormat::Mono8, kMaxImageSide + 1, 10));
    auto tooManyBits = Frame::create(PixelFormat::Mono8, 4, 4, 12);
    ASSERT_FALSE(tooManyBits);
    EXPECT_NE(tooManyBits.error().message().find("1..8"), std::string::npos);
    EXPECT_EQ(Frame::create(PixelFormat::RGB8, 2, 2)->significantBits(), 8);
}

TEST(SliceMetadata, ValidSliceIsAccepted) {
    EXPECT_TRUE(validate(goodSlice()));
}

TEST(SliceMetadata, NegativeThicknessNamesSliceAndValue) {
    auto m = goodSlice();
    m.thicknessUm = -3;
    auto r = validate(m);
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message(), "slice 12: thickness must be > 0 µm, got -3");
}

TEST(SliceMetadata, EveryRuleIsChecked) {
    const auto rejects = [](auto mutate, const char* fragment) {
        auto m = goodSlice();
        mutate(m);
        auto r = validate(m);
        ASSERT_FALSE(r) << fragment;
        EXPECT_EQ(r.error().code(), ErrorCode::InvalidArgument);
        EXPECT_NE(r.error().message().find(fragment), std::string::npos) << r.error().message();
    };
    const double nan = std::numeric_limits<double>::quiet_NaN();
    rejects([&](SliceMetadata& m) { m.thicknessUm = nan; }, "thickness must be > 0");
    rejects([](SliceMetadata& m) { m.thicknessUm = 0; }, "thickness must be > 0");
    rejects([](SliceMetadata& m) { m.thicknessUm = 5000; }, "unit mistake");
    rejects([](SliceMetadata& m) { m.pixelSizeUm = 0; }, "pixel size must be > 0");
    rejects([&](SliceMetadata& m) { m.pixelSizeUm = nan; }, "pixel size must be > 0");
    rejects([](SliceMetadata& m) { m.index = -1; }, "index must be >= 0");
    rejects([](SliceMetadata& m) { m.exposureUs = -1; }, "exposure must be >= 0");
    rejects([](SliceMetadata& m) { m.gainDb = std::numeric_limits<double>::infinity(); },
            "gain must be finite");
    rejects([](SliceMetadata& m) { m.bitDepth = 17; }, "bit depth must be within 1..16");
}

TEST(Logging, LevelsParseAndUnknownLevelIsAnError) {
    EXPECT_TRUE(log::setLevel("warn"));
    EXPECT_EQ(log::get("pipeline")->level(), spdlog::level::warn);
    EXPECT_EQ(log::get("pipeline"), log::get("pipeline"));
    auto bad = log::setLevel("verbose");
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message().find("verbose"), std::string::npos);
    EXPECT_TRUE(log::setLevel("info"));
}

}  // namespace
}  // namespace microvol
