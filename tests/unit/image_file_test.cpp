#include "pipeline/io/image_file.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"
#include "tests/support/mat_helpers.h"
#include "tests/support/scratch.h"
#include "tests/support/test_data.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;
using microvol::testing::sameImage;

class ImageFileTest : public ::testing::Test {
  protected:
    // Writes raw samples through OIIO directly, to produce files microvol's writer would refuse.
    void writeWithOiio(const fs::path& path, int channels, OIIO::TypeDesc type, const void* data,
                       int width, int height) {
        auto out = OIIO::ImageOutput::create(path.string());
        ASSERT_TRUE(out);
        OIIO::ImageSpec spec(width, height, channels, type);
        spec.attribute("oiio:UnassociatedAlpha", 1);  // store the samples as given
        ASSERT_TRUE(out->open(path.string(), spec));
        ASSERT_TRUE(out->write_image(type, data));
        ASSERT_TRUE(out->close());
    }

    microvol::testing::ScratchDir scratch_{"microvol-image-file"};
    const fs::path& dir_ = scratch_.path();
};

cv::Mat patterned(int type) {
    cv::Mat m(7, 5, type);
    cv::RNG rng(3);
    rng.fill(m, cv::RNG::UNIFORM, 0, m.depth() == CV_16U ? 65536 : 256);
    return m;
}

TEST_F(ImageFileTest, RoundTripsEveryFormatThroughPngAndTiff) {
    for (int type : {CV_8UC1, CV_16UC1, CV_8UC3}) {
        for (const char* ext : {".png", ".tif"}) {
            const cv::Mat original = patterned(type);
            const fs::path path = dir_ / (std::string("image") + ext);
            ASSERT_TRUE(writeImage(path, original));
            auto back = readImage(path);
            ASSERT_TRUE(back) << back.error().message();
            EXPECT_TRUE(sameImage(*back, original)) << ext << " type " << type;
        }
    }
}

TEST_F(ImageFileTest, RgbChannelOrderIsPreserved) {
    cv::Mat red(1, 1, CV_8UC3, cv::Scalar(200, 10, 20));  // R, G, B
    ASSERT_TRUE(writeImage(dir_ / "red.png", red));
    auto back = readImage(dir_ / "red.png");
    ASSERT_TRUE(back);
    EXPECT_EQ(back->at<cv::Vec3b>(0, 0), cv::Vec3b(200, 10, 20));
}

TEST_F(ImageFileTest, AlphaChannelsAreDropped) {
    const std::uint8_t rgba[] = {10, 20, 30, 255, 40, 50, 60, 128};
    writeWithOiio(dir_ / "rgba.png", 4, OIIO::TypeDesc::UINT8, rgba, 2, 1);
    auto rgb = readImage(dir_ / "rgba.png");
    ASSERT_TRUE(rgb) << rgb.error().message();
    ASSERT_EQ(rgb->type(), CV_8UC3);
    EXPECT_EQ(rgb->at<cv::Vec3b>(0, 1), cv::Vec3b(40, 50, 60));

    const std::uint16_t grayAlpha[] = {1000, 65535, 2000, 0};
    writeWithOiio(dir_ / "ga.png", 2, OIIO::TypeDesc::UINT16, grayAlpha, 2, 1);
    auto gray = readImage(dir_ / "ga.png");
    ASSERT_TRUE(gray) << gray.error().message();
    ASSERT_EQ(gray->type(), CV_16UC1);
    EXPECT_EQ(gray->at<std::uint16_t>(0, 1), 2000);
}

TEST_F(ImageFileTest, MissingFileIsNotFound) {
    auto r = readImage(dir_ / "absent.png");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code(), ErrorCode::NotFound);
    EXPECT_NE(r.error().message().find("absent.png"), std::string::npos);
}

TEST_F(ImageFileTest, TruncatedFileIsDataLoss) {
    ASSERT_TRUE(writeImage(dir_ / "whole.png", patterned(CV_8UC3)));
    std::ifstream in(dir_ / "whole.png", std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(dir_ / "cut.png", std::ios::binary)
        .write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
    auto r = readImage(dir_ / "cut.png");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code(), ErrorCode::DataLoss) << r.error().message();

    // Found by the image_decode fuzz target: one byte that OpenImageIO's HEIF reader, probed for
    // an unknown format, answered by allocating over 2 GB. Only TIFF, PNG and JPEG are decoded.
    const auto byte = decodeImage(std::string_view("\x04", 1), "upload");
    ASSERT_FALSE(byte);
    EXPECT_EQ(byte.error().message(), "upload: not a TIFF, PNG or JPEG image");

    std::ofstream(dir_ / "noise.tif", std::ios::binary) << "this is not a TIFF file";
    auto noise = readImage(dir_ / "noise.tif");
    ASSERT_FALSE(noise);
    EXPECT_EQ(noise.error().code(), ErrorCode::DataLoss);
}

