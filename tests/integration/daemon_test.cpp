// The real microvold binary on a temporary socket and data directory, spoken to with the real
// gRPC client and with the microvol CLI.

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <functional>
#include <sstream>

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "microvol/v1/microvol.grpc.pb.h"
#include "pipeline/io/file_list.h"
#include "tests/support/daemon_process.h"
#include "tests/support/scratch.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;
using testing::context;
using testing::Daemon;

class DaemonTest : public ::testing::Test {
  protected:
    testing::ScratchDir dir_{"microvol-daemon"};
};

TEST_F(DaemonTest, ServesInfoAndSessionsOverItsUnixSocket) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready()) << "microvold did not come up on " << daemon.socket();
    struct stat st {};
    ASSERT_EQ(::stat(daemon.socket().c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0660u);

    v1::ServerInfo info;
    ASSERT_TRUE(daemon.stub().GetServerInfo(context().get(), {}, &info).ok());
    EXPECT_EQ(info.api_version(), "v1");
    EXPECT_NE(std::find(info.drivers().begin(), info.drivers().end(), "replay"),
              info.drivers().end());
    // The project's version (CMakeLists.txt), as both programs say it too.
    EXPECT_EQ(info.server_version(), MICROVOL_PROJECT_VERSION);
    for (const std::string program : {MICROVOLD, MICROVOL_CLI}) {
        const auto version = testing::runCommand(program + " --version");
        EXPECT_EQ(version.exitCode, 0) << version.output;
        EXPECT_EQ(version.output,
                  fs::path(program).filename().string() + " " + MICROVOL_PROJECT_VERSION + "\n");
    }

    v1::CreateSessionRequest request;
    request.set_specimen("mouse brain");
    request.set_pixel_size_um(4.0);
    request.set_default_thickness_um(50.0);
    v1::Session created;
    ASSERT_TRUE(daemon.stub().CreateSession(context().get(), request, &created).ok());
    EXPECT_GT(created.id(), 0);

    request.set_default_thickness_um(-3);
    v1::Session rejected;
    const auto bad = daemon.stub().CreateSession(context().get(), request, &rejected);
    EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(bad.error_message(), "session: default thickness must be > 0 µm, got -3");

    v1::GetSessionRequest get;
    get.set_id(999);
    v1::Session missing;
    const auto notFound = daemon.stub().GetSession(context().get(), get, &missing);
    EXPECT_EQ(notFound.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(notFound.error_message(), "session 999: not found");

    // The CLI against the same daemon.
    const auto cli = testing::runCommand(std::string(MICROVOL_CLI) + " --socket " +
                                         daemon.socket() + " session list");
    ASSERT_EQ(cli.exitCode, 0) << cli.output;
    EXPECT_EQ(nlohmann::json::parse(cli.output)["specimen"], "mouse brain");
    const auto cliBad =
        testing::runCommand(std::string(MICROVOL_CLI) + " --socket " + daemon.socket() +
                            " session create --specimen x --pixel-size 0 --thickness 5");
    EXPECT_NE(cliBad.exitCode, 0);
    EXPECT_NE(cliBad.output.find("pixel size must be > 0"), std::string::npos) << cliBad.output;

    EXPECT_EQ(daemon.stop(), 0);  // SIGTERM: graceful
    EXPECT_FALSE(fs::exists(daemon.socket()));
}

// Purpose: `session set` and `session camera` change the parameters they name and keep the rest —
// SetProcessing and SetCameraSettings take the whole set, so the CLI writes the options given
// over the session's current parameters (it used to send its own defaults for the rest: a new
// exposure reset the format, a new contrast dropped segmentation and zones unless repeated).
// The groups are switched off by name (--no-segment, --no-zones), a segmentation option without
// segmentation is refused naming it, and a refused change leaves the session as it was.
TEST_F(DaemonTest, SessionSetAndCameraChangeOnlyTheOptionsGiven) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon.socket() + " ";
    const auto run = [&](const std::string& args) { return testing::runCommand(cli + args); };
    const auto processing = [](const testing::CommandResult& r) {
        return nlohmann::json::parse(r.output)["processing"];
    };

    const auto refusedCreate =
        run("session create --specimen x --pixel-size 1 --thickness 5 --threshold 100");
    EXPECT_NE(refusedCreate.exitCode, 0);
    EXPECT_NE(refusedCreate.output.find("--threshold is a segmentation option: add --segment"),
              std::string::npos)
        << refusedCreate.output;
    const auto created =
        run("session create --specimen x --pixel-size 1 --thickness 5 --median 5 --no-mirror "
            "--segment --min-size 20 --zones --format Mono16 --exposure 12000");
    ASSERT_EQ(created.exitCode, 0) << created.output;
    const std::string id = std::to_string(nlohmann::json::parse(created.output)["id"].get<int>());
    EXPECT_EQ(processing(created)["median"], 5);
    EXPECT_EQ(processing(created)["mirror"], false);
    EXPECT_EQ(processing(created)["segmentation"]["min_size"], 20);
    EXPECT_FALSE(processing(created)["segmentation"].contains("threshold"));  // Otsu, pending
    EXPECT_TRUE(processing(created).contains("zones"));
    const auto gain = run("session camera " + id + " --gain 3");
    ASSERT_EQ(gain.exitCode, 0) << gain.output;
    const auto camera = nlohmann::json::parse(gain.output)["camera_settings"];
    EXPECT_EQ(camera["gain_db"], 3.0);
    EXPECT_EQ(camera["format"], "Mono16");
    EXPECT_EQ(camera["exposure_us"], 12000.0);
    const auto noCamera = run("session camera " + id);
    EXPECT_NE(noCamera.exitCode, 0);
    EXPECT_NE(noCamera.output.find("session " + id + ": nothing to change"), std::string::npos)
        << noCamera.output;
    const auto badGain = run("session camera " + id + " --gain 300");
    EXPECT_NE(badGain.exitCode, 0);
    EXPECT_NE(badGain.output.find("gain must be within -100..100 dB, got 300"), std::string::npos)
        << badGain.output;

    const auto contrast = run("session set " + id + " --contrast clahe");
    ASSERT_EQ(contrast.exitCode, 0) << contrast.output;
    auto p = processing(contrast);
    EXPECT_EQ(p["contrast"], "clahe");
    EXPECT_EQ(p["median"], 5);
    EXPECT_EQ(p["mirror"], false);
    EXPECT_EQ(p["segmentation"]["min_size"], 20);
    EXPECT_TRUE(p.contains("zones"));

    const auto threshold = run("session set " + id + " --threshold 90 --invert --mirror");
    ASSERT_EQ(threshold.exitCode, 0) << threshold.output;
    p = processing(threshold);
    EXPECT_EQ(p["segmentation"]["threshold"], 90);
    EXPECT_EQ(p["segmentation"]["invert"], true);
    EXPECT_EQ(p["segmentation"]["min_size"], 20);
    EXPECT_EQ(p["mirror"], true);
    // --disk 0 means no open/close here as in the offline commands (the API's field has
    // presence: only an unset one is the default, 3).
    const auto noDisk = run("session set " + id + " --disk 0");
    ASSERT_EQ(noDisk.exitCode, 0) << noDisk.output;
    EXPECT_EQ(processing(noDisk)["segmentation"]["disk"], 0);
    const auto otsu = run("session set " + id + " --threshold otsu --no-invert");
    ASSERT_EQ(otsu.exitCode, 0) << otsu.output;
    EXPECT_FALSE(processing(otsu)["segmentation"].contains("threshold"));
    EXPECT_EQ(processing(otsu)["segmentation"]["invert"], false);

    const auto off = run("session set " + id + " --no-segment --no-zones");
    ASSERT_EQ(off.exitCode, 0) << off.output;
    p = processing(off);
    EXPECT_FALSE(p.contains("segmentation"));
    EXPECT_FALSE(p.contains("zones"));
    EXPECT_EQ(p["contrast"], "clahe");

    // Refused, each naming its rule; the session keeps what it had.
    const std::vector<std::pair<std::string, std::string>> refused{
        {"--min-size 3", "--min-size is a segmentation option: add --segment"},
        {"--segment --threshold dark", "--threshold must be a gray level or otsu, got 'dark'"},
        {"--median 4", "median must be 0, 1 or odd (3..255), got 4"},
        {"", "session " + id + ": nothing to change"},
        {"--no-zones --zone-table t.json", "--no-zones stops mapping zones"},
    };
    for (const auto& [args, message] : refused) {
        const auto r = run("session set " + id + " " + args);
        EXPECT_NE(r.exitCode, 0) << args;
        EXPECT_NE(r.output.find(message), std::string::npos) << args << ": " << r.output;
    }
    const auto shown = run("session show " + id);
    ASSERT_EQ(shown.exitCode, 0) << shown.output;
    EXPECT_EQ(processing(shown), processing(off));
    EXPECT_EQ(nlohmann::json::parse(shown.output)["camera_settings"], camera);
}

