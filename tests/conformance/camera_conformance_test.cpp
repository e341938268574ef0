// One conformance suite for every camera driver (libcamera's lc-compliance idea). Each case
// opens a camera through the driver table by URI. Backends whose hardware is missing here are
// instantiated by their own issues and skip with the reason; replay runs everywhere, on
// synthetic sections written into a temporary directory.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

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
constexpr milliseconds kTimeout{1000};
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

// What the suite needs from each backend: a camera to open, and a way to make it vanish and
// come back (unplug and replug).
class Backend {
  public:
    virtual ~Backend() = default;
    // Empty when the backend cannot run here; the tests then skip with this reason.
    virtual std::string unavailableReason() { return {}; }
    virtual std::string uri() = 0;
    // Makes the open camera go away (the backend's own way: a fault, a killed peer).
    virtual std::string disconnectingUri() { return uri(); }
    virtual void disconnect() {}
    virtual void reconnect() {}
};

class ReplayBackend final : public Backend {
  public:
    std::string uri() override { return replaySeries().uri("loop=1"); }
    std::string disconnectingUri() override {
        return replaySeries().uri("loop=1&fault=disconnect@2");
    }
};

bool hasDriver(std::string_view name) {
    for (const auto& d : builtInDrivers()) {
        if (d->name() == name) {
            return true;
        }
    }
    return false;
}

// A real arv-fake-gv-camera-0.8 process on 127.0.0.1 (GigE Vision over loopback).
class FakeGigECamera {
  public:
    static constexpr const char* kPath = "/usr/bin/arv-fake-gv-camera-0.8";
    static constexpr const char* kUri = "aravis:127.0.0.1";

    ~FakeGigECamera() { stop(); }

    // Empty when it can run here, else why not.
    static std::string unavailableReason() {
        if (!hasDriver("aravis")) {
            return "microvol was built without the Aravis driver";
        }
        if (::access(kPath, X_OK) != 0) {
            return std::string(kPath) + " is missing (apt-get install aravis-tools)";
        }
        return {};
    }

    // Starts it (with e.g. {"-r", "20"} for 2 % lost packets) and waits until it answers.
    bool start(std::vector<std::string> extra = {}) {
        stop();
        pid_ = ::fork();
        if (pid_ == 0) {
            std::vector<std::string> args{kPath, "-i", "127.0.0.1"};
            args.insert(args.end(), extra.begin(), extra.end());
            std::vector<char*> argv;
            for (auto& a : args) {
                argv.push_back(a.data());
            }
            argv.push_back(nullptr);
            ::execv(kPath, argv.data());
            ::_exit(127);
        }
        // Bounded polling for readiness (discovery answers), not a fixed sleep.
        for (int attempt = 0; attempt < 100; ++attempt) {
            if (openCamera(kUri)) {
                return true;
            }
            std::this_thread::sleep_for(milliseconds(50));
        }
        return false;
    }

    // Kills it: to the client, the camera was unplugged.
    void stop() {
        if (pid_ > 0) {
            ::kill(pid_, SIGKILL);
            ::waitpid(pid_, nullptr, 0);
            pid_ = 0;
        }
    }
    bool running() const { return pid_ > 0; }

  private:
    pid_t pid_ = 0;
};

class AravisBackend final : public Backend {
  public:
    std::string unavailableReason() override {
        if (auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
            return reason;
        }
        if (!fake_.running() && !fake_.start()) {
            return "arv-fake-gv-camera-0.8 did not answer on 127.0.0.1";
        }
        return {};
    }
    std::string uri() override { return FakeGigECamera::kUri; }
    void disconnect() override { fake_.stop(); }
    void reconnect() override { fake_.start(); }

  private:
    FakeGigECamera fake_;
};

struct DriverCase {
    const char* name;
    Backend* (*backend)();
};

Backend* replayBackend() {
    static ReplayBackend backend;
    return &backend;
}
Backend* aravisBackend() {  // NOLINT: one fake camera process per test process
    static AravisBackend backend;
    return &backend;
}

class CameraConformance : public ::testing::TestWithParam<DriverCase> {
  protected:
    void SetUp() override {
        backend_ = GetParam().backend();
        if (const std::string reason = backend_->unavailableReason(); !reason.empty()) {
            GTEST_SKIP() << reason;
        }
    }
    std::unique_ptr<Camera> open(const std::string& uri) {
        auto camera = openCamera(uri);
        EXPECT_TRUE(camera) << camera.error().message();
        return camera ? std::move(*camera) : nullptr;
    }
    std::unique_ptr<Camera> open() { return open(backend_->uri()); }
    static Status configure(Camera& camera, PixelFormat format = PixelFormat::Mono16,
                            bool softwareTrigger = false) {
        CameraConfig config;
        config.format = format;
        config.width = 256;
        config.height = 0;
        config.softwareTrigger = softwareTrigger;
        return camera.configure(config);
    }

