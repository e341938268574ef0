// The daemon's live volume end to end, through the real microvold: replay capture of real
// sections with their thicknesses -> processed -> registered -> volume versions -> rendered ->
// exported, with the events in order; bad requests; concurrent renders during capture; and a
// SIGKILL in the middle of capturing and processing.

#include <algorithm>
#include <array>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <sqlite3.h>

#include "daemon/session/plane_cache.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image_file.h"
#include "pipeline/stages/zones.h"
#include "pipeline/stages/zones_geojson.h"
#include "tests/support/daemon_process.h"
#include "tests/support/sanitizers.h"
#include "tests/support/scratch.h"

namespace microvol {
namespace {

// A binary STL file's bytes (80-byte header, triangle count, 50 bytes a triangle) and its
// triangle count; the count is 0 when the file is shorter than its header or its size does not
// match the count.
struct Stl {
    std::string bytes;
    std::uint32_t triangles = 0;
};
Stl stlOf(std::string bytes) {
    Stl stl{std::move(bytes), 0};
    if (stl.bytes.size() >= 84) {
        std::memcpy(&stl.triangles, stl.bytes.data() + 80, sizeof stl.triangles);
        if (stl.bytes.size() != 84u + 50u * stl.triangles) {
            stl.triangles = 0;
        }
    }
    return stl;
}
Stl readStl(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    return stlOf(std::string((std::istreambuf_iterator<char>(in)), {}));
}

namespace fs = std::filesystem;
using std::chrono::seconds;
using testing::context;
using testing::Daemon;

constexpr double kPixelSizeUm = 4.0;

// Events of one session, read on their own thread; waits use a condition variable.
class EventLog {
  public:
    EventLog(v1::Microvol::Stub& stub, std::int64_t session) {
        v1::WatchEventsRequest request;
        request.set_session_id(session);
        reader_ = stub.WatchEvents(&context_, request);
        thread_ = std::thread([this] {
            v1::Event event;
            while (reader_->Read(&event)) {
                std::lock_guard lock(mutex_);
                events_.push_back(event);
                changed_.notify_all();
            }
        });
        // The subscription stands once "watching" arrived: nothing after it is missed.
        waitFor([](const std::vector<v1::Event>& e) { return !e.empty(); });
    }
    ~EventLog() {
        context_.TryCancel();
        thread_.join();
        (void)reader_->Finish();
    }
    // Waits (up to 60 s) until `done(events)`; returns whether it became true.
    bool waitFor(const std::function<bool(const std::vector<v1::Event>&)>& done) {
        std::unique_lock lock(mutex_);
        return changed_.wait_for(lock, seconds(60), [&] { return done(events_); });
    }
    // Until a volume holding `slices` slices was published.
    bool waitForSlices(std::uint64_t slices) {
        return waitFor([slices](const std::vector<v1::Event>& events) {
            return std::any_of(events.begin(), events.end(), [&](const v1::Event& e) {
                return e.kind() == "volume" && e.count() >= slices;
            });
        });
    }
    std::vector<v1::Event> events() {
        std::lock_guard lock(mutex_);
        return events_;
    }

  private:
    grpc::ClientContext context_;
    std::unique_ptr<grpc::ClientReader<v1::Event>> reader_;
    std::mutex mutex_;
    std::condition_variable changed_;
    std::vector<v1::Event> events_;
    std::thread thread_;
};

class LiveVolumeTest : public ::testing::Test {
  protected:
    // A configuration allowing renders far beyond the default render-cost limit
    // (render_max_gigasamples), for the tests that need renders to take long.
    fs::path costlyConfig() {
        const fs::path config = dir_.path() / "costly.yaml";
        std::ofstream(config) << "render_max_gigasamples: 1000000\n";
        return config;
    }
    // A 4096x4096 render at step 0.05: about 40 s of both cores on a one-slice volume (measured
    // offline).
    static v1::RenderRequest heavyRender(std::int64_t session) {
        v1::RenderRequest request = smallRender(session);
        request.mutable_parameters()->set_width(4096);
        request.mutable_parameters()->set_height(4096);
        request.mutable_parameters()->set_step_voxels(0.05);
        request.mutable_parameters()->set_zoom(4);
        return request;
    }
    static v1::RenderRequest smallRender(std::int64_t session) {
        v1::RenderRequest request;
        request.set_session_id(session);
        request.mutable_parameters()->set_width(64);
        request.mutable_parameters()->set_height(64);
        return request;
    }
    // A session whose volume holds its first slice.
    std::int64_t sessionWithOneSlice(Daemon& daemon) {
        const std::int64_t session = createSession(daemon);
        EventLog log(daemon.stub(), session);
        EXPECT_TRUE(capture(daemon, session, 50).ok());
        EXPECT_TRUE(log.waitForSlices(1));
        return session;
    }
    // A new session with `count` slices captured and in its volume (0 when that failed).
    std::int64_t sessionWithSlices(Daemon& daemon, int count) {
        const std::int64_t session = createSession(daemon);
        EventLog log(daemon.stub(), session);
        return captureAndWait(daemon, log, session, count) ? session : 0;
    }
    // Captures `count` slices of 50 µm into an empty `session` and waits (on `log`, watching it)
    // until its volume holds them all; whether both happened.
    static bool captureAndWait(Daemon& daemon, EventLog& log, std::int64_t session, int count) {
        for (int k = 0; k < count; ++k) {
            if (!capture(daemon, session, 50).ok()) {
                return false;
            }
        }
        return log.waitForSlices(static_cast<std::uint64_t>(count));
    }
    // A session of the test's specimen: pixel size kPixelSizeUm, 50 µm sections, the replay
    // camera playing `images` (default: the sample series); the caller adds its processing.
    static v1::CreateSessionRequest sessionRequest(
        const fs::path& images = fs::path(MICROVOL_SAMPLE_SERIES)) {
        v1::CreateSessionRequest request;
        request.set_specimen("mouse brain");
        request.set_pixel_size_um(kPixelSizeUm);
        request.set_default_thickness_um(50);
        request.set_camera_uri("replay:" + images.string());
        return request;
    }
    static bool createSession(Daemon& daemon, const v1::CreateSessionRequest& request,
                              v1::Session* session) {
        return daemon.stub().CreateSession(context().get(), request, session).ok();
    }
    std::int64_t createSession(Daemon& daemon) {
        v1::Session session;
        EXPECT_TRUE(createSession(daemon, sessionRequest(), &session));
        return session.id();
    }
    static grpc::Status capture(Daemon& daemon, std::int64_t session, double thickness,
                                v1::Slice* slice = nullptr) {
        v1::CaptureSliceRequest request;
        request.set_session_id(session);
        request.set_thickness_um(thickness);
        v1::Slice ignored;
        return daemon.stub().CaptureSlice(context().get(), request, slice ? slice : &ignored);
    }
    // `microvol export --session` of the session's volume to `output` (OME-TIFF, a mesh...).
    static testing::CommandResult exportSession(Daemon& daemon, std::int64_t session,
                                                const fs::path& output,
                                                const std::string& options = "") {
        return testing::runCommand(std::string(MICROVOL_CLI) + " --socket " + daemon.socket() +
                                   " export --session " + std::to_string(session) + " -o " +
                                   output.string() + options);
    }
    // The session's slices as ListSlices gives them (empty and a failure when the call fails).
    static v1::ListSlicesResponse listSlices(Daemon& daemon, std::int64_t session) {
        v1::ListSlicesRequest request;
        request.set_session_id(session);
        v1::ListSlicesResponse listed;
        EXPECT_TRUE(daemon.stub().ListSlices(context().get(), request, &listed).ok());
        return listed;
    }
    static grpc::Status render(Daemon& daemon, std::int64_t session, int width, int height,
                               v1::RenderResponse* response) {
        v1::RenderRequest request;
        request.set_session_id(session);
        request.mutable_parameters()->set_width(width);
        request.mutable_parameters()->set_height(height);
        request.mutable_parameters()->set_classifier("drebin");
        request.mutable_parameters()->set_azimuth_deg(30);
        request.mutable_parameters()->set_elevation_deg(30);
        return daemon.stub().Render(context(seconds(60)).get(), request, response);
    }

    // The first `count` files of the sample series, each after a space: command-line inputs.
    static std::string sampleInputs(std::size_t count) {
        auto files = pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)});
        EXPECT_TRUE(files && files->size() >= count) << "the sample series";
        std::string inputs;
        for (std::size_t k = 0; files && k < std::min(count, files->size()); ++k) {
            inputs += " " + (*files)[k].string();
        }
        return inputs;
    }

    // The daemon's resident memory (VmRSS), KiB.
    static long residentKb(Daemon& daemon) {
        std::ifstream status("/proc/" + std::to_string(daemon.pid()) + "/status");
        long kb = 0;
        for (std::string line; std::getline(status, line);) {
            if (line.rfind("VmRSS:", 0) == 0) {
                kb = std::stol(line.substr(6));
            }
        }
        return kb;
    }

    testing::ScratchDir dir_{"microvol-live"};
};

