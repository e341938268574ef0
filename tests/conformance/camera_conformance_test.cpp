// One conformance suite for every camera driver (libcamera's lc-compliance idea). Each case
// opens a camera through the driver table by URI. Backends whose hardware is missing here are
// instantiated by their own issues and skip with the reason; replay runs everywhere, on
// synthetic sections written into a temporary directory.

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "drivers/registry.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/image_file.h"
#include "tests/tools/synthetic_section.h"

namespace microvol::drivers {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

constexpr int kFrames = 6;
constexpr milliseconds kTimeout{200};
constexpr milliseconds kShortTimeout{30};

// A directory of kFrames synthetic 16-bit sections (96x64) with a sidecar.
class ReplaySeries {
  public:
    ReplaySeries()
        : dir_(fs::temp_directory_path() / ("microvol-replay-" + std::to_string(::getpid()))) {
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        testing::SyntheticOptions o;
        o.width = 96;
        o.height = 64;
        o.nucleusCount = 5;
        o.format = PixelFormat::Mono16;
        for (int i = 0; i < kFrames; ++i) {
            o.seed = static_cast<std::uint64_t>(i + 1);
            EXPECT_TRUE(pipeline::writeImage(dir_ / ("s" + std::to_string(i * 5) + ".tif"),
                                             testing::makeSyntheticSection(o).image));
        }
        std::ofstream(dir_ / "replay.json")
            << R"({"default": {"thickness_um": 5, "pixel_size_um": 0.65}, "files": {"s10.tif": {"thickness_um": 7}}})";
    }
    ~ReplaySeries() { fs::remove_all(dir_); }
    std::string uri(const std::string& query = "") const {
        return "replay:" + dir_.string() + (query.empty() ? "" : "?" + query);
    }

