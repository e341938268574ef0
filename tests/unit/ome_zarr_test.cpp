// OME-Zarr stores checked by an independent reader (Debian's python3-zarr with numcodecs' blosc):
// shapes, chunks, dtype, the NGFF multiscales metadata, values equal to the OME-TIFF export, the
// pyramid's area averages, and a store that grows slice by slice and reads consistently at every
// step, with a slice rewritten in place.

#include "pipeline/export/ome_zarr.h"

#include <fstream>

#include <gtest/gtest.h>

#include "pipeline/export/ome_tiff.h"
#include "tests/support/scratch.h"

namespace microvol::pipeline {
namespace {

namespace fs = std::filesystem;

Volume randomVolume(int bits, const std::vector<double>& thicknesses) {
    auto v = Volume::create(300, 200, thicknesses, bits, 0.5, 0.5);
    EXPECT_TRUE(v);
    cv::RNG rng(5);
    for (int z = 0; z < v->depth(); ++z) {
        rng.fill(v->slice(z), cv::RNG::UNIFORM, 0, bits == 8 ? 256 : 65536);
    }
    return *v;
}

class OmeZarr : public ::testing::Test {
  protected:
    void SetUp() override {
        if (testing::runCommand("/usr/bin/python3 -c 'import zarr, numcodecs, tifffile'")
                .exitCode != 0) {
            GTEST_SKIP() << "python3-zarr, python3-numcodecs or python3-tifffile is not installed "
                            "(scripts/setup.sh installs them)";
        }
    }
    // Runs a python3 script; returns its output, failing the test unless it exits 0.
    std::string python(const std::string& script) {
        const fs::path file = scratch_.path() / "check.py";
        std::ofstream(file) << script;
        const auto [status, out] = testing::runCommand("/usr/bin/python3 " + file.string());
        EXPECT_EQ(status, 0) << out;
        return out;
    }