// Purpose: the whole path. Six real sections with their own thicknesses become a six-slice
// volume; each slice's events come in the order captured < committed < processed < registered <
// volume; the render is a PNG of the asked size with tissue in it; the export re-reads with the
// grid size and the physical sizes (pixel size, per-slice thickness). Example failure: a volume
// version published before its slice was registered, or an export that loses the z spacing.
TEST_F(LiveVolumeTest, CaptureProcessRegisterRenderExport) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    EventLog log(daemon.stub(), session);
    const std::vector<double> thicknesses{50, 50, 40, 60, 50, 45};
    for (const double t : thicknesses) {
        ASSERT_TRUE(capture(daemon, session, t).ok());
    }
    ASSERT_TRUE(log.waitForSlices(thicknesses.size())) << "the volume never reached 6 slices";

    const auto events = log.events();
    EXPECT_EQ(events.front().kind(), "watching");
    for (std::size_t k = 1; k < events.size(); ++k) {
        EXPECT_GT(events[k].serial(), events[k - 1].serial());
    }
    for (int slice = 0; slice < static_cast<int>(thicknesses.size()); ++slice) {
        std::vector<std::string> kinds;
        for (const auto& e : events) {
            if (e.slice_index() == slice) {
                kinds.push_back(e.kind());
            }
        }
        std::vector<std::string> expected{"captured", "committed", "processed"};
        if (slice > 0) {
            expected.push_back("registered");
        }
        expected.push_back("volume");
        EXPECT_EQ(kinds, expected) << "slice " << slice;
    }

    v1::RenderResponse rendered;
    ASSERT_TRUE(render(daemon, session, 320, 240, &rendered).ok());
    EXPECT_EQ(rendered.volume_version(), thicknesses.size());
    EXPECT_GT(rendered.samples(), 0u);
    std::ofstream(dir_ / "view.png", std::ios::binary) << rendered.png();
    auto image = pipeline::readImage(dir_ / "view.png");
    ASSERT_TRUE(image) << image.error().message();
    EXPECT_EQ(image->cols, 320);
    EXPECT_EQ(image->rows, 240);
    // No classifier parameter: fitted to the volume and reported, so it can be sent back.
    EXPECT_TRUE(rendered.classifier_fitted());
    const auto fitted = nlohmann::json::parse(rendered.classifier_json());
    EXPECT_EQ(fitted["kind"], "drebin");
    EXPECT_EQ(fitted["drebin"]["materials"].size(), 4u);
    v1::RenderRequest again;
    again.set_session_id(session);
    again.mutable_parameters()->set_width(320);
    again.mutable_parameters()->set_height(240);
    again.mutable_parameters()->set_azimuth_deg(30);
    again.mutable_parameters()->set_elevation_deg(30);
    again.mutable_parameters()->set_classifier_json(rendered.classifier_json());
    v1::RenderResponse reproduced;
    ASSERT_TRUE(daemon.stub().Render(context(seconds(60)).get(), again, &reproduced).ok());
    EXPECT_FALSE(reproduced.classifier_fitted());
    EXPECT_EQ(reproduced.png(), rendered.png());  // the same classifier, the same image
    again.mutable_parameters()->set_iso_value(100);
    const auto both = daemon.stub().Render(context(seconds(60)).get(), again, &reproduced);
    EXPECT_EQ(both.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(both.error_message().find("not both"), std::string::npos) << both.error_message();

    v1::ExportRequest exportRequest;
    exportRequest.set_session_id(session);
    std::uint64_t bytes = 0;
    std::uint64_t announced = 0;  // what the last chunk says the whole file is
    ASSERT_TRUE(testing::exportToFile(daemon.stub(), exportRequest, dir_ / "volume.ome.tif",
                                      [&](const v1::ExportChunk& chunk) {
                                          bytes += chunk.data().size();
                                          announced = chunk.total_bytes();
                                          EXPECT_EQ(chunk.volume_version(), thicknesses.size());
                                      })
                    .ok());
    EXPECT_EQ(bytes, announced);
    auto volume = pipeline::readOmeTiff(dir_ / "volume.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    EXPECT_EQ(volume->depth(), static_cast<int>(thicknesses.size()));
    EXPECT_EQ(volume->width(), 512);
    EXPECT_EQ(volume->height(), 335);
    EXPECT_DOUBLE_EQ(volume->spacingXUm(), kPixelSizeUm);
    EXPECT_EQ(volume->thicknessesUm(), thicknesses);

    // One implementation of register-and-stack: the offline build of the same six files, in
    // the first slice's frame (the live rule), gives the same volume as the daemon.
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon.socket();
    const auto built = testing::runCommand(
        std::string(MICROVOL_CLI) + " build" + sampleInputs(thicknesses.size()) +
        " --reference first --thickness 50,50,40,60,50,45 --pixel-size 4 -o " +
        (dir_ / "offline.ome.tif"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    auto offline = pipeline::readOmeTiff(dir_ / "offline.ome.tif");
    ASSERT_TRUE(offline) << offline.error().message();
    ASSERT_EQ(offline->depth(), volume->depth());
    for (int z = 0; z < volume->depth(); ++z) {
        cv::Mat difference;
        cv::absdiff(volume->slice(z), offline->slice(z), difference);
        EXPECT_LE(cv::mean(difference)[0], 0.5) << "slice " << z;
    }

    // The CLI's view of the same session.
    const auto waited = testing::runCommand(cli + " watch --session " + std::to_string(session) +
                                            " --until-slices 6 --timeout 30 --quiet");
    ASSERT_EQ(waited.exitCode, 0) << waited.output;
    const auto exported = exportSession(daemon, session, dir_ / "cli.ome.tif");
    ASSERT_EQ(exported.exitCode, 0) << exported.output;
    EXPECT_EQ(pipeline::readOmeTiff(dir_ / "cli.ome.tif")->depth(), 6);
    // A surface mesh of the tissue (darker than the glass), in µm within the volume's extent.
    const auto meshed = exportSession(daemon, session, dir_ / "tissue.stl", " --iso 200");
    ASSERT_EQ(meshed.exitCode, 0) << meshed.output;
    const Stl tissue = readStl(dir_ / "tissue.stl");
    const std::uint32_t triangles = tissue.triangles;
    ASSERT_GT(triangles, 100u) << "a binary STL of its size, " << tissue.bytes.size() << " bytes";
    float lo[3] = {1e9f, 1e9f, 1e9f};
    float hi[3] = {-1e9f, -1e9f, -1e9f};
    for (std::uint32_t t = 0; t < triangles; ++t) {
        for (int corner = 0; corner < 3; ++corner) {
            float v[3];
            std::memcpy(v, tissue.bytes.data() + 84 + 50 * t + 12 + 12 * corner, sizeof v);
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], v[a]);
                hi[a] = std::max(hi[a], v[a]);
            }
        }
    }
    const double extent[3] = {512 * kPixelSizeUm, 335 * kPixelSizeUm, 295.0};
    for (int a = 0; a < 3; ++a) {
        EXPECT_GE(lo[a], -kPixelSizeUm / 2) << "axis " << a;
        EXPECT_LE(hi[a], extent[a]) << "axis " << a;
        EXPECT_GT(hi[a] - lo[a], extent[a] / 4) << "axis " << a;  // the tissue spans the volume
    }
    const auto view =
        testing::runCommand(cli + " render --session " + std::to_string(session) + " -o " +
                            (dir_ / "cli.png") + " --width 64 --height 48 --classifier drebin");
    ASSERT_EQ(view.exitCode, 0) << view.output;
    EXPECT_EQ(pipeline::readImage(dir_ / "cli.png")->cols, 64);
    const auto levoy = testing::runCommand(cli + " render --session " + std::to_string(session) +
                                           " -o " + (dir_ / "iso.png") +
                                           " --width 32 --height 32 --classifier levoy --iso 150");
    EXPECT_EQ(levoy.exitCode, 0) << levoy.output;
    const auto offlineOnly =
        testing::runCommand(cli + " render --session " + std::to_string(session) + " -o " +
                            (dir_ / "x.png") + " --threads 2");
    EXPECT_NE(offlineOnly.exitCode, 0);
    EXPECT_NE(offlineOnly.output.find("--threads is not available through microvold"),
              std::string::npos)
        << offlineOnly.output;
}

// Purpose: elastic registration live. A session set to "elastic" stores each slice's
// displacement field with its registration (GetRegistration), the blink comparator shows it, and
// the live volume is the offline `build --register elastic` of the same files. Example failure:
// a field computed but dropped from the stored transform, the blink or the volume.
TEST_F(LiveVolumeTest, AnElasticSessionStoresFieldsAndMatchesTheOfflineBuild) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    v1::SetProcessingRequest change;
    change.set_session_id(session);
    change.mutable_processing()->set_registration("elastic");
    v1::Session changed;
    ASSERT_TRUE(daemon.stub().SetProcessing(context().get(), change, &changed).ok());
    EXPECT_EQ(changed.processing().registration(), "elastic");
    EventLog log(daemon.stub(), session);
    const int count = 4;
    ASSERT_TRUE(captureAndWait(daemon, log, session, count));

    v1::GetRegistrationRequest get;
    get.set_session_id(session);
    for (int index = 1; index < count; ++index) {
        get.set_index(index);
        v1::Registration registration;
        ASSERT_TRUE(daemon.stub().GetRegistration(context().get(), get, &registration).ok());
        const auto stored = nlohmann::json::parse(registration.transform_json());
        EXPECT_TRUE(stored.contains("elastic")) << "slice " << index;
        EXPECT_EQ(stored["elastic"]["canvas"], nlohmann::json({512, 335})) << "slice " << index;
    }

    const auto exported = exportSession(daemon, session, dir_ / "live.ome.tif");
    ASSERT_EQ(exported.exitCode, 0) << exported.output;
    const auto built = testing::runCommand(std::string(MICROVOL_CLI) + " build" +
                                           sampleInputs(static_cast<std::size_t>(count)) +
                                           " --register elastic --reference first --thickness 50"
                                           " --pixel-size 4 -o " +
                                           (dir_ / "offline.ome.tif"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    auto live = pipeline::readOmeTiff(dir_ / "live.ome.tif");
    auto offline = pipeline::readOmeTiff(dir_ / "offline.ome.tif");
    ASSERT_TRUE(live && offline);
    ASSERT_EQ(live->depth(), count);
    ASSERT_EQ(offline->depth(), count);
    for (int z = 0; z < count; ++z) {
        cv::Mat difference;
        cv::absdiff(live->slice(z), offline->slice(z), difference);
        EXPECT_LE(cv::mean(difference)[0], 0.5) << "slice " << z;
    }

    // The blink comparator shows the field: the same pair with the affine part alone differs.
    v1::BlinkSlicesRequest blink;
    blink.set_session_id(session);
    blink.set_index(2);
    blink.set_mode("difference");
    v1::BlinkImage withField;
    ASSERT_TRUE(daemon.stub().BlinkSlices(context().get(), blink, &withField).ok());
    get.set_index(2);
    v1::Registration registration;
    ASSERT_TRUE(daemon.stub().GetRegistration(context().get(), get, &registration).ok());
    auto affineOnly = nlohmann::json::parse(registration.transform_json());
    affineOnly.erase("elastic");
    v1::SetTransformRequest set;
    set.set_session_id(session);
    set.set_index(2);
    set.set_transform_json(affineOnly.dump());
    ASSERT_TRUE(daemon.stub().SetTransform(context().get(), set, &registration).ok());
    v1::BlinkImage withoutField;
    ASSERT_TRUE(daemon.stub().BlinkSlices(context().get(), blink, &withoutField).ok());
    EXPECT_NE(withField.png(), withoutField.png());
}

// Purpose: metadata end to end. The replay camera's replay.json gives thickness and pixel size
// per file; a capture without a thickness takes the camera's, a capture argument wins over it,
// the session's default comes last, an expert's edit is recorded as such, and the catalog says
// which for each slice; the volume uses the slices' values. A replay.json of the wrong type is a
// clear error, and the daemon keeps serving. Example failure: the daemon stacking at the
// session's 50 µm although the camera said 7.
TEST_F(LiveVolumeTest, ReplayMetadataIsUsedAndItsSourceRecorded) {
    auto files = pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)});
    ASSERT_TRUE(files);
    const fs::path camera = dir_ / "camera";
    fs::create_directories(camera);
    for (int k = 0; k < 3; ++k) {
        fs::copy_file((*files)[static_cast<std::size_t>(k)],
                      camera / (*files)[static_cast<std::size_t>(k)].filename());
    }
    const std::string first = (*files)[0].filename().string();
    const std::string third = (*files)[2].filename().string();
    std::ofstream(camera / "replay.json") << nlohmann::json{
        {"default", {{"pixel_size_um", 2.5}}},
        {"files",
         {{first, {{"thickness_um", 7}}},
          {third, {{"thickness_um", 12}}}}}}.dump();
    Daemon daemon(dir_.path() / "data");
    ASSERT_TRUE(daemon.ready());
    auto create = sessionRequest(camera);
    v1::Session session;
    ASSERT_TRUE(createSession(daemon, create, &session));
    EventLog log(daemon.stub(), session.id());
    ASSERT_TRUE(capture(daemon, session.id(), 0).ok());   // the camera's 7 µm
    ASSERT_TRUE(capture(daemon, session.id(), 20).ok());  // the request's 20 µm
    ASSERT_TRUE(capture(daemon, session.id(), 0).ok());   // the camera's 12 µm
    ASSERT_TRUE(log.waitForSlices(3));

    const auto listed = listSlices(daemon, session.id());
    ASSERT_EQ(listed.slices_size(), 3);
    const std::vector<std::pair<double, std::string>> thickness{
        {7, "camera"}, {20, "request"}, {12, "camera"}};
    for (int k = 0; k < 3; ++k) {
        const auto& slice = listed.slices(k);
        EXPECT_DOUBLE_EQ(slice.thickness_um(), thickness[static_cast<std::size_t>(k)].first) << k;
        EXPECT_EQ(slice.thickness_source(), thickness[static_cast<std::size_t>(k)].second) << k;
        EXPECT_DOUBLE_EQ(slice.pixel_size_um(), 2.5) << k;
        EXPECT_EQ(slice.pixel_size_source(), "camera") << k;
    }
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon.socket();
    const auto exported = exportSession(daemon, session.id(), dir_ / "metadata.ome.tif");
    ASSERT_EQ(exported.exitCode, 0) << exported.output;
    auto volume = pipeline::readOmeTiff(dir_ / "metadata.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    EXPECT_EQ(volume->thicknessesUm(), (std::vector<double>{7, 20, 12}));
    EXPECT_DOUBLE_EQ(volume->spacingXUm(), 2.5);

    v1::UpdateSliceRequest update;
    update.set_session_id(session.id());
    update.set_index(1);
    update.set_thickness_um(9);
    v1::Slice updated;
    ASSERT_TRUE(daemon.stub().UpdateSlice(context().get(), update, &updated).ok());
    EXPECT_EQ(updated.thickness_source(), "edit");
    const auto shown =
        testing::runCommand(cli + " slices --session " + std::to_string(session.id()));
    ASSERT_EQ(shown.exitCode, 0) << shown.output;
    EXPECT_NE(shown.output.find("\"thickness_source\":\"edit\""), std::string::npos)
        << shown.output;

    // A replay.json of the wrong type: the capture fails naming the file and the key.
    const fs::path broken = dir_ / "broken";
    fs::create_directories(broken);
    fs::copy_file((*files)[0], broken / (*files)[0].filename());
    std::ofstream(broken / "replay.json") << R"({"default": {"thickness_um": "x"}})";
    create.set_camera_uri("replay:" + broken.string());
    v1::Session other;
    const auto created = daemon.stub().CreateSession(context().get(), create, &other);
    grpc::Status status = created;
    if (created.ok()) {
        status = capture(daemon, other.id(), 0);
    }
    EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(status.error_message().find("default.thickness_um must be a number > 0"),
              std::string::npos)
        << status.error_message();
    EXPECT_EQ(listSlices(daemon, session.id()).slices_size(), 3);  // still serving
}