// Purpose: a client that stays connected without a call does not hold up SIGTERM — the stop
// waits for calls, not for connections. gRPC's Shutdown alone waited its whole 2 s grace for such
// a connection (every stop of a daemon with a client attached took 2.0-2.1 s); microvold closes
// it as soon as no call is left (0.1 s measured). Example failure: the stop taking the grace.
TEST_F(DaemonTest, AClientThatStaysConnectedDoesNotHoldUpTheStop) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    v1::ServerInfo info;
    ASSERT_TRUE(daemon.stub().GetServerInfo(context().get(), {}, &info).ok());
    // The channel is connected and carries no call.
    const auto before = std::chrono::steady_clock::now();
    EXPECT_EQ(daemon.stop(), 0);
    const double took =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - before).count();
    EXPECT_LT(took, 1.5) << "SIGTERM took " << took << " s: it waited for the idle connection";
}

TEST_F(DaemonTest, SessionsSurviveARestartAndAKill) {
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        v1::CreateSessionRequest request;
        request.set_specimen("first");
        request.set_pixel_size_um(1);
        request.set_default_thickness_um(5);
        v1::Session s;
        ASSERT_TRUE(daemon.stub().CreateSession(context().get(), request, &s).ok());
    }  // SIGKILL: no graceful shutdown
    Daemon again(dir_.path());
    ASSERT_TRUE(again.ready());
    v1::ListSessionsResponse list;
    ASSERT_TRUE(again.stub().ListSessions(context().get(), {}, &list).ok());
    ASSERT_EQ(list.sessions_size(), 1);
    EXPECT_EQ(list.sessions(0).specimen(), "first");
}

