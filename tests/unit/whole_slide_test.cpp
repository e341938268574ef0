// Whole-slide images through OpenSlide (pipeline/io/whole_slide.h), on slides made the way
// scanners' software makes them: a generic pyramidal TIFF by vips (libvips-tools), and an
// Aperio SVS by tests/tools/make_aperio_slide.py (tifffile). Every read is checked against the
// slide's source image reduced by OpenCV's area averaging to the same pixel size — computed
// here from the source, not from the slide.

#include <filesystem>
#include <fstream>
#include <regex>
#include <string>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/limits.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/io/whole_slide.h"
#include "tests/support/scratch.h"
#include "tests/support/slides.h"
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;
using microvol::testing::runCommand;

double meanDifference(const cv::Mat& a, const cv::Mat& b) {
    return cv::norm(a, b, cv::NORM_L1) / static_cast<double>(a.total() * a.channels());
}
double largestDifference(const cv::Mat& a, const cv::Mat& b) {
    return cv::norm(a, b, cv::NORM_INF);
}

class WholeSlideTest : public ::testing::Test {
  protected:
    void SetUp() override {
        if (!microvol::testing::haveVips()) {
            GTEST_SKIP() << "vips (Debian's libvips-tools, installed by scripts/setup.sh) is "
                            "missing: it makes the pyramidal TIFFs these tests read";
        }
        source_ = microvol::testing::slideSource();
        ASSERT_FALSE(source_.empty());
        ASSERT_TRUE(writeImage(dir_.path() / "source.png", source_));
    }

    fs::path vipsPyramid(const std::string& name, double pixelUm, const fs::path& from = {}) {
        const fs::path out = dir_.path() / name;
        const auto made = microvol::testing::makeVipsPyramid(
            from.empty() ? dir_.path() / "source.png" : from, out, pixelUm);
        EXPECT_EQ(made.exitCode, 0) << made.output;
        return out;
    }

    // An Aperio SVS of the source: levels downsampled 4x, 16x; 0.25 µm/px at 40x.
    fs::path aperioSlide() {
        if (runCommand("/usr/bin/python3 -c 'import tifffile, cv2'").exitCode != 0) {
            return {};
        }
        const fs::path out = dir_.path() / "slide.svs";
        const auto made = runCommand(fmt::format(
            "/usr/bin/python3 '{}/tests/tools/make_aperio_slide.py' '{}' '{}' --mpp 0.25 "
            "--objective 40",
            MICROVOL_SOURCE_DIR, (dir_.path() / "source.png").string(), out.string()));
        EXPECT_EQ(made.exitCode, 0) << made.output;
        return out;
    }

    cv::Mat reduced(cv::Size size) const {
        cv::Mat out;
        cv::resize(source_, out, size, 0, 0, cv::INTER_AREA);
        return out;
    }

    microvol::testing::ScratchDir dir_{"microvol-slide"};
    cv::Mat source_;
};

TEST_F(WholeSlideTest, PyramidsAreWholeSlidesAndFlatImagesAreNot) {
    const auto pyramid = vipsPyramid("pyramid.tif", 0.5);
    EXPECT_TRUE(isWholeSlide(pyramid));
    // Its TIFF pages are its levels: one section (what the replay camera plays), not a series.
    EXPECT_EQ(countPages(pyramid).value_or(0), 4);
    EXPECT_EQ(countSections(pyramid).value_or(0), 1);
    EXPECT_FALSE(isWholeSlide(dir_.path() / "source.png"));
    ASSERT_TRUE(writeImage(dir_.path() / "flat.tif", source_));
    EXPECT_FALSE(isWholeSlide(dir_.path() / "flat.tif"));
    // Tiled, but one level: an ordinary image (read by OpenImageIO, 16-bit samples and all).
    const auto tiled = runCommand(fmt::format("vips tiffsave '{}' '{}' --tile",
                                              (dir_.path() / "source.png").string(),
                                              (dir_.path() / "tiled.tif").string()));
    ASSERT_EQ(tiled.exitCode, 0) << tiled.output;
    EXPECT_FALSE(isWholeSlide(dir_.path() / "tiled.tif"));
    EXPECT_FALSE(isWholeSlide(dir_.path() / "absent.svs"));
    EXPECT_TRUE(isSliceImageFile("scan.SVS"));
    EXPECT_TRUE(isSliceImageFile("scan.ndpi"));
}

