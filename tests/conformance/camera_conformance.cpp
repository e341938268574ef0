// The cases every camera driver passes (see camera_conformance.h); no backend lives here.

#include "tests/conformance/camera_conformance.h"

#include <optional>

namespace microvol::drivers::conformance {

using std::chrono::milliseconds;

namespace {
constexpr int kFrames = 6;
constexpr milliseconds kTimeout{1000};
constexpr milliseconds kShortTimeout{30};
}  // namespace

void CameraConformance::SetUp() {
    backend_ = GetParam().backend();
    if (const std::string reason = backend_->unavailableReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
}

std::unique_ptr<Camera> CameraConformance::open(const std::string& uri) {
    auto camera = backend_->open(uri);
    EXPECT_TRUE(camera) << camera.error().message();
    return camera ? std::move(*camera) : nullptr;
}

Status CameraConformance::configure(Camera& camera, std::optional<PixelFormat> format,
                                    bool softwareTrigger) const {
    CameraConfig config;
    config.format = format.value_or(backend_->format());
    config.width = 256;
    config.height = 0;
    config.frameRate = backend_->frameRate();
    config.softwareTrigger = softwareTrigger;
    return camera.configure(config);
}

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
    config.format = backend_->format();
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
    EXPECT_EQ(frame->format(), backend_->format());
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
        EXPECT_EQ(frame->format(), backend_->format());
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
    ASSERT_TRUE(configure(*camera, std::nullopt, /*softwareTrigger=*/true));
    ASSERT_TRUE(camera->start());
    auto none = camera->grab(kShortTimeout);
    ASSERT_FALSE(none);
    EXPECT_EQ(none.error().code(), ErrorCode::Timeout);
    EXPECT_EQ(camera->state(), CameraState::Running);
    ASSERT_TRUE(camera->trigger());
    auto frame = camera->grab(milliseconds(2000));
    EXPECT_TRUE(frame) << (frame ? "" : frame.error().message());
}

// Purpose: a disconnect is reported as Unavailable, the camera refuses to restart, and reopening
// through the driver recovers. Example failure: a backend that hangs in grab after unplugging.
TEST_P(CameraConformance, DisconnectIsUnavailableThenReopenRecovers) {
    if (const auto reason = backend_->cannotDisconnectReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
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

}  // namespace microvol::drivers::conformance