    Backend* backend_ = nullptr;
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

// Purpose: when nothing arrives (software trigger, no trigger), grab reports Timeout and the
// camera keeps running; a trigger then brings one frame.
TEST_P(CameraConformance, TimeoutWhenNothingArrives) {
    auto camera = open();
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera, PixelFormat::Mono8, /*softwareTrigger=*/true));
    ASSERT_TRUE(camera->start());
    auto none = camera->grab(kShortTimeout);
    ASSERT_FALSE(none);
    EXPECT_EQ(none.error().code(), ErrorCode::Timeout);
    EXPECT_EQ(camera->state(), CameraState::Running);
    ASSERT_TRUE(camera->trigger());
    auto frame = camera->grab(milliseconds(2000));
    EXPECT_TRUE(frame) << (frame ? "" : frame.error().message());
}

// Purpose: a stalled, a dropped and a corrupt frame each give the error a real camera gives,
// and capture goes on; the drop shows as a sequence gap.
TEST(ReplayFaults, FaultsAreReportedAndCounted) {
    auto opened = openCamera(replaySeries().uri("loop=1&fault=stall@1,drop@2,corrupt@4"));
    ASSERT_TRUE(opened) << opened.error().message();
    auto camera = std::move(*opened);
    CameraConfig config;
    config.format = PixelFormat::Mono16;
    ASSERT_TRUE(camera->configure(config));
    ASSERT_TRUE(camera);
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
    auto camera = open(backend_->disconnectingUri());
    ASSERT_TRUE(camera);
    ASSERT_TRUE(configure(*camera));
    ASSERT_TRUE(camera->start());
    ASSERT_TRUE(camera->grab(kTimeout));
    ASSERT_TRUE(camera->grab(kTimeout));
    backend_->disconnect();
    // The loss shows within a bounded number of grabs (Aravis notices a missing heartbeat after
    // about 10 s here).
    std::optional<Error> gone;
    for (int attempt = 0; attempt < 160 && !gone; ++attempt) {  // up to ~40 s
        auto frame = camera->grab(milliseconds(250));
        if (!frame && frame.error().code() == ErrorCode::Unavailable) {
            gone = frame.error();
        }
    }
    ASSERT_TRUE(gone) << "the camera never reported the disconnect";
    EXPECT_EQ(camera->state(), CameraState::Unavailable);
    EXPECT_FALSE(camera->start());
    EXPECT_FALSE(configure(*camera));
    camera.reset();
    backend_->reconnect();
    auto again = open();
    ASSERT_TRUE(again);
    ASSERT_TRUE(configure(*again));
    ASSERT_TRUE(again->start());
    EXPECT_TRUE(again->grab(kTimeout));
}

INSTANTIATE_TEST_SUITE_P(Drivers, CameraConformance,
                         ::testing::Values(DriverCase{"replay", replayBackend},
                                           DriverCase{"aravis", aravisBackend}),
                         [](const auto& instance) { return std::string(instance.param.name); });

// --- Aravis specifics ---

// A complete frame of the fake camera's Mono8 pattern is a diagonal ramp, value = (x + y + c)
// mod 255 for one c; a frame with lost or stale packets breaks it.
bool isIntactFakePattern(const Frame& frame) {
    const int c = frame.row(0)[0];
    for (int y = 0; y < frame.height(); ++y) {
        const std::uint8_t* row = frame.row(y);
        for (int x = 0; x < frame.width(); ++x) {
            if (row[x] != (x + y + c) % 255) {
                return false;
            }
        }
    }
    return true;
}

// Purpose: with 0.5 % of the GVSP packets lost, every delivered frame is intact (resent packets
// recovered it) and every frame that could not be recovered is an error — never a silently
// corrupt frame. The counts are reported.
TEST(AravisPacketLoss, FramesAreCompleteOrFlaggedNeverSilentlyCorrupt) {
    if (const auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    FakeGigECamera fake;
    ASSERT_TRUE(fake.start({"-r", "5"}));
    auto camera = openCamera(FakeGigECamera::kUri);
    ASSERT_TRUE(camera) << camera.error().message();
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.width = 512;
    config.height = 512;
    ASSERT_TRUE((*camera)->configure(config));
    ASSERT_TRUE((*camera)->start());
    int intact = 0;
    int flagged = 0;
    int timeouts = 0;
    for (int i = 0; i < 40; ++i) {
        auto frame = (*camera)->grab(milliseconds(2000));
        if (frame) {
            EXPECT_TRUE(isIntactFakePattern(*frame))
                << "frame " << frame->sequence << " is corrupt";
            ++intact;
        } else if (frame.error().code() == ErrorCode::DataLoss) {
            ++flagged;
        } else {
            ++timeouts;
        }
    }
    const auto counters = (*camera)->counters();
    std::cout << "[ LOSS     ] 0.5 % packets lost: " << intact << " intact, " << flagged
              << " flagged incomplete, " << timeouts << " timeouts, " << counters.sequenceGaps
              << " sequence gaps\n";
    EXPECT_GT(intact, 5);
    EXPECT_GT(flagged, 0);  // the loss did happen, and was reported
    EXPECT_EQ(counters.delivered, static_cast<std::uint64_t>(intact));
    EXPECT_EQ(counters.errors, static_cast<std::uint64_t>(flagged + timeouts));
}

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
    EXPECT_NE(message("gige:10.0.0.1").find("unknown driver 'gige' (built in: replay"),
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
