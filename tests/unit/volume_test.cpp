#include "pipeline/volume/volume.h"

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/image_file.h"
#include "pipeline/volume/slice_stack.h"
#include "tests/support/mat_helpers.h"
#include "tests/support/scratch.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

Volume ramp(int bits, std::vector<double> thicknesses) {
    auto v = Volume::create(5, 4, std::move(thicknesses), bits, 0.65, 0.7);
    EXPECT_TRUE(v);
    for (int z = 0; z < v->depth(); ++z) {
        cv::Mat s = v->slice(z);
        for (int y = 0; y < s.rows; ++y) {
            for (int x = 0; x < s.cols; ++x) {
                const int value = (bits == 16 ? 1000 : 10) * (x + 2 * y + 7 * z);
                if (bits == 16) {
                    s.at<std::uint16_t>(y, x) = static_cast<std::uint16_t>(value);
                } else {
                    s.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(value);
                }
            }
        }
    }
    return *v;
}

TEST(Volume, LabelChannelsAreSeparateAndNamed) {
    auto v = Volume::create(6, 5, {2.0, 3.0}, 16, 0.5, 0.5);
    ASSERT_TRUE(v);
    EXPECT_EQ(channelNames(*v), std::vector<std::string>{"density"});
    v->enableLabels(LabelChannel::Zones);
    v->labelSlice(1, LabelChannel::Zones).at<std::uint8_t>(2, 3) = 7;
    EXPECT_TRUE(v->hasLabels(LabelChannel::Zones));
    EXPECT_FALSE(v->hasLabels(LabelChannel::Nuclei));
    v->enableLabels(LabelChannel::Nuclei);
    EXPECT_EQ(v->labelSlice(1, LabelChannel::Nuclei).at<std::uint8_t>(2, 3), 0);
    EXPECT_EQ(v->labelSlice(1, LabelChannel::Zones).at<std::uint8_t>(2, 3), 7);
    v->enableColour();
    EXPECT_EQ(channelNames(*v),
              (std::vector<std::string>{"density", "red", "green", "blue", "nuclei", "zones"}));
    EXPECT_EQ(*parseLabelChannel("zones"), LabelChannel::Zones);
    const auto unknown = parseLabelChannel("cells");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("'cells'"), std::string::npos);
}

class VolumeFiles : public ::testing::Test {
  protected:
    // Runs python3 with a script; returns its exit status and output.
    testing::CommandResult python(const std::string& script) {
        const fs::path file = dir_ / "script.py";
        std::ofstream(file) << script;
        return testing::runCommand("/usr/bin/python3 " + file.string());
    }
    bool haveTifffile() { return python("import tifffile\n").exitCode == 0; }

    testing::ScratchDir scratch_{"microvol-volume"};
    const fs::path& dir_ = scratch_.path();
};

TEST(Volume, ZPositionsAccumulateThicknesses) {
    auto v = Volume::create(2, 2, {3, 5, 4}, 8, 1, 1);
    ASSERT_TRUE(v);
    const auto z = v->zPositionsUm();
    EXPECT_DOUBLE_EQ(z[0], 1.5);
    EXPECT_DOUBLE_EQ(z[1], 3 + 2.5);
    EXPECT_DOUBLE_EQ(z[2], 8 + 2);
    EXPECT_FALSE(v->uniformZ());
    EXPECT_DOUBLE_EQ(v->meanThicknessUm(), 4.0);
}

TEST(Volume, CreateValidates) {
    auto bad = Volume::create(2, 2, {3, -1}, 8, 1, 1);
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().message(), "slice 1: thickness must be > 0 µm, got -1");
    EXPECT_FALSE(Volume::create(2, 2, {1}, 12, 1, 1));
    EXPECT_FALSE(Volume::create(2, 2, {1}, 8, 0, 1));
    EXPECT_FALSE(Volume::create(0, 2, {1}, 8, 1, 1));
    auto huge = Volume::create(32768, 32768, std::vector<double>(8, 1.0), 8, 1, 1);
    ASSERT_FALSE(huge);
    EXPECT_EQ(huge.error().code(), ErrorCode::ResourceExhausted);
}

