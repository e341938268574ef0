// The conformance suite (camera_conformance.h) for the backends that run on the host: replay,
// on synthetic sections written into a temporary directory, and aravis, against a real
// arv-fake-gv-camera-0.8 on 127.0.0.1. Then what is particular to each of them.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <thread>

#include <gtest/gtest.h>

#include "drivers/registry.h"
#ifdef MICROVOL_HAVE_ARAVIS
#include <arv.h>

#include "drivers/aravis/gige_replay_server.h"
#endif
#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/image_file.h"
#include "tests/conformance/camera_conformance.h"
#include "tests/support/daemon_process.h"
#include "tests/support/lossy_gige_link.h"
#include "tests/support/scratch.h"
#include "tests/support/test_data.h"
#include "tests/tools/synthetic_section.h"

namespace microvol::drivers {
namespace {

namespace fs = std::filesystem;
using conformance::Backend;
using conformance::CameraConformance;
using conformance::DriverCase;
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

// Both host backends open through the driver table.
class HostBackend : public Backend {
  public:
    Result<std::unique_ptr<Camera>> open(const std::string& uri) override {
        return openCamera(uri);
    }
};

class ReplayBackend final : public HostBackend {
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

class AravisBackend final : public HostBackend {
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

// Whatever camera libcamera finds on the host. Machines without a CSI or UVC camera skip, saying
// so; the libcamera driver meets a kernel camera (vimc) in the VM: libcamera_kernel_test.cpp.
class LibcameraBackend final : public HostBackend {
  public:
    std::string unavailableReason() override {
        if (!hasDriver("libcamera")) {
            return "microvol was built without the libcamera driver";
        }
        if (uri_.empty()) {
            for (const auto& driver : builtInDrivers()) {
                if (driver->name() == "libcamera") {
                    const auto cameras = driver->enumerate();
                    uri_ = cameras.empty() ? "" : cameras.front().uri;
                }
            }
        }
        return uri_.empty() ? "libcamera sees no camera on this host (no CSI or UVC camera; the "
                              "vimc kernel test, ctest -R libcamera_kernel_vimc, runs it in a VM)"
                            : "";
    }
    std::string uri() override { return uri_; }
    std::string cannotDisconnectReason() override {
        return "a real camera cannot be unplugged by the test";
    }

