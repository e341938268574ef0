// OME-Zarr stores checked by an independent reader (Debian's python3-zarr with numcodecs' blosc):
// shapes, chunks, dtype, the NGFF multiscales metadata, values equal to the OME-TIFF export, the
// pyramid's area averages, and a store that grows slice by slice and reads consistently at every
// step, with a slice rewritten in place. The label channels (nuclei, zones) as the NGFF labels
// group, checked by python3-zarr against the OME-TIFF's channels and by a second reader, the npm
// package @fideus-labs/ngff-zarr with its schema validation (tests/tools/ngff).

#include "pipeline/export/ome_zarr.h"

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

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

// A volume with both label channels: nuclei (255) as scattered discs, zones 1..3 as bands.
Volume labelledVolume() {
    Volume v = randomVolume(16, {4, 5, 6, 5});
    v.enableLabels(LabelChannel::Nuclei);
    v.enableLabels(LabelChannel::Zones);
    cv::RNG rng(11);
    for (int z = 0; z < v.depth(); ++z) {
        for (int k = 0; k < 12; ++k) {
            cv::circle(v.labelSlice(z, LabelChannel::Nuclei),
                       {rng.uniform(5, 295), rng.uniform(5, 195)}, rng.uniform(2, 6),
                       cv::Scalar(255), cv::FILLED);
        }
        // Zone 3 only from slice 2 on: the colours list what the store holds.
        for (int zone = 1; zone <= (z < 2 ? 2 : 3); ++zone) {
            v.labelSlice(z, LabelChannel::Zones)(cv::Rect(0, 60 * zone - 50, 300, 40 + z))
                .setTo(cv::Scalar(zone));
        }
    }
    return v;
}