  private:
    fs::path dir_;
};

const ReplaySeries& replaySeries() {
    static const ReplaySeries series;
    return series;
}

struct DriverCase {
    const char* name;
    // The camera under test with the given fault spec ("" = none) and end-of-stream behaviour.
    std::string (*uri)(const std::string& faults, bool loop);
};

std::string replayUri(const std::string& faults, bool loop) {
    std::string query = std::string("loop=") + (loop ? "1" : "0");
    if (!faults.empty()) {
        query += "&fault=" + faults;
    }
    return replaySeries().uri(query);
}

class CameraConformance : public ::testing::TestWithParam<DriverCase> {
  protected:
    std::unique_ptr<Camera> open(const std::string& faults = "", bool loop = true) {
        auto camera = openCamera(GetParam().uri(faults, loop));
        EXPECT_TRUE(camera) << camera.error().message();
        return camera ? std::move(*camera) : nullptr;
    }
    static Status configure(Camera& camera, PixelFormat format = PixelFormat::Mono16) {
        CameraConfig config;
        config.format = format;
        return camera.configure(config);
    }
};

// Purpose: several start/stop cycles on one camera. Example failure: a backend that does not
// release its buffers on stop and fails the second start.
TEST_P(CameraConformance, RepeatedStartStopCycles) {
    auto camera = open();
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    for (int cycle = 0; cycle < 5; ++cycle) {
        ASSERT_TRUE(camera->start()) << "cycle " << cycle;
        for (int i = 0; i < 2; ++i) {
            auto frame = camera->grab(kTimeout);
            ASSERT_TRUE(frame) << frame.error().message();
        }
        camera->stop();
        EXPECT_EQ(camera->state(), CameraState::Configured);
    }
}

// Purpose: stop is safe in every state. Example failure: stopDevice called on an idle device.
TEST_P(CameraConformance, StopWithoutStart) {
    auto camera = open();
    ASSERT_TRUE(camera);
    camera->stop();
    EXPECT_EQ(camera->state(), CameraState::Opened);
    ASSERT_TRUE(configure(*camera));
    camera->stop();
    camera->stop();
    EXPECT_EQ(camera->state(), CameraState::Configured);
    EXPECT_FALSE(camera->grab(kShortTimeout));  // not running
    EXPECT_EQ(camera->start().has_value(), true);
}

// Purpose: impossible requests are adjusted, and frames follow the adjusted configuration.
TEST_P(CameraConformance, AdjustedConfigurationIsReportedAndUsed) {
    auto camera = open();
    ASSERT_TRUE(camera);
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.width = 4000;
    config.height = 3;
    EXPECT_EQ(camera->validate(config), ConfigStatus::Adjusted);
    EXPECT_NE(config.width, 4000);
    ASSERT_TRUE(camera->configure(config));
    EXPECT_EQ(camera->config().width, config.width);
    ASSERT_TRUE(camera->start());
    auto frame = camera->grab(kTimeout);
    ASSERT_TRUE(frame);
    EXPECT_EQ(frame->width(), config.width);
    EXPECT_EQ(frame->height(), config.height);
    EXPECT_EQ(frame->format(), PixelFormat::Mono8);
    CameraConfig invalid;
    invalid.width = -1;
    EXPECT_EQ(camera->validate(invalid), ConfigStatus::Invalid);
    EXPECT_FALSE(camera->configure(invalid));  // and not while running either
}

// Purpose: N frames with increasing sequence numbers, timestamps and metadata filled.
TEST_P(CameraConformance, FramesHaveIncreasingSequenceAndMetadata) {
    auto camera = open();
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    ASSERT_TRUE(camera->start());
    std::optional<std::uint64_t> last;
    std::chrono::system_clock::time_point lastTime{};
    for (int i = 0; i < kFrames + 3; ++i) {  // past the end: the loop continues counting
        auto frame = camera->grab(kTimeout);
        ASSERT_TRUE(frame) << frame.error().message();
        if (last) {
            EXPECT_EQ(frame->sequence, *last + 1);
        }
        EXPECT_GE(frame->timestamp, lastTime);
        EXPECT_EQ(frame->format(), PixelFormat::Mono16);
        EXPECT_GT(frame->width(), 0);
        last = frame->sequence;
        lastTime = frame->timestamp;
    }
    EXPECT_EQ(camera->counters().delivered, static_cast<std::uint64_t>(kFrames + 3));
    EXPECT_EQ(camera->counters().sequenceGaps, 0u);
}

// Purpose: when nothing arrives, grab reports Timeout and the camera keeps running.
TEST_P(CameraConformance, TimeoutWhenNothingArrives) {
    auto camera = open("", /*loop=*/false);
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    ASSERT_TRUE(camera->start());
    for (int i = 0; i < kFrames; ++i) {
        ASSERT_TRUE(camera->grab(kTimeout));
    }
    auto none = camera->grab(kShortTimeout);
    ASSERT_FALSE(none);
    EXPECT_EQ(none.error().code(), ErrorCode::Timeout);
    EXPECT_EQ(camera->state(), CameraState::Running);
}

// Purpose: a stalled, a dropped and a corrupt frame each give the error a real camera gives,
// and capture goes on; the drop shows as a sequence gap.
TEST_P(CameraConformance, FaultsAreReportedAndCounted) {
    auto camera = open("stall@1,drop@2,corrupt@4");
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    ASSERT_TRUE(camera->start());
    ASSERT_EQ(camera->grab(kTimeout)->sequence, 0u);
    auto stalled = camera->grab(kShortTimeout);
    ASSERT_FALSE(stalled);
    EXPECT_EQ(stalled.error().code(), ErrorCode::Timeout);
    EXPECT_EQ(camera->grab(kTimeout)->sequence, 1u);
    EXPECT_EQ(camera->grab(kTimeout)->sequence, 3u);  // 2 was dropped
    auto corrupt = camera->grab(kTimeout);
    ASSERT_FALSE(corrupt);
    EXPECT_EQ(corrupt.error().code(), ErrorCode::DataLoss);
    EXPECT_EQ(camera->grab(kTimeout)->sequence, 5u);
    const auto counters = camera->counters();
    EXPECT_EQ(counters.delivered, 4u);
    EXPECT_EQ(counters.sequenceGaps, 2u);  // 2 (dropped) and 4 (corrupt) never delivered
    EXPECT_EQ(counters.errors, 2u);
}

// Purpose: a disconnect is reported as Unavailable, the camera refuses to restart, and reopening
// through the driver recovers. Example failure: a backend that hangs in grab after unplugging.
TEST_P(CameraConformance, DisconnectIsUnavailableThenReopenRecovers) {
    auto camera = open("disconnect@2");
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    ASSERT_TRUE(camera->start());
    ASSERT_TRUE(camera->grab(kTimeout));
    ASSERT_TRUE(camera->grab(kTimeout));
    auto gone = camera->grab(kTimeout);
    ASSERT_FALSE(gone);
    EXPECT_EQ(gone.error().code(), ErrorCode::Unavailable);
    EXPECT_EQ(camera->state(), CameraState::Unavailable);
    EXPECT_FALSE(camera->start());
    EXPECT_FALSE(configure(*camera));
    auto again = open();
    ASSERT_TRUE(again);
    ASSERT_TRUE(configure(*again));
    ASSERT_TRUE(again->start());
    EXPECT_TRUE(again->grab(kTimeout));
}

INSTANTIATE_TEST_SUITE_P(Drivers, CameraConformance,
                         ::testing::Values(DriverCase{"replay", replayUri}),
                         [](const auto& instance) { return std::string(instance.param.name); });

// --- replay specifics ---

TEST(Replay, SidecarHintsAndFormatConversionAndPacing) {
    auto camera = openCamera(replaySeries().uri("fps=50"));
    ASSERT_TRUE(camera) << camera.error().message();
    CameraConfig config;
    config.format = PixelFormat::RGB8;
    ASSERT_TRUE((*camera)->configure(config));
    EXPECT_DOUBLE_EQ((*camera)->config().frameRate, 50.0);
    ASSERT_TRUE((*camera)->start());
    const auto start = std::chrono::steady_clock::now();
    std::vector<Frame> frames;
    for (int i = 0; i < 4; ++i) {
        auto frame = (*camera)->grab(kTimeout);
        ASSERT_TRUE(frame) << frame.error().message();
        frames.push_back(std::move(*frame));
    }
    // Four frames at 50 fps: the last is due 60 ms after the first.
    EXPECT_GE(std::chrono::steady_clock::now() - start, milliseconds(55));
    EXPECT_EQ(frames[0].format(), PixelFormat::RGB8);
    EXPECT_DOUBLE_EQ(frames[0].thicknessUm, 5.0);
    EXPECT_DOUBLE_EQ(frames[0].pixelSizeUm, 0.65);
    EXPECT_DOUBLE_EQ(frames[2].thicknessUm, 7.0);  // s10.tif, the third in natural order
}

TEST(Replay, BadUrisGetClearErrors) {
    const auto message = [](const std::string& uri) {
        auto c = openCamera(uri);
        return c ? std::string("opened") : c.error().message();
    };
    EXPECT_NE(message("gige:10.0.0.1").find("unknown driver 'gige' (built in: replay)"),
              std::string::npos);
    EXPECT_NE(message("replay:/no/such/dir").find("no such file or directory"), std::string::npos);
    EXPECT_NE(message(replaySeries().uri("fps=fast")).find("fps must be"), std::string::npos);
    EXPECT_NE(message(replaySeries().uri("fault=melt@3")).find("fault kind 'melt' is unknown"),
              std::string::npos);
    EXPECT_NE(message(replaySeries().uri("speed=2")).find("option 'speed' is unknown"),
              std::string::npos);
}

TEST(Replay, MultiPageTiffPagesAreFrames) {
    const fs::path dir =
        fs::temp_directory_path() / ("microvol-multipage-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    auto volume = pipeline::Volume::create(16, 8, {5, 5, 5}, 8, 1, 1);
    ASSERT_TRUE(volume);
    for (int z = 0; z < 3; ++z) {
        volume->slice(z).setTo(cv::Scalar(40 * (z + 1)));
    }
    ASSERT_TRUE(pipeline::writeOmeTiff(dir / "stack.ome.tif", *volume));
    auto camera = openCamera("replay:" + (dir / "stack.ome.tif").string() + "?loop=0");
    ASSERT_TRUE(camera) << camera.error().message();
    ASSERT_TRUE((*camera)->configure({}));
    ASSERT_TRUE((*camera)->start());
    for (int z = 0; z < 3; ++z) {
        auto frame = (*camera)->grab(kTimeout);
        ASSERT_TRUE(frame);
        EXPECT_EQ(frame->bytes()[0], 40 * (z + 1));
    }
    EXPECT_FALSE((*camera)->grab(kShortTimeout));
    fs::remove_all(dir);
}

}  // namespace
}  // namespace microvol::drivers