// Purpose: the paper's segmentation in the live chain. A session with segmentation and no
// threshold fixes Otsu's suggestion on the first slice and records it (the same value an
// independent OpenCV Otsu of the median-filtered first section gives); the nuclei are merged in
// red on odd and yellow on even slices; the live volume carries them as labels, rendered with
// --colour labels and meshed from the labels. Example failure: every slice thresholded at its own
// Otsu value, or the labels dropped from the volume.
TEST_F(LiveVolumeTest, ASegmentedSessionHasNucleiLabelsAndOneRecordedThreshold) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    auto create = sessionRequest();
    create.mutable_processing()->mutable_segmentation()->set_min_size(10);
    v1::Session session;
    ASSERT_TRUE(createSession(daemon, create, &session));
    ASSERT_TRUE(session.processing().has_segmentation());
    EXPECT_FALSE(session.processing().segmentation().has_threshold());
    EventLog log(daemon.stub(), session.id());
    const int count = 3;
    ASSERT_TRUE(captureAndWait(daemon, log, session.id(), count));

    v1::GetSessionRequest get;
    get.set_id(session.id());
    v1::Session after;
    ASSERT_TRUE(daemon.stub().GetSession(context().get(), get, &after).ok());
    ASSERT_TRUE(after.processing().segmentation().has_threshold());
    auto files = pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)});
    ASSERT_TRUE(files);
    cv::Mat first = cv::imread((*files)[0].string(), cv::IMREAD_COLOR);
    cv::medianBlur(first, first, 3);
    cv::Mat gray;
    cv::cvtColor(first, gray, cv::COLOR_BGR2GRAY);
    cv::Mat ignored;
    const double otsu = cv::threshold(gray, ignored, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    EXPECT_NEAR(after.processing().segmentation().threshold(), otsu, 1.0);

    // Merged: red on odd, yellow on even slice indices.
    for (int index = 0; index < count; ++index) {
        v1::GetSliceRequest slice;
        slice.set_session_id(session.id());
        slice.set_index(index);
        slice.set_image(v1::GetSliceRequest::PROCESSED);
        v1::SliceImage image;
        ASSERT_TRUE(daemon.stub().GetSlice(context().get(), slice, &image).ok());
        const std::vector<unsigned char> bytes(image.image().begin(), image.image().end());
        const cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
        const cv::Scalar mark = index % 2 == 1 ? cv::Scalar(0, 0, 255) : cv::Scalar(0, 255, 255);
        cv::Mat marked;
        cv::inRange(bgr, mark, mark, marked);
        EXPECT_GT(cv::countNonZero(marked), 50) << "slice " << index;
    }

    v1::RenderResponse byClassifier;
    ASSERT_TRUE(render(daemon, session.id(), 160, 120, &byClassifier).ok());
    v1::RenderRequest labels;
    labels.set_session_id(session.id());
    labels.mutable_parameters()->set_width(160);
    labels.mutable_parameters()->set_height(120);
    labels.mutable_parameters()->set_classifier("drebin");
    labels.mutable_parameters()->set_azimuth_deg(30);
    labels.mutable_parameters()->set_elevation_deg(30);
    labels.mutable_parameters()->set_colour("labels");
    v1::RenderResponse byLabels;
    ASSERT_TRUE(daemon.stub().Render(context(seconds(60)).get(), labels, &byLabels).ok());
    EXPECT_NE(byLabels.png(), byClassifier.png());  // the nuclei coloured by label

    const auto meshed =
        exportSession(daemon, session.id(), dir_ / "nuclei.stl", " --source labels");
    ASSERT_EQ(meshed.exitCode, 0) << meshed.output;
    EXPECT_GT(readStl(dir_ / "nuclei.stl").triangles, 100u)
        << "a binary STL, its size matching its count";

    // A bad segmentation rule is refused with its name.
    v1::SetProcessingRequest bad;
    bad.set_session_id(session.id());
    bad.mutable_processing()->mutable_segmentation()->set_channel("magenta");
    v1::Session ignoredSession;
    const auto refused = daemon.stub().SetProcessing(context().get(), bad, &ignoredSession);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(refused.error_message().find("magenta"), std::string::npos)
        << refused.error_message();
}