    testing::ScratchDir scratch_{"microvol-zarr"};
};

TEST_F(OmeZarr, ReadsBackWithZarrAsTheOmeTiffExportWithItsMultiscales) {
    for (int bits : {8, 16}) {
        const Volume v = randomVolume(bits, {4, 5, 6, 5, 4});
        const fs::path zarr = scratch_.path() / ("v" + std::to_string(bits) + ".ome.zarr");
        const fs::path tiff = scratch_.path() / ("v" + std::to_string(bits) + ".ome.tif");
        ASSERT_TRUE(writeOmeZarr(zarr, v, {.chunk = 64}));
        ASSERT_TRUE(writeOmeTiff(tiff, v));
        const std::string out = python(R"(
import numpy, tifffile, zarr
g = zarr.open_group(')" + zarr.string() +
                                       R"(', mode='r')
ms = g.attrs['multiscales'][0]
assert ms['version'] == '0.4', ms
assert [a['name'] for a in ms['axes']] == ['z', 'y', 'x'], ms['axes']
assert all(a['unit'] == 'micrometer' and a['type'] == 'space' for a in ms['axes'])
assert len(ms['datasets']) == 4, ms['datasets']  # 300 -> 150 -> 75 -> 37 <= 64
tif = tifffile.imread(')" + tiff.string() +
                                       R"(')
dtype = numpy.uint8 if )" + std::to_string(bits) +
                                       R"( == 8 else numpy.uint16
shapes = [(5, 200, 300), (5, 100, 150), (5, 50, 75), (5, 25, 37)]
previous = None
for k, d in enumerate(ms['datasets']):
    a = g[d['path']]
    assert a.shape == shapes[k], (k, a.shape)
    assert a.dtype == dtype, a.dtype
    assert a.chunks == (1, min(64, shapes[k][1]), min(64, shapes[k][2])), a.chunks
    assert a.compressor.codec_id == 'blosc' and a.compressor.cname == 'zstd', a.compressor
    scale = d['coordinateTransformations'][0]
    assert scale['type'] == 'scale'
    assert numpy.allclose(scale['scale'], [4.8, 0.5 * 2**k, 0.5 * 2**k]), scale
    shift = d['coordinateTransformations'][1]['translation']
    # z: the first slice's centre (4 µm thick: 2), as the OME-TIFF's PositionZ and the meshes.
    assert numpy.allclose(shift, [2.0, 0.25 * (2**k - 1), 0.25 * (2**k - 1)]), shift
    data = a[:]
    if k == 0:
        assert numpy.array_equal(data, tif), 'level 0 differs from the OME-TIFF'
    else:
        h, w = shapes[k][1], shapes[k][2]
        blocks = previous[:, :2 * h, :2 * w].astype(float).reshape(5, h, 2, w, 2).mean(axis=(2, 4))
        assert numpy.abs(data - blocks).max() <= 1.0, numpy.abs(data - blocks).max()
    previous = data
assert g.attrs['microvol']['thicknesses_um'] == [4, 5, 6, 5, 4]
import xml.etree.ElementTree as ET
ome = tifffile.TiffFile(')" + tiff.string() +
                                       R"(').ome_metadata
planes = [e for e in ET.fromstring(ome).iter() if e.tag.endswith('Plane')]
first = ms['datasets'][0]['coordinateTransformations'][1]['translation'][0]
assert abs(float(planes[0].get('PositionZ')) - first) < 1e-9, (planes[0].get('PositionZ'), first)
print('ok')
)");
        EXPECT_NE(out.find("ok"), std::string::npos) << bits << "-bit: " << out;
    }
}

TEST_F(OmeZarr, GrowsSliceBySliceAndReadsConsistentlyAtEveryStep) {
    const Volume v = randomVolume(8, {5, 5, 7, 3});
    const fs::path zarr = scratch_.path() / "live.ome.zarr";
    auto writer =
        OmeZarrWriter::create(zarr, v.width(), v.height(), 8, 0.5, 0.5, "live", {.chunk = 128});
    ASSERT_TRUE(writer) << writer.error().message();
    // The reader's view is checked after every append against the slices appended so far.
    const fs::path expected = scratch_.path() / "expected.raw";
    std::ofstream raw(expected, std::ios::binary);
    for (int z = 0; z < v.depth(); ++z) {
        ASSERT_TRUE(writer->append(v.slice(z), v.thicknessesUm()[static_cast<std::size_t>(z)]));
        const cv::Mat s = v.slice(z);
        raw.write(reinterpret_cast<const char*>(s.data), static_cast<std::streamsize>(s.total()));
        raw.flush();
        const std::string out = python(R"(
import numpy, zarr
g = zarr.open_group(')" + zarr.string() +
                                       R"(', mode='r')
a = g['0']
expected = numpy.fromfile(')" + expected.string() +
                                       R"(', dtype=numpy.uint8).reshape(-1, 200, 300)
assert a.shape == expected.shape, (a.shape, expected.shape)
assert numpy.array_equal(a[:], expected)
assert g['1'].shape[0] == expected.shape[0]
assert len(g.attrs['microvol']['thicknesses_um']) == expected.shape[0]
print('ok', a.shape[0])
)");
        EXPECT_NE(out.find("ok " + std::to_string(z + 1)), std::string::npos) << out;
    }
    // A slice the stack solve moved is rewritten in place, every level with it; the others
    // and the shape stay.
    cv::Mat moved(v.height(), v.width(), CV_8UC1);
    cv::RNG(9).fill(moved, cv::RNG::UNIFORM, 0, 256);
    ASSERT_TRUE(writer->replace(1, moved));
    raw.seekp(static_cast<std::streamoff>(v.width()) * v.height());
    raw.write(reinterpret_cast<const char*>(moved.data),
              static_cast<std::streamsize>(moved.total()));
    raw.flush();
    const std::string out = python(R"(
import numpy, zarr
g = zarr.open_group(')" + zarr.string() +
                                   R"(', mode='r')
expected = numpy.fromfile(')" + expected.string() +
                                   R"(', dtype=numpy.uint8).reshape(-1, 200, 300)
assert numpy.array_equal(g['0'][:], expected)
half = expected[1].reshape(100, 2, 150, 2).mean(axis=(1, 3))
assert numpy.abs(g['1'][1].astype(float) - half).max() <= 1.0
print('replaced', g['0'].shape[0])
)");
    EXPECT_NE(out.find("replaced 4"), std::string::npos) << out;
    const auto outside = writer->replace(4, moved);
    ASSERT_FALSE(outside);
    EXPECT_EQ(outside.error().message(), "ome-zarr: slice 4 is not in the store (0..3)");
}

TEST(OmeZarrWriter, BadInputGetsClearErrors) {
    testing::ScratchDir scratch("microvol-zarr");
    const fs::path zarr = scratch.path() / "bad.ome.zarr";
    auto writer = OmeZarrWriter::create(zarr, 40, 30, 8, 1.0, 1.0, "bad");
    ASSERT_TRUE(writer);
    const auto again = OmeZarrWriter::create(zarr, 40, 30, 8, 1.0, 1.0, "bad");
    ASSERT_FALSE(again);
    EXPECT_EQ(again.error().code(), ErrorCode::AlreadyExists);
    const auto wrongSize = writer->append(cv::Mat(31, 40, CV_8UC1, cv::Scalar(0)), 5.0);
    ASSERT_FALSE(wrongSize);
    EXPECT_NE(wrongSize.error().message().find("slice 0 must be 40x30 8-bit gray"),
              std::string::npos)
        << wrongSize.error().message();
    const auto thickness = writer->append(cv::Mat(30, 40, CV_8UC1, cv::Scalar(0)), -3.0);
    ASSERT_FALSE(thickness);
    EXPECT_NE(thickness.error().message().find("slice 0: thickness must be > 0 µm, got -3"),
              std::string::npos)
        << thickness.error().message();
    EXPECT_EQ(writer->depth(), 0);
    EXPECT_FALSE(
        OmeZarrWriter::create(scratch.path() / "c.zarr", 4, 4, 8, 1, 1, "c", {.chunk = 8}));
}

}  // namespace
}  // namespace microvol::pipeline