// A session's camera settings: validated with the rule named, stored across a restart, applied
// from the next capture on (here the replay camera's pixel format, read back from the stored
// TIFF by OpenCV), and exposure/gain a replay cannot set recorded as 0 (unknown), not as asked.
TEST_F(DaemonTest, CameraSettingsAreValidatedStoredAndApplied) {
    v1::CreateSessionRequest create;
    create.set_specimen("settings");
    create.set_pixel_size_um(4);
    create.set_default_thickness_um(50);
    create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
    std::int64_t id = 0;
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        v1::Session session;
        auto bad = create;
        bad.mutable_camera_settings()->set_exposure_us(-5);
        auto refused = daemon.stub().CreateSession(context().get(), bad, &session);
        EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_EQ(refused.error_message(),
                  "camera settings: exposure must be within 0..60000000 µs, got -5");
        bad = create;
        bad.mutable_camera_settings()->set_format("Mono12");
        refused = daemon.stub().CreateSession(context().get(), bad, &session);
        EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_NE(refused.error_message().find("Mono12"), std::string::npos)
            << refused.error_message();
        v1::ListSessionsResponse none;
        ASSERT_TRUE(daemon.stub().ListSessions(context().get(), {}, &none).ok());
        EXPECT_EQ(none.sessions_size(), 0);  // nothing was created

        create.mutable_camera_settings()->set_format("Mono8");
        create.mutable_camera_settings()->set_exposure_us(8000);
        ASSERT_TRUE(daemon.stub().CreateSession(context().get(), create, &session).ok());
        id = session.id();
        v1::SetCameraSettingsRequest change;
        change.set_session_id(id);
        change.mutable_settings()->set_format("RGB8");
        change.mutable_settings()->set_gain_db(150);
        v1::Session changed;
        refused = daemon.stub().SetCameraSettings(context().get(), change, &changed);
        EXPECT_EQ(refused.error_message(),
                  "camera settings: gain must be within -100..100 dB, got 150");
        change.set_session_id(999);
        change.mutable_settings()->set_gain_db(0);
        refused = daemon.stub().SetCameraSettings(context().get(), change, &changed);
        EXPECT_EQ(refused.error_code(), grpc::StatusCode::NOT_FOUND);
    }
    Daemon daemon(dir_.path());  // the settings outlive the daemon
    ASSERT_TRUE(daemon.ready());
    v1::GetSessionRequest get;
    get.set_id(id);
    v1::Session stored;
    ASSERT_TRUE(daemon.stub().GetSession(context().get(), get, &stored).ok());
    EXPECT_EQ(stored.camera_settings().format(), "Mono8");
    EXPECT_EQ(stored.camera_settings().exposure_us(), 8000);
    const auto captureChannels = [&](v1::Slice& slice) {
        v1::CaptureSliceRequest capture;
        capture.set_session_id(id);
        const auto status = daemon.stub().CaptureSlice(context().get(), capture, &slice);
        EXPECT_TRUE(status.ok()) << status.error_message();
        v1::GetSliceRequest request;
        request.set_session_id(id);
        request.set_index(slice.index());
        request.set_image(v1::GetSliceRequest::RAW);
        v1::SliceImage image;
        EXPECT_TRUE(daemon.stub().GetSlice(context().get(), request, &image).ok());
        const std::string& tiff = image.image();
        const cv::Mat pixels = cv::imdecode(
            cv::Mat(1, static_cast<int>(tiff.size()), CV_8UC1, const_cast<char*>(tiff.data())),
            cv::IMREAD_UNCHANGED);
        return pixels.channels();
    };
    v1::Slice first;
    EXPECT_EQ(captureChannels(first), 1);
    EXPECT_EQ(first.exposure_us(), 0);  // a replay has no exposure to set
    v1::SetCameraSettingsRequest change;
    change.set_session_id(id);
    change.mutable_settings()->set_format("RGB8");
    v1::Session changed;
    ASSERT_TRUE(daemon.stub().SetCameraSettings(context().get(), change, &changed).ok());
    EXPECT_EQ(changed.camera_settings().format(), "RGB8");
    v1::Slice second;
    EXPECT_EQ(captureChannels(second), 3);
    EXPECT_EQ(second.index(), first.index() + 1);
}

