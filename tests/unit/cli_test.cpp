// The microvol binary as a user runs it: outputs on success, one-line errors and non-zero exit
// codes on bad input.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <fmt/core.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/core/memory_budget.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/export/ome_zarr_reader.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "tests/support/file_tree.h"
#include "tests/support/sanitizers.h"
#include "tests/support/scratch.h"
#include "tests/support/slides.h"
#include "tests/support/test_data.h"
#include "tests/tools/synthetic_section.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;

testing::CommandResult runCli(const std::string& args) {
    return testing::runCommand(std::string(MICROVOL_CLI) + " " + args);
}

class CliTest : public ::testing::Test {
  protected:
    std::string path(const std::string& name) const { return scratch_ / name; }
    // The first `count` bundled sample sections, copied into the scratch folder "series".
    fs::path sampleSeries(std::size_t count) const {
        const auto sample = *pipeline::expandSliceInputs({testing::sampleSeriesDir()});
        const fs::path series = path("series");
        fs::create_directories(series);
        for (std::size_t k = 0; k < count; ++k) {
            fs::copy_file(sample[k], series / sample[k].filename());
        }
        return series;
    }

    // `count` synthetic RGB sections of side² (seeds seed, seed + 1, ...; nuclei ~ side² / 3000)
    // as PNG files in the scratch folder `name`.
    fs::path syntheticRgbSeries(const std::string& name, int count, int side,
                                std::uint64_t seed) const {
        const fs::path dir = path(name);
        fs::create_directories(dir);
        for (int k = 0; k < count; ++k) {
            testing::SyntheticOptions options;
            options.width = side;
            options.height = side;
            options.format = PixelFormat::RGB8;
            options.nucleusCount = side * side / 3000;
            options.seed = seed + static_cast<std::uint64_t>(k);
            EXPECT_TRUE(pipeline::writeImage(dir / fmt::format("s{:02}.png", k),
                                             testing::makeSyntheticSection(options).image));
        }
        return dir;
    }
    // The peak resident memory (MiB) of `build SERIES --thickness 5 --pixel-size 1 --segment
    // EXTRA... -o OUTPUT`, which must succeed.
    double buildPeakMib(const fs::path& series, const std::vector<std::string>& extra,
                        const std::string& output) const {
        std::vector<std::string> argv{MICROVOL_CLI,   "build", series.string(), "--thickness", "5",
                                      "--pixel-size", "1",     "--segment"};
        argv.insert(argv.end(), extra.begin(), extra.end());
        argv.insert(argv.end(), {"-o", path(output)});
        const auto run = testing::runMeasured(argv, {}, path("build.log"));
        EXPECT_EQ(run.exitCode, 0) << testing::fileBytes(path("build.log"));
        return run.peakRssMib;
    }

    testing::ScratchDir scratch_{"microvol-cli"};
};

TEST_F(CliTest, SegmentWritesMergedMaskAndPreview) {
    const auto r =
        runCli("segment " + testing::ihcImagePath().string() + " -o " + path("m.png") +
               " --channel hematoxylin --threshold 170 --min-size 20 --mask-out " +
               path("mask.png") + " --preview-out " + path("p.png") + " --slice-index 3");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = nlohmann::json::parse(r.output);
    EXPECT_EQ(summary["threshold"], 170);
    EXPECT_EQ(summary["threshold_source"], "given");
    EXPECT_GT(summary["objects"].get<int>(), 10);

    auto mask = pipeline::readImage(path("mask.png"));
    ASSERT_TRUE(mask);
    EXPECT_EQ(mask->size(), cv::Size(512, 512));
    EXPECT_EQ(mask->type(), CV_8UC1);
    cv::Mat notBinary = (*mask != 0) & (*mask != 255);
    EXPECT_EQ(cv::countNonZero(notBinary), 0);
    EXPECT_EQ(cv::countNonZero(*mask), summary["object_pixels"].get<int>());
    EXPECT_EQ(pipeline::readImage(path("m.png"))->type(), CV_8UC3);
    EXPECT_EQ(pipeline::readImage(path("p.png"))->type(), CV_8UC3);
}

// The chain's options are the session's (`session create|set`: --disk, --invert/--no-invert);
// the name `segment` had before, --disk-diameter, still means the same.
TEST_F(CliTest, SegmentTakesTheSessionsOptionNames) {
    const auto objects = [&](const std::string& options) {
        const auto r = runCli("segment " + testing::ihcImagePath().string() + " -o " +
                              path("m.png") + " --channel hematoxylin --threshold 170 " + options);
        EXPECT_EQ(r.exitCode, 0) << options << ": " << r.output;
        return r.exitCode == 0 ? nlohmann::json::parse(r.output)["object_pixels"].get<int>() : -1;
    };
    const int disk5 = objects("--disk 5 --no-invert");
    EXPECT_GT(disk5, 0);
    EXPECT_EQ(objects("--disk-diameter 5"), disk5);
    EXPECT_NE(objects("--disk 1"), disk5);  // the option reaches the chain
    EXPECT_NE(objects("--disk 5 --invert"), disk5);
}

TEST_F(CliTest, SegmentSuggestsOtsuWithoutAThreshold) {
    const auto r = runCli("segment " + testing::ihcImagePath().string() + " -o " + path("m.tif"));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto summary = nlohmann::json::parse(r.output);
    EXPECT_EQ(summary["threshold_source"], "otsu");
    EXPECT_GT(summary["threshold"].get<int>(), 0);
    EXPECT_LT(summary["threshold"].get<int>(), 255);
}

// Purpose: help names each on/off option with its default. Example failure: CLI11's
// "--mirror,--no-mirror{false}", which reads as though mirroring were off by default.
TEST_F(CliTest, HelpShowsEachFlagsDefaultAsOnOrOff) {
    const auto help = runCli("register --help");
    ASSERT_EQ(help.exitCode, 0) << help.output;
    EXPECT_NE(help.output.find("--mirror,--no-mirror=on "), std::string::npos) << help.output;
    const auto build = runCli("build --help");
    EXPECT_NE(build.output.find("--invert,--no-invert=off "), std::string::npos) << build.output;
    for (const auto* output : {&help.output, &build.output}) {
        EXPECT_EQ(output->find('{'), std::string::npos) << *output;
    }
    // The negated form still parses with a default shown.
    const auto series = testing::sampleSeriesDir();
    const auto off = runCli("register " + (series / "641_2002_2568_NM01_s064.png").string() + " " +
                            (series / "641_2002_2568_NM01_s069.png").string() + " --no-mirror");
    ASSERT_EQ(off.exitCode, 0) << off.output;
}

TEST_F(CliTest, BadInputGivesOneLineErrorsAndNonZeroExit) {
    const std::string ihc = testing::ihcImagePath().string();
    const struct {
        std::string args;
        std::string message;
    } cases[] = {
        {"segment " + path("absent.png") + " -o " + path("o.png"), "no such image file"},
        {"segment " + ihc + " -o " + path("o.png") + " --median 4",
         "median: size must be 0 (off) or odd"},
        {"segment " + ihc + " -o " + path("o.png") + " --threshold 300",
         "segment: threshold must be within 0..255"},
        {"segment " + ihc + " -o " + path("o.png") + " --slice-index -2",
         "slice index must be >= 0"},
        {"segment " + ihc + " -o " + path("o.png") + " --contrast gamma",
         "method 'gamma' is unknown"},
        {"zones " + ihc + " -o " + path("o.png"), "exactly one of --labels and --geojson"},
        // Outputs into a folder that is not there: refused while parsing, before any work (the
        // build once processed and registered the whole series first).
        {"build " + ihc + " " + ihc + " --thickness 5 --pixel-size 1 -o " + path("no/v.ome.tif"),
         "--output: folder " + path("no") + " does not exist"},
        // A registration rule that cannot hold: refused before any section is read (the
        // truncated one would fail the read).
        {"build " + (testing::testDataDir() / "bad" / "half.jpg").string() + " " + ihc +
             " --thickness 5 --pixel-size 1 -o " + path("v.ome.tif") + " --min-scale 2",
         "registration: minimum scale must be within (0, 1], got 2"},
        {"segment " + ihc + " -o " + path("o.png") + " --mask-out " + path("no/m.png"),
         "--mask-out: folder " + path("no") + " does not exist"},
        {"render " + path("v.ome.tif") + " -o " + path("no/r.png"),
         "--output: folder " + path("no") + " does not exist"},
    };
    for (const auto& c : cases) {
        const auto r = runCli(c.args);
        EXPECT_NE(r.exitCode, 0) << c.args;
        EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
        EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
        EXPECT_FALSE(fs::exists(path("o.png")));
    }
    EXPECT_NE(runCli("segment").exitCode, 0);
    EXPECT_NE(runCli("frobnicate").exitCode, 0);
}

// Inputs that once crashed the CLI or the daemon (issue 16; tests/data/bad): each is a one-line
// error and a non-zero exit, never an abort or a segfault.
TEST_F(CliTest, RegressionInputsFromTestsDataBadGiveErrorsNotCrashes) {
    const fs::path bad = testing::testDataDir() / "bad";
    const std::string section =
        (testing::sampleSeriesDir() / "641_2002_2568_NM01_s064.png").string();
    fs::create_directories(path("replay"));
    fs::copy_file(section, path("replay") + "/s064.png");
    fs::copy_file(bad / "replay-thickness-string.json", path("replay") + "/replay.json");
    const struct {
        std::string args;
        std::string message;
    } cases[] = {
        {"zones " + section + " -o " + path("o.png") + " --geojson " +
             (bad / "feature-type-number.geojson").string(),
         "GeoJSON feature 0: not an object of type \"Feature\""},
        {"zones " + section + " -o " + path("o.png") + " --geojson " +
             (bad / "nested-100000.geojson").string(),
         "GeoJSON: JSON nests deeper than 64 levels"},
        {"register " + section + " " + section + " --init " +
             (bad / "transform-provenance-number.json").string(),
         "\"provenance\" must be a string"},
        {"register " + section + " " + section + " --init " +
             (bad / "transform-score-string.json").string(),
         "\"score\" must be a finite number"},
        {"zones " + section + " -o " + path("o.png") + " --table " +
             (bad / "zone-table-name-number.json").string() + " --geojson " +
             (bad / "feature-type-number.geojson").string(),
         "zone #0: \"name\" must be a string"},
        {"snap replay:" + path("replay") + " -o " + path("o.png"),
         "default.thickness_um must be a number > 0"},
        {"segment " + (bad / "huge-header.png").string() + " -o " + path("o.png"), "huge-header"},
        // Truncated files: decoders fill the missing part and report success; refused instead.
        {"segment " + (bad / "half-uncompressed.tif").string() + " -o " + path("o.png"),
         "ends at byte 16576, past the end of the file (9728 bytes): the file is truncated"},
        {"segment " + (bad / "strip-offset-past-end.tif").string() + " -o " + path("o.png"),
         "past the end of the file"},
        {"segment " + (bad / "half.jpg").string() + " -o " + path("o.png"),
         "the JPEG data has no end-of-image marker: the file is truncated"},
        // A header declaring gigabytes: refused from the header, before any allocation.
        {"segment " + (bad / "declares-5gb.png").string() + " -o " + path("o.png"),
         "30000x30000 px would decode to 5400000000 bytes"},
        // A tiny image declaring a 4 GiB tile (a fuzzer finding): refused the same way.
        {"segment " + (bad / "huge-tile.tif").string() + " -o " + path("o.png"),
         "tiles of 16x268435456 px would decode to 4294967296 bytes each"},
        // A 12x9 px TIFF declaring 385875977 rows per strip (a fuzzer finding): the same.
        {"segment " + (bad / "huge-strip.tif").string() + " -o " + path("o.png"),
         "strips of 385875977 rows of 12 px would decode to 4630511724 bytes each"},
        // A 309-byte tiled TIFF on which OpenImageIO throws (a fuzzer finding): refused too.
        {"segment " + (bad / "tile-length-error.tif").string() + " -o " + path("o.png"),
         "tile-length-error.tif: image data cannot be decoded"},
    };
    for (const auto& c : cases) {
        const auto r = runCli(c.args);
        EXPECT_TRUE(r.exitCode == 1 || r.exitCode == 2) << c.args << " exit " << r.exitCode;
        EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
        EXPECT_FALSE(fs::exists(path("o.png")));
    }
}

