// Reading OME-Zarr level by level: microvol's own stores read back exactly (level 0 equal to the
// volume written, coarser levels equal to 2×2 means computed here by hand, labels to every
// second pixel); stores written by an independent writer (python3-zarr) in layouts microvol never
// writes (chunks of several slices, big-endian samples, "." separators, lz4 and uncompressed
// arrays, a missing chunk, nanometre units); the level that fits a memory budget; a level read a
// section at a time equal to the level read whole; and broken stores refused with the file
// named.

#include "pipeline/export/ome_zarr_reader.h"

#include <fstream>

#include <gtest/gtest.h>

#include "pipeline/export/ome_zarr.h"
#include "tests/support/scratch.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

// 16-bit noise with nuclei and zones planes; a size that is no multiple of the chunk.
Volume labelledVolume() {
    auto v = Volume::create(300, 170, {4.0, 6.5, 3.0, 5.0, 4.0}, 16, 0.5, 0.75);
    EXPECT_TRUE(v);
    v->enableLabels(LabelChannel::Nuclei);
    v->enableLabels(LabelChannel::Zones);
    cv::RNG rng(11);
    for (int z = 0; z < v->depth(); ++z) {
        rng.fill(v->slice(z), cv::RNG::UNIFORM, 0, 65536);
        cv::Mat nuclei = v->labelSlice(z, LabelChannel::Nuclei);
        rng.fill(nuclei, cv::RNG::UNIFORM, 0, 2);
        nuclei *= 255;
        rng.fill(v->labelSlice(z, LabelChannel::Zones), cv::RNG::UNIFORM, 0, 6);
    }
    return *v;
}

bool samePixels(const cv::Mat& a, const cv::Mat& b) {
    return a.size() == b.size() && a.type() == b.type() && cv::countNonZero(a != b) == 0;
}

// Level k read a section at a time, in order, is the level read whole: every plane, every
// thickness.
void expectSectionsAreTheLevel(const OmeZarrReader& reader, int k, const Volume& level) {
    auto cursor = reader.sections(k);
    ASSERT_TRUE(cursor) << cursor.error().message();
    for (int z = 0; z < reader.depth(); ++z) {
        auto section = cursor->read(z);
        ASSERT_TRUE(section) << section.error().message();
        EXPECT_TRUE(samePixels(section->density, level.slice(z))) << "level " << k << " z " << z;
        EXPECT_EQ(section->thicknessUm, level.thicknessesUm()[static_cast<std::size_t>(z)]);
        for (const LabelChannel c : kLabelChannels) {
            const cv::Mat& labels = section->labels[static_cast<std::size_t>(c)];
            if (level.hasLabels(c)) {
                EXPECT_TRUE(samePixels(labels, level.labelSlice(z, c)))
                    << "level " << k << " z " << z << " " << labelChannelName(c);
            } else {
                EXPECT_TRUE(labels.empty());
            }
        }
    }
}