TEST(Volume, ResampleToUniformZInterpolatesBetweenSliceCentres) {
    // Thicknesses 2 and 6: centres at 1 and 5, total 8, thinnest 2 -> four slices centred at
    // 1, 3, 5 and 7.
    auto v = Volume::create(1, 1, {2, 6}, 8, 1, 1);
    ASSERT_TRUE(v);
    v->slice(0).at<std::uint8_t>(0, 0) = 0;
    v->slice(1).at<std::uint8_t>(0, 0) = 200;
    const Volume u = resampledToUniformZ(*v);
    ASSERT_EQ(u.depth(), 4);
    EXPECT_TRUE(u.uniformZ());
    EXPECT_DOUBLE_EQ(u.thicknessesUm().front(), 2.0);
    EXPECT_EQ(u.slice(0).at<std::uint8_t>(0, 0), 0);    // z = 1: slice 0's own plane
    EXPECT_EQ(u.slice(1).at<std::uint8_t>(0, 0), 100);  // z = 3: half-way from 1 to 5
    EXPECT_EQ(u.slice(2).at<std::uint8_t>(0, 0), 200);  // z = 5: slice 1's centre
    EXPECT_EQ(u.slice(3).at<std::uint8_t>(0, 0), 200);  // z = 7: beyond the last centre
    // A very thin slice among thick ones: the spacing stops at total / (4 x slices).
    auto thin = Volume::create(1, 1, {0.1, 10, 10}, 8, 1, 1);
    ASSERT_TRUE(thin);
    EXPECT_EQ(resampledToUniformZ(*thin).depth(), 12);
}

// Purpose: a cancelled OME-TIFF write stops at the next plane and leaves no file, not even a
// temporary one. Example failure: a client that gave up still costing the whole export, or a
// half-written hidden file left in the export directory.
TEST_F(VolumeFiles, ACancelledOmeTiffWriteStopsAndLeavesNothing) {
    const Volume original = ramp(8, {3, 5, 4, 6, 2});
    int asked = 0;
    const fs::path path = dir_ / "v.ome.tif";
    auto cancelled = writeOmeTiff(path, original, [&] { return ++asked > 2; });
    ASSERT_FALSE(cancelled);
    EXPECT_EQ(cancelled.error().code(), ErrorCode::Cancelled);
    EXPECT_EQ(asked, 3);  // sections 0 and 1 written, stopped before section 2
    EXPECT_TRUE(fs::is_empty(dir_));
    ASSERT_TRUE(writeOmeTiff(path, original, [] { return false; }));
    EXPECT_EQ(readOmeTiff(path)->depth(), 5);
}

TEST_F(VolumeFiles, OmeTiffRoundTripKeepsSamplesSpacingAndThicknesses) {
    for (int bits : {8, 16}) {
        const Volume original = ramp(bits, {3, 5, 4});
        const fs::path path = dir_ / "v.ome.tif";
        ASSERT_TRUE(writeOmeTiff(path, original));
        auto back = readOmeTiff(path);
        ASSERT_TRUE(back) << back.error().message();
        EXPECT_EQ(back->width(), 5);
        EXPECT_EQ(back->height(), 4);
        EXPECT_EQ(back->depth(), 3);
        EXPECT_EQ(back->bits(), bits);
        EXPECT_DOUBLE_EQ(back->spacingXUm(), 0.65);
        EXPECT_DOUBLE_EQ(back->spacingYUm(), 0.7);
        for (int k = 0; k < 3; ++k) {
            EXPECT_NEAR(back->thicknessesUm()[static_cast<std::size_t>(k)],
                        original.thicknessesUm()[static_cast<std::size_t>(k)], 1e-9);
            EXPECT_TRUE(microvol::testing::sameImage(back->slice(k), original.slice(k)));
        }
    }
}