// Purpose: tissue zones live. Outlines stored for slice 3 only reach slices 4, 5, 6 through
// their registrations (a real section moved by known shifts per slice), land within a pixel of
// where the known motion puts them, are not applied to slices 0-2, and the catalog says where
// each slice's zones came from. Example failure: the outline copied at the same pixel position
// into every slice (off by the sections' motion), or zones applied before they were drawn.
TEST_F(LiveVolumeTest, ZonesReachLaterSlices) {
    const cv::Mat base =
        cv::imread((fs::path(MICROVOL_SAMPLE_SERIES) / "641_2002_2568_NM01_s064.png").string(),
                   cv::IMREAD_COLOR);
    ASSERT_FALSE(base.empty());
    const fs::path camera = dir_ / "moving";
    fs::create_directories(camera);
    const auto shift = [](int k) { return cv::Point(3 * k, -2 * k); };  // slice k's content
    for (int k = 0; k < 7; ++k) {
        cv::Mat moved;
        const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, shift(k).x, 0, 1, shift(k).y);
        cv::warpAffine(base, moved, m, base.size(), cv::INTER_NEAREST, cv::BORDER_CONSTANT,
                       cv::Scalar::all(255));
        ASSERT_TRUE(cv::imwrite((camera / fmt::format("s{}.png", k)).string(), moved));
    }
    Daemon daemon(dir_.path() / "data");
    ASSERT_TRUE(daemon.ready());
    const std::string table = R"({"zones": [{"label": 1, "name": "lesion", "low": 0, "high": 0}]})";
    auto create = sessionRequest(camera);
    create.mutable_processing()->set_registration("rigid");
    create.mutable_processing()->mutable_zones()->set_table_json(table);
    v1::Session session;
    ASSERT_TRUE(createSession(daemon, create, &session));
    EventLog log(daemon.stub(), session.id());
    ASSERT_TRUE(captureAndWait(daemon, log, session.id(), 4));
    // The expert outlines a region on slice 3 (in slice 3's pixels) and stores it.
    const auto rectangle = [](cv::Point o) {
        return fmt::format(
            R"({{"type": "FeatureCollection", "features": [{{"type": "Feature", "geometry":
            {{"type": "Polygon", "coordinates": [[[{0}, {1}], [{2}, {1}], [{2}, {3}], [{0}, {3}],
            [{0}, {1}]]]}}, "properties": {{"classification": {{"name": "lesion"}}}}}}]}})",
            200 + o.x, 120 + o.y, 300 + o.x, 200 + o.y);
    };
    v1::MapZonesRequest outline;
    outline.set_session_id(session.id());
    outline.set_index(3);
    outline.set_geojson(rectangle({0, 0}));
    outline.set_table_json(table);
    outline.set_store(true);
    v1::ZonedSlice zoned;
    ASSERT_TRUE(daemon.stub().MapZones(context().get(), outline, &zoned).ok());
    for (int k = 4; k < 7; ++k) {
        ASSERT_TRUE(capture(daemon, session.id(), 50).ok());
    }
    ASSERT_TRUE(log.waitForSlices(7));

    const auto listed = listSlices(daemon, session.id());
    ASSERT_EQ(listed.slices_size(), 7);
    for (int k = 0; k < 7; ++k) {
        const std::string expected = k < 3 ? "" : (k == 3 ? "own" : "slice 3");
        EXPECT_EQ(listed.slices(k).zones_source(), expected) << "slice " << k;
    }
    const auto exported = exportSession(daemon, session.id(), dir_ / "zoned.ome.tif");
    ASSERT_EQ(exported.exitCode, 0) << exported.output;
    auto volume = pipeline::readOmeTiff(dir_ / "zoned.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    ASSERT_EQ(volume->depth(), 7);
    // In the volume (slice 0's frame) the outline sits where slice 3's content came from: shifted
    // back by slice 3's motion, and the same for every slice that carries it.
    auto zoneTable = pipeline::parseZoneTable(table);
    ASSERT_TRUE(zoneTable);
    auto truth = pipeline::rasterizeGeoJson(rectangle(-shift(3)), *zoneTable, base.size());
    ASSERT_TRUE(truth);
    const cv::Mat expected = truth->labels > 0;
    const int perimeter = 2 * (100 + 80);
    for (int z = 0; z < 7; ++z) {
        const cv::Mat black = volume->slice(z) == 0;
        cv::Mat differ;
        cv::bitwise_xor(black, expected, differ);
        if (z < 3) {
            EXPECT_LT(cv::countNonZero(black), 50) << "slice " << z << " got zones before they "
                                                   << "were drawn";
            continue;
        }
        // Within a pixel: at most one boundary pixel's worth of disagreement all round.
        EXPECT_LE(cv::countNonZero(differ), perimeter) << "slice " << z;
        EXPECT_GT(cv::countNonZero(black & expected), 0.9 * cv::countNonZero(expected))
            << "slice " << z;
    }
    // The zones channel holds the same outline (label 1) and nothing before slice 3.
    ASSERT_TRUE(volume->hasLabels(pipeline::LabelChannel::Zones));
    for (int z = 0; z < 7; ++z) {
        const cv::Mat zone = volume->labelSlice(z, pipeline::LabelChannel::Zones) == 1;
        if (z < 3) {
            EXPECT_EQ(cv::countNonZero(zone), 0) << "slice " << z;
            continue;
        }
        cv::Mat differ;
        cv::bitwise_xor(zone, expected, differ);
        EXPECT_LE(cv::countNonZero(differ), perimeter) << "slice " << z;
    }

    // The offline build of the same files with the same outlines makes the same volume: one
    // series builder (pipeline/build/series_builder.h) registers and zones both.
    ASSERT_TRUE(pipeline::writeTextFile(dir_ / "s3.geojson", rectangle({0, 0})));
    ASSERT_TRUE(pipeline::writeTextFile(dir_ / "table.json", table));
    std::string inputs;
    for (int k = 0; k < 7; ++k) {
        inputs += " " + (camera / fmt::format("s{}.png", k)).string();
    }
    const auto built = testing::runCommand(
        std::string(MICROVOL_CLI) + " build" + inputs +
        fmt::format(" --register rigid --reference first --thickness 50 --pixel-size {}",
                    kPixelSizeUm) +
        " --outlines 3=" + (dir_ / "s3.geojson") + " --zone-table " + (dir_ / "table.json") +
        " -o " + (dir_ / "offline.ome.tif"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    auto offline = pipeline::readOmeTiff(dir_ / "offline.ome.tif");
    ASSERT_TRUE(offline) << offline.error().message();
    ASSERT_EQ(offline->depth(), 7);
    ASSERT_TRUE(offline->hasLabels(pipeline::LabelChannel::Zones));
    for (int z = 0; z < 7; ++z) {
        const cv::Mat zonesDiffer = volume->labelSlice(z, pipeline::LabelChannel::Zones) !=
                                    offline->labelSlice(z, pipeline::LabelChannel::Zones);
        EXPECT_EQ(cv::countNonZero(zonesDiffer), 0) << "slice " << z;
        cv::Mat difference;
        cv::absdiff(volume->slice(z), offline->slice(z), difference);
        EXPECT_LE(cv::mean(difference)[0], 0.5) << "slice " << z;
    }
}

// A binary PLY (pipeline/export/mesh.h) as its triangles; closed when every edge has exactly two.
struct PlyMesh {
    std::size_t vertices = 0;
    std::vector<std::array<std::uint32_t, 3>> triangles;
    bool closed() const {
        std::map<std::pair<std::uint32_t, std::uint32_t>, int> edges;
        for (const auto& t : triangles) {
            for (int i = 0; i < 3; ++i) {
                const auto a = t[static_cast<std::size_t>(i)];
                const auto b = t[static_cast<std::size_t>((i + 1) % 3)];
                ++edges[{std::min(a, b), std::max(a, b)}];
            }
        }
        return !edges.empty() &&
               std::all_of(edges.begin(), edges.end(), [](const auto& e) { return e.second == 2; });
    }
};

PlyMesh readPly(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::string line;
    PlyMesh mesh;
    std::size_t faces = 0;
    while (std::getline(in, line) && line != "end_header") {
        std::istringstream words(line);
        std::string keyword, kind;
        std::size_t count = 0;
        if (words >> keyword >> kind >> count && keyword == "element") {
            (kind == "vertex" ? mesh.vertices : faces) = count;
        }
    }
    in.seekg(static_cast<std::streamoff>(mesh.vertices * 12), std::ios::cur);
    for (std::size_t f = 0; f < faces && in; ++f) {
        unsigned char n = 0;
        std::array<std::uint32_t, 3> t{};
        in.read(reinterpret_cast<char*>(&n), 1);
        in.read(reinterpret_cast<char*>(t.data()), 12);
        if (n == 3 && in) {
            mesh.triangles.push_back(t);
        }
    }
    return mesh;
}

// Purpose: the paper's whole chain live, on real sections. A replay session with segmentation
// and zones (outlines stored on slice 1 only) builds a volume whose exports carry density, nuclei
// and zones: the OME-TIFF names the three channels, the OME-Zarr has both label images; the
// nuclei mesh is closed; renders coloured by labels and by zones show the nuclei's red and the
// zone's colour where the classifier's colours show neither. Example failure: segmentation or
// zones dropped from the live volume, or a channel missing from an export.
TEST_F(LiveVolumeTest, WholeChainExportsEveryChannel) {
    Daemon daemon(dir_.path() / "data");
    ASSERT_TRUE(daemon.ready());
    auto create = sessionRequest();
    create.mutable_processing()->mutable_segmentation()->set_min_size(10);
    create.mutable_processing()->mutable_zones();  // the paper's Table 1
    v1::Session session;
    ASSERT_TRUE(createSession(daemon, create, &session));
    EventLog log(daemon.stub(), session.id());
    ASSERT_TRUE(capture(daemon, session.id(), 50).ok());
    ASSERT_TRUE(capture(daemon, session.id(), 50).ok());
    ASSERT_TRUE(log.waitForSlices(2));
    v1::MapZonesRequest outline;
    outline.set_session_id(session.id());
    outline.set_index(1);
    outline.set_geojson(R"({"type": "FeatureCollection", "features": [{"type": "Feature",
        "geometry": {"type": "Polygon", "coordinates": [[[100, 80], [300, 80], [300, 260],
        [100, 260], [100, 80]]]}, "properties": {"classification": {"name": "region2"}}}]})");
    outline.set_store(true);
    v1::ZonedSlice zoned;
    ASSERT_TRUE(daemon.stub().MapZones(context().get(), outline, &zoned).ok());
    ASSERT_TRUE(capture(daemon, session.id(), 50).ok());
    ASSERT_TRUE(capture(daemon, session.id(), 50).ok());
    ASSERT_TRUE(log.waitForSlices(4));

    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon.socket() +
                            " export --session " + std::to_string(session.id());
    const auto tiff = testing::runCommand(cli + " -o " + (dir_ / "chain.ome.tif"));
    ASSERT_EQ(tiff.exitCode, 0) << tiff.output;
    auto volume = pipeline::readOmeTiff(dir_ / "chain.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    EXPECT_EQ(pipeline::channelNames(*volume),
              (std::vector<std::string>{"density", "nuclei", "zones"}));
    for (int z = 0; z < 4; ++z) {
        EXPECT_GT(cv::countNonZero(volume->labelSlice(z, pipeline::LabelChannel::Nuclei)), 50)
            << "slice " << z;
        const int zone =
            cv::countNonZero(volume->labelSlice(z, pipeline::LabelChannel::Zones) == 2);
        if (z == 0) {
            EXPECT_EQ(zone, 0);  // outlined on slice 1: nothing before it
        } else {
            EXPECT_GT(zone, 150 * 150) << "slice " << z;  // the 200x180 rectangle, registered
        }
    }
    const auto zarr = testing::runCommand(cli + " -o " + (dir_ / "chain.ome.zarr"));
    ASSERT_EQ(zarr.exitCode, 0) << zarr.output;
    const fs::path store = fs::path(dir_ / "chain.ome.zarr");
    std::ifstream labelsGroup(store / "labels" / ".zattrs");
    EXPECT_EQ(nlohmann::json::parse(labelsGroup)["labels"], nlohmann::json({"nuclei", "zones"}));
    for (const char* name : {"nuclei", "zones"}) {
        EXPECT_TRUE(fs::exists(store / "labels" / name / "0" / ".zarray")) << name;
    }

    const auto mesh =
        testing::runCommand(cli + " -o " + (dir_ / "nuclei.ply") + " --source labels");
    ASSERT_EQ(mesh.exitCode, 0) << mesh.output;
    const PlyMesh nuclei = readPly(dir_ / "nuclei.ply");
    EXPECT_GT(nuclei.triangles.size(), 100u);
    EXPECT_TRUE(nuclei.closed());

    // Coloured by a channel: its colour appears (label_colours.h: nuclei red, zone 2 green).
    const auto pixelsNear = [&](const std::string& colour, cv::Vec3b rgb) {
        v1::RenderRequest request;
        request.set_session_id(session.id());
        request.mutable_parameters()->set_width(200);
        request.mutable_parameters()->set_height(160);
        request.mutable_parameters()->set_classifier("drebin");
        request.mutable_parameters()->set_shading(false);
        request.mutable_parameters()->set_colour(colour);
        v1::RenderResponse response;
        const auto status = daemon.stub().Render(context(seconds(60)).get(), request, &response);
        EXPECT_TRUE(status.ok()) << colour << ": " << status.error_message();
        const std::vector<unsigned char> bytes(response.png().begin(), response.png().end());
        cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
        if (bgr.empty()) {
            return -1;
        }
        cv::Mat rgbImage;
        cv::cvtColor(bgr, rgbImage, cv::COLOR_BGR2RGB);
        // Hue by dominance: the colour's strongest component well above the other two.
        const auto strongest = [](cv::Vec3b c) {
            for (int i = 0; i < 3; ++i) {
                if (c[i] > c[(i + 1) % 3] + 60 && c[i] > c[(i + 2) % 3] + 60) {
                    return i;
                }
            }
            return -1;
        };
        int near = 0;
        for (int y = 0; y < rgbImage.rows; ++y) {
            for (int x = 0; x < rgbImage.cols; ++x) {
                const int hue = strongest(rgbImage.at<cv::Vec3b>(y, x));
                near += hue >= 0 && hue == strongest(rgb) ? 1 : 0;
            }
        }
        return near;
    };
    const int redByClassifier = pixelsNear("classifier", {230, 51, 51});
    const int red = pixelsNear("labels", {230, 51, 51});
    const int green = pixelsNear("zones", {77, 204, 89});
    const int greenByClassifier = pixelsNear("classifier", {77, 204, 89});
    EXPECT_GT(red, redByClassifier + 100) << "the nuclei are not red with --colour labels";
    EXPECT_GT(green, greenByClassifier + 100) << "the zone is not coloured with --colour zones";
}

// Purpose: a live OME-Zarr export grows while replay capture runs, and an independent reader
// (python3-zarr) can read the store completely at every step; the finished store equals the
// OME-TIFF export. Example failure: a shape written before its chunks.
TEST_F(LiveVolumeTest, LiveOmeZarrExportGrowsWhileCapturing) {
    if (testing::runCommand("/usr/bin/python3 -c 'import zarr, numcodecs, tifffile'").exitCode !=
        0) {
        GTEST_SKIP() << "python3-zarr, python3-numcodecs or python3-tifffile is not installed "
                        "(scripts/setup.sh installs them)";
    }
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    const fs::path store = fs::absolute(dir_.path()) / "live.ome.zarr";
    const fs::path script = dir_.path() / "read.py";
    std::ofstream(script) << "import sys, numpy, zarr\n"
                             "g = zarr.open_group(sys.argv[1], mode='r')\n"
                             "n = int(sys.argv[2])\n"
                             "for d in g.attrs['multiscales'][0]['datasets']:\n"
                             "    a = g[d['path']]\n"
                             "    assert a.shape[0] >= n, (d['path'], a.shape, n)\n"
                             "    assert a[:].shape == a.shape\n"
                             "print('read', g['0'].shape[0])\n";
    constexpr std::uint64_t kSlices = 4;
    std::vector<std::uint64_t> seen;
    std::vector<std::string> failures;
    grpc::ClientContext exportContext;
    v1::ExportZarrRequest request;
    request.set_session_id(session);
    request.set_path(store.string());
    request.set_live(true);
    request.set_until_slices(kSlices);
    request.set_chunk(128);
    auto reader = daemon.stub().ExportZarr(&exportContext, request);
    std::thread follower([&] {
        v1::ExportZarrProgress progress;
        while (reader->Read(&progress)) {
            seen.push_back(progress.slices());
            const auto read =
                testing::runCommand("/usr/bin/python3 " + script.string() + " " + store.string() +
                                    " " + std::to_string(progress.slices()));
            if (read.exitCode != 0) {
                failures.push_back(read.output);
            }
        }
    });
    const std::vector<double> thicknesses{50, 40, 60, 50};
    for (const double t : thicknesses) {
        ASSERT_TRUE(capture(daemon, session, t).ok());
    }
    follower.join();
    const grpc::Status status = reader->Finish();
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_TRUE(failures.empty()) << failures.front();
    ASSERT_FALSE(seen.empty());
    EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
    EXPECT_EQ(seen.back(), kSlices);

    // The finished store holds what the OME-TIFF export holds.
    ASSERT_TRUE(testing::exportToFile(daemon.stub(), session, dir_ / "live.ome.tif").ok());
    // The OME-TIFF's channel 0 is the density (then the RGB sections' colours: Z, C, Y, X).
    const auto same = testing::runCommand(
        "/usr/bin/python3 -c \"import numpy, tifffile, zarr; g = zarr.open_group('" +
        store.string() + "', mode='r'); t = tifffile.imread('" + (dir_ / "live.ome.tif") +
        "')[:, 0]; assert numpy.array_equal(g['0'][:], t), 'differs'; "
        "assert g.attrs['microvol']['thicknesses_um'] == [50, 40, 60, 50]; print('same')\"");
    EXPECT_EQ(same.exitCode, 0) << same.output;

    // An edit rebuilds the volume: a live store is rewritten (swapped in whole) with it.
    {
        const fs::path rebuilt = fs::absolute(dir_.path()) / "rebuilt.ome.zarr";
        grpc::ClientContext c;
        v1::ExportZarrRequest live;
        live.set_session_id(session);
        live.set_path(rebuilt.string());
        live.set_live(true);
        auto stream = daemon.stub().ExportZarr(&c, live);
        v1::ExportZarrProgress progress;
        ASSERT_TRUE(stream->Read(&progress));
        EXPECT_EQ(progress.slices(), kSlices);
        v1::UpdateSliceRequest update;
        update.set_session_id(session);
        update.set_index(2);
        update.set_thickness_um(20);
        v1::Slice slice;
        ASSERT_TRUE(daemon.stub().UpdateSlice(context().get(), update, &slice).ok());
        bool rewritten = false;
        while (stream->Read(&progress)) {
            rewritten = rewritten || progress.rewritten();
            if (rewritten && progress.slices() == kSlices) {
                break;
            }
        }
        EXPECT_TRUE(rewritten);
        c.TryCancel();
        EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
        const auto edited = testing::runCommand(
            "/usr/bin/python3 -c \"import zarr; g = zarr.open_group('" + rebuilt.string() +
            "', mode='r'); print(g.attrs['microvol']['thicknesses_um'], g['0'].shape)\"");
        EXPECT_NE(edited.output.find("[50.0, 40.0, 20.0, 50.0] (4, 335, 512)"), std::string::npos)
            << edited.output;
    }

    // Refusals: an existing path, a relative path, an unknown session.
    for (const auto& [path, id, code] :
         std::vector<std::tuple<std::string, std::int64_t, grpc::StatusCode>>{
             {store.string(), session, grpc::StatusCode::ALREADY_EXISTS},
             {"relative.ome.zarr", session, grpc::StatusCode::INVALID_ARGUMENT},
             {(fs::absolute(dir_.path()) / "x.ome.zarr").string(), 999,
              grpc::StatusCode::NOT_FOUND}}) {
        grpc::ClientContext c;
        v1::ExportZarrRequest bad;
        bad.set_session_id(id);
        bad.set_path(path);
        auto refused = daemon.stub().ExportZarr(&c, bad);
        v1::ExportZarrProgress ignored;
        EXPECT_FALSE(refused->Read(&ignored));
        EXPECT_EQ(refused->Finish().error_code(), code) << path;
    }
}