// The camera, live: frames downscaled to the asked size with the camera's aspect, looking like
// the section (compared with the file itself, resized by OpenCV here), the replay's preview
// taking nothing (the capture after it stores the frame it showed, with no frame reported
// lost), bad options refused with their rule, and no preview while continuous capture runs.
TEST_F(DaemonTest, PreviewShowsTheNextSectionWithoutTakingIt) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    v1::CreateSessionRequest create;
    create.set_specimen("preview");
    create.set_pixel_size_um(4);
    create.set_default_thickness_um(50);
    create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
    create.mutable_camera_settings()->set_format("Mono8");
    v1::Session session;
    ASSERT_TRUE(daemon.stub().CreateSession(context().get(), create, &session).ok());

    v1::PreviewCameraRequest request;
    request.set_session_id(session.id());
    request.set_max_side(128);
    request.set_frame_rate(30);
    std::vector<v1::PreviewFrame> frames;
    {
        grpc::ClientContext c;
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
        auto stream = daemon.stub().PreviewCamera(&c, request);
        v1::PreviewFrame frame;
        while (frames.size() < 3 && stream->Read(&frame)) {
            frames.push_back(frame);
        }
        c.TryCancel();
        (void)stream->Finish();
    }
    ASSERT_EQ(frames.size(), 3u);
    // The first file of the series, in the replay's (natural) order, in gray.
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(MICROVOL_SAMPLE_SERIES)) {
        if (entry.path().extension() != ".json") {
            files.push_back(entry.path());
        }
    }
    std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
        return pipeline::naturalLess(a.filename().string(), b.filename().string());
    });
    const cv::Mat section = cv::imread(files.front().string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(section.empty());
    for (const auto& frame : frames) {
        EXPECT_EQ(frame.sequence(), frames.front().sequence());  // nothing was taken
        EXPECT_EQ(frame.camera_width(), section.cols);
        EXPECT_EQ(frame.camera_height(), section.rows);
        const cv::Mat jpeg = cv::imdecode(cv::Mat(1, static_cast<int>(frame.jpeg().size()), CV_8UC1,
                                                  const_cast<char*>(frame.jpeg().data())),
                                          cv::IMREAD_UNCHANGED);
        ASSERT_FALSE(jpeg.empty());
        EXPECT_EQ(std::max(jpeg.cols, jpeg.rows), 128);
        EXPECT_EQ(jpeg.cols, frame.width());
        EXPECT_NEAR(static_cast<double>(jpeg.cols) / jpeg.rows,
                    static_cast<double>(section.cols) / section.rows, 0.02);
        cv::Mat expected;
        cv::resize(section, expected, jpeg.size(), 0, 0, cv::INTER_AREA);
        EXPECT_LT(cv::norm(jpeg, expected, cv::NORM_L1) / static_cast<double>(jpeg.total()), 6.0)
            << "the preview does not look like the section";
    }

    // The same from a terminal: `microvol camera-preview` writes each frame over its file and
    // prints it; it takes nothing either.
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon.socket() +
                            " camera-preview --session " + std::to_string(session.id()) + " -o " +
                            (dir_.path() / "focus.jpg").string();
    const auto shown = testing::runCommand(cli + " --frames 2 --max-side 96");
    ASSERT_EQ(shown.exitCode, 0) << shown.output;
    std::istringstream lines(shown.output);
    int printed = 0;
    for (std::string line; std::getline(lines, line); ++printed) {
        const auto j = nlohmann::json::parse(line);
        EXPECT_EQ(j["sequence"], frames.front().sequence());
        EXPECT_EQ(std::max(j["width"].get<int>(), j["height"].get<int>()), 96);
        EXPECT_EQ(j["camera_width"], section.cols);
    }
    EXPECT_EQ(printed, 2);
    const cv::Mat focus = cv::imread((dir_.path() / "focus.jpg").string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(focus.empty());
    EXPECT_EQ(std::max(focus.cols, focus.rows), 96);
    const auto tooSmall = testing::runCommand(cli + " --max-side 5");
    EXPECT_NE(tooSmall.exitCode, 0);
    EXPECT_NE(tooSmall.output.find("max_side must be within 16..4096 px, got 5"), std::string::npos)
        << tooSmall.output;

    // Subscribed first, so the capture's events are all seen.
    grpc::ClientContext watching;
    watching.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    v1::WatchEventsRequest watch;
    watch.set_session_id(session.id());
    auto events = daemon.stub().WatchEvents(&watching, watch);
    v1::Event event;
    ASSERT_TRUE(events->Read(&event));
    ASSERT_EQ(event.kind(), "watching");
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    ASSERT_TRUE(daemon.stub().CaptureSlice(context().get(), capture, &slice).ok());
    EXPECT_EQ(slice.sequence(), frames.front().sequence());
    bool dropped = false;
    while (events->Read(&event) && event.kind() != "captured") {
        dropped = dropped || event.kind() == "dropped";
    }
    EXPECT_EQ(event.kind(), "captured");
    EXPECT_FALSE(dropped) << "a preview counted as a lost frame";
    watching.TryCancel();
    (void)events->Finish();

    const auto refusal = [&](const v1::PreviewCameraRequest& bad) {
        grpc::ClientContext c;
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
        auto stream = daemon.stub().PreviewCamera(&c, bad);
        v1::PreviewFrame frame;
        while (stream->Read(&frame)) {
        }
        return stream->Finish();
    };
    auto tiny = request;
    tiny.set_max_side(5);
    const auto refused = refusal(tiny);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(refused.error_message(), "preview: max_side must be within 16..4096 px, got 5");
    v1::StartCaptureRequest start;
    start.set_session_id(session.id());
    v1::Session running;
    ASSERT_TRUE(daemon.stub().StartCapture(context().get(), start, &running).ok());
    const auto busy = refusal(request);
    EXPECT_EQ(busy.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(busy.error_message().find("capturing continuously"), std::string::npos)
        << busy.error_message();
    const auto busyCli = testing::runCommand(cli);
    EXPECT_NE(busyCli.exitCode, 0);
    EXPECT_NE(busyCli.output.find("capturing continuously"), std::string::npos) << busyCli.output;
    v1::StopCaptureRequest stop;
    stop.set_session_id(session.id());
    v1::CaptureSummary summary;
    EXPECT_TRUE(daemon.stub().StopCapture(context().get(), stop, &summary).ok());
}

// The microtome workflow through the daemon: capture slices one by one from a replay camera with
// their thicknesses; each is stored before the call returns and survives a kill.
TEST_F(DaemonTest, CapturedSlicesAreStoredWithTheirThicknesses) {
    const std::string cli = std::string(MICROVOL_CLI) + " --socket ";
    std::string socket;
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        socket = daemon.socket();
        v1::CreateSessionRequest request;
        request.set_specimen("mouse brain");
        request.set_pixel_size_um(4);
        request.set_default_thickness_um(50);
        request.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
        v1::Session session;
        ASSERT_TRUE(daemon.stub().CreateSession(context().get(), request, &session).ok());
        const std::string id = std::to_string(session.id());

        const auto two = testing::runCommand(cli + socket + " capture --session " + id +
                                             " --thickness 40 --count 2");
        ASSERT_EQ(two.exitCode, 0) << two.output;
        const auto third =
            testing::runCommand(cli + socket + " capture --session " + id + " --thickness 0");
        ASSERT_EQ(third.exitCode, 0) << third.output;
        const auto bad =
            testing::runCommand(cli + socket + " capture --session " + id + " --thickness -3");
        EXPECT_NE(bad.exitCode, 0);
        EXPECT_NE(bad.output.find("slice 3: thickness must be > 0 µm, got -3"), std::string::npos)
            << bad.output;
        const auto noSession =
            testing::runCommand(cli + socket + " capture --session 99 --thickness 5");
        EXPECT_NE(noSession.output.find("session 99: not found"), std::string::npos)
            << noSession.output;
    }  // SIGKILL
    Daemon again(dir_.path());
    ASSERT_TRUE(again.ready());
    const auto list = testing::runCommand(cli + again.socket() + " slices --session 1");
    ASSERT_EQ(list.exitCode, 0) << list.output;
    std::vector<nlohmann::json> slices;
    std::istringstream lines(list.output);
    for (std::string line; std::getline(lines, line);) {
        slices.push_back(nlohmann::json::parse(line));
    }
    ASSERT_EQ(slices.size(), 3u);
    EXPECT_EQ(slices[0]["thickness_um"], 40.0);
    EXPECT_EQ(slices[2]["thickness_um"], 50.0);  // 0 = the session's default
    EXPECT_EQ(slices[1]["sequence"].get<std::uint64_t>(),
              slices[0]["sequence"].get<std::uint64_t>() + 1);
    for (const auto& s : slices) {
        EXPECT_TRUE(fs::exists(s["file"].get<std::string>())) << s.dump();
        EXPECT_EQ(s["bit_depth"], 8);
    }
}

// Purpose: one daemon per data directory, and what it creates is not world-readable. A second
// microvold on the same data exits with the holder's pid and leaves the first one's socket alone
// (before: it deleted it on exit, and the first was unreachable); started with umask 0, the
// daemon still creates its socket 0660 and its files without any access for others.
TEST_F(DaemonTest, OneDaemonPerDataDirectoryAndPrivateFiles) {
    const mode_t previous = ::umask(0);  // the child inherits it
    Daemon daemon(dir_.path());
    ::umask(previous);
    ASSERT_TRUE(daemon.ready());
    const auto second =
        testing::runCommand(std::string(MICROVOLD) + " --data-dir " + dir_.path().string() +
                            " --socket " + (dir_ / "other.sock"));
    EXPECT_EQ(second.exitCode, 1);
    EXPECT_NE(second.output.find("is in use by another microvold (pid " +
                                 std::to_string(daemon.pid()) + ")"),
              std::string::npos)
        << second.output;
    // Another data directory cannot take the first one's socket either.
    const auto socketTaken =
        testing::runCommand(std::string(MICROVOLD) + " --data-dir " + (dir_ / "elsewhere") +
                            " --socket " + daemon.socket());
    EXPECT_EQ(socketTaken.exitCode, 1);
    EXPECT_NE(socketTaken.output.find("is in use by another process"), std::string::npos)
        << socketTaken.output;
    v1::ServerInfo info;
    EXPECT_TRUE(daemon.stub().GetServerInfo(context().get(), {}, &info).ok());  // still served

    struct stat st {};
    ASSERT_EQ(::stat(daemon.socket().c_str(), &st), 0);
    EXPECT_EQ(st.st_mode & 0777, 0660u);
    v1::CreateSessionRequest request;
    request.set_specimen("private");
    request.set_pixel_size_um(4.0);
    request.set_default_thickness_um(50.0);
    v1::Session created;
    ASSERT_TRUE(daemon.stub().CreateSession(context().get(), request, &created).ok());
    int checked = 0;
    for (const auto& entry : fs::recursive_directory_iterator(dir_.path())) {
        if (entry.is_symlink() || entry.path() == daemon.socket()) {
            continue;
        }
        ASSERT_EQ(::stat(entry.path().c_str(), &st), 0);
        EXPECT_EQ(st.st_mode & 0007, 0u) << entry.path() << " is open to others";
        ++checked;
    }
    EXPECT_GT(checked, 2);  // at least the catalog, the lock and the sessions directory
}

// Purpose: a client names paths on the daemon's host only beneath its roots. With microvold's
// defaults, a replay camera outside <data>/replay and an OME-Zarr store outside <data>/exports
// are refused with PERMISSION_DENIED before anything is opened — the same message whether the
// file exists or not — and a store inside the export root is written.
TEST_F(DaemonTest, ClientPathsStayBeneathTheRoots) {
    const fs::path data = dir_.path() / "data";
    Daemon daemon(data, {}, testing::DaemonRoots::kDaemonDefaults);
    ASSERT_TRUE(daemon.ready());
    std::ofstream(dir_ / "secret.png") << "not for viewers";
    const auto create = [&](const std::string& uri, v1::Session* out) {
        v1::CreateSessionRequest request;
        request.set_specimen("roots");
        request.set_pixel_size_um(4.0);
        request.set_default_thickness_um(50.0);
        request.set_camera_uri(uri);
        return daemon.stub().CreateSession(context().get(), request, out);
    };
    v1::Session ignored;
    const auto existing = create("replay:" + (dir_ / "secret.png"), &ignored);
    const auto missing = create("replay:" + (dir_ / "absent.png"), &ignored);
    EXPECT_EQ(existing.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    EXPECT_EQ(missing.error_code(), grpc::StatusCode::PERMISSION_DENIED);
    const auto tail = [](const std::string& m) { return m.substr(m.find("' is not")); };
    EXPECT_EQ(tail(existing.error_message()), tail(missing.error_message()));
    EXPECT_NE(existing.error_message().find((data / "replay").string()), std::string::npos)
        << existing.error_message();

    // A camera inside the replay root works; its volume exports only into the export root.
    fs::copy(fs::path(MICROVOL_SAMPLE_SERIES), data / "replay" / "series");
    v1::Session session;
    ASSERT_TRUE(create("replay:" + (data / "replay" / "series").string(), &session).ok());
    grpc::ClientContext watching;
    watching.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    v1::WatchEventsRequest watch;
    watch.set_session_id(session.id());
    auto events = daemon.stub().WatchEvents(&watching, watch);
    v1::Event event;
    ASSERT_TRUE(events->Read(&event));  // "watching": from here nothing is missed
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session.id());
    v1::Slice slice;
    ASSERT_TRUE(daemon.stub().CaptureSlice(context().get(), capture, &slice).ok());
    bool volume = false;
    while (!volume && events->Read(&event)) {
        volume = event.kind() == "volume";
    }
    ASSERT_TRUE(volume) << "the slice never reached the volume";
    watching.TryCancel();
    (void)events->Finish();
    const auto exportTo = [&](const fs::path& path) {
        grpc::ClientContext c;
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
        v1::ExportZarrRequest request;
        request.set_session_id(session.id());
        request.set_path(path.string());
        auto reader = daemon.stub().ExportZarr(&c, request);
        v1::ExportZarrProgress progress;
        while (reader->Read(&progress)) {
        }
        return reader->Finish();
    };
    for (const auto& outside : {dir_.path() / "x.ome.zarr", data / "exports" / ".." / "y.ome.zarr",
                                fs::path("/tmp/z.ome.zarr")}) {
        const auto refused = exportTo(outside);
        EXPECT_EQ(refused.error_code(), grpc::StatusCode::PERMISSION_DENIED)
            << outside << ": " << refused.error_message();
        EXPECT_FALSE(fs::exists(outside)) << outside;
    }
    const auto written = exportTo(data / "exports" / "v.ome.zarr");
    EXPECT_TRUE(written.ok()) << written.error_message();
    EXPECT_TRUE(fs::exists(data / "exports" / "v.ome.zarr" / ".zattrs"));
}

TEST(DaemonConfigCheck, BadConfigurationFailsStartupNamingTheKey) {
    testing::ScratchDir dir{"microvol-config"};
    std::ofstream(dir / "bad.yaml") << "data_dir: " << dir.path().string() << "\nworkers: 4\n";
    const auto bad =
        testing::runCommand(std::string(MICROVOLD) + " --config " + (dir / "bad.yaml"));
    EXPECT_EQ(bad.exitCode, 2);
    EXPECT_NE(bad.output.find("unknown key 'workers'"), std::string::npos) << bad.output;
    std::ofstream(dir / "good.yaml")
        << "data_dir: " << dir.path().string() << "\nlog_level: warn\n";
    const auto good =
        testing::runCommand(std::string(MICROVOLD) + " --config " + (dir / "good.yaml") +
                            " --check-config --socket " + (dir / "s.sock"));
    ASSERT_EQ(good.exitCode, 0) << good.output;
    const auto effective = nlohmann::json::parse(good.output);
    EXPECT_EQ(effective["log_level"], "warn");
    EXPECT_EQ(effective["socket"], dir / "s.sock");  // the command line overrides the file
}

TEST(DaemonCli, UnreachableDaemonIsAOneLineError) {
    const auto r = testing::runCommand(std::string(MICROVOL_CLI) +
                                       " --socket /nonexistent/microvold.sock info");
    EXPECT_NE(r.exitCode, 0);
    EXPECT_NE(r.output.find("cannot reach microvold at unix:/nonexistent/microvold.sock"),
              std::string::npos)
        << r.output;
}

// Purpose: a full disk loses nothing and stops nothing for good. On a 32 MiB tmpfs, slices are
// captured and processed; the daemon is restarted with the file system full but for the room
// SQLite's shared memory needs, so re-processing the stored slices cannot record its results:
// processing pauses (one "error" event saying no space is left), a capture is refused
// RESOURCE_EXHAUSTED and stores nothing, no slice is marked failed; once the filler is removed
// processing resumes by itself, the volume holds every slice and capture works again. Needs root
// (mount); skipped otherwise. Example failure: slices marked failed and left out of the volume
// for good, or a capture acknowledged and then lost.
TEST_F(DaemonTest, AFullDiskLosesNothingAndResumes) {
    const fs::path mount = dir_.path() / "fs";
    fs::create_directories(mount);
    if (::geteuid() != 0 ||
        testing::runCommand("mount -t tmpfs -o size=32m tmpfs " + mount.string()).exitCode != 0) {
        GTEST_SKIP() << "mounting a small tmpfs needs root (the disk-full case)";
    }
    struct Unmount {
        fs::path path;
        ~Unmount() { testing::runCommand("umount -l " + path.string()); }
    } unmount{mount};
    const fs::path data = mount / "d";
    constexpr int kSlices = 6;
    std::int64_t session = 0;
    const auto stateOf = [&](Daemon& daemon) {
        v1::GetSessionRequest get;
        get.set_id(session);
        v1::Session state;
        EXPECT_TRUE(daemon.stub().GetSession(context().get(), get, &state).ok());
        return state;
    };
    // Reads the session's events until `done` holds at one (the first, "watching", included: a
    // state reached before the stream began is seen too), or the stream ends.
    const auto waitForEvent = [&](Daemon& daemon,
                                  const std::function<bool(const v1::Event&)>& done) {
        grpc::ClientContext c;
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(90));
        v1::WatchEventsRequest watch;
        watch.set_session_id(session);
        auto events = daemon.stub().WatchEvents(&c, watch);
        v1::Event event;
        bool seen = false;
        while (!seen && events->Read(&event)) {
            seen = done(event);
        }
        c.TryCancel();
        (void)events->Finish();
        return seen;
    };
    {
        Daemon daemon(data);
        ASSERT_TRUE(daemon.ready());
        v1::CreateSessionRequest create;
        create.set_specimen("full disk");
        create.set_pixel_size_um(4);
        create.set_default_thickness_um(50);
        create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
        v1::Session created;
        ASSERT_TRUE(daemon.stub().CreateSession(context().get(), create, &created).ok());
        session = created.id();
        for (int k = 0; k < kSlices; ++k) {
            v1::CaptureSliceRequest capture;
            capture.set_session_id(session);
            v1::Slice slice;
            ASSERT_TRUE(daemon.stub().CaptureSlice(context().get(), capture, &slice).ok());
        }
        ASSERT_TRUE(waitForEvent(daemon, [&](const v1::Event&) {
            return stateOf(daemon).volume_slices() == static_cast<std::uint64_t>(kSlices);
        }));
        ASSERT_EQ(daemon.stop(), 0);
    }
    // Full but for 40 KiB: SQLite's shared memory (32 KiB) fits, its log does not grow much.
    struct statvfs space {};
    ASSERT_EQ(::statvfs(mount.c_str(), &space), 0);
    const auto free = static_cast<off_t>(space.f_bavail * space.f_frsize);
    const fs::path filler = mount / "filler";
    {
        const int fd = ::open(filler.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0600);
        ASSERT_GE(fd, 0);
        ASSERT_EQ(::posix_fallocate(fd, 0, free - (40 << 10)), 0);
        ::close(fd);
    }
    Daemon daemon(data);
    ASSERT_TRUE(daemon.ready());
    std::string paused;
    ASSERT_TRUE(waitForEvent(daemon, [&](const v1::Event&) {
        paused = stateOf(daemon).processing_paused();
        return !paused.empty();
    }));
    EXPECT_NE(paused.find("no space left"), std::string::npos) << paused;
    v1::CaptureSliceRequest capture;
    capture.set_session_id(session);
    v1::Slice slice;
    const auto refused = daemon.stub().CaptureSlice(context().get(), capture, &slice);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << refused.error_message();
    EXPECT_NE(refused.error_message().find("no space left"), std::string::npos)
        << refused.error_message();
    EXPECT_EQ(stateOf(daemon).slices_failed(), 0u);  // nothing marked failed

    fs::remove(filler);
    ASSERT_TRUE(waitForEvent(daemon, [&](const v1::Event&) {
        return stateOf(daemon).volume_slices() == static_cast<std::uint64_t>(kSlices);
    })) << "processing did not resume once space was back";
    EXPECT_EQ(stateOf(daemon).slices_failed(), 0u);
    EXPECT_EQ(stateOf(daemon).processing_paused(), "");
    ASSERT_TRUE(daemon.stub().CaptureSlice(context().get(), capture, &slice).ok());
    EXPECT_EQ(slice.index(), kSlices);
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse slices;
    ASSERT_TRUE(daemon.stub().ListSlices(context().get(), list, &slices).ok());
    EXPECT_EQ(slices.slices_size(), kSlices + 1);
    EXPECT_EQ(daemon.stop(), 0);
}

}  // namespace
}  // namespace microvol