// The ramp with random colours, nuclei and zones.
Volume everyChannel(int bits) {
    Volume v = ramp(bits, {3, 5, 4});
    v.enableColour();
    v.enableLabels(LabelChannel::Nuclei);
    v.enableLabels(LabelChannel::Zones);
    cv::RNG rng(bits);
    for (int z = 0; z < v.depth(); ++z) {
        rng.fill(v.colourSlice(z), cv::RNG::UNIFORM, 0, 256);
        rng.fill(v.labelSlice(z, LabelChannel::Nuclei), cv::RNG::UNIFORM, 0, 2);
        v.labelSlice(z, LabelChannel::Nuclei) *= 255;
        rng.fill(v.labelSlice(z, LabelChannel::Zones), cv::RNG::UNIFORM, 0, 5);
    }
    return v;
}

void expectSameChannels(const Volume& back, const Volume& original) {
    ASSERT_EQ(back.depth(), original.depth());
    EXPECT_EQ(back.bits(), original.bits());
    EXPECT_EQ(back.thicknessesUm(), original.thicknessesUm());
    EXPECT_EQ(channelNames(back), channelNames(original));
    for (int z = 0; z < original.depth(); ++z) {
        EXPECT_TRUE(microvol::testing::sameImage(back.slice(z), original.slice(z))) << "z " << z;
        EXPECT_TRUE(microvol::testing::sameImage(back.colourSlice(z), original.colourSlice(z)))
            << "z " << z;
        for (const LabelChannel channel : kLabelChannels) {
            EXPECT_TRUE(microvol::testing::sameImage(back.labelSlice(z, channel),
                                                     original.labelSlice(z, channel)))
                << labelChannelName(channel) << " z " << z;
        }
    }
}

TEST_F(VolumeFiles, OmeTiffKeepsEveryChannel) {
    for (int bits : {8, 16}) {
        const Volume original = everyChannel(bits);
        const fs::path path = dir_ / "channels.ome.tif";
        ASSERT_TRUE(writeOmeTiff(path, original));
        auto back = readOmeTiff(path);
        ASSERT_TRUE(back) << back.error().message();
        expectSameChannels(*back, original);
    }
}