TEST_F(WholeSlideTest, InspectionGivesLevelsPixelSizeAndObjective) {
    auto generic = inspectSlide(vipsPyramid("pyramid.tif", 0.5));
    ASSERT_TRUE(generic) << generic.error().message();
    EXPECT_EQ(generic->vendor, "generic-tiff");
    ASSERT_GE(generic->levels.size(), 3u);
    EXPECT_EQ(generic->levels[0].width, 2048);
    EXPECT_EQ(generic->levels[0].height, 2048);
    EXPECT_EQ(generic->levels[1].width, 1024);
    EXPECT_DOUBLE_EQ(generic->levels[1].downsample, 2.0);
    EXPECT_NEAR(generic->pixelWidthUm, 0.5, 1e-9);  // from the TIFF's resolution tags
    EXPECT_NEAR(generic->pixelHeightUm, 0.5, 1e-9);
    EXPECT_EQ(generic->objective, 0);

    const auto svs = aperioSlide();
    if (svs.empty()) {
        GTEST_SKIP() << "python3-tifffile or python3-opencv is missing (scripts/setup.sh "
                        "installs them): no Aperio slide to inspect";
    }
    auto aperio = inspectSlide(svs);
    ASSERT_TRUE(aperio) << aperio.error().message();
    EXPECT_EQ(aperio->vendor, "aperio");
    ASSERT_EQ(aperio->levels.size(), 3u);  // the thumbnail is not a level
    EXPECT_EQ(aperio->levels[1].width, 512);
    EXPECT_DOUBLE_EQ(aperio->levels[2].downsample, 16.0);
    EXPECT_NEAR(aperio->pixelWidthUm, 0.25, 1e-9);
    EXPECT_EQ(aperio->objective, 40);
}

TEST_F(WholeSlideTest, AGenericPyramidReadsAtTwoPixelSizes) {
    const auto slide = vipsPyramid("pyramid.tif", 0.5);
    // 1 µm/px is level 1 itself.
    auto one = readSlide(slide, 1.0);
    ASSERT_TRUE(one) << one.error().message();
    EXPECT_EQ(one->level, 1);
    EXPECT_EQ(one->pixelSizeUm, 1.0);
    ASSERT_EQ(one->image.size(), cv::Size(1024, 1024));
    ASSERT_EQ(one->image.type(), CV_8UC3);
    EXPECT_LT(meanDifference(one->image, reduced({1024, 1024})), 0.6);
    EXPECT_LE(largestDifference(one->image, reduced({1024, 1024})), 2);
    // 1.5 µm/px lies between levels 1 (1 µm) and 2 (2 µm): level 1 reduced by 2/3.
    auto between = readSlide(slide, 1.5);
    ASSERT_TRUE(between) << between.error().message();
    EXPECT_EQ(between->level, 1);
    ASSERT_EQ(between->image.size(), cv::Size(683, 683));  // 2048 × 0.5 / 1.5, rounded
    EXPECT_LT(meanDifference(between->image, reduced({683, 683})), 1.0);
    // Without a pixel size: the finest level that fits, as it is (deflate is lossless).
    auto finest = readSlide(slide);
    ASSERT_TRUE(finest) << finest.error().message();
    EXPECT_EQ(finest->level, 0);
    EXPECT_EQ(finest->pixelSizeUm, 0.5);
    EXPECT_EQ(largestDifference(finest->image, source_), 0);
}

TEST_F(WholeSlideTest, AnAperioSlideReadsFromTheLevelItsPixelSizeNeeds) {
    const auto svs = aperioSlide();
    if (svs.empty()) {
        GTEST_SKIP() << "python3-tifffile or python3-opencv is missing (scripts/setup.sh "
                        "installs them)";
    }
    auto one = readSlide(svs, 1.0);  // level 1 (4 × 0.25 µm)
    ASSERT_TRUE(one) << one.error().message();
    EXPECT_EQ(one->level, 1);
    ASSERT_EQ(one->image.size(), cv::Size(512, 512));
    EXPECT_LT(meanDifference(one->image, reduced({512, 512})), 0.6);
    auto half = readSlide(svs, 0.5);  // finer than level 1: level 0 halved
    ASSERT_TRUE(half) << half.error().message();
    EXPECT_EQ(half->level, 0);
    ASSERT_EQ(half->image.size(), cv::Size(1024, 1024));
    EXPECT_LT(meanDifference(half->image, reduced({1024, 1024})), 0.6);
    auto coarse = readSlide(svs, 3.0);  // level 1 (1 µm) reduced by 3; level 2 is 4 µm
    ASSERT_TRUE(coarse) << coarse.error().message();
    EXPECT_EQ(coarse->level, 1);
    ASSERT_EQ(coarse->image.size(), cv::Size(171, 171));
    EXPECT_LT(meanDifference(coarse->image, reduced({171, 171})), 1.5);

    // The same pixels through readSection, with the slide's origin for its record.
    auto section = readSection(svs, 0, 1.0);
    ASSERT_TRUE(section) << section.error().message();
    EXPECT_EQ(largestDifference(section->image, one->image), 0);
    EXPECT_EQ(section->pixelSizeUm, 1.0);
    EXPECT_NE(section->origin.find("aperio slide, 40x objective, scanned at 0.25 µm/px"),
              std::string::npos)
        << section->origin;
    // And from the file's bytes, as an upload arrives.
    auto uploaded = decodeSection(microvol::testing::fileBytes(svs), "slide.svs", 1.0);
    ASSERT_TRUE(uploaded) << uploaded.error().message();
    EXPECT_EQ(largestDifference(uploaded->image, one->image), 0);
    EXPECT_EQ(uploaded->origin, section->origin);
}