TEST(OmeZarrReader, ReadsMicrovolsStoresBackExactlyAtEveryLevel) {
    testing::ScratchDir scratch("microvol-zarr-read");
    const Volume volume = labelledVolume();
    const fs::path store = scratch.path() / "v.zarr";
    ASSERT_TRUE(writeOmeZarr(store, volume, OmeZarrOptions{64, 3}));

    auto reader = OmeZarrReader::open(store);
    ASSERT_TRUE(reader) << reader.error().message();
    EXPECT_EQ(reader->depth(), 5);
    EXPECT_EQ(reader->bits(), 16);
    EXPECT_EQ(reader->thicknessesUm(), volume.thicknessesUm());
    ASSERT_EQ(reader->labelChannels().size(), 2u);
    // 300×170 → 150×85 → 75×42 → 37×21: halved until one 64-px chunk holds it.
    ASSERT_EQ(reader->levels(), 4);
    EXPECT_EQ(reader->level(3).width, 37);
    EXPECT_EQ(reader->level(3).height, 21);
    EXPECT_EQ(reader->level(0).memoryBytes, 300u * 170 * 5 * 4);

    auto full = reader->readLevel(0);
    ASSERT_TRUE(full) << full.error().message();
    EXPECT_DOUBLE_EQ(full->spacingXUm(), 0.5);
    EXPECT_DOUBLE_EQ(full->spacingYUm(), 0.75);
    for (int z = 0; z < volume.depth(); ++z) {
        EXPECT_TRUE(samePixels(full->slice(z), volume.slice(z))) << "slice " << z;
        for (const LabelChannel c : kLabelChannels) {
            EXPECT_TRUE(samePixels(full->labelSlice(z, c), volume.labelSlice(z, c)))
                << "slice " << z << " " << labelChannelName(c);
        }
    }

    // Level 2: each pixel the mean of a 4×4 block (two 2×2 steps, each rounded), labels the
    // pixel at (4x, 4y).
    auto quarter = reader->readLevel(2);
    ASSERT_TRUE(quarter) << quarter.error().message();
    EXPECT_EQ(quarter->width(), 75);
    EXPECT_EQ(quarter->height(), 42);
    EXPECT_DOUBLE_EQ(quarter->spacingXUm(), 2.0);
    EXPECT_DOUBLE_EQ(quarter->spacingYUm(), 3.0);
    int worst = 0;
    for (int z = 0; z < volume.depth(); ++z) {
        const cv::Mat source = volume.slice(z);
        for (int y = 0; y < quarter->height(); ++y) {
            for (int x = 0; x < quarter->width(); ++x) {
                double sum = 0;
                for (int dy = 0; dy < 4; ++dy) {
                    for (int dx = 0; dx < 4; ++dx) {
                        sum += source.at<std::uint16_t>(4 * y + dy, 4 * x + dx);
                    }
                }
                worst = std::max(worst, std::abs(quarter->slice(z).at<std::uint16_t>(y, x) -
                                                 static_cast<int>(std::lround(sum / 16))));
                for (const LabelChannel c : kLabelChannels) {
                    ASSERT_EQ(quarter->labelSlice(z, c).at<std::uint8_t>(y, x),
                              volume.labelSlice(z, c).at<std::uint8_t>(4 * y, 4 * x));
                }
            }
        }
    }
    EXPECT_LE(worst, 1);  // two roundings

    // The budget picks the finest level that fits; below the coarsest, a clear refusal.
    EXPECT_EQ(*reader->finestLevelWithin(reader->level(0).memoryBytes), 0);
    EXPECT_EQ(*reader->finestLevelWithin(reader->level(0).memoryBytes - 1), 1);
    EXPECT_EQ(*reader->finestLevelWithin(reader->level(2).memoryBytes), 2);
    auto none = reader->finestLevelWithin(1000);
    ASSERT_FALSE(none);
    EXPECT_EQ(none.error().code(), ErrorCode::ResourceExhausted);
    EXPECT_NE(none.error().message().find("coarsest level (3, 37x21x5)"), std::string::npos)
        << none.error().message();
    EXPECT_EQ(reader->readLevel(4).error().code(), ErrorCode::OutOfRange);

    // A section at a time (an export that never holds the level): the same planes.
    expectSectionsAreTheLevel(*reader, 0, *full);
    expectSectionsAreTheLevel(*reader, 2, *quarter);
    auto cursor = reader->sections(0);
    ASSERT_TRUE(cursor);
    ASSERT_TRUE(cursor->read(2));
    const auto back = cursor->read(1);
    ASSERT_FALSE(back);
    EXPECT_EQ(back.error().code(), ErrorCode::OutOfRange);
    EXPECT_NE(back.error().message().find("section 1 is not within 3..4 (read in order)"),
              std::string::npos)
        << back.error().message();
    EXPECT_EQ(reader->sections(4).error().code(), ErrorCode::OutOfRange);
}

class ForeignStore : public ::testing::Test {
  protected:
    void SetUp() override {
        if (testing::runCommand("/usr/bin/python3 -c 'import zarr, numcodecs'").exitCode != 0) {
            GTEST_SKIP() << "python3-zarr or python3-numcodecs is not installed (scripts/setup.sh "
                            "installs them)";
        }
    }
    void python(const std::string& script) {
        const fs::path file = scratch_.path() / "write.py";
        std::ofstream(file) << script;
        const auto [status, out] = testing::runCommand("/usr/bin/python3 " + file.string());
        ASSERT_EQ(status, 0) << out;
    }
    testing::ScratchDir scratch_{"microvol-zarr-foreign"};
};

// The value the writer below puts at (z, y, x) of level k.
std::uint16_t foreignValue(int k, int z, int y, int x) {
    return static_cast<std::uint16_t>((k * 20000 + z * 3001 + y * 131 + x * 7) % 65536);
}