// Purpose: a volume given a section at a time (what `build` writes, never holding the volume)
// makes the file the whole volume makes: every channel, in order, each section asked for once;
// a section not as the shape says, or one that cannot be given, is an error naming it that
// leaves no file. Example failure: pages in the wrong order for the OME-XML, a section asked
// for twice, a partial file left behind.
TEST_F(VolumeFiles, AnOmeTiffWrittenSectionBySectionIsTheVolumesFile) {
    for (int bits : {8, 16}) {
        const Volume original = everyChannel(bits);
        const OmeTiffShape shape{original.width(),
                                 original.height(),
                                 bits,
                                 original.spacingXUm(),
                                 original.spacingYUm(),
                                 original.thicknessesUm(),
                                 true,
                                 {LabelChannel::Nuclei, LabelChannel::Zones}};
        std::vector<int> asked;
        const auto section = [&](int z) -> Result<OmeTiffSection> {
            asked.push_back(z);
            // Copies: the writer must not rely on the volume outliving the call.
            return OmeTiffSection{original.slice(z).clone(),
                                  original.colourSlice(z).clone(),
                                  {original.labelSlice(z, LabelChannel::Nuclei).clone(),
                                   original.labelSlice(z, LabelChannel::Zones).clone()}};
        };
        const fs::path path = dir_ / "sections.ome.tif";
        ASSERT_TRUE(writeOmeTiff(path, shape, section));
        EXPECT_EQ(asked, (std::vector<int>{0, 1, 2}));
        auto back = readOmeTiff(path);
        ASSERT_TRUE(back) << back.error().message();
        expectSameChannels(*back, original);
    }

    const Volume gray = ramp(8, {3, 5, 4});
    const OmeTiffShape shape{gray.width(), gray.height(), 8, 0.65, 0.7, {3, 5, 4}, false, {}};
    const fs::path refusedDir = dir_ / "refused";
    fs::create_directories(refusedDir);
    const fs::path path = refusedDir / "refused.ome.tif";
    const auto wrongSize = writeOmeTiff(path, shape, [&](int z) -> Result<OmeTiffSection> {
        return OmeTiffSection{z == 2 ? cv::Mat(3, 3, CV_8UC1) : gray.slice(z), {}, {}};
    });
    ASSERT_FALSE(wrongSize);
    EXPECT_EQ(wrongSize.error().code(), ErrorCode::InvalidArgument);
    EXPECT_NE(wrongSize.error().message().find("section 2: the density must be 5x4"),
              std::string::npos)
        << wrongSize.error().message();
    const auto missingLabels = writeOmeTiff(
        path, OmeTiffShape{5, 4, 8, 0.65, 0.7, {3, 5, 4}, false, {LabelChannel::Zones}},
        [&](int z) -> Result<OmeTiffSection> {
            return OmeTiffSection{gray.slice(z), {}, {}};
        });
    ASSERT_FALSE(missingLabels);
    EXPECT_NE(missingLabels.error().message().find("section 0: the zones labels must be 5x4"),
              std::string::npos)
        << missingLabels.error().message();
    const auto unreadable = writeOmeTiff(path, shape, [&](int z) -> Result<OmeTiffSection> {
        if (z == 1) {
            return fail(ErrorCode::DataLoss, "slice 1: truncated");
        }
        return OmeTiffSection{gray.slice(z), {}, {}};
    });
    ASSERT_FALSE(unreadable);
    EXPECT_EQ(unreadable.error().code(), ErrorCode::DataLoss);
    EXPECT_EQ(unreadable.error().message(), "slice 1: truncated");
    const auto badShape = writeOmeTiff(path, OmeTiffShape{5, 4, 8, 0.65, 0.7, {3, -1}, false, {}},
                                       [&](int z) -> Result<OmeTiffSection> {
                                           return OmeTiffSection{gray.slice(z), {}, {}};
                                       });
    ASSERT_FALSE(badShape);
    EXPECT_NE(badShape.error().message().find("slice 1: thickness must be > 0 µm, got -1"),
              std::string::npos)
        << badShape.error().message();
    EXPECT_TRUE(fs::is_empty(refusedDir)) << "a refused write left a file";
}

// Purpose: an OME-TIFF whose planes pass 4 GiB is written as a BigTIFF another reader opens,
// its pages in order: 350 sections of 1024² in 16 bits with colour, nuclei and zones (6 planes of
// 2 MiB a section, 4.1 GiB; constant planes, so the file itself is small and quick to write).
// Example failure: a classic TIFF whose 32-bit offsets cannot hold the file (libtiff stops with
// "Maximum TIFF file size exceeded" once the compressed pages reach 4 GiB).
TEST_F(VolumeFiles, AnOmeTiffPastFourGiBOfPlanesIsABigTiff) {
    if (!haveTifffile()) {
        GTEST_SKIP() << "python3-tifffile is not installed (scripts/setup.sh installs it)";
    }
    constexpr int kSide = 1024;
    constexpr int kSections = 350;
    const OmeTiffShape shape{kSide, kSide,
                             16,    0.5,
                             0.5,   std::vector<double>(kSections, 5.0),
                             true,  {LabelChannel::Nuclei, LabelChannel::Zones}};
    const fs::path path = dir_ / "big.ome.tif";
    ASSERT_TRUE(writeOmeTiff(path, shape, [&](int z) -> Result<OmeTiffSection> {
        const cv::Mat labels(kSide, kSide, CV_8UC1, cv::Scalar(z % 256));
        return OmeTiffSection{cv::Mat(kSide, kSide, CV_16UC1, cv::Scalar(100 * z)),
                              cv::Mat(kSide, kSide, CV_8UC3, cv::Scalar(1, 2, 3)),
                              {labels, labels}};
    }));
    const auto [status, out] = python(
        "import tifffile\n"
        "with tifffile.TiffFile('" +
        path.string() +
        "') as f:\n"
        "    assert f.is_bigtiff, 'classic TIFF'\n"
        "    series = f.series[0]\n"
        "    assert series.axes == 'ZCYX' and series.shape == (350, 6, 1024, 1024), series.shape\n"
        "    for z in (0, 123, 349):\n"
        "        assert int(f.pages[6 * z].asarray()[5, 7]) == 100 * z, z\n"
        "        assert int(f.pages[6 * z + 3].asarray()[5, 7]) == 3, z\n"
        "        assert int(f.pages[6 * z + 5].asarray()[5, 7]) == z % 256, z\n"
        "print('ok')\n");
    EXPECT_EQ(status, 0) << out;
}