TEST_F(OmeZarr, LabelChannelsAreAnNgffLabelsGroupLikeTheOmeTiffChannels) {
    const Volume v = labelledVolume();
    const fs::path zarr = scratch_.path() / "labels.ome.zarr";
    const fs::path tiff = scratch_.path() / "labels.ome.tif";
    ASSERT_TRUE(writeOmeZarr(zarr, v, {.chunk = 64}));
    ASSERT_TRUE(writeOmeTiff(tiff, v));
    const std::string out = python(R"(
import numpy, tifffile, zarr
import xml.etree.ElementTree as ET
g = zarr.open_group(')" + zarr.string() +
                                   R"(', mode='r')
with tifffile.TiffFile(')" + tiff.string() +
                                   R"(') as t:
    assert t.series[0].axes == 'ZCYX', t.series[0].axes  # a section's channels side by side
    tif = numpy.moveaxis(t.series[0].asarray(), 1, 0)
    names = [e.get('Name') for e in ET.fromstring(t.ome_metadata).iter() if e.tag.endswith('}Channel')]
assert names == ['density', 'nuclei', 'zones'], names
assert tif.shape == (3, 4, 200, 300), tif.shape  # C, Z, Y, X
assert numpy.array_equal(g['0'][:], tif[0]), 'density differs from the OME-TIFF'
assert g.attrs['omero']['channels'][0]['label'] == 'density'
assert g.attrs['omero']['channels'][0]['window']['max'] == 65535
assert g['labels'].attrs['labels'] == ['nuclei', 'zones'], dict(g['labels'].attrs)
for c, name in ((1, 'nuclei'), (2, 'zones')):
    image = g['labels'][name]
    ms = image.attrs['multiscales'][0]
    assert len(ms['datasets']) == 4, ms['datasets']
    full = image['0'][:]
    assert full.dtype == numpy.uint8, full.dtype
    assert numpy.array_equal(full, tif[c]), name + ' differs from the OME-TIFF channel'
    for k, d in enumerate(ms['datasets']):
        level = image[d['path']][:]
        step = 2 ** k
        # Categories: every step-th pixel, never an average; the grid starts at pixel 0.
        expected = full[:, ::step, ::step][:, :level.shape[1], :level.shape[2]]
        assert numpy.array_equal(level, expected), (name, k)
        shift = d['coordinateTransformations'][1]['translation']
        assert numpy.allclose(shift, [2.0, 0.0, 0.0]), (name, k, shift)
    label = image.attrs['image-label']
    assert label['source']['image'] == '../../', label
    values = sorted(c['label-value'] for c in label['colors'])
    assert values == sorted(int(x) for x in numpy.unique(full) if x != 0), (name, values)
    assert all(len(c['rgba']) == 4 for c in label['colors'])
print('ok')
)");
    EXPECT_NE(out.find("ok"), std::string::npos) << out;
}

TEST_F(OmeZarr, TheNpmNgffReaderValidatesAndReadsTheLabels) {
    const fs::path tool = MICROVOL_NGFF_TOOL_DIR;
    if (testing::runCommand("node --version").exitCode != 0 ||
        !fs::exists(tool / "node_modules" / "@fideus-labs" / "ngff-zarr")) {
        GTEST_SKIP() << "Node.js or the npm package @fideus-labs/ngff-zarr is not installed "
                        "(scripts/setup.sh installs them)";
    }
    const Volume v = labelledVolume();
    const fs::path zarr = scratch_.path() / "npm.ome.zarr";
    ASSERT_TRUE(writeOmeZarr(zarr, v, {.chunk = 64}));
    const auto [status, out] =
        testing::runCommand("node " + (tool / "check.mjs").string() + " " + zarr.string());
    ASSERT_EQ(status, 0) << out;
    const auto read = nlohmann::json::parse(out.substr(out.find('{')));
    EXPECT_EQ(read["image"]["levels"], 4);
    EXPECT_EQ(read["image"]["shape"], nlohmann::json({4, 200, 300}));
    EXPECT_DOUBLE_EQ(read["image"]["scale"]["z"].get<double>(), 5.0);
    EXPECT_DOUBLE_EQ(read["image"]["translation"]["z"].get<double>(), 2.0);
    EXPECT_EQ(read["omero"], nlohmann::json({"density"}));
    for (const LabelChannel channel : kLabelChannels) {
        const std::string name(labelChannelName(channel));
        const auto& label = read["labels"][name];
        int nonzero = 0;
        for (int z = 0; z < v.depth(); ++z) {
            nonzero += cv::countNonZero(v.labelSlice(z, channel));
        }
        EXPECT_EQ(label["levels"], 4) << name;
        EXPECT_EQ(label["shape"], nlohmann::json({4, 200, 300})) << name;
        EXPECT_EQ(label["nonzero"], nonzero) << name;
        EXPECT_EQ(label["source"], "../../") << name;
    }
    EXPECT_EQ(read["labels"]["nuclei"]["colors"], nlohmann::json({255}));
    EXPECT_EQ(read["labels"]["zones"]["colors"], nlohmann::json({1, 2, 3}));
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
    // writeOmeZarr replaces an OME-Zarr store, nothing else: a directory of other files stays.
    const fs::path notAStore = scratch.path() / "documents";
    fs::create_directories(notAStore);
    std::ofstream(notAStore / "thesis.txt") << "keep";
    const Volume small = randomVolume(8, {5});
    const auto refused = writeOmeZarr(notAStore, small);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code(), ErrorCode::AlreadyExists);
    EXPECT_TRUE(fs::exists(notAStore / "thesis.txt"));
    ASSERT_TRUE(writeOmeZarr(scratch.path() / "s.ome.zarr", small));
    ASSERT_TRUE(writeOmeZarr(scratch.path() / "s.ome.zarr", small));  // a store is replaced
    for (const auto& entry : fs::directory_iterator(scratch.path())) {
        EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos)
            << entry.path() << " left behind";
    }
    // Label planes: exactly the store's channels, 8-bit of its size.
    LabelPlanes nuclei;
    nuclei[static_cast<std::size_t>(LabelChannel::Nuclei)] = cv::Mat(30, 40, CV_8UC1, 0.0);
    const auto notHeld = writer->append(cv::Mat(30, 40, CV_8UC1, cv::Scalar(0)), 5.0, nuclei);
    ASSERT_FALSE(notHeld);
    EXPECT_NE(notHeld.error().message().find("the store has no nuclei labels"), std::string::npos)
        << notHeld.error().message();
    auto labelled = OmeZarrWriter::create(scratch.path() / "l.zarr", 40, 30, 8, 1.0, 1.0, "l", {},
                                          {LabelChannel::Zones});
    ASSERT_TRUE(labelled);
    const auto missing = labelled->append(cv::Mat(30, 40, CV_8UC1, cv::Scalar(0)), 5.0);
    ASSERT_FALSE(missing);
    EXPECT_NE(missing.error().message().find("slice 0: the zones labels must be 40x30 8-bit"),
              std::string::npos)
        << missing.error().message();
}

}  // namespace
}  // namespace microvol::pipeline