// Purpose: every bad request gets its status code and a message naming the object, and the
// daemon keeps serving. Example failure: an oversized render that allocates 16 GB.
TEST_F(LiveVolumeTest, BadRequestsGetTheirStatusAndTheDaemonKeepsServing) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    v1::RenderResponse response;
    const auto early = render(daemon, session, 64, 64, &response);
    EXPECT_EQ(early.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << early.error_message();
    EXPECT_NE(early.error_message().find("no volume yet"), std::string::npos);
    const auto missing = render(daemon, 999, 64, 64, &response);
    EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_EQ(missing.error_message(), "session 999: not found");
    const auto nan = capture(daemon, session, std::nan(""));
    EXPECT_EQ(nan.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(nan.error_message().find("slice 0: thickness"), std::string::npos)
        << nan.error_message();
    EXPECT_EQ(capture(daemon, session, -1).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    {
        EventLog log(daemon.stub(), session);
        ASSERT_TRUE(capture(daemon, session, 50).ok());
        ASSERT_TRUE(log.waitForSlices(1));
    }
    const auto huge = render(daemon, session, 100000, 100000, &response);
    EXPECT_EQ(huge.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(huge.error_message().find("exceeds the daemon's limit"), std::string::npos);
    // Within the size limit, but at a step that makes it cost minutes of both cores: refused
    // before it starts (the render-cost limit), a cheaper one of the same size is not.
    v1::RenderRequest costly;
    costly.set_session_id(session);
    costly.mutable_parameters()->set_width(4096);
    costly.mutable_parameters()->set_height(4096);
    costly.mutable_parameters()->set_step_voxels(0.05);
    const auto tooCostly = daemon.stub().Render(context().get(), costly, &response);
    EXPECT_EQ(tooCostly.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(tooCostly.error_message().find("render: 4096x4096 at step 0.05 takes up to"),
              std::string::npos)
        << tooCostly.error_message();
    EXPECT_NE(tooCostly.error_message().find("render_max_gigasamples"), std::string::npos);
    costly.mutable_parameters()->set_width(256);
    costly.mutable_parameters()->set_height(256);
    costly.mutable_parameters()->set_step_voxels(1);
    EXPECT_TRUE(daemon.stub().Render(context().get(), costly, &response).ok());
    v1::RenderRequest unknown;
    unknown.set_session_id(session);
    unknown.mutable_parameters()->set_classifier("mip");
    const auto badName = daemon.stub().Render(context().get(), unknown, &response);
    EXPECT_EQ(badName.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(badName.error_message().find("mip"), std::string::npos) << badName.error_message();
    for (const auto& [format, source, expected] :
         std::vector<std::tuple<std::string, std::string, std::string>>{
             {"obj", "density",
              "export: format 'obj' is unknown (valid: ome-tiff, ome-zarr, ply, stl)"},
             {"ply", "sparkles", "mesh: source 'sparkles' is unknown"},
             {"ply", "labels", "the volume has no nuclei channel"}}) {
        v1::ExportRequest bad;
        bad.set_session_id(session);
        bad.set_format(format);
        bad.mutable_mesh()->set_source(source);
        grpc::ClientContext c;
        auto reader = daemon.stub().Export(&c, bad);
        v1::ExportChunk chunk;
        EXPECT_FALSE(reader->Read(&chunk));
        const grpc::Status status = reader->Finish();
        EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << format;
        EXPECT_NE(status.error_message().find(expected), std::string::npos)
            << status.error_message();
    }
    v1::ServerInfo info;
    EXPECT_TRUE(daemon.stub().GetServerInfo(context().get(), {}, &info).ok());
    EXPECT_TRUE(render(daemon, session, 64, 64, &response).ok());
}

// Purpose: a client that gives up frees the cores. Two 4096x4096 renders at step 0.05 (about 40 s
// of both cores each, measured offline on this one-slice volume) fill both render threads and are
// abandoned after 1 s (their deadline); a small render sent next must then finish within 1 s —
// without cancellation it would wait over a minute behind them. Then SIGTERM stops the daemon
// gracefully.
TEST_F(LiveVolumeTest, AbandonedRendersFreeTheCores) {
    // The renders are far beyond the default render-cost limit (render_max_gigasamples): this
    // daemon allows them, so that cancellation is what frees the cores.
    Daemon daemon(dir_.path(), costlyConfig());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = sessionWithOneSlice(daemon);
    std::vector<std::thread> heavy;
    std::atomic<int> abandoned{0};
    for (int k = 0; k < 2; ++k) {
        heavy.emplace_back([&] {
            v1::RenderResponse response;
            const auto status =
                daemon.stub().Render(context(seconds(1)).get(), heavyRender(session), &response);
            abandoned += status.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ? 1 : 0;
        });
    }
    for (auto& t : heavy) {
        t.join();
    }
    EXPECT_EQ(abandoned, 2);
    v1::RenderResponse response;
    const auto sent = std::chrono::steady_clock::now();
    const auto quick =
        daemon.stub().Render(context(seconds(20)).get(), smallRender(session), &response);
    const auto took = std::chrono::steady_clock::now() - sent;
    EXPECT_TRUE(quick.ok()) << quick.error_message() << " (the abandoned renders kept running)";
    // The cores are free within a tile of the cancellation: the small render does not wait.
    std::cout << "[ CANCEL   ] the render after the abandoned ones took "
              << std::chrono::duration<double>(took).count() << " s\n";
    EXPECT_LT(took, seconds(1));
    EXPECT_EQ(daemon.stop(), 0);
}

// Purpose: an edit is never queued behind renders. Both render threads busy with 4096x4096
// renders at step 0.05 (about 40 s each, as above) and their backlog holding more — a small
// render then times out, which shows it — an exclusion (UpdateSlice, which rebuilds) and new
// processing parameters (SetProcessing) are answered within 2 s, from the edit thread.
// Example failure: edits on the render pool, waiting minutes behind the renders.
TEST_F(LiveVolumeTest, EditsAreNotQueuedBehindRenders) {
    Daemon daemon(dir_.path(), costlyConfig());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = sessionWithOneSlice(daemon);
    constexpr int kHeavy = 6;  // two running, four waiting
    std::vector<std::unique_ptr<grpc::ClientContext>> heavyContexts;
    for (int k = 0; k < kHeavy; ++k) {
        heavyContexts.push_back(context(seconds(120)));
    }
    std::vector<std::thread> heavy;
    for (int k = 0; k < kHeavy; ++k) {
        heavy.emplace_back([&, k] {
            v1::RenderResponse response;
            (void)daemon.stub().Render(heavyContexts[k].get(), heavyRender(session), &response);
        });
    }
    // The render pool is taken once a small render cannot get through within a second.
    bool congested = false;
    for (int attempt = 0; attempt < 20 && !congested; ++attempt) {
        v1::RenderResponse response;
        congested = daemon.stub()
                        .Render(context(seconds(1)).get(), smallRender(session), &response)
                        .error_code() == grpc::StatusCode::DEADLINE_EXCEEDED;
    }
    ASSERT_TRUE(congested) << "the renders never filled the render pool";

    v1::UpdateSliceRequest exclude;
    exclude.set_session_id(session);
    exclude.set_index(0);
    exclude.set_excluded(true);
    v1::Slice slice;
    const auto excluded = daemon.stub().UpdateSlice(context(seconds(2)).get(), exclude, &slice);
    EXPECT_TRUE(excluded.ok()) << excluded.error_message();
    EXPECT_TRUE(slice.excluded());
    v1::SetProcessingRequest processing;
    processing.set_session_id(session);
    processing.mutable_processing()->set_median(5);
    v1::Session updated;
    const auto set = daemon.stub().SetProcessing(context(seconds(2)).get(), processing, &updated);
    EXPECT_TRUE(set.ok()) << set.error_message();
    EXPECT_EQ(updated.processing().median(), 5);

    for (auto& c : heavyContexts) {
        c->TryCancel();
    }
    for (auto& t : heavy) {
        t.join();
    }
    EXPECT_EQ(daemon.stop(), 0);
}

// Purpose: SIGTERM stops the daemon within 3 s with work in flight — continuous capture with
// processing behind it, a live OME-Zarr export, a watcher, and four clients rendering 1024² at
// a fine step (several seconds each) — and exits 0: the streams end at once (the watcher's last
// event is "stopping", the export ends UNAVAILABLE) and the renders stop within a tile, so the
// server's 2 s shutdown deadline is seldom waited out (0.1 s alone; under the parallel test
// load sometimes 2.2 s: a call not finished in time, not yet traced). Example failure: shutdown
// waiting for every queued render, for a processing backlog, or for streams that never end.
TEST_F(LiveVolumeTest, SigtermUnderLoadStopsWithinThreeSeconds) {
    Daemon daemon(dir_.path(), costlyConfig());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = sessionWithOneSlice(daemon);
    EventLog log(daemon.stub(), session);
    v1::StartCaptureRequest start;
    start.set_session_id(session);
    start.set_thickness_um(50);
    v1::Session state;
    ASSERT_TRUE(daemon.stub().StartCapture(context().get(), start, &state).ok());
    grpc::ClientContext exportContext;
    v1::ExportZarrRequest live;
    live.set_session_id(session);
    live.set_path((dir_.path() / "live.zarr").string());
    live.set_live(true);
    auto exporting = daemon.stub().ExportZarr(&exportContext, live);
    std::atomic<int> rendersStarted{0};
    std::vector<std::thread> renderers;
    for (int k = 0; k < 4; ++k) {
        renderers.emplace_back([&] {
            for (int i = 0; i < 20; ++i) {
                v1::RenderRequest request;
                request.set_session_id(session);
                request.mutable_parameters()->set_width(1024);
                request.mutable_parameters()->set_height(1024);
                request.mutable_parameters()->set_step_voxels(0.1);
                v1::RenderResponse response;
                ++rendersStarted;
                const auto status =
                    daemon.stub().Render(context(seconds(60)).get(), request, &response);
                if (status.error_code() == grpc::StatusCode::UNAVAILABLE ||
                    status.error_code() == grpc::StatusCode::CANCELLED) {
                    return;  // the daemon is stopping or gone
                }
            }
        });
    }
    ASSERT_TRUE(log.waitForSlices(4));  // capture, processing and the export are under way
    ASSERT_GE(rendersStarted.load(), 4);
    const auto before = std::chrono::steady_clock::now();
    const int exitStatus = daemon.stop();
    const auto took = std::chrono::steady_clock::now() - before;
    std::cout << "[ SIGTERM  ] stopped in " << std::chrono::duration<double>(took).count()
              << " s\n";
    EXPECT_EQ(exitStatus, 0);
    EXPECT_LT(took, seconds(3)) << "SIGTERM took " << std::chrono::duration<double>(took).count()
                                << " s";
    for (auto& renderer : renderers) {
        renderer.join();
    }
    v1::ExportZarrProgress progress;
    while (exporting->Read(&progress)) {
    }
    const auto exported = exporting->Finish();
    EXPECT_EQ(exported.error_code(), grpc::StatusCode::UNAVAILABLE) << exported.error_message();
    EXPECT_TRUE(log.waitFor([](const std::vector<v1::Event>& events) {
        return !events.empty() && events.back().kind() == "stopping";
    }));
}

// Purpose: eight clients render at once, over and over, while capture goes on: every render
// succeeds (or is refused as RESOURCE_EXHAUSTED, never a crash or a hang), each client sees
// volume versions that never go backwards, and the daemon's memory stays bounded.
TEST_F(LiveVolumeTest, ConcurrentRendersWhileCapturing) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = sessionWithOneSlice(daemon);
    std::atomic<int> ok{0};
    std::atomic<int> refused{0};
    std::atomic<int> failed{0};
    std::atomic<bool> backwards{false};
    std::vector<std::thread> clients;
    for (int c = 0; c < 8; ++c) {
        clients.emplace_back([&] {
            std::uint64_t last = 0;
            for (int i = 0; i < 4; ++i) {
                v1::RenderResponse response;
                const auto status = render(daemon, session, 256, 256, &response);
                if (status.ok()) {
                    ++ok;
                    backwards = backwards || response.volume_version() < last;
                    last = response.volume_version();
                } else if (status.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
                    ++refused;
                } else {
                    ++failed;
                }
            }
        });
    }
    for (int k = 0; k < 8; ++k) {
        EXPECT_TRUE(capture(daemon, session, 50).ok());
    }
    for (auto& client : clients) {
        client.join();
    }
    EXPECT_EQ(failed, 0);
    EXPECT_EQ(ok + refused, 32);
    EXPECT_GT(ok, 0);
    EXPECT_FALSE(backwards);
    if (testing::kAddressSanitizer) {
        GTEST_SKIP() << testing::kResidentMemoryUnderAsan;
    }
    // Resident memory: nine 512x335 RGB slices and their volume are ~10 MB; renders and
    // buffers must not pile up beyond a few hundred MB.
    const long rssKb = residentKb(daemon);
    EXPECT_GT(rssKb, 0);
    EXPECT_LT(rssKb, 600 * 1024) << "microvold holds " << rssKb / 1024 << " MB";
}

// Purpose: the load test. Sixteen clients render at once, round after round, first while
// continuous capture fills the volume (35 sections), then on the full volume: no render fails
// (RESOURCE_EXHAUSTED, the bounded backlog, is allowed), and resident memory reaches a plateau —
// two more rounds of 64 renders add less than 32 MB. Example failure: each render leaving a
// buffer or a volume version behind.
TEST_F(LiveVolumeTest, SixteenClientsRenderAndMemoryPlateaus) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = sessionWithOneSlice(daemon);
    v1::StartCaptureRequest start;
    start.set_session_id(session);
    start.set_thickness_um(50);
    v1::Session state;
    ASSERT_TRUE(daemon.stub().StartCapture(context().get(), start, &state).ok());
    std::atomic<int> failed{0};
    std::atomic<int> ok{0};
    const auto round = [&] {
        std::vector<std::thread> clients;
        for (int c = 0; c < 16; ++c) {
            clients.emplace_back([&] {
                for (int i = 0; i < 4; ++i) {
                    v1::RenderResponse response;
                    const auto status = render(daemon, session, 256, 256, &response);
                    if (status.ok()) {
                        ++ok;
                    } else if (status.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED) {
                        ++failed;
                    }
                }
            });
        }
        for (auto& client : clients) {
            client.join();
        }
    };
    round();  // while capturing
    {
        EventLog log(daemon.stub(), session);
        ASSERT_TRUE(log.waitFor([&](const std::vector<v1::Event>&) {
            v1::GetSessionRequest get;
            get.set_id(session);
            v1::Session now;
            return daemon.stub().GetSession(context().get(), get, &now).ok() &&
                   now.volume_slices() == 35;  // the replay's 35 sections, one by one
        }));
    }
    round();
    const long warm = residentKb(daemon);
    round();
    round();
    const long after = residentKb(daemon);
    std::cout << "[ RSS      ] after warm-up " << warm / 1024 << " MB, after 128 more renders "
              << after / 1024 << " MB\n";
    EXPECT_EQ(failed, 0);
    EXPECT_GT(ok, 0);
    EXPECT_LT(after - warm, 32 * 1024)
        << "resident memory grew by " << (after - warm) / 1024 << " MB over 128 renders";
}

// Purpose: the crash soak. 20 rounds of SIGKILL while a client captures continuously, another
// edits slices (notes every time, a thickness every fourth edit: a rebuild) and a live OME-Zarr
// export follows the volume. Afterwards every acknowledged slice is there with its last
// acknowledged edit and readable pixels, the catalog passes SQLite's integrity check, no
// temporary file or scratch directory is left anywhere (data directory, export root), every
// export store is one complete store, and processing finishes the volume. Example failure: an
// acknowledged edit lost with the process, or a rebuild directory left per crash.
TEST_F(LiveVolumeTest, KillSoakWithEditsAndLiveExportLosesNothing) {
    constexpr int kRounds = 20;
    const fs::path data = dir_.path() / "data";
    std::map<int, v1::Slice> acknowledged;  // by index: the last acknowledged state
    // By index: what the store may hold — the last acknowledged value, or one of the edits sent
    // after it whose answer the kill cut off (committed or not: either is right).
    std::map<int, std::set<std::string>> allowedNotes;
    std::map<int, std::set<double>> allowedThickness;
    std::int64_t session = 0;
    for (int round = 0; round < kRounds; ++round) {
        Daemon daemon(data);
        ASSERT_TRUE(daemon.ready()) << "round " << round;
        if (round == 0) {
            v1::CreateSessionRequest create;
            create.set_specimen("soak");
            create.set_pixel_size_um(kPixelSizeUm);
            create.set_default_thickness_um(50);
            create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES) + "?loop=1");
            v1::Session created;
            ASSERT_TRUE(daemon.stub().CreateSession(context().get(), create, &created).ok());
            session = created.id();
        }
        grpc::ClientContext exportContext;
        v1::ExportZarrRequest live;
        live.set_session_id(session);
        live.set_path((dir_.path() / fmt::format("live-{}.zarr", round)).string());
        live.set_live(true);
        auto exporting = daemon.stub().ExportZarr(&exportContext, live);
        std::mutex mutex;
        std::condition_variable progressed;
        int capturedThisRound = 0;
        std::atomic<bool> gone{false};
        std::thread capturer([&] {
            while (!gone) {
                v1::Slice slice;
                if (!capture(daemon, session, 40 + round, &slice).ok()) {
                    return;  // killed
                }
                std::lock_guard lock(mutex);
                acknowledged[slice.index()] = slice;
                allowedNotes[slice.index()] = {slice.notes()};
                allowedThickness[slice.index()] = {slice.thickness_um()};
                ++capturedThisRound;
                progressed.notify_all();
            }
        });
        std::thread editor([&] {
            for (int edit = 0; !gone; ++edit) {
                int index = -1;
                {
                    std::unique_lock lock(mutex);
                    if (acknowledged.empty()) {
                        progressed.wait_for(lock, seconds(1));
                        continue;
                    }
                    index = std::next(acknowledged.begin(),
                                      edit % static_cast<int>(acknowledged.size()))
                                ->first;
                }
                v1::UpdateSliceRequest update;
                update.set_session_id(session);
                update.set_index(index);
                update.set_notes(fmt::format("round {} edit {}", round, edit));
                const double thickness = 30.0 + edit % 7;
                if (edit % 4 == 3) {
                    update.set_thickness_um(thickness);
                }
                {
                    std::lock_guard lock(mutex);
                    allowedNotes[index].insert(update.notes());
                    if (update.has_thickness_um()) {
                        allowedThickness[index].insert(thickness);
                    }
                }
                v1::Slice slice;
                if (!daemon.stub().UpdateSlice(context().get(), update, &slice).ok()) {
                    return;  // killed (or the session's rebuild queue is full: next round)
                }
                std::lock_guard lock(mutex);
                acknowledged[index] = slice;
                allowedNotes[index] = {slice.notes()};
                allowedThickness[index] = {slice.thickness_um()};
            }
        });
        {
            std::unique_lock lock(mutex);
            ASSERT_TRUE(
                progressed.wait_for(lock, seconds(60), [&] { return capturedThisRound >= 2; }))
                << "round " << round;
        }
        daemon.kill();
        gone = true;
        capturer.join();
        editor.join();
        exportContext.TryCancel();
        (void)exporting->Finish();
    }

    Daemon again(data);
    ASSERT_TRUE(again.ready());
    const auto stored = listSlices(again, session);
    std::map<int, v1::Slice> byIndex;
    for (const auto& slice : stored.slices()) {
        byIndex[slice.index()] = slice;
    }
    ASSERT_GE(acknowledged.size(), static_cast<std::size_t>(2 * kRounds));
    for (const auto& [index, slice] : acknowledged) {
        ASSERT_EQ(byIndex.count(index), 1u) << "acknowledged slice " << index << " is lost";
        EXPECT_EQ(byIndex[index].sequence(), slice.sequence()) << "slice " << index;
        EXPECT_EQ(allowedNotes[index].count(byIndex[index].notes()), 1u)
            << "slice " << index << ": notes '" << byIndex[index].notes() << "', acknowledged '"
            << slice.notes() << "'";
        EXPECT_EQ(allowedThickness[index].count(byIndex[index].thickness_um()), 1u)
            << "slice " << index << ": thickness " << byIndex[index].thickness_um()
            << ", acknowledged " << slice.thickness_um();
        v1::GetSliceRequest get;
        get.set_session_id(session);
        get.set_index(index);
        get.set_image(v1::GetSliceRequest::RAW);
        v1::SliceImage raw;
        EXPECT_TRUE(again.stub().GetSlice(context().get(), get, &raw).ok()) << "slice " << index;
    }
    const auto integrity =
        testing::runCommand("/usr/bin/python3 -c \"import sqlite3; print(sqlite3.connect('" +
                            (data / "catalog.sqlite").string() +
                            "').execute('PRAGMA integrity_check').fetchone()[0])\"");
    EXPECT_EQ(integrity.output, "ok\n") << integrity.output;
    std::vector<std::string> leftovers;
    for (const auto& entry : fs::recursive_directory_iterator(dir_.path())) {
        const std::string name = entry.path().filename().string();
        if (pipeline::isTemporaryName(name)) {
            leftovers.push_back(entry.path().string());
        }
    }
    EXPECT_TRUE(leftovers.empty()) << leftovers.size() << " left, e.g. " << leftovers.front();
    EXPECT_TRUE(!fs::exists(data / "tmp") || fs::is_empty(data / "tmp"));
    for (int round = 0; round < kRounds; ++round) {
        const fs::path store = dir_.path() / fmt::format("live-{}.zarr", round);
        if (fs::exists(store)) {  // a round killed before the first version was written has none
            EXPECT_TRUE(pipeline::isOmeZarrStore(store)) << store;
        }
    }
    // The state is looked at when the watch starts and at every event: a volume finished
    // before the watch began is seen too.
    EventLog log(again.stub(), session);
    EXPECT_TRUE(log.waitFor([&](const std::vector<v1::Event>&) {
        v1::GetSessionRequest get;
        get.set_id(session);
        v1::Session state;
        return again.stub().GetSession(context().get(), get, &state).ok() &&
               state.volume_slices() == static_cast<std::uint64_t>(stored.slices_size());
    })) << "processing did not finish";
}

// Purpose: a restart rebuilds the live volume from the stored registrations, not by registering
// every slice again (issue 18). One stored registration is altered while the daemon is down
// (x translation + 7 px, in the catalog itself): after the restart that slice's transform to its
// neighbour is the altered one, which only reusing the stored registration can give, and the
// others are as before. Example failure: a restart that re-registers (the slice's original
// transform comes back) or that loses the stored ones.
TEST_F(LiveVolumeTest, ARestartReusesTheStoredRegistrations) {
    constexpr int kSlices = 5;
    std::int64_t session = 0;
    std::map<int, double> before;  // slice index -> x translation to the slice before it
    const auto translations = [&](Daemon& daemon) {
        std::map<int, double> tx;
        for (int index = 1; index < kSlices; ++index) {
            v1::GetRegistrationRequest request;
            request.set_session_id(session);
            request.set_index(index);
            v1::Registration registration;
            EXPECT_TRUE(
                daemon.stub().GetRegistration(context().get(), request, &registration).ok());
            const auto json = nlohmann::json::parse(registration.transform_json());
            tx[index] = json.at("matrix").at(0).at(2).get<double>();
        }
        return tx;
    };
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        session = sessionWithSlices(daemon, kSlices);
        ASSERT_NE(session, 0);
        before = translations(daemon);
    }
    // Slice 3's registration to slice 2, moved 7 px in x, in the catalog.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open((dir_.path() / "catalog.sqlite").c_str(), &db), SQLITE_OK);
    const std::string where = fmt::format(
        " WHERE moving_id = (SELECT id FROM slices WHERE session_id = {0} AND "
        "slice_index = 3) AND reference_id = (SELECT id FROM slices WHERE "
        "session_id = {0} AND slice_index = 2)",
        session);
    sqlite3_stmt* select = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db, ("SELECT transform FROM registrations" + where).c_str(), -1,
                                 &select, nullptr),
              SQLITE_OK);
    ASSERT_EQ(sqlite3_step(select), SQLITE_ROW) << "no stored registration of slice 3 to 2";
    auto link =
        nlohmann::json::parse(reinterpret_cast<const char*>(sqlite3_column_text(select, 0)));
    sqlite3_finalize(select);
    EXPECT_NEAR(link["matrix"][0][2].get<double>(), before[3], 1e-9)
        << "the stored registration is the slice's transform to its neighbour";
    link["matrix"][0][2] = link["matrix"][0][2].get<double>() + 7.0;
    sqlite3_stmt* update = nullptr;
    ASSERT_EQ(sqlite3_prepare_v2(db, ("UPDATE registrations SET transform = ?" + where).c_str(), -1,
                                 &update, nullptr),
              SQLITE_OK);
    const std::string altered = link.dump();
    sqlite3_bind_text(update, 1, altered.c_str(), -1, SQLITE_TRANSIENT);
    ASSERT_EQ(sqlite3_step(update), SQLITE_DONE);
    EXPECT_EQ(sqlite3_changes(db), 1);
    sqlite3_finalize(update);
    sqlite3_close(db);

    Daemon again(dir_.path());
    ASSERT_TRUE(again.ready());
    EventLog log(again.stub(), session);
    v1::GetSessionRequest get;
    get.set_id(session);
    ASSERT_TRUE(log.waitFor([&](const std::vector<v1::Event>&) {
        v1::Session state;
        return again.stub().GetSession(context().get(), get, &state).ok() &&
               state.volume_slices() == kSlices;
    })) << "the volume was not rebuilt";
    const auto after = translations(again);
    for (int index = 1; index < kSlices; ++index) {
        EXPECT_NEAR(after.at(index), before.at(index) + (index == 3 ? 7.0 : 0.0), 1e-9)
            << "slice " << index;
    }
}