// Purpose: files whose pages could pass classic TIFF's 4 GiB are BigTIFF, decided from the
// shape before the first page (the compressed size is not known then): the planes' bytes with
// deflate's worst-case growth (< 1/256) and 16 KiB a page for its directory and metadata.
// Example failure: a long series' OME-TIFF that stops at 4 GiB with a write error.
TEST(OmeTiffLayout, BigTiffWhereThePagesCouldPassFourGiB) {
    constexpr std::uint64_t kMiB = 1024 * 1024;
    EXPECT_FALSE(needsBigTiff(4 * kMiB, 100));  // 400 MiB
    EXPECT_FALSE(needsBigTiff(kMiB, 4000));     // 4000 + 15.6 + 62.5 MiB < 4096 MiB
    EXPECT_TRUE(needsBigTiff(kMiB, 4020));      // 4020 + 15.7 + 62.8 MiB > 4096 MiB
    EXPECT_TRUE(needsBigTiff(4096 * kMiB, 1));  // one plane of 4 GiB
    // 1,000 sections of 1280 x 1024 RGB with nuclei and zones (6 channels): 7.3 GiB.
    EXPECT_TRUE(needsBigTiff(1280 * 1024, 6000));
    EXPECT_FALSE(needsBigTiff(1280 * 1024, 6 * 100));
}