TEST_F(CliTest, ZonesFromGeoJsonWithThePaperTable) {
    const std::string geojson = path("zones.geojson");
    FILE* f = std::fopen(geojson.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(R"({"type": "FeatureCollection", "features": [{"type": "Feature", "geometry":
        {"type": "Polygon", "coordinates": [[[0, 0], [256, 0], [256, 512], [0, 512], [0, 0]]]},
        "properties": {"classification": {"name": "region2"}}}]})",
               f);
    std::fclose(f);
    const auto r =
        runCli("zones " + testing::ihcImagePath().string() + " --geojson " + geojson +
               " --preset table1 -o " + path("z.png") + " --labels-out " + path("l.png"));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    auto zoned = pipeline::readImage(path("z.png"));
    ASSERT_TRUE(zoned);
    ASSERT_EQ(zoned->type(), CV_8UC1);
    double maxLeft = 0;
    cv::minMaxLoc((*zoned)(cv::Rect(0, 0, 256, 512)), nullptr, &maxLeft);
    EXPECT_LE(maxLeft, 63);  // region 2 -> 0..63
    double maxRight = 0;
    cv::minMaxLoc((*zoned)(cv::Rect(256, 0, 256, 512)), nullptr, &maxRight);
    EXPECT_GT(maxRight, 63);  // outside every region: luma unchanged
}

TEST_F(CliTest, RegisterPrintsTheTransformAndWritesWarpedAndOverlay) {
    const auto series = testing::sampleSeriesDir();
    const std::string ref = (series / "641_2002_2568_NM01_s064.png").string();
    const std::string mov = (series / "641_2002_2568_NM01_s069.png").string();
    const auto r = runCli("register " + ref + " " + mov + " --warped " + path("w.png") +
                          " --overlay " + path("o.png") + " --blink-mode checkerboard");
    ASSERT_EQ(r.exitCode, 0) << r.output;
    const auto j = nlohmann::json::parse(r.output.substr(0, r.output.find('\n')));
    EXPECT_EQ(j["model"], "affine");
    EXPECT_EQ(j["provenance"], "automatic");
    EXPECT_EQ(j["matrix"].size(), 2u);
    EXPECT_GT(j["score"].get<double>(), 0.5);
    auto warped = pipeline::readImage(path("w.png"));
    auto refImage = pipeline::readImage(ref);
    ASSERT_TRUE(warped && refImage);
    EXPECT_EQ(warped->size(), refImage->size());
    EXPECT_EQ(pipeline::readImage(path("o.png"))->type(), CV_8UC3);

    // The expert's transform as a start, saved with -o.
    FILE* f = std::fopen(path("init.json").c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fputs(j.dump().c_str(), f);
    std::fclose(f);
    const auto again = runCli("register " + ref + " " + mov + " --init " + path("init.json") +
                              " -o " + path("t.json"));
    ASSERT_EQ(again.exitCode, 0) << again.output;
    EXPECT_TRUE(fs::exists(path("t.json")));

    // Expert correction: the saved transform nudged by 2°, 3 px, re-scored, marked manual.
    const auto manual = runCli("register " + ref + " " + mov + " --init " + path("init.json") +
                               " --manual --nudge-rotate 2 --nudge-tx 3 --flicker " + path("f"));
    ASSERT_EQ(manual.exitCode, 0) << manual.output;
    const auto m = nlohmann::json::parse(manual.output);
    EXPECT_EQ(m["provenance"], "manual");
    EXPECT_NEAR(m["rotation_deg"].get<double>(), j["rotation_deg"].get<double>() + 2, 1e-6);
    EXPECT_NEAR(m["tx"].get<double>(), j["tx"].get<double>() + 3, 1e-6);
    EXPECT_LT(m["score"].get<double>(), j["score"].get<double>());
    EXPECT_TRUE(fs::exists(path("f-reference.png")));
    EXPECT_TRUE(fs::exists(path("f-moving.png")));

    // Elastic: the affine and a displacement field, which the warp and the overlay apply.
    const auto elastic = runCli("register " + ref + " " + mov + " --model elastic -o " +
                                path("e.json") + " --warped " + path("we.png"));
    ASSERT_EQ(elastic.exitCode, 0) << elastic.output;
    std::ifstream elasticFile(path("e.json"));
    const auto e = nlohmann::json::parse(elasticFile);
    ASSERT_TRUE(e.contains("elastic")) << e.dump().substr(0, 200);
    EXPECT_EQ(e["elastic"]["canvas"], nlohmann::json({refImage->cols, refImage->rows}));
    EXPECT_GE(e["score"].get<double>(), j["score"].get<double>() - 0.01);
    auto warpedElastic = pipeline::readImage(path("we.png"));
    ASSERT_TRUE(warpedElastic);
    EXPECT_GT(cv::norm(*warpedElastic, *warped, cv::NORM_L1), 0.0);  // the field moved pixels

    const auto bad = runCli("register " + ref + " " + mov + " --model bspline");
    EXPECT_NE(bad.exitCode, 0);
    EXPECT_NE(bad.output.find("registration: model 'bspline' is unknown (valid: translation, "
                              "rigid, similarity, affine, elastic)"),
              std::string::npos)
        << bad.output;
}

// A QuPath-style GeoJSON of one 200 × 150 px rectangle of zone 2 ("region2").
void writeRectangleOutline(const std::string& file) {
    std::ofstream(file) << R"({"type": "FeatureCollection", "features": [{"type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [[[150, 100], [350, 100], [350, 250],
        [150, 250], [150, 100]]]}, "properties": {"classification": {"name": "region2"}}}]})";
}

// That rectangle given as slice 1's outlines: in the zones channel of every slice from 1 on
// (moved with the sections, in the volume's frame; ±10 % of its area), on slice 0 not at all.
constexpr int kRectangle = 200 * 150;
void expectTheRectangleFromSlice1(const pipeline::Volume& volume) {
    for (int z = 0; z < volume.depth(); ++z) {
        const int zone = cv::countNonZero(volume.labelSlice(z, pipeline::LabelChannel::Zones) == 2);
        if (z == 0) {
            EXPECT_EQ(zone, 0);
        } else {
            EXPECT_NEAR(zone, kRectangle, 0.1 * kRectangle) << "slice " << z;
        }
    }
}