TEST_F(ForeignStore, ReadsLayoutsMicrovolNeverWrites) {
    const fs::path store = scratch_.path() / "foreign.zarr";
    python(R"(
import numpy as np, zarr, numcodecs, os
root = zarr.open_group(')" +
           store.string() + R"(', mode='w')
shapes = [(5, 123, 90), (5, 61, 45)]
codecs = [numcodecs.Blosc(cname='lz4', clevel=3, shuffle=numcodecs.Blosc.BITSHUFFLE), None]
for k, (shape, codec) in enumerate(zip(shapes, codecs)):
    z, y, x = np.meshgrid(*[np.arange(n) for n in shape], indexing='ij')
    values = ((k * 20000 + z * 3001 + y * 131 + x * 7) % 65536).astype('>u2')
    a = root.create_dataset(str(k), shape=shape, chunks=(2, 50, 40), dtype='>u2',
                            compressor=codec, fill_value=7)
    a[:] = values
# One chunk of level 1 missing: the reader gives the fill value there.
os.remove(')" +
           store.string() + R"(/1/2.1.0')
root.attrs['multiscales'] = [{
    'version': '0.4', 'name': 'foreign',
    'axes': [{'name': 'z', 'type': 'space', 'unit': 'nanometer'},
             {'name': 'y', 'type': 'space', 'unit': 'nanometer'},
             {'name': 'x', 'type': 'space', 'unit': 'nanometer'}],
    'datasets': [{'path': str(k), 'coordinateTransformations': [
        {'type': 'scale', 'scale': [4000.0, 250.0 * 2**k, 200.0 * 2**k]}]} for k in range(2)]}]
)");
    auto reader = OmeZarrReader::open(store);
    ASSERT_TRUE(reader) << reader.error().message();
    ASSERT_EQ(reader->levels(), 2);
    EXPECT_EQ(reader->bits(), 16);
    EXPECT_EQ(reader->thicknessesUm(), std::vector<double>(5, 4.0));  // the z scale, in µm
    EXPECT_TRUE(reader->labelChannels().empty());
    for (int k = 0; k < 2; ++k) {
        auto volume = reader->readLevel(k);
        ASSERT_TRUE(volume) << volume.error().message();
        EXPECT_DOUBLE_EQ(volume->spacingXUm(), 0.2 * (1 << k));
        EXPECT_DOUBLE_EQ(volume->spacingYUm(), 0.25 * (1 << k));
        int wrong = 0;
        for (int z = 0; z < volume->depth(); ++z) {
            for (int y = 0; y < volume->height(); ++y) {
                for (int x = 0; x < volume->width(); ++x) {
                    // Chunk (2, 1, 0) of level 1 (z 4, y 50.., x 0..39) was removed.
                    const bool missing = k == 1 && z == 4 && y >= 50 && x < 40;
                    const std::uint16_t expected = missing ? 7 : foreignValue(k, z, y, x);
                    wrong += volume->slice(z).at<std::uint16_t>(y, x) != expected;
                }
            }
        }
        EXPECT_EQ(wrong, 0) << "level " << k;
        // Chunks two slices deep, one missing: read a section at a time, each block once.
        expectSectionsAreTheLevel(*reader, k, *volume);
    }
}

TEST_F(ForeignStore, BrokenStoresAreRefusedNamingTheFile) {
    const fs::path store = scratch_.path() / "broken.zarr";
    auto volume = Volume::create(64, 48, {5.0, 5.0}, 8, 1.0, 1.0);
    ASSERT_TRUE(volume);
    ASSERT_TRUE(writeOmeZarr(store, *volume, OmeZarrOptions{32, 3}));
    // A chunk cut short.
    {
        const fs::path chunk = store / "0" / "1" / "0" / "1";
        const auto size = fs::file_size(chunk);
        fs::resize_file(chunk, size / 2);
        auto reader = OmeZarrReader::open(store);
        ASSERT_TRUE(reader) << reader.error().message();  // metadata alone is fine
        auto level = reader->readLevel(0);
        ASSERT_FALSE(level);
        EXPECT_EQ(level.error().code(), ErrorCode::DataLoss);
        EXPECT_NE(level.error().message().find(chunk.string()), std::string::npos)
            << level.error().message();
        EXPECT_TRUE(reader->readLevel(1));  // the other level is whole
    }
    const auto rewrite = [&](const fs::path& file, const std::string& text) {
        std::ofstream(file, std::ios::trunc) << text;
    };
    const std::string attributes = [&] {
        std::ifstream in(store / ".zattrs");
        return std::string(std::istreambuf_iterator<char>(in), {});
    }();
    const auto expectRefused = [&](ErrorCode code, const std::string& words) {
        auto reader = OmeZarrReader::open(store);
        ASSERT_FALSE(reader) << words;
        EXPECT_EQ(reader.error().code(), code) << reader.error().message();
        EXPECT_NE(reader.error().message().find(words), std::string::npos)
            << reader.error().message();
    };
    rewrite(store / ".zattrs", attributes.substr(0, attributes.size() / 2));
    expectRefused(ErrorCode::DataLoss, ".zattrs is not a JSON object");
    rewrite(store / ".zattrs",
            R"({"multiscales":[{"axes":["t","z","y","x"],"datasets":[{"path":"0"}]}]})");
    expectRefused(ErrorCode::Unimplemented, "4 axes");
    rewrite(store / ".zattrs",
            R"({"multiscales":[{"axes":["z","y","x"],"datasets":[{"path":"../0"}]}]})");
    expectRefused(ErrorCode::InvalidArgument, "a dataset's path must be a name in the store");
    rewrite(store / ".zattrs",
            R"({"multiscales":[{"axes":["z","y","x"],"datasets":[{"path":"0"},{"path":"1"}]}]})");
    {
        std::ifstream in(store / "1" / ".zarray");
        std::string array(std::istreambuf_iterator<char>(in), {});
        array.replace(array.find("\"|u1\""), 5, "\"<f4\"");
        rewrite(store / "1" / ".zarray", array);
    }
    expectRefused(ErrorCode::Unimplemented, (store / "1" / ".zarray").string() + ": dtype \"<f4\"");
    fs::remove_all(store);
    expectRefused(ErrorCode::NotFound, "is not a directory");
}

}  // namespace
}  // namespace microvol::pipeline
