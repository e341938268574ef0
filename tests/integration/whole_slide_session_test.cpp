// A whole-slide image (a generic pyramidal TIFF made by vips) into a live session of the real
// microvold, by each way a section arrives: ImportSlice with the slide's bytes, `microvol
// import` (which reads the slide itself and uploads the section), and the replay camera
// playing it. Each stores the same pixels: the slide read at the session's pixel size, checked
// against the source reduced by OpenCV's area averaging.

#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/io/image_file.h"
#include "tests/support/daemon_process.h"
#include "tests/support/scratch.h"
#include "tests/support/slides.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;
using testing::context;

using testing::fileBytes;
TEST(WholeSlideSessionTest, ASlideArrivesByImportCliAndReplay) {
    if (!testing::haveVips()) {
        GTEST_SKIP() << "vips (Debian's libvips-tools, installed by scripts/setup.sh) is "
                        "missing: it makes the pyramidal TIFF this test imports";
    }
    testing::ScratchDir dir("mv-slide");
    const cv::Mat source = testing::slideSource();
    ASSERT_FALSE(source.empty());
    ASSERT_TRUE(pipeline::writeImage(dir.path() / "source.png", source));
    const fs::path slides = dir.path() / "slides";
    fs::create_directories(slides);
    const fs::path slide = slides / "section-01.tif";
    const auto made = testing::makeVipsPyramid(dir.path() / "source.png", slide, 0.5);
    ASSERT_EQ(made.exitCode, 0) << made.output;
    // The replay camera reads it at the sidecar's pixel size.
    std::ofstream(slides / "replay.json") << R"({"default": {"pixel_size_um": 1.0}})";

    testing::Daemon daemon(dir.path() / "data");
    ASSERT_TRUE(daemon.ready());
    v1::CreateSessionRequest create;
    create.set_specimen("whole-slide series");
    create.set_pixel_size_um(1.0);  // the slide was scanned at 0.5: its level 1
    create.set_default_thickness_um(5);
    create.set_camera_uri("replay:" + slides.string());
    v1::Session session;
    ASSERT_TRUE(daemon.stub().CreateSession(context().get(), create, &session).ok());

    v1::ImportSliceRequest import;
    import.set_session_id(session.id());
    import.set_name(slide.filename().string());
    import.set_image(fileBytes(slide));
    v1::Slice imported;
    const auto status = daemon.stub().ImportSlice(context().get(), import, &imported);
    ASSERT_TRUE(status.ok()) << status.error_message();
    EXPECT_EQ(imported.pixel_size_um(), 1.0);
    EXPECT_NE(imported.camera().find("generic-tiff slide, scanned at 0.5 µm/px, level 1 of"),
              std::string::npos)
        << imported.camera();

    const auto cli = testing::runCommand(std::string(MICROVOL_CLI) + " --socket " +
                                         daemon.socket() + " import --session " +
                                         std::to_string(session.id()) + " " + slide.string());
    ASSERT_EQ(cli.exitCode, 0) << cli.output;
    const auto cliSlice = nlohmann::json::parse(cli.output);
    EXPECT_EQ(cliSlice["index"], 1);
    EXPECT_EQ(cliSlice["camera"], imported.camera());

    v1::CaptureSliceRequest captureRequest;
    captureRequest.set_session_id(session.id());
    v1::Slice captured;
    const auto capture = daemon.stub().CaptureSlice(context().get(), captureRequest, &captured);
    ASSERT_TRUE(capture.ok()) << capture.error_message();
    EXPECT_EQ(captured.index(), 2);
    EXPECT_EQ(captured.pixel_size_um(), 1.0);

    cv::Mat expected;
    cv::resize(source, expected, cv::Size(1024, 1024), 0, 0, cv::INTER_AREA);
    cv::Mat first;
    for (int index = 0; index < 3; ++index) {
        v1::GetSliceRequest get;
        get.set_session_id(session.id());
        get.set_index(index);
        get.set_image(v1::GetSliceRequest::RAW);
        v1::SliceImage stored;
        ASSERT_TRUE(daemon.stub().GetSlice(context().get(), get, &stored).ok());
        auto pixels = pipeline::decodeImage(stored.image(), "slice");
        ASSERT_TRUE(pixels) << pixels.error().message();
        ASSERT_EQ(pixels->size(), cv::Size(1024, 1024)) << "slice " << index;
        ASSERT_EQ(pixels->type(), CV_8UC3) << "slice " << index;
        EXPECT_LT(cv::norm(*pixels, expected, cv::NORM_L1) / (1024.0 * 1024 * 3), 0.6)
            << "slice " << index;
        if (index == 0) {
            first = *pixels;
        } else {
            EXPECT_EQ(cv::norm(*pixels, first, cv::NORM_INF), 0) << "slice " << index;
        }
    }

    // Finer than the scan: refused, naming the upload, and no slice is added.
    v1::CreateSessionRequest fine = create;
    fine.set_pixel_size_um(0.2);
    v1::Session fineSession;
    ASSERT_TRUE(daemon.stub().CreateSession(context().get(), fine, &fineSession).ok());
    import.set_session_id(fineSession.id());
    const auto refused = daemon.stub().ImportSlice(context().get(), import, &imported);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(refused.error_message().find("import 'section-01.tif': scanned at 0.5 µm/px"),
              std::string::npos)
        << refused.error_message();
}

}  // namespace
}  // namespace microvol