// Purpose: a rebuild reads the placed planes kept on disk instead of making them again, and the
// volume is the same to the byte (issue 18: a restart within seconds). Slices that left the stack
// solve's window have their planes on disk; a restart reads them (the session counts them); a
// damaged file is found by its checksum and that slice made again; after an expert's transform
// (an edit: a rebuild with the daemon running) the slices the solve moves are made again and the
// others taken from the volume before (nothing read from disk), and the volume equals one
// rebuilt with no planes on disk at all. Example failure:
// planes read though the transform that placed them changed (the volume differs from the one
// made without them), or a damaged file served.
TEST_F(LiveVolumeTest, RebuildsReadThePlacedPlanesKeptOnDiskAndGiveTheSameVolume) {
    constexpr int kSlices = 16;
    constexpr int kWindow = 9;  // the stack solve's window and the newest slice: may still move
    if (fs::space(dir_.path()).available < 2 * daemon::kPlaneCacheFreeSpace) {
        GTEST_SKIP() << "under 2 GiB free where the test's data directory is: no planes are kept";
    }
    // The session's volume as exported (OME-TIFF), as text that differs where any voxel, size,
    // spacing or channel does (the file's own bytes carry the time it was written).
    int exports = 0;
    const auto exported = [&](Daemon& daemon, std::int64_t session) {
        const fs::path file = dir_ / fmt::format("export-{}.ome.tif", exports++);
        EXPECT_TRUE(testing::exportToFile(daemon.stub(), session, file).ok());
        auto volume = pipeline::readOmeTiff(file);
        EXPECT_TRUE(volume) << volume.error().message();
        if (!volume) {
            return std::string();
        }
        std::string voxels = fmt::format("{}x{}x{} {} {} colour {}", volume->width(),
                                         volume->height(), volume->depth(), volume->spacingXUm(),
                                         volume->meanThicknessUm(), volume->hasColour());
        for (int z = 0; z < volume->depth(); ++z) {
            for (const cv::Mat& plane :
                 {volume->slice(z), volume->hasColour() ? volume->colourSlice(z) : cv::Mat()}) {
                const cv::Mat c = plane.clone();
                voxels.append(reinterpret_cast<const char*>(c.data), c.total() * c.elemSize());
            }
        }
        return voxels;
    };
    const auto rebuilt = [&](Daemon& daemon, std::int64_t session, std::uint64_t version,
                             std::uint64_t slices) {
        EventLog log(daemon.stub(), session);
        v1::GetSessionRequest get;
        get.set_id(session);
        v1::Session state;
        EXPECT_TRUE(log.waitFor([&](const std::vector<v1::Event>&) {
            return daemon.stub().GetSession(context().get(), get, &state).ok() &&
                   state.volume_slices() == slices && state.slices_processed() == slices &&
                   state.volume_version() > version;
        })) << "the volume was not rebuilt with "
            << slices << " slices";
        return state;
    };
    std::int64_t session = 0;
    std::string before;
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        session = sessionWithSlices(daemon, kSlices);
        ASSERT_NE(session, 0);
        before = exported(daemon, session);
    }
    const fs::path placed = dir_.path() / "sessions" / std::to_string(session) / "placed";
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(placed)) {
        files.push_back(entry.path());
    }
    EXPECT_EQ(files.size(), static_cast<std::size_t>(kSlices - kWindow))
        << "the slices that left the window have their planes on disk";

    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        const auto state = rebuilt(daemon, session, 0, kSlices);
        EXPECT_EQ(state.slices_placed_from_disk(), static_cast<std::uint64_t>(kSlices - kWindow));
        EXPECT_EQ(exported(daemon, session), before) << "the restarted volume differs";
    }
    // One file damaged in its pixels: found, that slice made again, the volume the same.
    {
        std::fstream damaged(files.front(), std::ios::in | std::ios::out | std::ios::binary);
        damaged.seekp(static_cast<std::streamoff>(fs::file_size(files.front()) / 2));
        damaged.put('\x5a');
    }
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        const auto state = rebuilt(daemon, session, 0, kSlices);
        EXPECT_EQ(state.slices_placed_from_disk(),
                  static_cast<std::uint64_t>(kSlices - kWindow - 1));
        EXPECT_EQ(exported(daemon, session), before) << "a damaged file changed the volume";

        // An expert places slice 4 (its transform to slice 3 moved 3 px): the rebuild takes the
        // planes of the slices before it from the volume it replaces (reading nothing from
        // disk) and makes the moved ones again.
        v1::GetRegistrationRequest get;
        get.set_session_id(session);
        get.set_index(4);
        v1::Registration registration;
        ASSERT_TRUE(daemon.stub().GetRegistration(context().get(), get, &registration).ok());
        auto moved = nlohmann::json::parse(registration.transform_json());
        moved["matrix"][0][2] = moved["matrix"][0][2].get<double>() + 3.0;
        v1::SetTransformRequest set;
        set.set_session_id(session);
        set.set_index(4);
        set.set_transform_json(moved.dump());
        v1::Registration approved;
        ASSERT_TRUE(daemon.stub().SetTransform(context().get(), set, &approved).ok());
        const auto edited = rebuilt(daemon, session, state.volume_version(), kSlices);
        EXPECT_GT(edited.slices_placed_from_memory(), 0u) << "the slices before the edit";
        EXPECT_LT(edited.slices_placed_from_memory(), static_cast<std::uint64_t>(kSlices - kWindow))
            << "the slices the edit moved are made again";
        EXPECT_EQ(edited.slices_placed_from_disk(), 0u) << "an edit reads nothing it kept";
        before = exported(daemon, session);
        EXPECT_NE(before.size(), 0u);
    }
    // The same session with no planes on disk: made from the store alone, the same volume.
    fs::remove_all(placed);
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const auto state = rebuilt(daemon, session, 0, kSlices);
    EXPECT_EQ(state.slices_placed_from_disk(), 0u);
    EXPECT_EQ(exported(daemon, session), before)
        << "the edited volume made with planes from disk differs from the one made without";

    // An excluded slice's planes are removed once the rebuild has been through the session;
    // the others stay.
    v1::UpdateSliceRequest exclude;
    exclude.set_session_id(session);
    exclude.set_index(1);
    exclude.set_excluded(true);
    v1::Slice excluded;
    ASSERT_TRUE(daemon.stub().UpdateSlice(context().get(), exclude, &excluded).ok());
    ASSERT_TRUE(fs::exists(placed / fmt::format("{}.planes", excluded.id())))
        << "slice 1's planes were on disk before";
    rebuilt(daemon, session, state.volume_version(), kSlices - 1);
    EXPECT_FALSE(fs::exists(placed / fmt::format("{}.planes", excluded.id())));
    std::size_t left = 0;
    for ([[maybe_unused]] const auto& entry : fs::directory_iterator(placed)) {
        ++left;
    }
    EXPECT_EQ(left, static_cast<std::size_t>(kSlices - 1 - kWindow));
}