TEST_F(ImageFileTest, FloatSamplesAreRefusedWithTheirType) {
    const float samples[] = {0.5f, 0.25f};
    writeWithOiio(dir_ / "float.tif", 1, OIIO::TypeDesc::FLOAT, samples, 2, 1);
    auto r = readImage(dir_ / "float.tif");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code(), ErrorCode::InvalidArgument);
    EXPECT_NE(r.error().message().find("float"), std::string::npos) << r.error().message();
}

TEST_F(ImageFileTest, SixteenBitJpegIsRefusedAndNothingIsWritten) {
    auto r = writeImage(dir_ / "deep.jpg", patterned(CV_16UC1));
    ASSERT_FALSE(r);
    EXPECT_NE(r.error().message().find("JPEG holds only 8-bit"), std::string::npos);
    EXPECT_FALSE(fs::exists(dir_ / "deep.jpg"));
}

TEST_F(ImageFileTest, WriteLeavesNoTemporaryFilesAndReplacesAtomically) {
    ASSERT_TRUE(writeImage(dir_ / "a.png", patterned(CV_8UC1)));
    ASSERT_TRUE(writeImage(dir_ / "a.png", patterned(CV_16UC1)));  // replace in place
    int files = 0;
    for (const auto& entry : fs::directory_iterator(dir_)) {
        EXPECT_EQ(entry.path().filename(), "a.png");
        ++files;
    }
    EXPECT_EQ(files, 1);
    EXPECT_EQ(readImage(dir_ / "a.png")->type(), CV_16UC1);
}

// Purpose: atomic files never write through what someone planted. Temporary files are new and
// unpredictable (two calls, two names, both created exclusively); a symlink at the target is
// replaced, its victim untouched; a private file is 0600 whatever was there before.
TEST_F(ImageFileTest, AtomicFilesAreExclusiveAndNeverFollowLinks) {
    auto first = tempPathFor(dir_ / "out.txt");
    auto second = tempPathFor(dir_ / "out.txt");
    ASSERT_TRUE(first && second);
    EXPECT_NE(*first, *second);
    EXPECT_TRUE(fs::is_regular_file(*first));
    EXPECT_TRUE(fs::is_regular_file(*second));
    fs::remove(*first);
    fs::remove(*second);

    std::ofstream(dir_ / "victim.txt") << "keep";
    fs::create_symlink(dir_ / "victim.txt", dir_ / "link.txt");
    ASSERT_TRUE(writeTextFile(dir_ / "link.txt", "new"));
    EXPECT_FALSE(fs::is_symlink(dir_ / "link.txt"));
    std::ifstream victim(dir_ / "victim.txt");
    EXPECT_EQ(std::string(std::istreambuf_iterator<char>(victim), {}), "keep");

    std::ofstream(dir_ / "token.txt") << "old";
    fs::permissions(dir_ / "token.txt", fs::perms(0644));
    ASSERT_TRUE(writeTextFile(dir_ / "token.txt", "secret", kPrivateFile));
    EXPECT_EQ(fs::status(dir_ / "token.txt").permissions(), fs::perms(0600));
}