TEST_F(VolumeFiles, ReadsAVolumeWrittenByTifffile) {
    if (!haveTifffile()) {
        GTEST_SKIP() << "python3-tifffile is not installed (scripts/setup.sh installs it)";
    }
    const fs::path path = dir_ / "tifffile.ome.tif";
    const auto [status, out] = python(
        "import numpy, tifffile\n"
        "data = numpy.arange(4 * 6 * 7, dtype=numpy.uint16).reshape(4, 6, 7) * 50\n"
        "tifffile.imwrite('" +
        path.string() +
        "', data, ome=True, metadata={'axes': 'ZYX', "
        "'PhysicalSizeX': 0.325, 'PhysicalSizeY': 0.325, 'PhysicalSizeZ': 5.0})\n");
    ASSERT_EQ(status, 0) << out;
    auto v = readOmeTiff(path);
    ASSERT_TRUE(v) << v.error().message();
    EXPECT_EQ(v->width(), 7);
    EXPECT_EQ(v->height(), 6);
    EXPECT_EQ(v->depth(), 4);
    EXPECT_EQ(v->bits(), 16);
    EXPECT_DOUBLE_EQ(v->spacingXUm(), 0.325);
    EXPECT_DOUBLE_EQ(v->meanThicknessUm(), 5.0);
    EXPECT_EQ(v->slice(2).at<std::uint16_t>(3, 4), (2 * 42 + 3 * 7 + 4) * 50);

    // Channels from another writer: named by tifffile's metadata, C before Z (XYZCT is not
    // tifffile's order for CZYX), the density found by name.
    const fs::path named = dir_ / "tifffile-channels.ome.tif";
    const auto [namedStatus, namedOut] = python(
        "import numpy, tifffile\n"
        "data = numpy.zeros((2, 3, 6, 7), dtype=numpy.uint8)\n"
        "data[0] = 9\n"
        "data[1, 1, 2, 3] = 4\n"
        "tifffile.imwrite('" +
        named.string() +
        "', data, ome=True, metadata={'axes': 'CZYX', 'Channel': {'Name': ['zones', "
        "'density']}, 'PhysicalSizeX': 1.0, 'PhysicalSizeY': 1.0, 'PhysicalSizeZ': 4.0})\n");
    ASSERT_EQ(namedStatus, 0) << namedOut;
    auto channels = readOmeTiff(named);
    ASSERT_TRUE(channels) << channels.error().message();
    EXPECT_EQ(channels->depth(), 3);
    EXPECT_EQ(channelNames(*channels), (std::vector<std::string>{"density", "zones"}));
    EXPECT_EQ(channels->slice(1).at<std::uint8_t>(2, 3), 4);
    EXPECT_EQ(channels->labelSlice(0, LabelChannel::Zones).at<std::uint8_t>(0, 0), 9);

    // A 16-bit label channel must still hold 8-bit labels.
    const fs::path wide = dir_ / "tifffile-wide-labels.ome.tif";
    const auto [wideStatus, wideOut] = python(
        "import numpy, tifffile\n"
        "data = numpy.zeros((2, 3, 6, 7), dtype=numpy.uint16)\n"
        "data[1, 2, 0, 0] = 300\n"
        "tifffile.imwrite('" +
        wide.string() +
        "', data, ome=True, metadata={'axes': 'CZYX', 'Channel': {'Name': ['density', "
        "'nuclei']}, 'PhysicalSizeX': 1.0, 'PhysicalSizeY': 1.0, 'PhysicalSizeZ': 4.0})\n");
    ASSERT_EQ(wideStatus, 0) << wideOut;
    const auto refused = readOmeTiff(wide);
    ASSERT_FALSE(refused);
    EXPECT_NE(
        refused.error().message().find("channel 'nuclei' holds 300 at z 2, more than its 255"),
        std::string::npos)
        << refused.error().message();
}

TEST_F(VolumeFiles, TifffileReadsOurVolumeWithItsMetadata) {
    if (!haveTifffile()) {
        GTEST_SKIP() << "python3-tifffile is not installed (scripts/setup.sh installs it)";
    }
    const fs::path path = dir_ / "ours.ome.tif";
    ASSERT_TRUE(writeOmeTiff(path, ramp(8, {5, 5, 5})));
    const auto [status, out] = python(
        "import tifffile\n"
        "with tifffile.TiffFile('" +
        path.string() +
        "') as f:\n"
        "    assert f.is_ome, 'not OME'\n"
        "    data = f.asarray()\n"
        "    assert data.shape == (3, 4, 5), data.shape\n"
        "    assert data.dtype.name == 'uint8', data.dtype\n"
        "    assert int(data[2, 3, 4]) == 10 * (4 + 6 + 14), data[2, 3, 4]\n"
        "    xml = tifffile.xml2dict(f.ome_metadata)\n"
        "    px = xml['OME']['Image']['Pixels']\n"
        "    assert abs(float(px['PhysicalSizeX']) - 0.65) < 1e-9, px['PhysicalSizeX']\n"
        "    assert abs(float(px['PhysicalSizeZ']) - 5) < 1e-9, px['PhysicalSizeZ']\n"
        "print('ok')\n");
    EXPECT_EQ(status, 0) << out;

    // Every channel, a section's side by side (XYCZT): tifffile's axes and each plane's values.
    Volume channels = ramp(8, {3, 5, 4});
    channels.enableColour();
    channels.enableLabels(LabelChannel::Zones);
    for (int z = 0; z < channels.depth(); ++z) {
        channels.colourSlice(z).setTo(cv::Scalar(100 + 10 * z, 101 + 10 * z, 102 + 10 * z));
        channels.labelSlice(z, LabelChannel::Zones).setTo(z + 1);
    }
    const fs::path multi = dir_ / "channels.ome.tif";
    ASSERT_TRUE(writeOmeTiff(multi, channels));
    const auto [multiStatus, multiOut] = python(
        "import tifffile\n"
        "with tifffile.TiffFile('" +
        multi.string() +
        "') as f:\n"
        "    series = f.series[0]\n"
        "    assert series.axes == 'ZCYX', series.axes\n"
        "    data = series.asarray()\n"
        "    assert data.shape == (3, 5, 4, 5), data.shape\n"
        "    for z in range(3):\n"
        "        assert int(data[z, 0, 3, 4]) == 10 * (4 + 6 + 7 * z), (z, data[z, 0, 3, 4])\n"
        "        for c in range(3):\n"
        "            assert (data[z, 1 + c] == 100 + 10 * z + c).all(), (z, c)\n"
        "        assert (data[z, 4] == z + 1).all(), z\n"
        "print('ok')\n");
    EXPECT_EQ(multiStatus, 0) << multiOut;
}