// Purpose: an export over the daemon's mesh-size limit is refused before anything is made, with
// the estimate and the ways out in the message, and nothing is written; a coarser mesh
// (decimate) or allow_large goes through, and the estimate was right (issue 18). Example
// failure: the 8.4 GB STL the issue found, made silently.
TEST_F(LiveVolumeTest, AnOversizedMeshIsRefusedWithItsEstimateAndNothingWritten) {
    const fs::path config = dir_.path() / "small-meshes.yaml";
    std::ofstream(config) << "mesh_max_mbytes: 1\n";
    Daemon daemon(dir_.path(), config);
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    {
        EventLog log(daemon.stub(), session);
        ASSERT_TRUE(captureAndWait(daemon, log, session, 3));
    }
    // The progress chunks the last export sent, by stage: the last (done, total) of each.
    std::map<std::string, std::pair<std::uint64_t, std::uint64_t>> stages;
    const auto exportStl = [&](int decimate, bool allowLarge, std::string* bytes) {
        v1::ExportRequest request;
        request.set_session_id(session);
        request.set_format("stl");
        request.mutable_mesh()->set_level(200);
        request.mutable_mesh()->set_decimate(decimate);
        request.set_allow_large(allowLarge);
        const auto call = context(seconds(120));  // outlives the stream
        auto reader = daemon.stub().Export(call.get(), request);
        v1::ExportChunk chunk;
        stages.clear();
        while (reader->Read(&chunk)) {
            if (!chunk.stage().empty()) {
                EXPECT_TRUE(bytes->empty()) << "progress after the data";
                EXPECT_TRUE(chunk.data().empty());
                EXPECT_LE(chunk.done(), chunk.total()) << chunk.stage();
                stages[chunk.stage()] = {chunk.done(), chunk.total()};
                continue;
            }
            bytes->append(chunk.data());
        }
        return reader->Finish();
    };
    std::string refused;
    const auto tooLarge = exportStl(1, false, &refused);
    ASSERT_EQ(tooLarge.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
        << tooLarge.error_message();
    EXPECT_TRUE(refused.empty());
    const std::string& message = tooLarge.error_message();
    for (const char* part :
         {"stl mesh would be about", "triangles", "mesh_max_mbytes", "decimate 2", "allow_large"}) {
        EXPECT_NE(message.find(part), std::string::npos) << part << " in: " << message;
    }
    // The triangles the refusal announced.
    const auto announced = std::stoull(message.substr(message.find("MiB (") + 5));
    for (const auto& entry : fs::recursive_directory_iterator(dir_.path())) {
        EXPECT_NE(entry.path().extension(), ".stl") << "written: " << entry.path();
    }
    // The counting pass that found it too large said how far it was, to its end.
    ASSERT_EQ(stages.count("estimate"), 1u);
    EXPECT_EQ(stages["estimate"].first, stages["estimate"].second);
    EXPECT_GT(stages["estimate"].second, 0u);
    EXPECT_EQ(stages.count("mesh"), 0u) << "no mesh made";
    std::string whole;
    ASSERT_TRUE(exportStl(1, true, &whole).ok());
    // Both passes, each to its end, before the file's data.
    for (const char* stage : {"estimate", "mesh"}) {
        ASSERT_EQ(stages.count(stage), 1u) << stage;
        EXPECT_EQ(stages[stage].first, stages[stage].second) << stage;
    }
    EXPECT_EQ(stlOf(whole).triangles, announced);
    EXPECT_GT(whole.size(), 1u << 20);
    // Triangles fall with about the square of the factor (the full mesh here: 1.6 M, 77 MiB).
    std::string coarse;
    const auto reduced = exportStl(16, false, &coarse);
    ASSERT_TRUE(reduced.ok()) << reduced.error_message() << " (full: " << announced << ")";
    EXPECT_LT(coarse.size(), 1u << 20);
    std::uint32_t coarseTriangles = 0;
    std::memcpy(&coarseTriangles, coarse.data() + 80, sizeof coarseTriangles);
    EXPECT_LT(coarseTriangles, announced / 50);
    EXPECT_GT(coarseTriangles, 100u) << "still a surface";
}

// Purpose: bounded memory through the daemon (issue 18). With volume_memory_mbytes 1, ten RGB
// sections of 512×335 (density and colours, 4 bytes a pixel: 6.9 MB at full resolution) are
// served at a coarser level: the session, the events, the render and the export say which, the
// volume's voxels stay within the budget, the export covers the same specimen with every
// section, and its density is the offline build's at full resolution, halved as often. Example
// failure: the daemon holding the whole series at full resolution whatever the budget, or a
// reduced volume exported with the full-resolution pixel size.
TEST_F(LiveVolumeTest, AVolumeOverTheMemoryBudgetIsServedAtACoarserLevel) {
    const fs::path config = dir_.path() / "small-volumes.yaml";
    std::ofstream(config) << "volume_memory_mbytes: 1\n";
    Daemon daemon(dir_.path(), config);
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    constexpr int kSlices = 10;
    constexpr std::uint64_t kBudget = 1u << 20;
    // The level the budget allows, counted here: the finest whose halved grid fits.
    int level = 0;
    cv::Size grid(512, 335);
    while (static_cast<std::uint64_t>(grid.area()) * 4 * kSlices > kBudget) {
        grid = {(grid.width + 1) / 2, (grid.height + 1) / 2};
        ++level;
    }
    ASSERT_EQ(level, 2);
    {
        EventLog log(daemon.stub(), session);
        ASSERT_TRUE(captureAndWait(daemon, log, session, kSlices));
        const auto events = log.events();
        EXPECT_TRUE(std::any_of(events.begin(), events.end(), [](const v1::Event& e) {
            return e.kind() == "volume" && e.count() == kSlices &&
                   e.message().find("1/4 resolution") != std::string::npos;
        }));
    }
    v1::GetSessionRequest get;
    get.set_id(session);
    v1::Session state;
    ASSERT_TRUE(daemon.stub().GetSession(context().get(), get, &state).ok());
    EXPECT_EQ(state.volume_level(), level);
    EXPECT_EQ(state.volume_bytes(), static_cast<std::uint64_t>(grid.area()) * 4 * kSlices);
    EXPECT_LE(state.volume_bytes(), kBudget);

    v1::RenderResponse rendered;
    ASSERT_TRUE(render(daemon, session, 128, 128, &rendered).ok());
    EXPECT_EQ(rendered.volume_level(), level);

    v1::ExportRequest request;
    request.set_session_id(session);
    ASSERT_TRUE(testing::exportToFile(
                    daemon.stub(), request, dir_ / "reduced.ome.tif",
                    [&](const v1::ExportChunk& chunk) { EXPECT_EQ(chunk.volume_level(), level); })
                    .ok());
    auto volume = pipeline::readOmeTiff(dir_ / "reduced.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    ASSERT_EQ(volume->depth(), kSlices);
    EXPECT_EQ(volume->width(), grid.width);
    EXPECT_EQ(volume->height(), grid.height);
    EXPECT_NEAR(volume->width() * volume->spacingXUm(), 512 * kPixelSizeUm, 1e-3);
    EXPECT_NEAR(volume->height() * volume->spacingYUm(), 335 * kPixelSizeUm, 1e-3);

    // The offline build of the same sections at full resolution, halved twice by OpenCV.
    const auto built = testing::runCommand(
        std::string(MICROVOL_CLI) + " build" + sampleInputs(static_cast<std::size_t>(kSlices)) +
        " --reference first --thickness 50 --pixel-size 4 -o " + (dir_ / "offline.ome.tif"));
    ASSERT_EQ(built.exitCode, 0) << built.output;
    auto offline = pipeline::readOmeTiff(dir_ / "offline.ome.tif");
    ASSERT_TRUE(offline) << offline.error().message();
    ASSERT_EQ(offline->depth(), kSlices);
    for (int z = 0; z < kSlices; ++z) {
        cv::Mat halved = offline->slice(z);
        for (int l = 0; l < level; ++l) {
            cv::Mat next;
            cv::resize(halved, next, cv::Size((halved.cols + 1) / 2, (halved.rows + 1) / 2), 0, 0,
                       cv::INTER_AREA);
            halved = next;
        }
        cv::Mat difference;
        cv::absdiff(volume->slice(z), halved, difference);
        EXPECT_LE(cv::mean(difference)[0], 1.0) << "slice " << z;
    }
}

// Purpose: a thickness edit re-stacks the live volume without processing a slice again (issue
// 18): after it, the volume has the new thickness, and between the edit and that version no
// slice was processed or registered. Example failure: the edit rebuilding the session (every
// slice read, chained and registered again).
TEST_F(LiveVolumeTest, AThicknessEditRestacksWithoutProcessingAgain) {
    Daemon daemon(dir_.path());
    ASSERT_TRUE(daemon.ready());
    const std::int64_t session = createSession(daemon);
    EventLog log(daemon.stub(), session);
    ASSERT_TRUE(captureAndWait(daemon, log, session, 4));
    const std::size_t before = log.events().size();
    v1::UpdateSliceRequest update;
    update.set_session_id(session);
    update.set_index(1);
    update.set_thickness_um(20);
    v1::Slice updated;
    ASSERT_TRUE(daemon.stub().UpdateSlice(context().get(), update, &updated).ok());
    ASSERT_TRUE(log.waitFor([&](const std::vector<v1::Event>& events) {
        return std::any_of(events.begin() + static_cast<std::ptrdiff_t>(before), events.end(),
                           [](const v1::Event& e) { return e.kind() == "volume"; });
    })) << "no new volume version after the edit";
    const auto events = log.events();
    for (auto e = events.begin() + static_cast<std::ptrdiff_t>(before); e != events.end(); ++e) {
        EXPECT_NE(e->kind(), "processed") << "slice " << e->slice_index() << " processed again";
        EXPECT_NE(e->kind(), "registered") << "slice " << e->slice_index() << " registered again";
    }
    ASSERT_TRUE(testing::exportToFile(daemon.stub(), session, dir_ / "restacked.ome.tif").ok());
    auto volume = pipeline::readOmeTiff(dir_ / "restacked.ome.tif");
    ASSERT_TRUE(volume) << volume.error().message();
    EXPECT_EQ(volume->thicknessesUm(), (std::vector<double>{50, 20, 50, 50}));
}

// Purpose: SIGKILL while slices are being captured and processed. After the restart every slice
// acknowledged as committed is there and readable, no temporary file is visible, and processing
// resumes until the volume holds every stored slice.
TEST_F(LiveVolumeTest, KillDuringCaptureAndProcessingLosesNothingAndResumes) {
    std::vector<v1::Slice> acknowledged;
    std::int64_t session = 0;
    {
        Daemon daemon(dir_.path());
        ASSERT_TRUE(daemon.ready());
        session = createSession(daemon);
        std::atomic<bool> stop{false};
        std::mutex mutex;
        std::condition_variable enough;
        std::thread capturer([&] {
            while (!stop) {
                v1::Slice slice;
                if (!capture(daemon, session, 50, &slice).ok()) {
                    break;  // the daemon is gone
                }
                std::lock_guard lock(mutex);
                acknowledged.push_back(slice);
                enough.notify_all();
            }
        });
        {
            std::unique_lock lock(mutex);
            ASSERT_TRUE(
                enough.wait_for(lock, seconds(60), [&] { return acknowledged.size() >= 8; }));
        }
        daemon.kill();  // mid-capture, with processing behind
        stop = true;
        capturer.join();
    }
    Daemon again(dir_.path());
    ASSERT_TRUE(again.ready());
    const auto stored = listSlices(again, session);
    ASSERT_GE(stored.slices_size(), static_cast<int>(acknowledged.size()));
    for (const auto& ack : acknowledged) {
        const auto found = std::find_if(stored.slices().begin(), stored.slices().end(),
                                        [&](const v1::Slice& s) { return s.id() == ack.id(); });
        ASSERT_NE(found, stored.slices().end()) << "slice " << ack.index() << " was lost";
        auto pixels = pipeline::readImage(found->file());
        ASSERT_TRUE(pixels) << pixels.error().message();
        EXPECT_EQ(pixels->cols, 512);
    }
    for (const auto& entry : fs::recursive_directory_iterator(dir_.path())) {
        EXPECT_EQ(entry.path().string().find(".tmp"), std::string::npos) << entry.path();
    }
    EventLog log(again.stub(), session);
    v1::GetSessionRequest get;
    get.set_id(session);
    // Checked now and again at every event: processing may have finished before the watch.
    EXPECT_TRUE(log.waitFor([&](const std::vector<v1::Event>&) {
        v1::Session state;
        return again.stub().GetSession(context().get(), get, &state).ok() &&
               state.volume_slices() == static_cast<std::uint64_t>(stored.slices_size());
    })) << "processing did not resume to "
        << stored.slices_size() << " slices";
}

}  // namespace
}  // namespace microvol