// Purpose: zones over a series offline. Outlines given for slice 1 only reach slices 2 and 3 (by
// the registration) in `build`'s zones channel and in `process`'s zone labels, not slice 0; the
// zoned slices are gray with the zone's gray range; both say where each slice's zones came from.
TEST_F(CliTest, OutlinesOfOneSliceReachTheFollowingOnesInBuildAndProcess) {
    const auto series = testing::sampleSeriesDir();
    std::string inputs;
    for (const char* n : {"054", "059", "064", "069"}) {
        inputs += " " + (series / ("641_2002_2568_NM01_s" + std::string(n) + ".png")).string();
    }
    const std::string geojson = path("s1.geojson");
    writeRectangleOutline(geojson);
    const auto built =
        runCli("build" + inputs +
               " --thickness 50 --pixel-size 4 --reference first --segment "
               "--outlines 1=" +
               geojson + " -o " + path("z.ome.tif") + " --transforms-out " + path("zt.json"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    EXPECT_EQ(nlohmann::json::parse(built.output.substr(built.output.find('{')))["channels"],
              nlohmann::json({"density", "nuclei", "zones"}));
    auto volume = pipeline::readOmeTiff(path("z.ome.tif"));
    ASSERT_TRUE(volume) << volume.error().message();
    expectTheRectangleFromSlice1(*volume);
    std::ifstream transforms(path("zt.json"));
    const auto t = nlohmann::json::parse(transforms);
    EXPECT_EQ(t["slices"][0]["zones_source"], "");
    EXPECT_EQ(t["slices"][1]["zones_source"], "own");
    EXPECT_EQ(t["slices"][3]["zones_source"], "slice 1");
    // Offline renders colour by the file's channels: the zone and the nuclei change the image.
    std::map<std::string, std::string> images;
    for (const char* colour : {"classifier", "labels", "zones"}) {
        const std::string out = path(std::string("render-") + colour + ".png");
        const auto rendered =
            runCli("render " + path("z.ome.tif") + " -o " + out +
                   " --width 96 --height 64 --classifier drebin --colour " + colour);
        ASSERT_EQ(rendered.exitCode, 0) << colour << ": " << rendered.output;
        std::ifstream png(out, std::ios::binary);
        images[colour] = std::string(std::istreambuf_iterator<char>(png), {});
    }
    EXPECT_NE(images["labels"], images["classifier"]);
    EXPECT_NE(images["zones"], images["classifier"]);
    EXPECT_NE(images["zones"], images["labels"]);

    const auto processed = runCli("process" + inputs + " --threshold 120 --outlines 1=" + geojson +
                                  " -o " + path("zp"));
    ASSERT_EQ(processed.exitCode, 0) << processed.output;
    std::ifstream report(path("zp") + "/series.json");
    const auto r = nlohmann::json::parse(report);
    EXPECT_EQ(r["slices"][0]["zones_source"], "");
    EXPECT_EQ(r["slices"][2]["zones_source"], "slice 1");
    for (int k = 0; k < 4; ++k) {
        auto labels = pipeline::readImage(path("zp") + fmt::format("/zones/{:04}.png", k));
        ASSERT_TRUE(labels) << labels.error().message();
        const int zone = cv::countNonZero(*labels == 2);
        if (k == 0) {
            EXPECT_EQ(zone, 0);
        } else {  // each slice's own frame: the rectangle where its tissue carries it
            EXPECT_NEAR(zone, kRectangle, 0.1 * kRectangle) << "slice " << k;
        }
        auto image = pipeline::readImage(path("zp") + fmt::format("/processed/{:04}.png", k));
        ASSERT_TRUE(image);
        EXPECT_EQ(image->channels(), 1) << "zoned slices are gray";
        if (k > 0) {
            double highest = 0;
            cv::minMaxLoc(*image, nullptr, &highest, nullptr, nullptr, *labels == 2);
            EXPECT_LE(highest, 63) << "slice " << k << ": zone 2 is gray 0..63 (Table 1)";
        }
    }
}

// Purpose: `process --outlines` streams the series through the builder: the peak grows by the
// few slices in flight (twice the workers), not by the series (24 sections of 1024² RGB, two
// workers). Example failure: every slice read and prepared before the first is zoned (the old
// code: ~12 MiB more a section, the whole series held about four times over).
TEST_F(CliTest, ProcessWithOutlinesHoldsOnlyTheSlicesInFlight) {
    constexpr int kSections = 24;
    constexpr int kSide = 1024;
    const fs::path one = syntheticRgbSeries("one", 1, kSide, 41);
    const fs::path many = syntheticRgbSeries("many", kSections, kSide, 41);
    const std::string geojson = path("r.geojson");
    writeRectangleOutline(geojson);
    const auto peakMib = [&](const fs::path& series, const std::string& out) {
        const auto run =
            testing::runMeasured({MICROVOL_CLI, "process", series.string(), "--outlines",
                                  "0=" + geojson, "--threads", "2", "-o", path(out)},
                                 {}, path("process.log"));
        EXPECT_EQ(run.exitCode, 0) << testing::fileBytes(path("process.log"));
        return run.peakRssMib;
    };
    const double base = peakMib(one, "one-out");
    const double peak = peakMib(many, "many-out");
    // A slice in flight: its RGB image read and prepared, its mask, the zoned slice (gray,
    // nuclei, zones): ~11 bytes a pixel.
    const double sliceMib = 11.0 * kSide * kSide / (1024.0 * 1024.0);
    const double slicesHeld = (peak - base) / sliceMib;
    RecordProperty("slices_held", std::to_string(slicesHeld));
    std::ifstream report(path("many-out") + "/series.json");
    const auto r = nlohmann::json::parse(report);
    ASSERT_EQ(r["slices"].size(), static_cast<std::size_t>(kSections));
    EXPECT_EQ(r["slices"][0]["zones_source"], "own");
    EXPECT_EQ(r["slices"][kSections - 1]["zones_source"], "slice 0");
    for (int k = 0; k < kSections; k += kSections - 1) {
        auto labels = pipeline::readImage(path("many-out") + fmt::format("/zones/{:04}.png", k));
        ASSERT_TRUE(labels) << labels.error().message();
        EXPECT_GT(cv::countNonZero(*labels == 2), kRectangle / 2) << "slice " << k;
    }
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
    // Four tokens with two workers, and the builder's window of registration images: well
    // under the 23 more sections.
    EXPECT_LT(slicesHeld, 10.0) << "peak " << peak << " MiB, one section " << base << " MiB";
}

// Purpose: --max-memory bounds the slices `process` keeps in flight: with a budget smaller than
// one slice (~16 bytes a pixel by the command's estimate) one slice goes through at a time, said
// on stderr and in the printed JSON (12 sections of 2048² RGB with zones, two workers: four in
// flight by default); the outputs are the same file for file, with zones and without (two in
// flight by default: one a worker); a negative budget is refused, naming the option and the
// rule. The peaks are recorded, not bounded: how many of four tokens hold a slice at once
// depends on the scheduling (423 MiB alone, 379 MiB beside another test; one in flight 343 MiB
// either way), and TBB's token limit is what bounds them. Example failure: the budget ignored
// (four in flight), or a slice's outputs that depend on how many are in flight.
TEST_F(CliTest, ProcessKeepsTheSlicesInFlightWithinMaxMemory) {
    constexpr int kSections = 12;
    constexpr int kSide = 2048;
    // Four sections made and repeated three times over: memory does not depend on content,
    // and a 2048² section takes seconds to make.
    const fs::path series = syntheticRgbSeries("series", 4, kSide, 63);
    for (int k = 4; k < kSections; ++k) {
        fs::copy_file(series / fmt::format("s{:02}.png", k % 4),
                      series / fmt::format("s{:02}.png", k));
    }
    const std::string geojson = path("r.geojson");
    writeRectangleOutline(geojson);
    const auto run = [&](const fs::path& input, const std::string& out,
                         std::vector<std::string> extra) {
        std::vector<std::string> argv{MICROVOL_CLI, "process", input.string(), "--threads",
                                      "2",          "-o",      path(out)};
        argv.insert(argv.end(), extra.begin(), extra.end());
        const auto measured = testing::runMeasured(argv, {}, path(out + ".log"));
        const std::string log = testing::fileBytes(path(out + ".log"));
        EXPECT_EQ(measured.exitCode, 0) << log;
        return std::pair{measured.peakRssMib, log};
    };
    const std::vector<std::string> zones{"--outlines", "0=" + geojson};
    const auto [fullPeak, fullLog] = run(series, "full", zones);
    std::vector<std::string> bounded = zones;
    bounded.insert(bounded.end(), {"--max-memory", "40"});
    const auto [boundedPeak, boundedLog] = run(series, "bounded", bounded);
    EXPECT_NE(fullLog.find(R"("slices_in_flight":4)"), std::string::npos) << fullLog;
    EXPECT_NE(boundedLog.find(R"("slices_in_flight":1)"), std::string::npos) << boundedLog;
    EXPECT_NE(boundedLog.find("1 slice at a time (2 workers)"), std::string::npos) << boundedLog;
    EXPECT_NE(boundedLog.find("the budget (--max-memory) is 40 MiB"), std::string::npos)
        << boundedLog;
    EXPECT_TRUE(testing::sameTree(path("full"), path("bounded")));

    // Without zones (a smaller series: a 1024² slice is ~16 MiB by the estimate).
    const fs::path small = syntheticRgbSeries("small", 4, 1024, 71);
    const auto plainFull = run(small, "plain-full", {});
    const auto plainBounded = run(small, "plain-bounded", {"--max-memory", "10"});
    EXPECT_NE(plainFull.second.find(R"("slices_in_flight":2)"), std::string::npos)
        << plainFull.second;
    EXPECT_NE(plainBounded.second.find(R"("slices_in_flight":1)"), std::string::npos)
        << plainBounded.second;
    EXPECT_TRUE(testing::sameTree(path("plain-full"), path("plain-bounded")));

    const auto negative =
        runCli("process " + series.string() + " --max-memory -1 -o " + path("negative"));
    EXPECT_NE(negative.exitCode, 0);
    EXPECT_NE(negative.output.find("--max-memory must be >= 0 MiB"), std::string::npos)
        << negative.output;
    EXPECT_NE(negative.output.find("got -1"), std::string::npos) << negative.output;

    RecordProperty("peak_mib_4_in_flight", std::to_string(fullPeak));
    RecordProperty("peak_mib_1_in_flight", std::to_string(boundedPeak));
}

// A child of this process's own memory control group (v1, or v2 with the memory controller
// given to children), made for a test and removed with it; empty where none can be made here
// (not root, no writable memory hierarchy).
class MemoryGroup {
  public:
    explicit MemoryGroup(const std::string& name) {
        std::ifstream self("/proc/self/cgroup");
        std::string line;
        while (std::getline(self, line)) {
            const auto first = line.find(':');
            const auto second = line.find(':', first + 1);
            const std::string controllers = line.substr(first + 1, second - first - 1);
            const fs::path group = fs::path(line.substr(second + 1)).relative_path();
            if (controllers == "memory" || controllers.rfind("memory,", 0) == 0) {
                tryMake(fs::path("/sys/fs/cgroup/memory") / group / name, "memory.limit_in_bytes");
            } else if (controllers.empty() && line.rfind("0:", 0) == 0) {
                tryMake(fs::path("/sys/fs/cgroup") / group / name, "memory.max");
            }
        }
    }
    ~MemoryGroup() {
        if (!dir_.empty()) {
            ::rmdir(dir_.c_str());  // empty again once the command run in it has ended
        }
    }
    MemoryGroup(const MemoryGroup&) = delete;
    MemoryGroup& operator=(const MemoryGroup&) = delete;

    bool made() const { return !dir_.empty(); }
    // Sets the group's memory limit; false where the kernel refuses it.
    bool limit(std::uint64_t bytes) const {
        std::ofstream(dir_ / limitFile_) << bytes;
        std::ifstream in(dir_ / limitFile_);
        std::uint64_t read = 0;
        return static_cast<bool>(in >> read) && read == bytes;
    }
    // A shell command that runs `command` in the group.
    std::string inGroup(const std::string& command) const {
        return "sh -c 'echo $$ > " + (dir_ / "cgroup.procs").string() + " && exec " + command + "'";
    }

  private:
    void tryMake(const fs::path& dir, const std::string& limitFile) {
        std::error_code ec;
        if (!dir_.empty() || !fs::is_directory(dir.parent_path(), ec) ||
            !fs::create_directory(dir, ec)) {
            return;
        }
        if (!fs::exists(dir / limitFile, ec)) {  // v2 without the controller for children
            ::rmdir(dir.c_str());
            return;
        }
        dir_ = dir;
        limitFile_ = limitFile;
    }
    fs::path dir_;
    std::string limitFile_;
};

// Purpose: with no --max-memory the budget is a quarter of what the process may take, and a
// control group's limit (a Slurm job's --mem, a unit's MemoryMax) lowers it: in a real memory
// control group of 400 MiB, `process` takes a budget of 100 MiB, so a 2048² section (~64 MiB
// in flight by its estimate) goes through one at a time, not four, and says so. Skipped where no
// control group can be made (not root, or no writable memory hierarchy). Example failure: the
// default taken from the machine's 24 GB (four in flight), which under a job's limit gets the
// command killed.
TEST_F(CliTest, TheDefaultBudgetIsTheControlGroupsLimit) {
    MemoryGroup group(fmt::format("microvol-test-{}", ::getpid()));
    if (!group.made()) {
        GTEST_SKIP() << "no memory control group can be made here (needs root and a writable "
                        "cgroup memory hierarchy)";
    }
    constexpr std::uint64_t kLimit = 400ull << 20;
    ASSERT_TRUE(group.limit(kLimit));
    const fs::path section = syntheticRgbSeries("section", 1, 2048, 29);
    const std::string geojson = path("r.geojson");
    writeRectangleOutline(geojson);
    const auto run = testing::runCommand(
        group.inGroup(std::string(MICROVOL_CLI) + " process " + section.string() +
                      " --outlines 0=" + geojson + " --threads 2 -o " + path("out")));
    ASSERT_EQ(run.exitCode, 0) << run.output;
    EXPECT_NE(run.output.find(R"("slices_in_flight":1)"), std::string::npos) << run.output;
    EXPECT_NE(run.output.find("the budget (--max-memory) is 100 MiB"), std::string::npos)
        << run.output;
    // Outside the group the same command keeps its four in flight (where this machine's
    // budget holds them).
    if (defaultVolumeMemoryBytes() < 4 * (64ull << 20)) {
        return;
    }
    const auto outside = runCli("process " + section.string() + " --outlines 0=" + geojson +
                                " --threads 2 -o " + path("outside"));
    ASSERT_EQ(outside.exitCode, 0) << outside.output;
    EXPECT_NE(outside.output.find(R"("slices_in_flight":4)"), std::string::npos) << outside.output;
}

// Purpose: with outlines a slice that cannot be read stops `process` (zones carry from slice to
// slice): the exit status is non-zero, the error names the file, the slices before it are
// written and none after it. Example failure: the broken slice skipped and its successor zoned
// from the slice before it, or nothing said.
TEST_F(CliTest, ProcessWithOutlinesStopsAtASliceThatCannotBeRead) {
    const auto sample = *pipeline::expandSliceInputs({testing::sampleSeriesDir()});
    const fs::path series = path("series");
    fs::create_directories(series);
    for (int k = 0; k < 5; ++k) {
        const fs::path name = series / fmt::format("s{}.png", k);
        if (k == 2) {
            std::ofstream(name) << "not a png";
        } else {
            fs::copy_file(sample[static_cast<std::size_t>(k)], name);
        }
    }
    const std::string geojson = path("r.geojson");
    writeRectangleOutline(geojson);
    const auto run = runCli("process " + series.string() +
                            " --threshold 120 --outlines 0=" + geojson + " -o " + path("out"));
    EXPECT_NE(run.exitCode, 0);
    EXPECT_NE(run.output.find((series / "s2.png").string()), std::string::npos) << run.output;
    for (int k = 0; k < 5; ++k) {
        EXPECT_EQ(fs::exists(path("out") + fmt::format("/zones/{:04}.png", k)), k < 2)
            << "slice " << k;
    }
}

TEST_F(CliTest, BuildThenRenderASampleSeries) {
    const auto series = testing::sampleSeriesDir();
    std::string inputs;
    for (const char* n : {"054", "059", "064", "069"}) {
        inputs += " " + (series / ("641_2002_2568_NM01_s" + std::string(n) + ".png")).string();
    }
    const auto built = runCli("build" + inputs + " --thickness 50,50,40,60 --pixel-size 4 -o " +
                              path("v.ome.tif") + " --transforms-out " + path("t.json"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    const auto summary = nlohmann::json::parse(built.output.substr(built.output.find('{')));
    EXPECT_EQ(summary["size"], nlohmann::json({512, 335, 4}));
    EXPECT_DOUBLE_EQ(summary["spacing_um"][0].get<double>(), 4.0);
    EXPECT_DOUBLE_EQ(summary["spacing_um"][2].get<double>(), 50.0);
    std::ifstream transforms(path("t.json"));
    const auto t = nlohmann::json::parse(transforms);
    ASSERT_EQ(t["slices"].size(), 4u);
    EXPECT_EQ(t["slices"][2]["thickness_um"], 40.0);
    // Elastic: every slice after the first carries its field, pairwise and in the volume frame.
    const auto elastic = runCli("build" + inputs +
                                " --thickness 50 --pixel-size 4 --register "
                                "elastic --reference first -o " +
                                path("ve.ome.tif") + " --transforms-out " + path("te.json"));
    ASSERT_EQ(elastic.exitCode, 0) << elastic.output;
    std::ifstream elasticTransforms(path("te.json"));
    const auto te = nlohmann::json::parse(elasticTransforms);
    ASSERT_EQ(te["slices"].size(), 4u);
    EXPECT_FALSE(te["slices"][0]["to_reference"].contains("elastic"));
    for (std::size_t k = 1; k < 4; ++k) {
        EXPECT_TRUE(te["slices"][k]["to_previous"].contains("elastic")) << k;
        EXPECT_TRUE(te["slices"][k]["to_reference"].contains("elastic")) << k;
    }

    for (const char* classifier :
         {"density --l-inf 60 --l-sup 230 --l 150 --exp-constant 300 --opacity-scale 0.5",
          "levoy --iso 150", "drebin"}) {
        for (const char* angles :
             {"--azimuth 0", "--azimuth 60 --elevation 20 --projection perspective"}) {
            const auto view =
                runCli("render " + path("v.ome.tif") + " -o " + path("c.png") +
                       " --width 64 --height 48 --classifier " + classifier + " " + angles);
            ASSERT_EQ(view.exitCode, 0) << classifier << " " << angles << "\n" << view.output;
            auto image = pipeline::readImage(path("c.png"));
            ASSERT_TRUE(image);
            double brightest = 0;
            cv::minMaxLoc(image->reshape(1), nullptr, &brightest);
            EXPECT_GT(brightest, 30) << classifier << " " << angles << ": nothing visible";
        }
    }
    const auto rendered = runCli("render " + path("v.ome.tif") + " -o " + path("r.png") +
                                 " --width 96 --height 64 --classifier drebin --azimuth 20 "
                                 "--elevation 30 --repeat 3");
    ASSERT_EQ(rendered.exitCode, 0) << rendered.output;
    const auto timing = nlohmann::json::parse(rendered.output);
    EXPECT_EQ(timing["renders"], 3);
    EXPECT_GT(timing["median_ms"].get<double>(), 0.0);
    EXPECT_GT(timing["samples"].get<std::uint64_t>(), 1000u);
    auto image = pipeline::readImage(path("r.png"));
    ASSERT_TRUE(image);
    EXPECT_EQ(image->size(), cv::Size(96, 64));
    // No classifier parameter: fitted, and reported in the form --classifier-file reads back.
    EXPECT_TRUE(timing["classifier_fitted"].get<bool>());
    EXPECT_EQ(timing["classifier"]["kind"], "drebin");
    {
        std::ofstream file(path("surfaces.json"));
        file << R"({"kind": "levoy", "levoy": {"surfaces": [)"
             << R"({"value": 90, "opacity": 0.9, "width": 2, "colour": [0.7, 0.1, 0.1]},)"
             << R"({"value": 190, "opacity": 0.3, "width": 2, "colour": [0.9, 0.9, 0.8]}]}})";
    }
    const auto surfaces =
        runCli("render " + path("v.ome.tif") + " -o " + path("s.png") +
               " --width 64 --height 48 --classifier-file " + path("surfaces.json"));
    ASSERT_EQ(surfaces.exitCode, 0) << surfaces.output;
    const auto used = nlohmann::json::parse(surfaces.output);
    EXPECT_FALSE(used["classifier_fitted"].get<bool>());
    EXPECT_EQ(used["classifier"]["levoy"]["surfaces"].size(), 2u);
    EXPECT_DOUBLE_EQ(used["classifier"]["levoy"]["surfaces"][1]["value"].get<double>(), 190.0);

    // Offline exports of the built volume: OME-Zarr (its metadata holds the thicknesses) and a
    // surface mesh of the tissue.
    const auto zarr =
        runCli("export " + path("v.ome.tif") + " -o " + path("v.ome.zarr") + " --chunk 128");
    ASSERT_EQ(zarr.exitCode, 0) << zarr.output;
    EXPECT_EQ(nlohmann::json::parse(zarr.output)["slices"], 4);
    std::ifstream attributes(path("v.ome.zarr") + "/.zattrs");
    EXPECT_EQ(nlohmann::json::parse(attributes)["microvol"]["thicknesses_um"],
              nlohmann::json({50.0, 50.0, 40.0, 60.0}));
    const auto mesh = runCli("export " + path("v.ome.tif") + " -o " + path("v.ply") + " --iso 200");
    ASSERT_EQ(mesh.exitCode, 0) << mesh.output;
    EXPECT_GT(nlohmann::json::parse(mesh.output)["triangles"].get<std::uint64_t>(), 100u);
    // Nuclei: segmented while building, kept as the volume's nuclei channel, meshed from it.
    const auto segmented = runCli("build" + inputs +
                                  " --thickness 50,50,40,60 --pixel-size 4 "
                                  "--segment -o " +
                                  path("s.ome.tif"));
    ASSERT_EQ(segmented.exitCode, 0) << segmented.output;
    // RGB sections: their (merged) colours are channels too.
    EXPECT_EQ(nlohmann::json::parse(segmented.output)["channels"],
              nlohmann::json({"density", "red", "green", "blue", "nuclei"}));
    const auto nuclei =
        runCli("export " + path("s.ome.tif") + " --source labels -o " + path("n.stl"));
    ASSERT_EQ(nuclei.exitCode, 0) << nuclei.output;
    EXPECT_GT(nlohmann::json::parse(nuclei.output)["triangles"].get<std::uint64_t>(), 100u);

    const struct {
        std::string args;
        std::string message;
    } bad[] = {
        {"export " + path("v.ome.tif") + " -o " + path("x.obj"), "cannot tell the format from"},
        {"export " + path("v.ome.tif") + " -o " + path("x.ply") + " --iso 300",
         "mesh: iso level must be within [0, 255], got 300"},
        {"export " + path("v.ome.tif") + " -o " + path("x.ply") + " --source labels",
         "the volume has no nuclei channel"},
        {"export " + path("v.ome.tif") + " -o " + path("x.ply") + " --source zones",
         "the volume has no zones channel"},
        {"render " + path("v.ome.tif") + " -o " + path("x.png") + " --colour zones",
         "colour 'zones' needs the volume's zones channel"},
        {"build" + inputs + " --thickness 50 --pixel-size 4 -o " + path("x.ome.tif") +
             " --outlines 9=" + path("none.geojson"),
         "slice 9 is not in the series (0..3)"},
        {"build" + inputs + " --thickness 50 --pixel-size 4 -o " + path("x.ome.tif") +
             " --outlines one",
         "must be INDEX=FILE"},
        {"export " + path("v.ome.tif") + " -o " + path("x.ome.zarr") + " --live",
         "--live needs --session"},
        {"build" + inputs + " --thickness -5 --pixel-size 4 -o " + path("x.ome.tif"),
         "slice 0: thickness must be > 0 µm"},
        {"build" + inputs + " --thickness 5,5 --pixel-size 4 -o " + path("x.ome.tif"),
         "4 slices, 2 thicknesses"},
        {"build" + inputs + " --thickness 5 --pixel-size 0 -o " + path("x.ome.tif"),
         "pixel size must be > 0"},
        {"build" + inputs + " --thickness 5 --pixel-size 4 -o " + path("x.png"),
         "-o " + path("x.png") +
             ": a volume is written as OME-TIFF (a name ending in .ome.tif) "
             "or as an OME-Zarr store (.ome.zarr)"},
        {"build" + inputs + " --thickness 5 --pixel-size 4 -o " + path("x.ply"),
         "`microvol export VOLUME -o NAME.ply|.stl` makes a mesh of it"},
        {"render " + path("v.ome.tif") + " -o " + path("x.png") + " --classifier mip",
         "render: classifier 'mip' is unknown"},
        {"render " + path("v.ome.tif") + " -o " + path("x.png") + " --width 0",
         "image size must be within 1..8192"},
        {"render " + path("absent.ome.tif") + " -o " + path("x.png"), "no such volume file"},
        {"render " + path("v.ome.tif") + " -o " + path("x.png") + " --classifier-file " +
             path("surfaces.json") + " --iso 100",
         "give --classifier-file or --classifier and its options, not both"},
        {"render " + path("v.ome.tif") + " -o " + path("x.png") + " --classifier-file " +
             path("absent.json"),
         "cannot open"},
    };
    for (const auto& c : bad) {
        const auto r = runCli(c.args);
        EXPECT_NE(r.exitCode, 0) << c.args;
        EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
    }
    EXPECT_FALSE(fs::exists(path("x.ome.tif")));
    EXPECT_FALSE(fs::exists(path("x.png")));
    EXPECT_FALSE(fs::exists(path("x.ply")));
    EXPECT_FALSE(fs::exists(path("x.ome.zarr")));
}

// Purpose: `slide` describes a whole-slide file; whole-slide files (vips pyramids scanned at
// 0.5 µm/px) go into `build` at its
// --pixel-size and into `process` at their finest level that fits, and a pixel size finer than
// the scan is an error naming the slide. Example failure: a slide's pyramid levels taken as a
// series, or a volume at the scan's resolution whatever --pixel-size says.
TEST_F(CliTest, BuildAndProcessReadWholeSlides) {
    if (!testing::haveVips()) {
        GTEST_SKIP() << "vips (Debian's libvips-tools, installed by scripts/setup.sh) is missing";
    }
    const cv::Mat source = testing::slideSource();
    ASSERT_TRUE(pipeline::writeImage(path("source.png"), source));
    cv::Mat flipped;
    cv::flip(source, flipped, 1);
    ASSERT_TRUE(pipeline::writeImage(path("flipped.png"), flipped));
    for (const auto& [from, to] : {std::pair{"source.png", "s1.tif"}, {"flipped.png", "s2.tif"}}) {
        const auto made = testing::makeVipsPyramid(path(from), path(to), 0.5);
        ASSERT_EQ(made.exitCode, 0) << made.output;
    }
    const auto described = runCli("slide " + path("s1.tif"));
    ASSERT_EQ(described.exitCode, 0) << described.output;
    const auto info = nlohmann::json::parse(described.output);
    EXPECT_EQ(info["vendor"], "generic-tiff");
    EXPECT_EQ(info["pixel_size_um"], nlohmann::json({0.5, 0.5}));
    EXPECT_EQ(info["levels"].size(), 4u);
    EXPECT_EQ(info["levels"][1]["pixel_size_um"], nlohmann::json({1.0, 1.0}));
    EXPECT_EQ(info["finest_pixel_size_um"], 0.5);  // the whole scan fits
    EXPECT_TRUE(info["objective"].is_null());
    const auto notSlide = runCli("slide " + path("source.png"));
    EXPECT_NE(notSlide.exitCode, 0);
    EXPECT_NE(notSlide.output.find("not a whole-slide image"), std::string::npos)
        << notSlide.output;

    const std::string slides = " " + path("s1.tif") + " " + path("s2.tif");
    const auto built = runCli(
        "build" + slides + " --thickness 5 --pixel-size 1 --register none -o " + path("v.ome.tif"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    const auto summary = nlohmann::json::parse(built.output.substr(built.output.find('{')));
    EXPECT_EQ(summary["size"], nlohmann::json({1024, 1024, 2}));
    EXPECT_DOUBLE_EQ(summary["spacing_um"][0].get<double>(), 1.0);

    const auto processed = runCli("process" + slides + " -o " + path("out"));
    ASSERT_EQ(processed.exitCode, 0) << processed.output;
    std::ifstream report(path("out/series.json"));
    const auto series = nlohmann::json::parse(report);
    EXPECT_EQ(series["slices"][1]["pixel_size_um"], 0.5);
    auto image = pipeline::readImage(path("out/processed/0001.png"));
    ASSERT_TRUE(image) << image.error().message();
    EXPECT_EQ(image->size(), cv::Size(2048, 2048));

    const auto finer =
        runCli("build" + slides + " --thickness 5 --pixel-size 0.25 -o " + path("fine.ome.tif"));
    EXPECT_NE(finer.exitCode, 0);
    EXPECT_NE(finer.output.find("s1.tif: scanned at 0.5 µm/px, it cannot be read at 0.25 µm/px"),
              std::string::npos)
        << finer.output;
}

// The density and nuclei of two volumes, voxel for voxel.
void expectSameDensityAndNuclei(const pipeline::Volume& a, const pipeline::Volume& b,
                                const std::string& what) {
    ASSERT_EQ(a.depth(), b.depth()) << what;
    for (int z = 0; z < a.depth(); ++z) {
        EXPECT_EQ(cv::norm(a.slice(z), b.slice(z), cv::NORM_INF), 0) << what << ", slice " << z;
        EXPECT_EQ(cv::norm(a.labelSlice(z, pipeline::LabelChannel::Nuclei),
                           b.labelSlice(z, pipeline::LabelChannel::Nuclei), cv::NORM_INF),
                  0)
            << what << ", slice " << z;
    }
}

// Purpose: `batch` runs build as tasks (here, without a cluster) into the OME-Zarr store that
// `build -o` writes, byte for byte, or into an OME-TIFF of the same volume; a task that failed
// (a truncated section) is the only one a rerun of the same command does again; a name that is
// not a volume's is refused before any task. Example failure: a batch whose slices are
// registered or stacked differently from build, a rerun that redoes finished tasks, or an
// OME-TIFF stack task never seen as done.
TEST_F(CliTest, ABatchWritesTheBuildsStoreAndARerunRedoesOnlyWhatFailed) {
    const fs::path series = sampleSeries(6);
    for (const char* dir : {"b", "t"}) {
        fs::create_directories(path(dir));
    }
    const std::string args =
        " " + series.string() + " --thickness 50,40,50,60,50,50 --pixel-size 4 --segment";
    const auto built = runCli("build" + args + " -o " + path("b/vol.ome.zarr"));
    ASSERT_EQ(built.exitCode, 0) << built.output;

    const fs::path victim = pipeline::expandSliceInputs({series})->at(2);
    const std::string whole = testing::fileBytes(victim);
    std::ofstream(victim, std::ios::binary | std::ios::trunc) << whole.substr(0, whole.size() / 2);
    const std::string batch =
        "batch" + args + " -o " + path("t/vol.ome.zarr") + " --work " + path("w");
    const auto failed = runCli(batch);
    EXPECT_NE(failed.exitCode, 0);
    EXPECT_NE(failed.output.find(victim.filename().string()), std::string::npos) << failed.output;
    for (int k = 0; k < 6; ++k) {
        EXPECT_EQ(fs::exists(fmt::format("{}/slices/{:04}.tif", path("w"), k)), k != 2) << k;
    }
    const auto finished = fs::last_write_time(path("w") + "/slices/0000.tif");

    std::ofstream(victim, std::ios::binary | std::ios::trunc) << whole;
    const auto rerun = runCli(batch);
    ASSERT_EQ(rerun.exitCode, 0) << rerun.output;
    // The report is the last line (review notes of the stack task, if any, come before it).
    const auto report = nlohmann::json::parse(
        rerun.output.substr(rerun.output.rfind('\n', rerun.output.size() - 2) + 1));
    EXPECT_EQ(report["tasks_to_run"], nlohmann::json({{"chain", 1}, {"pairs", 5}, {"stack", 1}}));
    EXPECT_EQ(fs::last_write_time(path("w") + "/slices/0000.tif"), finished);
    EXPECT_TRUE(testing::sameTree(path("b/vol.ome.zarr"), path("t/vol.ome.zarr")));
    const auto again = runCli(batch);
    ASSERT_EQ(again.exitCode, 0) << again.output;
    EXPECT_EQ(nlohmann::json::parse(again.output)["tasks_to_run"],
              nlohmann::json({{"chain", 0}, {"pairs", 0}, {"stack", 0}}));

    const auto other = runCli("batch" + args + " --median 5 -o " + path("t/vol.ome.zarr") +
                              " --work " + path("w"));
    EXPECT_NE(other.exitCode, 0);
    EXPECT_NE(other.output.find("holds the plan of a batch with other arguments"),
              std::string::npos)
        << other.output;
    // To an OME-TIFF: the store's volume, voxel for voxel; done once the file is there.
    const std::string toTiff =
        "batch" + args + " -o " + path("v.ome.tif") + " --work " + path("w2");
    const auto tiff = runCli(toTiff);
    ASSERT_EQ(tiff.exitCode, 0) << tiff.output;
    auto tiffVolume = pipeline::readOmeTiff(path("v.ome.tif"));
    ASSERT_TRUE(tiffVolume) << tiffVolume.error().message();
    auto store = pipeline::OmeZarrReader::open(path("b/vol.ome.zarr"));
    ASSERT_TRUE(store) << store.error().message();
    auto storeVolume = store->readLevel(0);
    ASSERT_TRUE(storeVolume) << storeVolume.error().message();
    expectSameDensityAndNuclei(*tiffVolume, *storeVolume, "the batch's OME-TIFF");
    const auto tiffAgain = runCli(toTiff);
    ASSERT_EQ(tiffAgain.exitCode, 0) << tiffAgain.output;
    EXPECT_EQ(nlohmann::json::parse(tiffAgain.output)["tasks_to_run"]["stack"], 0);
    const auto png = runCli("batch" + args + " -o " + path("v.png") + " --work " + path("w3"));
    EXPECT_NE(png.exitCode, 0);
    EXPECT_NE(png.output.find("a volume is written as OME-TIFF"), std::string::npos) << png.output;
    EXPECT_FALSE(fs::exists(path("w3") + "/plan.json"));
    const auto sbatchHere = runCli(batch + " --stack-sbatch=--cpus-per-task=4");
    EXPECT_NE(sbatchHere.exitCode, 0);
    EXPECT_NE(sbatchHere.output.find("--sbatch and --stack-sbatch are options for Slurm's jobs: "
                                     "give --slurm as well"),
              std::string::npos)
        << sbatchHere.output;
}

// Purpose: the batch's store equals build's for other registrations (none; elastic, whose
// fields the stack task makes) and for 16-bit gray sections (synthetic, with nuclei). Example
// failure: a batch that registers pairs with the elastic step build leaves to the solve, or
// that stacks 16-bit slices as 8-bit.
TEST_F(CliTest, ABatchMatchesBuildForEachRegistrationAndSixteenBitSections) {
    const auto sample = *pipeline::expandSliceInputs({testing::sampleSeriesDir()});
    const fs::path rgb = path("rgb");
    const fs::path gray = path("gray");
    fs::create_directories(rgb);
    fs::create_directories(gray);
    for (std::size_t k = 0; k < 4; ++k) {
        fs::copy_file(sample[k], rgb / sample[k].filename());
        testing::SyntheticOptions options;
        options.width = 640;
        options.height = 512;
        options.format = PixelFormat::Mono16;
        options.seed = k + 7;
        ASSERT_TRUE(pipeline::writeImage(gray / fmt::format("s{}.png", k),
                                         testing::makeSyntheticSection(options).image));
    }
    int run = 0;
    for (const auto& [series, options] : {std::pair{rgb, "--register none"},
                                          {rgb, "--register elastic --reference first"},
                                          {gray, "--segment --register rigid"}}) {
        const std::string dir = path(fmt::format("run{}", run++));
        fs::create_directories(dir + "/b");
        fs::create_directories(dir + "/t");
        const std::string args =
            " " + series.string() + " --thickness 5 --pixel-size 1 " + options + " -o " + dir;
        const auto built = runCli("build" + args + "/b/v.ome.zarr");
        ASSERT_EQ(built.exitCode, 0) << options << ": " << built.output;
        const auto batch = runCli("batch" + args + "/t/v.ome.zarr --work " + dir + "/w");
        ASSERT_EQ(batch.exitCode, 0) << options << ": " << batch.output;
        EXPECT_TRUE(testing::sameTree(dir + "/b/v.ome.zarr", dir + "/t/v.ome.zarr")) << options;
    }
}

// Purpose: zones through a batch. Outlines of slice 1 reach the later slices by the series
// builder's rule in the stack task, and the store equals build's with the same outlines, zones
// channel included; an outline whose file is missing is refused with the plan, before any task
// runs. Example failure: a batch that carries zones by the final transforms instead of the ones
// build carries them by, that finishes slices without them, or that runs the chain tasks first.
TEST_F(CliTest, ABatchWithOutlinesWritesTheBuildsZones) {
    const fs::path series = sampleSeries(5);
    const std::string geojson = path("s1.geojson");
    writeRectangleOutline(geojson);
    for (const char* dir : {"b", "t"}) {
        fs::create_directories(path(dir));
    }
    const std::string args =
        " " + series.string() + " --thickness 50 --pixel-size 4 --segment --outlines 1=" + geojson;
    const auto built = runCli("build" + args + " -o " + path("b/v.ome.zarr") +
                              " --transforms-out " + path("b/t.json"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    const auto batch = runCli("batch" + args + " -o " + path("t/v.ome.zarr") + " --work " +
                              path("w") + " --transforms-out " + path("t/t.json"));
    ASSERT_EQ(batch.exitCode, 0) << batch.output;
    EXPECT_TRUE(testing::sameTree(path("b/v.ome.zarr"), path("t/v.ome.zarr")));
    // The same report of the transforms and of where each slice's zones came from.
    ASSERT_TRUE(fs::exists(path("t/t.json"))) << "--transforms-out is not ignored";
    const auto report = nlohmann::json::parse(testing::fileBytes(path("t/t.json")));
    EXPECT_EQ(report, nlohmann::json::parse(testing::fileBytes(path("b/t.json"))));
    EXPECT_EQ(report["slices"][3]["zones_source"], "slice 1");
    // The zones are there: the rectangle on slices 1..4 (carried), none on slice 0.
    auto store = pipeline::OmeZarrReader::open(path("t/v.ome.zarr"));
    ASSERT_TRUE(store) << store.error().message();
    auto volume = store->readLevel(0);
    ASSERT_TRUE(volume) << volume.error().message();
    ASSERT_TRUE(volume->hasLabels(pipeline::LabelChannel::Zones));
    expectTheRectangleFromSlice1(*volume);

    const auto missing =
        runCli("batch " + series.string() + " --thickness 50 --pixel-size 4 --outlines 2=" +
               path("absent.geojson") + " -o " + path("t/x.ome.zarr") + " --work " + path("w2"));
    EXPECT_NE(missing.exitCode, 0);
    EXPECT_NE(missing.output.find(path("absent.geojson") + ": no such zones file"),
              std::string::npos)
        << missing.output;
    EXPECT_FALSE(fs::exists(path("w2/slices/0000.tif")));
}

// Purpose: an OME-Zarr store (what build -o *.zarr and batch write) is read by render and export
// at one pyramid level: level 0 renders the very image of the same build's OME-TIFF, a memory
// budget below level 0 picks level 1 and says so, and an export of level 1 is the level's grid.
// Example failure: a store read with its samples or labels misplaced, a budget ignored, a level
// exported with the full level's spacing.
TEST_F(CliTest, RenderAndExportReadAStoreLevelByLevel) {
    const fs::path series = sampleSeries(5);
    const std::string args = " " + series.string() +
                             " --thickness 50,40,50,60,50 --pixel-size 4 "
                             "--segment -o ";
    for (const char* out : {"v.ome.tif", "v.ome.zarr"}) {
        const auto built = runCli("build" + args + path(out));
        ASSERT_EQ(built.exitCode, 0) << built.output;
    }
    const std::string view = " --width 80 --height 64 --elevation 20 --colour labels -o ";
    const auto tiff = runCli("render " + path("v.ome.tif") + view + path("tiff.png"));
    ASSERT_EQ(tiff.exitCode, 0) << tiff.output;
    const auto zarr = runCli("render " + path("v.ome.zarr") + view + path("zarr.png"));
    ASSERT_EQ(zarr.exitCode, 0) << zarr.output;
    const auto report = nlohmann::json::parse(zarr.output);
    EXPECT_EQ(report["volume_level"], 0);
    EXPECT_EQ(report["volume_levels"], 2);  // 512×335 → 256×167, within one 256 chunk
    EXPECT_EQ(report["volume_size"], nlohmann::json({512, 335, 5}));
    const cv::Mat fromTiff = *pipeline::readImage(path("tiff.png"));
    EXPECT_EQ(cv::norm(fromTiff, *pipeline::readImage(path("zarr.png")), cv::NORM_INF), 0);

    // Level 0 takes 512·335·5·2 bytes (density and nuclei), 1.6 MiB.
    const auto budget =
        runCli("render " + path("v.ome.zarr") + " --max-memory 1" + view + path("small.png"));
    ASSERT_EQ(budget.exitCode, 0) << budget.output;
    const auto small = nlohmann::json::parse(budget.output);
    EXPECT_EQ(small["volume_level"], 1);
    EXPECT_EQ(small["volume_size"], nlohmann::json({256, 167, 5}));
    EXPECT_EQ(small["volume_spacing_um"], nlohmann::json({8.0, 8.0, 50.0}));
    EXPECT_GT(cv::norm(fromTiff, *pipeline::readImage(path("small.png")), cv::NORM_INF), 0);
    const auto tooSmall =
        runCli("render " + path("v.ome.zarr") + " --max-memory 0.1" + view + path("x.png"));
    EXPECT_NE(tooSmall.exitCode, 0);
    EXPECT_NE(tooSmall.output.find("even its coarsest level (1, 256x167x5) needs 0.408 MiB; "
                                   "there is room for 0.1 MiB"),
              std::string::npos)
        << tooSmall.output;
    EXPECT_FALSE(fs::exists(path("x.png")));

    const auto exported =
        runCli("export " + path("v.ome.zarr") + " --level 1 -o " + path("level1.ome.tif"));
    ASSERT_EQ(exported.exitCode, 0) << exported.output;
    auto level1 = pipeline::readOmeTiff(path("level1.ome.tif"));
    ASSERT_TRUE(level1) << level1.error().message();
    EXPECT_EQ(level1->width(), 256);
    EXPECT_EQ(level1->height(), 167);
    EXPECT_DOUBLE_EQ(level1->spacingXUm(), 8.0);
    EXPECT_EQ(level1->thicknessesUm(), (std::vector<double>{50, 40, 50, 60, 50}));
    EXPECT_TRUE(level1->hasLabels(pipeline::LabelChannel::Nuclei));
    const auto beyond =
        runCli("export " + path("v.ome.zarr") + " --level 2 -o " + path("level2.ome.tif"));
    EXPECT_NE(beyond.exitCode, 0);
    EXPECT_NE(beyond.output.find("has levels 0..1, not 2"), std::string::npos) << beyond.output;
    const auto tiffLevel =
        runCli("render " + path("v.ome.tif") + " --level 1" + view + path("y.png"));
    EXPECT_NE(tiffLevel.exitCode, 0);
    EXPECT_NE(tiffLevel.output.find("an OME-TIFF has one resolution"), std::string::npos)
        << tiffLevel.output;
}

// Purpose: `build` holds one copy of the series at its peak, writing OME-Zarr or OME-TIFF: each
// processed slice is let go once it is placed, so the slices and the placed volume are never
// held side by side. Measured as the growth of the peak resident memory from 1 to 8 sections
// of 1536² RGB with --segment (the libraries' share cancels out): ~5 bytes a pixel for each
// section more (placed: density, colour, nuclei), where holding both took ~10. Example failure:
// a build that assembles the volume while its series builder still holds every slice.
TEST_F(CliTest, BuildHoldsOneCopyOfTheSeriesAtItsPeak) {
    constexpr int kSections = 8;
    constexpr int kSide = 1536;  // the sections' bytes well above the run-to-run noise
    const fs::path one = syntheticRgbSeries("one", 1, kSide, 21);
    const fs::path eight = syntheticRgbSeries("eight", kSections, kSide, 21);
    const double mibPerBytePerPixel = kSide * kSide / (1024.0 * 1024.0);
    for (const std::string extension : {".ome.zarr", ".ome.tif"}) {
        const double base = buildPeakMib(one, {}, "one" + extension);
        const double peak = buildPeakMib(eight, {}, "eight" + extension);
        const double perSection = (peak - base) / (kSections - 1) / mibPerBytePerPixel;
        RecordProperty("bytes_per_pixel_per_section" + extension, std::to_string(perSection));
        if (testing::kAddressSanitizer) {
            continue;  // after the runs' own checks: the bound is the release build's
        }
        EXPECT_LT(perSection, 7.0)
            << extension << ": peak " << peak << " MiB, one section " << base << " MiB";
    }
    // Both outputs hold the same placed slices: the store's density and nuclei are the
    // OME-TIFF's, voxel for voxel.
    auto store = pipeline::OmeZarrReader::open(path("eight.ome.zarr"));
    ASSERT_TRUE(store) << store.error().message();
    auto zarr = store->readLevel(0);
    ASSERT_TRUE(zarr) << zarr.error().message();
    auto tiff = pipeline::readOmeTiff(path("eight.ome.tif"));
    ASSERT_TRUE(tiff) << tiff.error().message();
    ASSERT_EQ(zarr->depth(), kSections);
    EXPECT_TRUE(tiff->hasColour());
    ASSERT_TRUE(zarr->hasLabels(pipeline::LabelChannel::Nuclei));
    expectSameDensityAndNuclei(*zarr, *tiff, "OME-Zarr and OME-TIFF");
    for (int z = 0; z < kSections; ++z) {
        EXPECT_GT(cv::countNonZero(tiff->labelSlice(z, pipeline::LabelChannel::Nuclei)), 100)
            << "slice " << z << ": nuclei were kept";
    }
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
}

// Purpose: `build` places and writes each slice as soon as it and the reference slice have left
// the stack solve's window, and that is the volume placed once the whole series is registered
// (the batch's stack task, which places after the solve): 14 of the bundled sections, more than
// the window, for --reference first and middle, to OME-Zarr (the batch's store, byte for byte)
// and OME-TIFF (the same density and nuclei). With --reference first only the window is held,
// whichever slice is the reference (first, middle, last: the slices before it wait on disk), for
// either output: the peak grows by the window's sections, not the series'. Example failure: a
// slice placed while the solve can still move it, or a build that holds the slices before the
// reference (or every section) in memory.
TEST_F(CliTest, ABuildIsWrittenAsItsSlicesSettle) {
    const fs::path series = sampleSeries(14);
    for (const std::string reference : {"first", "middle"}) {
        // The same store name in two folders: the name is in the store's metadata.
        const std::string built = path(reference + "/built");
        const std::string batched = path(reference + "/batched");
        fs::create_directories(built);
        fs::create_directories(batched);
        const std::string args = " " + series.string() +
                                 " --thickness 50 --pixel-size 4 --segment --reference " +
                                 reference + " -o ";
        const auto zarr = runCli("build" + args + built + "/v.ome.zarr");
        ASSERT_EQ(zarr.exitCode, 0) << zarr.output;
        // The OME-TIFF's slices wait in a directory of their own (--spill-dir), the store's
        // beside it: the same volume either way.
        const std::string spillDir = path(reference + "/spill");
        fs::create_directories(spillDir);
        const auto tiff = runCli("build" + args + built + "/v.ome.tif --spill-dir " + spillDir);
        ASSERT_EQ(tiff.exitCode, 0) << tiff.output;
        const auto batch =
            runCli("batch" + args + batched + "/v.ome.zarr --work " + path(reference + "/work"));
        ASSERT_EQ(batch.exitCode, 0) << batch.output;
        EXPECT_TRUE(testing::sameTree(built + "/v.ome.zarr", batched + "/v.ome.zarr")) << reference;
        auto store = pipeline::OmeZarrReader::open(batched + "/v.ome.zarr");
        ASSERT_TRUE(store) << store.error().message();
        auto placedAtTheEnd = store->readLevel(0);
        ASSERT_TRUE(placedAtTheEnd) << placedAtTheEnd.error().message();
        auto streamed = pipeline::readOmeTiff(built + "/v.ome.tif");
        ASSERT_TRUE(streamed) << streamed.error().message();
        expectSameDensityAndNuclei(*streamed, *placedAtTheEnd, reference);
    }

    // Memory: 1 and 24 synthetic sections of 1024² RGB, each reference.
    constexpr int kSections = 24;
    constexpr int kSide = 1024;
    const fs::path one = syntheticRgbSeries("one", 1, kSide, 41);
    const fs::path many = syntheticRgbSeries("many", kSections, kSide, 41);
    // A section held unplaced: its image and nuclei mask, 4 bytes a pixel.
    const double sectionMib = 4.0 * kSide * kSide / (1024.0 * 1024.0);
    for (const auto& [reference, extension] : std::vector<std::pair<std::string, std::string>>{
             {"first", ".ome.zarr"},
             {"first", ".ome.tif"},
             {"middle", ".ome.zarr"},
             {"middle", ".ome.tif"},
             {std::to_string(kSections - 1), ".ome.tif"}}) {
        const double base = buildPeakMib(one, {"--reference", "first"}, "one" + extension);
        const double peak = buildPeakMib(many, {"--reference", reference}, "many" + extension);
        const double sectionsHeld = (peak - base) / sectionMib;
        RecordProperty("sections_held_" + reference + extension, std::to_string(sectionsHeld));
        if (testing::kAddressSanitizer) {
            continue;  // after the runs' own checks: the bound is the release build's
        }
        // The window (8) and the newest, a placed slice and the writer's: well under the 23 more
        // (middle: the 12 before it held in memory would pass the bound).
        EXPECT_LT(sectionsHeld, 16.0) << "--reference " << reference << extension << ": peak "
                                      << peak << " MiB, one section " << base << " MiB";
        // Nothing is left beside the output: the spill is an unnamed file.
        for (const auto& entry : fs::directory_iterator(scratch_.path())) {
            EXPECT_EQ(entry.path().filename().string().find("spill"), std::string::npos)
                << entry.path();
        }
    }
    auto store = pipeline::OmeZarrReader::open(path("many.ome.zarr"));
    ASSERT_TRUE(store) << store.error().message();
    EXPECT_EQ(store->depth(), kSections);
    auto tiff = pipeline::readOmeTiff(path("many.ome.tif"));
    ASSERT_TRUE(tiff) << tiff.error().message();
    EXPECT_EQ(tiff->depth(), kSections);
    EXPECT_TRUE(tiff->hasColour());
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
}

// Purpose: the slices that wait for the reference slice go where --spill-dir says, and a
// directory that cannot take them fails the build before any section is read, naming the
// directory and the option, with nothing written; a build whose reference is the first slice
// sets nothing aside and does not need the directory. Example failure: --spill-dir ignored
// (the build succeeds beside its output), or the spill made only when the first slice settles,
// after minutes of work.
TEST_F(CliTest, BuildSetsSlicesAsideWhereSpillDirSays) {
    if (!fs::is_directory("/proc/self")) {
        GTEST_SKIP() << "no /proc here: it is the directory no file can be made in";
    }
    const fs::path series = sampleSeries(14);
    const std::string common = " " + series.string() + " --thickness 50 --pixel-size 4";
    const std::string args = common + " --spill-dir /proc -o ";
    // A first section that cannot be read: its error would come first if sections were read.
    const std::string unreadable = path("0000-unreadable.png");
    std::ofstream(unreadable) << "not a PNG";
    const auto refused = runCli("build " + unreadable + args + path("middle.ome.zarr"));
    EXPECT_NE(refused.exitCode, 0);
    EXPECT_EQ(refused.output.find("0000-unreadable"), std::string::npos) << refused.output;
    EXPECT_NE(refused.output.find("/proc: cannot make a file to set slices aside in"),
              std::string::npos)
        << refused.output;
    EXPECT_NE(refused.output.find("--spill-dir names another directory"), std::string::npos)
        << refused.output;
    EXPECT_FALSE(fs::exists(path("middle.ome.zarr")));

    const auto first = runCli("build" + args + path("first.ome.zarr") + " --reference first");
    ASSERT_EQ(first.exitCode, 0) << first.output;
    EXPECT_TRUE(fs::exists(path("first.ome.zarr")));

    const auto missing =
        runCli("build" + common + " --spill-dir " + path("absent") + " -o " + path("x.ome.zarr"));
    EXPECT_NE(missing.exitCode, 0);
    EXPECT_NE(missing.output.find("--spill-dir"), std::string::npos) << missing.output;
    EXPECT_NE(missing.output.find(path("absent")), std::string::npos) << missing.output;
}

// Purpose: `export` converts an OME-Zarr store or an OME-TIFF to OME-TIFF or OME-Zarr a section
// at a time, a store at full resolution by default, holding one section, not the volume: the
// same voxels, labels and thicknesses as the input; the peak does not grow with the depth (1 and
// 40 sections of 1024² with nuclei: the volume whole is 80 MiB); --max-memory, which only bounds
// a volume read whole, is refused with the reason. Example failure: an export that reads the
// volume whole (the peak grows by it), or that picks a coarser level where full resolution fits.
TEST_F(CliTest, AVolumeFileIsExportedASectionAtATime) {
    constexpr int kSide = 1024;
    const auto writeStore = [&](const std::string& name, int depth) {
        const pipeline::ZarrVolumeShape shape{
            kSide, kSide, 8, 0.5, 0.5, depth, {pipeline::LabelChannel::Nuclei}};
        cv::RNG rng(static_cast<std::uint64_t>(depth));
        ASSERT_TRUE(
            pipeline::writeOmeZarr(path(name), shape, [&](int z) -> Result<pipeline::ZarrSection> {
                pipeline::ZarrSection section{cv::Mat(kSide, kSide, CV_8UC1), 4.0 + z % 3, {}};
                rng.fill(section.density, cv::RNG::UNIFORM, 0, 256);
                cv::Mat nuclei(kSide, kSide, CV_8UC1);
                rng.fill(nuclei, cv::RNG::UNIFORM, 0, 2);
                section.labels[0] = nuclei * 255;
                return section;
            }));
    };
    writeStore("one.ome.zarr", 1);
    writeStore("many.ome.zarr", 40);
    const auto exportPeakMib = [&](const std::string& store, const std::string& output) {
        const auto run = testing::runMeasured(
            {MICROVOL_CLI, "export", path(store), "-o", path(output)}, {}, path("export.log"));
        EXPECT_EQ(run.exitCode, 0) << testing::fileBytes(path("export.log"));
        return run.peakRssMib;
    };
    const double base = exportPeakMib("one.ome.zarr", "one.ome.tif");
    const double peak = exportPeakMib("many.ome.zarr", "many.ome.tif");
    const std::string report = testing::fileBytes(path("export.log"));
    EXPECT_NE(report.find("\"volume_level\":0"), std::string::npos) << report;
    RecordProperty("growth_mib_from_a_store", std::to_string(peak - base));
    // And back: the OME-TIFFs (what build writes) to OME-Zarr, page by page.
    const double tiffBase = exportPeakMib("one.ome.tif", "one-back.ome.zarr");
    const double tiffPeak = exportPeakMib("many.ome.tif", "many-back.ome.zarr");
    RecordProperty("growth_mib_from_an_ome_tiff", std::to_string(tiffPeak - tiffBase));

    auto store = pipeline::OmeZarrReader::open(path("many.ome.zarr"));
    ASSERT_TRUE(store) << store.error().message();
    auto level = store->readLevel(0);
    ASSERT_TRUE(level) << level.error().message();
    auto tiff = pipeline::readOmeTiff(path("many.ome.tif"));
    ASSERT_TRUE(tiff) << tiff.error().message();
    EXPECT_EQ(tiff->thicknessesUm(), level->thicknessesUm());
    expectSameDensityAndNuclei(*tiff, *level, "OME-TIFF from the store");
    const auto rechunked =
        runCli("export " + path("many.ome.zarr") + " --chunk 128 -o " + path("again.ome.zarr"));
    ASSERT_EQ(rechunked.exitCode, 0) << rechunked.output;
    EXPECT_EQ(nlohmann::json::parse(rechunked.output)["slices"], 40);
    auto again = pipeline::OmeZarrReader::open(path("again.ome.zarr"));
    ASSERT_TRUE(again) << again.error().message();
    EXPECT_EQ(again->levels(), 4);  // 1024 → 128 px in chunks of 128
    auto againLevel = again->readLevel(0);
    ASSERT_TRUE(againLevel) << againLevel.error().message();
    expectSameDensityAndNuclei(*againLevel, *level, "OME-Zarr from the store");
    auto back = pipeline::OmeZarrReader::open(path("many-back.ome.zarr"));
    ASSERT_TRUE(back) << back.error().message();
    auto backLevel = back->readLevel(0);
    ASSERT_TRUE(backLevel) << backLevel.error().message();
    EXPECT_EQ(backLevel->thicknessesUm(), level->thicknessesUm());
    expectSameDensityAndNuclei(*backLevel, *level, "OME-Zarr from the OME-TIFF");

    const auto budget =
        runCli("export " + path("many.ome.zarr") + " --max-memory 10 -o " + path("budget.ome.tif"));
    EXPECT_NE(budget.exitCode, 0);
    EXPECT_NE(budget.output.find("--max-memory bounds a level read whole (render, a mesh); an "
                                 "export to OME-TIFF or OME-Zarr reads the store a section at a "
                                 "time"),
              std::string::npos)
        << budget.output;
    EXPECT_FALSE(fs::exists(path("budget.ome.tif")));
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
    // One section is 2 MiB (density and nuclei); the volume whole 80 MiB.
    EXPECT_LT(peak - base, 20.0) << "peak " << peak << " MiB, one section " << base << " MiB";
    EXPECT_LT(tiffPeak - tiffBase, 20.0)
        << "peak " << tiffPeak << " MiB, one section " << tiffBase << " MiB";
}

// Purpose: a long build or process says how far it is on a terminal — each stage's slices, with
// the time left — and none of it reaches a pipe, whose output stays the result alone (issue 18).
// Example failure: minutes of registration without a word, or progress lines in a script's JSON.
TEST_F(CliTest, BuildAndProcessShowTheirProgressOnATerminalOnly) {
    if (testing::runCommand("command -v script").exitCode != 0) {
        GTEST_SKIP() << "no script(1) (Debian's bsdutils) to run the CLI on a pseudo-terminal";
    }
    const auto series = testing::sampleSeriesDir();
    std::string inputs;
    for (const char* n : {"054", "059", "064", "069"}) {
        inputs += " " + (series / ("641_2002_2568_NM01_s" + std::string(n) + ".png")).string();
    }
    const std::string args = "build" + inputs + " --thickness 50 --pixel-size 4 -o ";
    // script(1) runs the command on a pseudo-terminal: its standard error is a terminal.
    const auto onTerminal = testing::runCommand("script -qec '" + std::string(MICROVOL_CLI) + " " +
                                                args + path("t.ome.tif") + "' /dev/null");
    ASSERT_EQ(onTerminal.exitCode, 0) << onTerminal.output;
    // Each slice is read, chained and added to the series builder in turn: one count.
    for (const char* step : {"microvol build: building, slice 1 of 4",
                             "microvol build: building, slice 4 of 4", "s left"}) {
        EXPECT_NE(onTerminal.output.find(step), std::string::npos)
            << step << " in: " << onTerminal.output;
    }
    const auto piped = runCli(args + path("p.ome.tif"));
    ASSERT_EQ(piped.exitCode, 0) << piped.output;
    EXPECT_EQ(piped.output.find(" of 4"), std::string::npos) << piped.output;
    EXPECT_EQ(piped.output.find("s left"), std::string::npos) << piped.output;

    // process, each slice as it is written, with zones (in order) and without (in parallel).
    const std::string geojson = path("r.geojson");
    writeRectangleOutline(geojson);
    for (const std::string& zones : {std::string(), " --outlines 0=" + geojson}) {
        const std::string process = "process" + inputs + zones + " -o ";
        const auto processOnTerminal =
            testing::runCommand("script -qec '" + std::string(MICROVOL_CLI) + " " + process +
                                path("pt") + "' /dev/null");
        ASSERT_EQ(processOnTerminal.exitCode, 0) << processOnTerminal.output;
        for (const char* step : {"microvol process: processing, slice 1 of 4",
                                 "microvol process: processing, slice 4 of 4", "s left"}) {
            EXPECT_NE(processOnTerminal.output.find(step), std::string::npos)
                << zones << ": " << step << " in: " << processOnTerminal.output;
        }
        const auto processPiped = runCli(process + path("pp"));
        ASSERT_EQ(processPiped.exitCode, 0) << processPiped.output;
        EXPECT_EQ(processPiped.output.find(" of 4"), std::string::npos) << processPiped.output;
    }
}

TEST_F(CliTest, CamerasAndSnapFromTheReplayDriver) {
    const auto list = runCli("cameras");
    ASSERT_EQ(list.exitCode, 0) << list.output;
    EXPECT_NE(list.output.find("replay:"), std::string::npos);
    const std::string uri = "replay:" + testing::sampleSeriesDir().string();
    const auto snap = runCli("snap " + uri + " -o " + path("s.tif") + " --format Mono16");
    ASSERT_EQ(snap.exitCode, 0) << snap.output;
    const auto j = nlohmann::json::parse(snap.output);
    EXPECT_EQ(j["format"], "Mono16");
    auto image = pipeline::readImage(path("s.tif"));
    ASSERT_TRUE(image);
    EXPECT_EQ(image->type(), CV_16UC1);
    EXPECT_EQ(image->size(), cv::Size(512, 335));
    // A damaged frame is discarded, said so, and the next one taken (as the daemon does); three
    // in a row fail with the reason and write nothing.
    const auto corrupt = runCli("snap '" + uri + "?fault=corrupt@0' -o " + path("c.tif"));
    ASSERT_EQ(corrupt.exitCode, 0) << corrupt.output;
    EXPECT_NE(corrupt.output.find("arrived corrupt; discarded, taking the next frame (2 of 3)"),
              std::string::npos)
        << corrupt.output;
    EXPECT_NE(corrupt.output.find("\"sequence\": 1,"), std::string::npos) << corrupt.output;
    EXPECT_TRUE(fs::exists(path("c.tif")));
    const auto broken =
        runCli("snap '" + uri + "?fault=corrupt@0,corrupt@1,corrupt@2' -o " + path("b.tif"));
    EXPECT_NE(broken.exitCode, 0);
    EXPECT_NE(broken.output.find("frame 2 (641_2002_2568_NM01_s"), std::string::npos)
        << broken.output;
    EXPECT_NE(broken.output.find("arrived corrupt"), std::string::npos) << broken.output;
    EXPECT_FALSE(fs::exists(path("b.tif")));
    const auto unknown = runCli("snap v4l3:/dev/video0 -o " + path("u.tif"));
    EXPECT_NE(unknown.exitCode, 0);
    EXPECT_NE(unknown.output.find("unknown driver 'v4l3'"), std::string::npos) << unknown.output;
    // A frame rate whose period overflows the clock, or one with trailing junk, is refused.
    for (const char* fps : {"1e-300", "5fps", "-1"}) {
        const auto bad = runCli("snap '" + uri + "?fps=" + fps + "' -o " + path("f.tif"));
        EXPECT_NE(bad.exitCode, 0) << fps;
        EXPECT_NE(bad.output.find("fps must be 0 (unpaced) or within 0.01..10000"),
                  std::string::npos)
            << bad.output;
    }
    EXPECT_FALSE(fs::exists(path("f.tif")));
}

// Purpose: `microvol serve-gige` plays a series as a GigE Vision camera that `microvol snap
// aravis:127.0.0.1` (another process, the real protocol over loopback) grabs a section from;
// SIGTERM stops it cleanly with its counts. Example failure: a server that never reports ready,
// or dies on the signal.
TEST_F(CliTest, ServeGigeThenSnapOverGigEVision) {
    if (runCli("serve-gige --help").output.find("GigE Vision") == std::string::npos) {
        GTEST_SKIP() << "microvol was built without Aravis";
    }
    const std::string uri = "replay:" + testing::sampleSeriesDir().string();
    // The shell prints its pid, then becomes the server; its first line says it is serving.
    FILE* server = ::popen(("sh -c 'echo $$; exec " + std::string(MICROVOL_CLI) + " serve-gige " +
                            uri + " --interface 127.0.0.1' 2>&1")
                               .c_str(),
                           "r");
    ASSERT_NE(server, nullptr);
    char line[512];
    ASSERT_NE(std::fgets(line, sizeof line, server), nullptr);
    const int pid = std::atoi(line);
    ASSERT_GT(pid, 0);
    ASSERT_NE(std::fgets(line, sizeof line, server), nullptr);
    EXPECT_NE(std::string(line).find("serving"), std::string::npos) << line;
    const auto snap = runCli("snap aravis:127.0.0.1 --format Mono8 -o " + path("g.tif"));
    ::kill(pid, SIGTERM);
    std::string rest;
    while (std::fgets(line, sizeof line, server) != nullptr) {
        rest += line;
    }
    const int status = ::pclose(server);
    ASSERT_EQ(snap.exitCode, 0) << snap.output;
    EXPECT_EQ(WEXITSTATUS(status), 0) << rest;
    EXPECT_NE(rest.find("\"source_failures\": 0"), std::string::npos) << rest;
    // The fake camera's full frame holds a section in its top-left corner: the first, or, where
    // snap discarded a frame damaged on the way (UDP on a loaded machine), the one its sequence
    // says (the server takes the source's next section for each frame).
    const auto summary = nlohmann::json::parse(snap.output.substr(snap.output.find('{')));
    const auto sequence = summary["sequence"].get<std::size_t>();
    ASSERT_LT(sequence, 3u) << snap.output;
    EXPECT_EQ(sequence == 0, snap.output.find("discarded") == std::string::npos) << snap.output;
    auto grabbed = pipeline::readImage(path("g.tif"));
    auto section = pipeline::readImage(
        pipeline::expandSliceInputs({testing::sampleSeriesDir()})->at(sequence));
    ASSERT_TRUE(grabbed && section);
    const cv::Mat expected = pipeline::grayOf(*section);
    const cv::Mat corner = (*grabbed)(cv::Rect(0, 0, expected.cols, expected.rows));
    EXPECT_EQ(cv::countNonZero(corner != expected), 0);
}

// The example zone table and GeoJSON in config/examples stay usable.
TEST_F(CliTest, ConfigExamplesWork) {
    const fs::path config = fs::path(MICROVOL_SOURCE_DIR) / "config" / "examples";
    const auto r = runCli("zones " + testing::ihcImagePath().string() + " --geojson " +
                          (config / "zones-ihc.geojson").string() + " --table " +
                          (config / "zones-tissues.json").string() + " -o " + path("z.png") +
                          " --labels-out " + path("l.png"));
    ASSERT_EQ(r.exitCode, 0) << r.output;
    auto labels = pipeline::readImage(path("l.png"));
    ASSERT_TRUE(labels);
    double maxLabel = 0;
    cv::minMaxLoc(*labels, nullptr, &maxLabel);
    EXPECT_EQ(maxLabel, 2);  // Tumor (1) and Stroma (2) outlines
    EXPECT_GT(cv::countNonZero(*labels == 1), 50000);
}

}  // namespace
}  // namespace microvol