  private:
    std::string uri_;
};

Backend* replayBackend() {
    static ReplayBackend backend;
    return &backend;
}
Backend* aravisBackend() {  // NOLINT: one fake camera process per test process
    static AravisBackend backend;
    return &backend;
}
Backend* libcameraBackend() {
    static LibcameraBackend backend;
    return &backend;
}

INSTANTIATE_TEST_SUITE_P(Drivers, CameraConformance,
                         ::testing::Values(DriverCase{"replay", replayBackend},
                                           DriverCase{"aravis", aravisBackend},
                                           DriverCase{"libcamera", libcameraBackend}),
                         [](const auto& instance) { return std::string(instance.param.name); });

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

// --- Aravis specifics ---

// A complete frame of the fake camera's Mono8 pattern is a diagonal ramp, value = (x + y + c)
// mod 255 for one c; a frame with lost or stale packets breaks it.
bool isIntactFakePattern(const cv::Mat& image) {
    if (image.type() != CV_8UC1 || image.empty()) {
        return false;
    }
    const int c = image.at<std::uint8_t>(0, 0);
    for (int y = 0; y < image.rows; ++y) {
        for (int x = 0; x < image.cols; ++x) {
            if (image.at<std::uint8_t>(y, x) != (x + y + c) % 255) {
                return false;
            }
        }
    }
    return true;
}

// The same check on a grabbed Mono8 frame, viewed in place.
bool isIntactFakePattern(const Frame& frame) {
    const cv::Mat view(frame.height(), frame.width(), CV_8UC1,
                       const_cast<std::uint8_t*>(frame.row(0)), frame.stride());
    return isIntactFakePattern(view);
}

// Purpose: with 2 % of the GVSP packets lost, every delivered frame is intact and every frame
// that could not be completed is an error (DataLoss) — never a silently corrupt frame — and the
// packet statistics say what was lost. The stream asks for resends (tuneStream), but Debian's
// arv-fake-gv-camera-0.8 (Aravis 0.8.26) answers no PACKET_RESEND command, so here lost packets
// stay lost: a 128x128 region (12 packets a frame) lets most frames through. Example failure: a
// frame with a hole delivered as if complete, or losses invisible in the counters.
TEST(AravisPacketLoss, FramesAreCompleteOrFlaggedAndLossesAreCounted) {
    if (const auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    FakeGigECamera fake;
    ASSERT_TRUE(fake.start({"-r", "20"}));
    auto camera = openCamera(FakeGigECamera::kUri);
    ASSERT_TRUE(camera) << camera.error().message();
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.width = 128;
    config.height = 128;
    ASSERT_TRUE((*camera)->configure(config));
    ASSERT_TRUE((*camera)->start());
    int intact = 0;
    int flagged = 0;
    int timeouts = 0;
    constexpr int kGrabs = 60;
    for (int i = 0; i < kGrabs; ++i) {
        auto frame = (*camera)->grab(milliseconds(3000));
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
    std::cout << "[ LOSS     ] 2 % packets lost: " << intact << " intact, " << flagged
              << " flagged incomplete, " << timeouts << " timeouts, " << counters.sequenceGaps
              << " sequence gaps, " << counters.packetsResent << " packets resent, "
              << counters.packetsMissing << " missing\n";
    EXPECT_GE(intact, kGrabs / 3);  // expected 0.98^12: 78 %
    EXPECT_GT(flagged, 0);          // the loss did happen, and was reported
    EXPECT_GT(counters.packetsMissing, 0u);
    EXPECT_EQ(counters.delivered, static_cast<std::uint64_t>(intact));
    EXPECT_EQ(counters.errors, static_cast<std::uint64_t>(flagged + timeouts));
}

// Through a lossy link that answers resends (tests/support/lossy_gige_link.h: a fake link in
// front of the real camera, since the camera itself answers none): a full 512x512 frame is ~180
// payload packets, so at 2 % loss nearly every frame loses some and only a resend completes it.
struct LossyGigE {
    FakeGigECamera camera;
    std::optional<testing::LossyGigELink> link;

    // Empty when camera and link run, else why not.
    std::string start(testing::LossyGigELink::Options options) {
        if (auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
            return reason;
        }
        if (!camera.start()) {
            return "arv-fake-gv-camera-0.8 did not answer on 127.0.0.1";
        }
        link.emplace(std::move(options));
        return link->unavailableReason();
    }
    static constexpr const char* kUri = "aravis:127.0.0.2";
};

bool configureFullFrame(Camera& camera) {
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.width = 512;
    config.height = 512;
    return camera.configure(config) && camera.start();
}

// Purpose: packets lost on the way are asked for again and every frame arrives whole — the
// stream's resend path (tuneStream) against a camera that answers it. Example failure: resends
// never requested (frames given up as incomplete), or a resent packet put in the wrong place.
TEST(AravisPacketResend, LostPacketsAreResentAndEveryFrameArrivesWhole) {
    LossyGigE gige;
    if (const auto reason = gige.start({.payloadLossRatio = 0.02, .seed = 7}); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    auto camera = openCamera(LossyGigE::kUri);
    ASSERT_TRUE(camera) << camera.error().message();
    ASSERT_TRUE(configureFullFrame(**camera));
    constexpr int kWholeFrames = 10;
    for (int i = 0; i < kWholeFrames; ++i) {
        auto frame = (*camera)->grab(milliseconds(3000));
        ASSERT_TRUE(frame) << "frame " << i << ": " << frame.error().message();
        EXPECT_TRUE(isIntactFakePattern(*frame)) << "frame " << frame->sequence << " is corrupt";
    }
    const auto counters = (*camera)->counters();
    const auto link = gige.link->stats();
    std::cout << "[ RESEND   ] 2 % of " << link.payloadForwarded + link.payloadDropped
              << " payload packets lost: " << link.resendRequests << " resend requests, "
              << counters.packetsResent << " packets resent; " << counters.delivered
              << " frames delivered, " << counters.errors << " errors\n";
    EXPECT_GT(link.payloadDropped, 0u);  // the loss did happen
    EXPECT_GT(counters.packetsResent, 0u);
    EXPECT_EQ(counters.delivered, static_cast<std::uint64_t>(kWholeFrames));
    EXPECT_EQ(counters.errors, 0u);
    EXPECT_EQ(counters.sequenceGaps, 0u);
}

// Purpose: a frame whose lost packets cannot be resent is reported (DataLoss, counted as missing
// packets), never delivered with a hole, and the frames after it still arrive. Example failure:
// a frame with stale bytes where the packets were, or the stream stalling after the first one.
TEST(AravisPacketResend, FramesThatCannotBeRecoveredAreReportedAndCaptureGoesOn) {
    LossyGigE gige;
    if (const auto reason =
            gige.start({.payloadLossRatio = 0.02, .seed = 11, .refuseResendEvery = 2});
        !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    auto camera = openCamera(LossyGigE::kUri);
    ASSERT_TRUE(camera) << camera.error().message();
    ASSERT_TRUE(configureFullFrame(**camera));
    int intact = 0;
    int flagged = 0;
    for (int grab = 0; grab < 40 && intact < 10; ++grab) {
        auto frame = (*camera)->grab(milliseconds(3000));
        if (frame) {
            EXPECT_TRUE(isIntactFakePattern(*frame))
                << "frame " << frame->sequence << " is corrupt";
            ++intact;
        } else {
            EXPECT_EQ(frame.error().code(), ErrorCode::DataLoss) << frame.error().message();
            ++flagged;
        }
    }
    const auto counters = (*camera)->counters();
    std::cout << "[ RESEND   ] resends of every other frame refused: " << intact << " intact, "
              << flagged << " reported incomplete, " << counters.packetsResent
              << " packets resent, " << counters.packetsMissing << " missing\n";
    EXPECT_EQ(intact, 10);
    EXPECT_GT(flagged, 0);
    EXPECT_GT(gige.link->stats().resendsRefused, 0u);
    EXPECT_GT(counters.packetsMissing, 0u);
    EXPECT_GT(counters.packetsResent, 0u);
}

// Purpose: a GigE camera that vanished does not hold up the daemon's shutdown. microvold
// captures from a real arv-fake-gv-camera-0.8, the camera is killed, and SIGTERM still stops the
// daemon within 3 s, exit 0 (every control write to the vanished camera waits out Aravis'
// retries: 12.6 s measured before the release deadline). Example failure: the unit's
// TimeoutStopSec SIGKILLing a daemon stuck closing a camera nobody can reach.
// A session of the daemon on the fake GigE camera.
bool createGigESession(testing::Daemon& daemon, const v1::CameraSettings& settings,
                       v1::Session& session, const char* uri = FakeGigECamera::kUri) {
    v1::CreateSessionRequest create;
    create.set_specimen("gige");
    create.set_pixel_size_um(4);
    create.set_default_thickness_um(5);
    create.set_camera_uri(uri);
    *create.mutable_camera_settings() = settings;
    return daemon.stub().CreateSession(testing::context().get(), create, &session).ok();
}

TEST(AravisShutdown, AVanishedCameraDoesNotHoldUpShutdown) {
    if (const auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    FakeGigECamera fake;
    ASSERT_TRUE(fake.start());
    testing::ScratchDir dir("microvol-gige");
    testing::Daemon daemon(dir.path());
    ASSERT_TRUE(daemon.ready());
    v1::Session session;
    ASSERT_TRUE(createGigESession(daemon, {}, session));
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    const auto captured = daemon.stub().CaptureSlice(testing::context().get(), capture, &slice);
    ASSERT_TRUE(captured.ok()) << captured.error_message();
    fake.stop();  // SIGKILL: unplugged
    const auto before = std::chrono::steady_clock::now();
    EXPECT_EQ(daemon.stop(), 0);
    const auto took = std::chrono::steady_clock::now() - before;
    std::cout << "[ SHUTDOWN ] with the camera gone: "
              << std::chrono::duration<double>(took).count() << " s\n";
    EXPECT_LT(took, std::chrono::seconds(3));
}

// Purpose: through the daemon, a 10-slice capture over the lossy link completes with every slice
// whole: frames recovered by resends are stored, the unrecoverable ones are discarded and the next
// frame taken, and the session's camera statistics show both. Example failure: a capture failing
// on the first incomplete frame, or a slice stored with a hole.
TEST(AravisPacketResend, ATenSliceCaptureOverALossyLinkCompletes) {
    LossyGigE gige;
    if (const auto reason =
            gige.start({.payloadLossRatio = 0.02, .seed = 13, .refuseResendEvery = 3});
        !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    testing::ScratchDir dir("microvol-gige-lossy");
    testing::Daemon daemon(dir.path());
    ASSERT_TRUE(daemon.ready());
    v1::Session session;
    ASSERT_TRUE(createGigESession(daemon, {}, session, LossyGigE::kUri));
    for (int i = 0; i < 10; ++i) {
        v1::CaptureSliceRequest capture;
        capture.set_session_id(session.id());
        v1::Slice slice;
        const auto status = daemon.stub().CaptureSlice(testing::context().get(), capture, &slice);
        ASSERT_TRUE(status.ok()) << "slice " << i << ": " << status.error_message();
        v1::GetSliceRequest get;
        get.set_session_id(session.id());
        get.set_index(slice.index());
        get.set_image(v1::GetSliceRequest::RAW);
        v1::SliceImage raw;
        ASSERT_TRUE(daemon.stub().GetSlice(testing::context().get(), get, &raw).ok());
        auto image = pipeline::decodeImage(raw.image(), "slice", 0, 64u << 20);
        ASSERT_TRUE(image) << image.error().message();
        EXPECT_TRUE(isIntactFakePattern(*image)) << "slice " << i << " has a hole";
    }
    v1::GetSessionRequest get;
    get.set_id(session.id());
    v1::Session state;
    ASSERT_TRUE(daemon.stub().GetSession(testing::context().get(), get, &state).ok());
    std::cout << "[ RESEND   ] daemon: 10 slices, " << state.camera().packets_resent()
              << " packets resent, " << state.camera().errors() << " frames discarded, "
              << state.camera().packets_missing() << " packets missing\n";
    EXPECT_GT(state.camera().packets_resent(), 0u);
    EXPECT_GT(state.camera().errors(), 0u);  // the refused frames were seen, and passed over
    EXPECT_GE(state.camera().frames_delivered(), 10u);
}

#ifdef MICROVOL_HAVE_ARAVIS
// The exposure, gain and frame rate of one camera read by Aravis itself, not by microvol's
// driver (its own connection, after microvold let the camera go).
struct GigESettings {
    double exposureUs = 0;
    double gainDb = 0;
};
std::optional<GigESettings> readGigESettings(const char* address) {
    GError* error = nullptr;
    ArvCamera* camera = arv_camera_new(address, &error);
    if (camera == nullptr) {
        g_clear_error(&error);
        return std::nullopt;
    }
    GigESettings settings;
    settings.exposureUs = arv_camera_get_exposure_time(camera, &error);
    settings.gainDb = arv_camera_get_gain(camera, &error);
    const bool ok = error == nullptr;
    g_clear_error(&error);
    g_object_unref(camera);
    return ok ? std::optional(settings) : std::nullopt;
}

// Purpose: a session's camera settings reach the real camera and each slice records what it was
// taken with; a change applies from the next capture on. Example failure: settings stored but
// never written to the device, or every slice recording exposure 0 (as before).
TEST(AravisSessionSettings, ExposureAndGainReachTheCameraAndEachSlice) {
    if (const auto reason = FakeGigECamera::unavailableReason(); !reason.empty()) {
        GTEST_SKIP() << reason;
    }
    FakeGigECamera fake;
    ASSERT_TRUE(fake.start());
    testing::ScratchDir dir("microvol-gige-settings");
    testing::Daemon daemon(dir.path());
    ASSERT_TRUE(daemon.ready());
    v1::CameraSettings settings;
    settings.set_exposure_us(12000);
    settings.set_gain_db(3);
    v1::Session session;
    ASSERT_TRUE(createGigESession(daemon, settings, session));
    EXPECT_EQ(session.camera_settings().exposure_us(), 12000);
    const auto capture = [&] {
        v1::CaptureSliceRequest request;
        request.set_session_id(session.id());
        v1::Slice slice;
        const auto status = daemon.stub().CaptureSlice(testing::context().get(), request, &slice);
        EXPECT_TRUE(status.ok()) << status.error_message();
        return slice;
    };
    const v1::Slice first = capture();
    EXPECT_EQ(first.exposure_us(), 12000);
    EXPECT_EQ(first.gain_db(), 3);

    v1::SetCameraSettingsRequest change;
    change.set_session_id(session.id());
    change.mutable_settings()->set_exposure_us(30000);
    change.mutable_settings()->set_gain_db(5);
    v1::Session changed;
    const auto set = daemon.stub().SetCameraSettings(testing::context().get(), change, &changed);
    ASSERT_TRUE(set.ok()) << set.error_message();
    const v1::Slice second = capture();
    EXPECT_EQ(second.exposure_us(), 30000);
    EXPECT_EQ(second.gain_db(), 5);
    EXPECT_EQ(daemon.stop(), 0);

    const auto onCamera = readGigESettings("127.0.0.1");
    ASSERT_TRUE(onCamera) << "the fake camera did not answer Aravis";
    EXPECT_NEAR(onCamera->exposureUs, 30000, 1);
    EXPECT_NEAR(onCamera->gainDb, 5, 0.01);
}

// Purpose: real sections travel intact over the real GigE Vision protocol: a replay of the
// DeepSlice series served by an in-process ArvGvFakeCamera, received by the aravis driver,
// compared byte for byte with the same replay read directly. Example failure: a fill callback
// that copies with the wrong row pitch, or frames served out of order.
TEST(GigeReplay, RealSectionsArriveIntactOverGigEVision) {
    const std::string uri = "replay:" + testing::sampleSeriesDir().string();
    const auto startedReplay = [&]() -> std::unique_ptr<Camera> {
        auto camera = openCamera(uri);
        EXPECT_TRUE(camera) << camera.error().message();
        CameraConfig config;
        config.format = PixelFormat::Mono8;
        EXPECT_TRUE((*camera)->configure(config));
        EXPECT_TRUE((*camera)->start());
        return std::move(*camera);
    };
    std::vector<Frame> expected;
    {
        auto direct = startedReplay();
        for (auto frame = direct->grab(kTimeout); frame; frame = direct->grab(kShortTimeout)) {
            expected.push_back(std::move(*frame));
        }
    }
    ASSERT_EQ(expected.size(), 35u);
    ASSERT_FALSE(std::equal(expected[0].bytes().begin(), expected[0].bytes().end(),
                            expected[1].bytes().begin()));  // the sections differ
    auto server = GigeReplayServer::start(startedReplay(), "127.0.0.1", "microvol-replay");
    ASSERT_TRUE(server) << server.error().message();
    auto client = openCamera("aravis:127.0.0.1");
    ASSERT_TRUE(client) << client.error().message();
    CameraConfig config;
    config.format = PixelFormat::Mono8;
    config.width = expected[0].width();
    config.height = expected[0].height();
    ASSERT_EQ((*client)->validate(config), ConfigStatus::Valid);
    ASSERT_TRUE((*client)->configure(config));
    ASSERT_TRUE((*client)->start());
    // The driver numbers buffers from 0 at start, lost ones included, and the fake camera fills
    // one source frame per buffer: frame n carries section n.
    int compared = 0;
    for (int i = 0; i < 12; ++i) {
        auto frame = (*client)->grab(milliseconds(3000));
        if (!frame && frame.error().code() == ErrorCode::DataLoss) {
            continue;  // a frame lost on the wire also used up its source frame: see sequence
        }
        ASSERT_TRUE(frame) << frame.error().message();
        const std::uint64_t index = frame->sequence;
        ASSERT_LT(index, expected.size());
        ASSERT_EQ(frame->width(), expected[index].width());
        ASSERT_EQ(frame->height(), expected[index].height());
        EXPECT_TRUE(std::equal(frame->bytes().begin(), frame->bytes().end(),
                               expected[index].bytes().begin()))
            << "frame " << frame->sequence << " differs from section " << index;
        ++compared;
    }
    (*client)->stop();
    EXPECT_GE(compared, 10);
    EXPECT_GE((*server)->framesServed(), static_cast<std::uint64_t>(compared));
    EXPECT_EQ((*server)->sourceFailures(), 0u);
}
#endif

// --- V4L2: what can be checked without a device (the rest runs in the kernel VM) ---

TEST(V4l2Uris, BadUrisGetClearErrors) {
    if (!hasDriver("v4l2")) {
        GTEST_SKIP() << "microvol was built without the V4L2 driver";
    }
    const auto error = [](const std::string& uri) {
        auto c = openCamera(uri);
        return c ? Error(ErrorCode::Internal, "opened") : c.error();
    };
    EXPECT_EQ(error("v4l2:/dev/no-such-video").code(), ErrorCode::NotFound);
    const Error notV4l2 = error("v4l2:/dev/null");
    EXPECT_EQ(notV4l2.code(), ErrorCode::InvalidArgument);
    EXPECT_NE(notV4l2.message().find("not a V4L2 device"), std::string::npos) << notV4l2.message();
    EXPECT_NE(error("v4l2:").message().find("needs a device node"), std::string::npos);
    EXPECT_NE(error("v4l2:/dev/video0?speed=2").message().find("option 'speed=2' is unknown"),
              std::string::npos);
    EXPECT_NE(error("v4l2:/dev/video0?source=TOOLONG").message().find("fourcc of 1-4"),
              std::string::npos);
}

TEST(LibcameraUris, UnknownCameraIsNotFoundAndListsWhatLibcameraSees) {
    if (!hasDriver("libcamera")) {
        GTEST_SKIP() << "microvol was built without the libcamera driver";
    }
    auto camera = openCamera("libcamera:/no/such/sensor@1a");
    ASSERT_FALSE(camera);
    EXPECT_EQ(camera.error().code(), ErrorCode::NotFound);
    EXPECT_NE(camera.error().message().find("libcamera sees:"), std::string::npos)
        << camera.error().message();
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