TEST_F(VolumeFiles, BadFilesGetClearErrors) {
    auto missing = readOmeTiff(dir_ / "absent.ome.tif");
    ASSERT_FALSE(missing);
    EXPECT_EQ(missing.error().code(), ErrorCode::NotFound);
    std::ofstream(dir_ / "junk.ome.tif") << "not a tiff";
    auto junk = readOmeTiff(dir_ / "junk.ome.tif");
    ASSERT_FALSE(junk);
    EXPECT_EQ(junk.error().code(), ErrorCode::DataLoss);
    // A plain TIFF without OME-XML.
    ASSERT_TRUE(writeImage(dir_ / "plain.tif", cv::Mat(3, 3, CV_8U, cv::Scalar(1))));
    auto plain = readOmeTiff(dir_ / "plain.tif");
    ASSERT_FALSE(plain);
    EXPECT_NE(plain.error().message().find("no OME-XML"), std::string::npos);
}

// Purpose: placeOnCanvas moves a slice by its transform onto the reference canvas (uncovered
// canvas: white glass), its labels by nearest neighbour, and leaves absent labels absent.
// Example failure: the inverse transform applied, or labels blended between values.
TEST(SliceStack, ASliceIsPlacedOnTheReferenceCanvas) {
    cv::Mat b(6, 8, CV_8U, cv::Scalar(255));
    b.at<std::uint8_t>(2, 5) = 0;  // the structure of the reference's (2, 3), 2 px to the right
    StackSlice slice{b, {}, {}, 7, Transform2D::translation(-2, 0)};
    const StackParams params{cv::Size(8, 6), 0.5, Interpolation::Nearest};
    auto placed = placeOnCanvas(slice, params);
    ASSERT_TRUE(placed) << placed.error().message();
    EXPECT_EQ(placed->image.size(), cv::Size(8, 6));
    EXPECT_EQ(placed->image.at<std::uint8_t>(2, 3), 0);
    EXPECT_EQ(placed->image.at<std::uint8_t>(2, 7), 255);  // uncovered: glass
    EXPECT_TRUE(placed->nuclei.empty());
    EXPECT_TRUE(placed->zones.empty());

    // Zone labels move with the slice by nearest neighbour, even where the image is blended.
    slice.zones = cv::Mat::zeros(6, 8, CV_8UC1);
    slice.zones.at<std::uint8_t>(2, 5) = 3;
    auto zoned = placeOnCanvas(slice, {params.canvas, 0.5, Interpolation::Linear});
    ASSERT_TRUE(zoned) << zoned.error().message();
    EXPECT_TRUE(zoned->nuclei.empty());
    ASSERT_EQ(zoned->zones.type(), CV_8UC1);
    EXPECT_EQ(zoned->zones.at<std::uint8_t>(2, 3), 3);
    EXPECT_EQ(cv::countNonZero(zoned->zones), 1);
}

}  // namespace
}  // namespace microvol::pipeline