TEST_F(WholeSlideTest, WhatCannotBeReadIsRefusedByName) {
    const auto slide = vipsPyramid("pyramid.tif", 0.5);
    auto finer = readSlide(slide, 0.25);
    ASSERT_FALSE(finer);
    EXPECT_EQ(finer.error().code(), ErrorCode::InvalidArgument);
    EXPECT_NE(finer.error().message().find("finer than the scan"), std::string::npos)
        << finer.error().message();
    auto negative = readSlide(slide, -1);
    ASSERT_FALSE(negative);
    EXPECT_EQ(negative.error().code(), ErrorCode::InvalidArgument);
    auto absent = readSlide(dir_.path() / "absent.svs", 1);
    ASSERT_FALSE(absent);
    EXPECT_EQ(absent.error().code(), ErrorCode::NotFound);
    auto flat = readSlide(dir_.path() / "source.png", 1);
    ASSERT_FALSE(flat);
    EXPECT_EQ(flat.error().code(), ErrorCode::DataLoss);

    // No pixel size in its metadata: readable at its finest level, not at a pixel size.
    const auto unscaled = vipsPyramid("unscaled.tif", 0);
    auto asked = readSlide(unscaled, 1.0);
    ASSERT_FALSE(asked);
    EXPECT_EQ(asked.error().code(), ErrorCode::InvalidArgument);
    EXPECT_NE(asked.error().message().find("records no pixel size"), std::string::npos)
        << asked.error().message();
    auto plain = readSlide(unscaled);
    ASSERT_TRUE(plain) << plain.error().message();
    EXPECT_EQ(plain->pixelSizeUm, 0);
    EXPECT_EQ(plain->image.size(), cv::Size(2048, 2048));

    // Cut short: a tile past the end is corrupt data, not pixels.
    const auto cut = dir_.path() / "cut.tif";
    fs::copy_file(slide, cut);
    fs::resize_file(cut, fs::file_size(cut) / 2);
    auto truncated = readSlide(cut);
    ASSERT_FALSE(truncated);
    EXPECT_EQ(truncated.error().code(), ErrorCode::DataLoss) << truncated.error().message();
}

// A slide too large for one image at full resolution (20000 x 18000 RGB: 1.08 GB) is refused
// before any pixel is read, with the finest pixel size that fits, and reads coarser.
TEST_F(WholeSlideTest, ALargeSlideNamesThePixelSizeThatFitsAndReadsCoarser) {
    const auto black = dir_.path() / "black.v";
    const auto made =
        runCommand(fmt::format("vips black '{}' 20000 18000 --bands 3", black.string()));
    ASSERT_EQ(made.exitCode, 0) << made.output;
    const auto slide = vipsPyramid("large.tif", 0.5, black);
    auto full = readSlide(slide, 0.5);
    ASSERT_FALSE(full);
    EXPECT_EQ(full.error().code(), ErrorCode::ResourceExhausted);
    std::smatch match;
    const std::string message = full.error().message();
    ASSERT_TRUE(std::regex_search(message, match, std::regex("read it at ([0-9.]+) µm/px")))
        << message;
    const double suggested = std::stod(match[1]);
    const auto bytesAt = [](double pixel) {
        return std::round(20000 * 0.5 / pixel) * std::round(18000 * 0.5 / pixel) * 3;
    };
    EXPECT_LE(bytesAt(suggested), static_cast<double>(kMaxDecodedBytes)) << suggested;
    EXPECT_GT(bytesAt(suggested / 1.01), static_cast<double>(kMaxDecodedBytes)) << suggested;

    auto coarse = readSlide(slide, 4.0);  // level 3 (8 × 0.5 µm) as it is
    ASSERT_TRUE(coarse) << coarse.error().message();
    EXPECT_EQ(coarse->level, 3);
    ASSERT_EQ(coarse->image.size(), cv::Size(2500, 2250));
    EXPECT_EQ(cv::countNonZero(coarse->image.reshape(1)), 0);
}

}  // namespace
}  // namespace microvol::pipeline