// Purpose: a directory tree goes into place whole. Without replace an existing target is
// refused and untouched; with replace the two are exchanged in one step and the old tree is gone;
// the temporary names are recognised for their target only. Example failure: a rename onto an
// existing empty directory silently replacing it, or a rebuild that removes the old store before
// the new one is in place.
TEST_F(ImageFileTest, DirectoriesAreInstalledWholeAndNeverOverwriteUnasked) {
    const fs::path target = dir_ / "store.zarr";
    auto first = tempDirectoryFor(target);
    ASSERT_TRUE(first);
    std::ofstream(*first / "v1") << "1";
    ASSERT_TRUE(installDirectory(*first, target, false));
    EXPECT_TRUE(fs::is_regular_file(target / "v1"));
    EXPECT_FALSE(fs::exists(*first));

    auto second = tempDirectoryFor(target);
    ASSERT_TRUE(second);
    std::ofstream(*second / "v2") << "2";
    fs::create_directories(dir_ / "empty");
    auto refused = installDirectory(*second, dir_ / "empty", false);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code(), ErrorCode::AlreadyExists);
    EXPECT_TRUE(fs::is_regular_file(*second / "v2"));  // nothing moved

    ASSERT_TRUE(installDirectory(*second, target, true));
    EXPECT_TRUE(fs::is_regular_file(target / "v2"));
    EXPECT_FALSE(fs::exists(target / "v1"));
    EXPECT_FALSE(fs::exists(*second));  // the old tree, exchanged out, removed

    EXPECT_TRUE(isTemporaryName(second->filename().string(), "store.zarr"));
    EXPECT_TRUE(isTemporaryName(second->filename().string()));
    EXPECT_FALSE(isTemporaryName(second->filename().string(), "store"));
    EXPECT_FALSE(isTemporaryName(".store.zarr", "store.zarr"));
    EXPECT_FALSE(isTemporaryName("store.zarr.tmp1"));
}

// Purpose: a full disk is named as such. On a 256 KiB tmpfs, writing an incompressible 3 MB
// image and a 1 MB text file fails with ResourceExhausted "no space left" (what the daemon
// answers as RESOURCE_EXHAUSTED), not an I/O error with libtiff's words, and leaves no partial
// or temporary file behind. Needs root (mount); skipped otherwise.
TEST_F(ImageFileTest, AFullDiskIsResourceExhaustedAndLeavesNothing) {
    const fs::path full = dir_ / "full";
    fs::create_directories(full);
    if (::geteuid() != 0 ||
        microvol::testing::runCommand("mount -t tmpfs -o size=256k tmpfs " + full.string())
                .exitCode != 0) {
        GTEST_SKIP() << "mounting a small tmpfs needs root (the disk-full case)";
    }
    cv::Mat noise(1024, 1024, CV_8UC3);
    cv::randu(noise, 0, 256);
    const auto image = writeImage(full / "slice.tif", noise);
    const auto text = writeTextFile(full / "notes.txt", std::string(1 << 20, 'x'));
    std::vector<std::string> left;
    for (const auto& entry : fs::directory_iterator(full)) {
        left.push_back(entry.path().filename().string());
    }
    microvol::testing::runCommand("umount " + full.string());
    for (const Status* result : {&image, &text}) {
        ASSERT_FALSE(*result);
        EXPECT_EQ(result->error().code(), ErrorCode::NoSpace) << result->error().message();
        EXPECT_NE(result->error().message().find("no space left on the device holding"),
                  std::string::npos)
            << result->error().message();
    }
    EXPECT_TRUE(left.empty()) << left.front();
}

TEST_F(ImageFileTest, UnwritableDirectoryIsAnIoError) {
    auto r = writeImage(dir_ / "no" / "such" / "dir.png", patterned(CV_8UC1));
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().code(), ErrorCode::Io);
}

TEST_F(ImageFileTest, ReadsTheBundledRealImages) {
    auto ihc = readImage(microvol::testing::ihcImagePath());
    ASSERT_TRUE(ihc) << ihc.error().message();
    EXPECT_EQ(ihc->type(), CV_8UC3);
    EXPECT_EQ(ihc->size(), cv::Size(512, 512));
}

TEST(ImageContract, CheckImageRejectsUnsupportedTypes) {
    EXPECT_FALSE(checkImage(cv::Mat(), "x"));
    EXPECT_FALSE(checkImage(cv::Mat(2, 2, CV_32F), "x"));
    auto r = checkImage(cv::Mat(2, 2, CV_16UC3), "median");
    ASSERT_FALSE(r);
    EXPECT_EQ(r.error().message().find("median: "), 0u);
    EXPECT_TRUE(checkImage(cv::Mat(2, 2, CV_8UC3), "x"));
}

TEST(ImageContract, FrameAndMatConvertWithoutLoss) {
    cv::Mat rgb = patterned(CV_8UC3);
    auto frame = toFrame(rgb);
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->format(), PixelFormat::RGB8);
    EXPECT_TRUE(sameImage(viewOf(*frame), rgb));
    cv::Mat roi = patterned(CV_16UC1)(cv::Rect(1, 1, 3, 4));  // not continuous
    auto fromRoi = toFrame(roi);
    ASSERT_TRUE(fromRoi);
    EXPECT_TRUE(sameImage(viewOf(*fromRoi), roi));
}

}  // namespace
}  // namespace microvol::pipeline
