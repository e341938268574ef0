// An expert's work on a live session through the real microvold: reading slices back, correcting
// thickness, excluding and reordering (each rebuilds the volume), importing files, the
// segmentation preview, zones, registration and the blink comparator; continuous capture with
// dropped frames; and the one-capturing-client-per-session rule.

#include <atomic>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <thread>
#include <tuple>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image_file.h"
#include "pipeline/register/warp.h"
#include "tests/support/daemon_process.h"
#include "tests/support/scratch.h"

namespace microvol {
namespace {

namespace fs = std::filesystem;
using testing::context;
using testing::Daemon;

using testing::fileBytes;
cv::Mat decode(const std::string& bytes) {
    return cv::imdecode(
        cv::Mat(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data())),
        cv::IMREAD_UNCHANGED);
}

// A context that names its client (the capture rule tells clients apart by it).
std::unique_ptr<grpc::ClientContext> as(const std::string& client) {
    auto c = context(std::chrono::seconds(60));
    c->AddMetadata("microvol-client", client);
    return c;
}

class SliceEditingTest : public ::testing::Test {
  protected:
    void SetUp() override { ASSERT_TRUE(daemon_.ready()); }

    std::int64_t createSession(const std::string& uriQuery = "") {
        v1::CreateSessionRequest request;
        request.set_specimen("mouse brain");
        request.set_pixel_size_um(4);
        request.set_default_thickness_um(50);
        request.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES) + uriQuery);
        v1::Session session;
        EXPECT_TRUE(daemon_.stub().CreateSession(context().get(), request, &session).ok());
        return session.id();
    }
    // Four captured slices, slice 1 corrected to 20 µm with a note, slice 2 excluded; the volume
    // rebuilt with them (3 slices).
    std::int64_t correctedSession() {
        const std::int64_t session = createSession();
        capture(session, 4);
        EXPECT_TRUE(
            waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 4; }));
        v1::UpdateSliceRequest update;
        update.set_session_id(session);
        update.set_index(1);
        update.set_thickness_um(-1);
        v1::Slice slice;
        const auto bad = daemon_.stub().UpdateSlice(context().get(), update, &slice);
        EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
        EXPECT_NE(bad.error_message().find("slice 1: thickness must be > 0"), std::string::npos);
        update.set_thickness_um(20);
        update.set_notes("fold at the top edge");
        EXPECT_TRUE(daemon_.stub().UpdateSlice(context().get(), update, &slice).ok());
        EXPECT_EQ(slice.notes(), "fold at the top edge");
        v1::UpdateSliceRequest exclude;
        exclude.set_session_id(session);
        exclude.set_index(2);
        exclude.set_excluded(true);
        EXPECT_TRUE(daemon_.stub().UpdateSlice(context().get(), exclude, &slice).ok());
        EXPECT_TRUE(
            waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 3; }));
        return session;
    }
    static std::vector<fs::path> sampleFiles() {
        return *pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)});
    }
    // A session with the first two sample sections imported (indices 0 and 1), both in the
    // volume.
    std::int64_t sessionWithTwoImports() {
        const std::int64_t session = createSession();
        const auto files = sampleFiles();
        for (int k = 0; k < 2; ++k) {
            v1::ImportSliceRequest import;
            import.set_session_id(session);
            import.set_name(files[k].filename().string());
            import.set_image(fileBytes(files[k]));
            v1::Slice slice;
            EXPECT_TRUE(daemon_.stub().ImportSlice(context().get(), import, &slice).ok());
            EXPECT_EQ(slice.index(), k);
        }
        EXPECT_TRUE(
            waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 2; }));
        return session;
    }
    void capture(std::int64_t session, int count) {
        for (int k = 0; k < count; ++k) {
            v1::CaptureSliceRequest request;
            request.set_session_id(session);
            v1::Slice slice;
            ASSERT_TRUE(daemon_.stub().CaptureSlice(as("tester").get(), request, &slice).ok());
        }
    }
    // The session's events from now on (its "watching" event read: nothing after it is missed),
    // for at most 60 s; null when the stream did not start.
    std::unique_ptr<grpc::ClientReader<v1::Event>> watchFrom(std::int64_t session,
                                                             grpc::ClientContext& c) {
        c.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
        v1::WatchEventsRequest watch;
        watch.set_session_id(session);
        auto events = daemon_.stub().WatchEvents(&c, watch);
        v1::Event watching;
        return events->Read(&watching) ? std::move(events) : nullptr;
    }
    // Waits, checking at every event of the session, until its state satisfies `done`.
    bool waitUntil(std::int64_t session, const std::function<bool(const v1::Session&)>& done) {
        // The deadline is the stream's too: a condition never reached fails after 60 s instead
        // of waiting in Read() for an event that does not come.
        const auto deadline = std::chrono::system_clock::now() + std::chrono::seconds(60);
        grpc::ClientContext watchContext;
        watchContext.set_deadline(deadline);
        v1::WatchEventsRequest watch;
        watch.set_session_id(session);
        auto reader = daemon_.stub().WatchEvents(&watchContext, watch);
        v1::Event event;
        bool reached = false;
        while (!reached && reader->Read(&event)) {
            v1::GetSessionRequest get;
            get.set_id(session);
            v1::Session state;
            reached = daemon_.stub().GetSession(context().get(), get, &state).ok() && done(state);
            events_.push_back(event);
        }
        watchContext.TryCancel();
        (void)reader->Finish();
        return reached;
    }
    pipeline::Volume exportVolume(std::int64_t session) {
        EXPECT_TRUE(testing::exportToFile(daemon_.stub(), session, dir_ / "v.ome.tif").ok());
        return *pipeline::readOmeTiff(dir_ / "v.ome.tif");
    }

    testing::ScratchDir dir_{"microvol-edit"};
    Daemon daemon_{dir_.path()};
    std::vector<v1::Event> events_;
};

// Purpose: a slice reads back as stored: its raw pixels as captured, its processed image at
// their size; a slice that is not there is NOT_FOUND naming it.
TEST_F(SliceEditingTest, SlicesReadBackAsCaptured) {
    const std::int64_t session = createSession();
    capture(session, 4);
    ASSERT_TRUE(waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 4; }));
    v1::GetSliceRequest get;
    get.set_session_id(session);
    get.set_index(0);
    get.set_image(v1::GetSliceRequest::RAW);
    v1::SliceImage raw;
    ASSERT_TRUE(daemon_.stub().GetSlice(context().get(), get, &raw).ok());
    EXPECT_EQ(raw.format(), "tiff");
    const auto first = pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)})->front();
    const cv::Mat source = decode(fileBytes(first));
    EXPECT_EQ(cv::norm(decode(raw.image()), source, cv::NORM_INF), 0.0);  // the pixels as captured
    get.set_image(v1::GetSliceRequest::PROCESSED);
    v1::SliceImage processed;
    ASSERT_TRUE(daemon_.stub().GetSlice(context().get(), get, &processed).ok());
    EXPECT_EQ(decode(processed.image()).size(), source.size());

    get.set_index(9);
    get.set_image(v1::GetSliceRequest::NONE);
    const auto missing = daemon_.stub().GetSlice(context().get(), get, &raw);
    EXPECT_EQ(missing.error_code(), grpc::StatusCode::NOT_FOUND);
    EXPECT_NE(missing.error_message().find("has no slice 9"), std::string::npos);
}

// Purpose: a thickness correction and an exclusion rebuild the volume with them, and a bad
// thickness is refused naming the slice; after the exclusion slice 3 sits on slice 1: its
// registration maps into slice 1 and the blink comparator shows it over slice 1, not over the
// excluded slice 2. Example failure: an excluded slice still in the export.
TEST_F(SliceEditingTest, AThicknessCorrectionAndAnExclusionRebuildTheVolume) {
    const std::int64_t session = correctedSession();
    EXPECT_EQ(exportVolume(session).thicknessesUm(), (std::vector<double>{50, 20, 50}));
    const auto processedOf = [&](int index) {
        v1::GetSliceRequest request;
        request.set_session_id(session);
        request.set_index(index);
        request.set_image(v1::GetSliceRequest::PROCESSED);
        v1::SliceImage image;
        EXPECT_TRUE(daemon_.stub().GetSlice(context().get(), request, &image).ok());
        cv::Mat rgb = decode(image.image());  // PNG order (BGR) -> the pipeline's RGB
        if (rgb.channels() == 3) {
            cv::cvtColor(rgb, rgb, cv::COLOR_BGR2RGB);
        }
        return rgb;
    };
    v1::GetRegistrationRequest registrationOf3;
    registrationOf3.set_session_id(session);
    registrationOf3.set_index(3);
    v1::Registration registration3;
    ASSERT_TRUE(
        daemon_.stub().GetRegistration(context().get(), registrationOf3, &registration3).ok());
    const auto transform3 = pipeline::transformFromJson(registration3.transform_json());
    ASSERT_TRUE(transform3);
    v1::BlinkSlicesRequest blink3;
    blink3.set_session_id(session);
    blink3.set_index(3);
    blink3.set_mode("difference");
    v1::BlinkImage shown;
    ASSERT_TRUE(daemon_.stub().BlinkSlices(context().get(), blink3, &shown).ok());
    const cv::Mat moving3 = processedOf(3);
    const auto overOne =
        pipeline::blinkImage(processedOf(1), moving3, *transform3, pipeline::BlinkMode::Difference);
    const auto overTwo =
        pipeline::blinkImage(processedOf(2), moving3, *transform3, pipeline::BlinkMode::Difference);
    ASSERT_TRUE(overOne && overTwo);
    EXPECT_LE(cv::norm(decode(shown.png()), *overOne, cv::NORM_INF), 1.0);
    EXPECT_GT(cv::norm(decode(shown.png()), *overTwo, cv::NORM_INF), 1.0);
}

// Purpose: a reorder takes every slice id once (a partial one is refused) and rebuilds the volume
// in the new order, exclusions and corrections kept. Example failure: a reorder that breaks the
// catalog's unique index.
TEST_F(SliceEditingTest, AReorderRebuildsTheVolumeInTheNewOrder) {
    const std::int64_t session = correctedSession();
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse before;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &before).ok());
    v1::ReorderSlicesRequest reorder;
    reorder.set_session_id(session);
    reorder.add_slice_ids(before.slices(0).id());
    const auto partial = daemon_.stub().ReorderSlices(context().get(), reorder, &before);
    EXPECT_EQ(partial.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    reorder.clear_slice_ids();
    for (int k = before.slices_size() - 1; k >= 0; --k) {
        reorder.add_slice_ids(before.slices(k).id());
    }
    v1::GetSessionRequest getSession;
    getSession.set_id(session);
    v1::Session beforeReorder;
    ASSERT_TRUE(daemon_.stub().GetSession(context().get(), getSession, &beforeReorder).ok());
    v1::ListSlicesResponse after;
    ASSERT_TRUE(daemon_.stub().ReorderSlices(context().get(), reorder, &after).ok());
    ASSERT_EQ(after.slices_size(), 4);
    EXPECT_EQ(after.slices(0).id(), before.slices(3).id());
    EXPECT_EQ(after.slices(0).index(), 0);
    EXPECT_TRUE(after.slices(1).excluded());  // was index 2
    // The first version after the reorder is the whole rebuilt stack (a rebuild publishes once).
    ASSERT_TRUE(waitUntil(session, [&](const v1::Session& s) {
        return s.volume_version() > beforeReorder.volume_version();
    }));
    ASSERT_TRUE(waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 3; }));
    EXPECT_EQ(exportVolume(session).thicknessesUm(), (std::vector<double>{50, 20, 50}));
}

// Purpose: an imported file becomes a slice like a captured one (the next index, in the volume);
// a corrupt or oversized one is refused naming it, with nothing stored and no index taken.
// Example failure: a truncated file decoded with its missing half filled in.
TEST_F(SliceEditingTest, ImportedFilesBecomeSlicesAndCorruptOnesAreRefused) {
    const std::int64_t session = createSession();
    const auto files = sampleFiles();
    v1::ImportSliceRequest import;
    import.set_session_id(session);
    import.set_name(files[0].filename().string());
    import.set_image(fileBytes(files[0]));
    v1::Slice slice;
    ASSERT_TRUE(daemon_.stub().ImportSlice(context().get(), import, &slice).ok());
    EXPECT_EQ(slice.index(), 0);
    const std::string whole = fileBytes(files[1]);
    import.set_name("truncated.png");
    import.set_image(whole.substr(0, whole.size() / 2));
    const auto corrupt = daemon_.stub().ImportSlice(context().get(), import, &slice);
    EXPECT_EQ(corrupt.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(corrupt.error_message().find("import 'truncated.png'"), std::string::npos)
        << corrupt.error_message();
    // A few dozen bytes declaring 65500 x 65500 px (tests/data/bad): refused, the daemon serves on.
    import.set_name("huge-header.png");
    import.set_image(fileBytes(fs::path(MICROVOL_SOURCE_DIR) / "tests/data/bad/huge-header.png"));
    const auto huge = daemon_.stub().ImportSlice(context().get(), import, &slice);
    EXPECT_EQ(huge.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << huge.error_message();
    EXPECT_NE(huge.error_message().find("import 'huge-header.png'"), std::string::npos)
        << huge.error_message();
    // Truncated files that decoders would fill in, and a header declaring gigabytes.
    for (const auto& [file, code, message] :
         std::vector<std::tuple<std::string, grpc::StatusCode, std::string>>{
             {"half-uncompressed.tif", grpc::StatusCode::INVALID_ARGUMENT, "the file is truncated"},
             {"half.jpg", grpc::StatusCode::INVALID_ARGUMENT, "no end-of-image marker"},
             {"declares-5gb.png", grpc::StatusCode::RESOURCE_EXHAUSTED, "more than the limit"},
             {"huge-tile.tif", grpc::StatusCode::RESOURCE_EXHAUSTED, "tiles of 16x268435456 px"},
             {"huge-strip.tif", grpc::StatusCode::RESOURCE_EXHAUSTED,
              "strips of 385875977 rows"}}) {
        import.set_name(file);
        import.set_image(fileBytes(fs::path(MICROVOL_SOURCE_DIR) / "tests/data/bad" / file));
        const auto refused = daemon_.stub().ImportSlice(context().get(), import, &slice);
        EXPECT_EQ(refused.error_code(), code) << file << ": " << refused.error_message();
        EXPECT_NE(refused.error_message().find(message), std::string::npos)
            << refused.error_message();
    }
    import.set_name(files[1].filename().string());
    import.set_image(whole);
    ASSERT_TRUE(daemon_.stub().ImportSlice(context().get(), import, &slice).ok());
    EXPECT_EQ(slice.index(), 1);  // the refused ones took no index
    ASSERT_TRUE(waitUntil(session, [](const v1::Session& s) { return s.volume_slices() == 2; }));
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse listed;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &listed).ok());
    EXPECT_EQ(listed.slices_size(), 2);  // nothing of the refused ones stored
}

// Purpose: the segmentation preview suggests Otsu's threshold on the slice as the threshold sees
// it — whatever the session segments with — and takes a given one. Example failure: the
// suggestion made on the session's nuclei-merged image.
TEST_F(SliceEditingTest, TheSegmentationPreviewSuggestsAndTakesAThreshold) {
    const std::int64_t session = sessionWithTwoImports();
    v1::PreviewSegmentationRequest preview;
    preview.set_session_id(session);
    preview.set_index(0);
    v1::SegmentationPreview shown;
    ASSERT_TRUE(daemon_.stub().PreviewSegmentation(context().get(), preview, &shown).ok());
    EXPECT_TRUE(shown.threshold_suggested());
    const int suggested = shown.threshold();
    {
        // Otsu's suggestion is made on the slice as the threshold sees it (after median and
        // contrast), whatever the session segments with: not on its nuclei-merged image.
        v1::SetProcessingRequest segmenting;
        segmenting.set_session_id(session);
        segmenting.mutable_processing()->mutable_segmentation()->set_threshold(200);
        segmenting.mutable_processing()->mutable_segmentation()->set_mark_value(255);
        v1::Session changed;
        ASSERT_TRUE(daemon_.stub().SetProcessing(context().get(), segmenting, &changed).ok());
        ASSERT_TRUE(daemon_.stub().PreviewSegmentation(context().get(), preview, &shown).ok());
        EXPECT_TRUE(shown.threshold_suggested());
        EXPECT_EQ(shown.threshold(), suggested);
        segmenting.clear_processing();
        ASSERT_TRUE(daemon_.stub().SetProcessing(context().get(), segmenting, &changed).ok());
    }
    preview.mutable_parameters()->set_threshold(60);
    preview.mutable_parameters()->set_min_size(20);
    ASSERT_TRUE(daemon_.stub().PreviewSegmentation(context().get(), preview, &shown).ok());
    EXPECT_EQ(shown.threshold(), 60);
    EXPECT_GT(shown.objects(), 0);
    EXPECT_EQ(decode(shown.png()).cols, 512);
}

// Purpose: `microvol preview` sends the session's segmentation options (the table's names; the
// old --disk-diameter still means --disk) and reports what the daemon used; a wrong channel is
// refused with the valid ones. Example failure: an option dropped on the way (the same mask
// for another disk).
TEST_F(SliceEditingTest, ThePreviewCommandTakesTheSessionsSegmentationOptions) {
    const std::int64_t session = sessionWithTwoImports();
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon_.socket() +
                            " preview --session " + std::to_string(session) + " --index 0 -o " +
                            (dir_ / "preview.png") + " ";
    const auto summary = [&](const std::string& options) {
        const auto r = testing::runCommand(cli + options);
        EXPECT_EQ(r.exitCode, 0) << options << ": " << r.output;
        return r.exitCode == 0 ? nlohmann::json::parse(r.output) : nlohmann::json();
    };
    const auto given = summary("--threshold 60 --min-size 20 --disk 5");
    EXPECT_EQ(given["threshold"], 60);
    EXPECT_EQ(given["threshold_source"], "given");
    EXPECT_GT(given["objects"].get<int>(), 0);
    EXPECT_EQ(decode(fileBytes(dir_ / "preview.png")).size(),
              decode(fileBytes(sampleFiles()[0])).size());
    EXPECT_EQ(summary("--threshold 60 --min-size 20 --disk-diameter 5")["object_pixels"],
              given["object_pixels"]);
    EXPECT_NE(summary("--threshold 60 --min-size 20 --disk 1")["object_pixels"],
              given["object_pixels"]);
    EXPECT_EQ(summary("")["threshold_source"], "otsu");
    const auto wrong = testing::runCommand(cli + "--channel eosin");
    EXPECT_NE(wrong.exitCode, 0);
    EXPECT_NE(wrong.output.find("channel 'eosin' is unknown (valid: luma, red, green, blue, "
                                "hematoxylin, dab)"),
              std::string::npos)
        << wrong.output;
}

// Purpose: zone outlines are mapped onto a slice, malformed ones refused, stored ones mapped
// again from the catalog to the same image; a slice without stored outlines has none to map.
TEST_F(SliceEditingTest, ZonesAreMappedStoredAndMappedAgainFromTheCatalog) {
    const std::int64_t session = sessionWithTwoImports();
    v1::MapZonesRequest zones;
    zones.set_session_id(session);
    zones.set_index(0);
    zones.set_geojson("{\"type\": \"FeatureCollection\", \"features\": [");
    v1::ZonedSlice zoned;
    const auto malformed = daemon_.stub().MapZones(context().get(), zones, &zoned);
    EXPECT_EQ(malformed.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    zones.set_geojson(
        fileBytes(fs::path(MICROVOL_SOURCE_DIR) / "config/examples/zones-ihc.geojson"));
    zones.set_table_json(
        fileBytes(fs::path(MICROVOL_SOURCE_DIR) / "config/examples/zones-tissues.json"));
    zones.set_store(true);
    const auto mapped = daemon_.stub().MapZones(context().get(), zones, &zoned);
    ASSERT_TRUE(mapped.ok()) << mapped.error_message();
    EXPECT_EQ(decode(zoned.zoned_png()).cols, 512);
    // Mapped again from the catalog: the same zoned slice.
    v1::MapZonesRequest again;
    again.set_session_id(session);
    again.set_index(0);
    v1::ZonedSlice fromStore;
    ASSERT_TRUE(daemon_.stub().MapZones(context().get(), again, &fromStore).ok());
    EXPECT_EQ(fromStore.zoned_png(), zoned.zoned_png());
    again.set_index(1);
    EXPECT_EQ(daemon_.stub().MapZones(context().get(), again, &fromStore).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);  // slice 1 has none stored
}

// Purpose: an expert's transform replaces the automatic one (provenance "manual", stored as
// given); nudges add up, and a NaN or singular one is refused naming the slice; slice 0, the
// first, has no transform to set.
TEST_F(SliceEditingTest, AnExpertTransformReplacesTheAutomaticOneAndNudgesAddUp) {
    const std::int64_t session = sessionWithTwoImports();
    v1::GetRegistrationRequest getRegistration;
    getRegistration.set_session_id(session);
    getRegistration.set_index(1);
    v1::Registration registration;
    ASSERT_TRUE(
        daemon_.stub().GetRegistration(context().get(), getRegistration, &registration).ok());
    EXPECT_EQ(registration.provenance(), "automatic");
    v1::SetTransformRequest set;
    set.set_session_id(session);
    set.set_index(0);
    set.set_transform_json(R"({"matrix": [[1, 0, 3], [0, 1, -2]]})");
    EXPECT_EQ(daemon_.stub().SetTransform(context().get(), set, &registration).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    set.set_index(1);
    ASSERT_TRUE(daemon_.stub().SetTransform(context().get(), set, &registration).ok());
    EXPECT_EQ(registration.provenance(), "manual");
    ASSERT_TRUE(
        daemon_.stub().GetRegistration(context().get(), getRegistration, &registration).ok());
    EXPECT_EQ(registration.provenance(), "manual");
    const auto stored = nlohmann::json::parse(registration.transform_json());
    EXPECT_DOUBLE_EQ(stored["tx"].get<double>(), 3.0);
    EXPECT_DOUBLE_EQ(stored["ty"].get<double>(), -2.0);
    // Nudges: a NaN increment is refused (it once stored a null matrix), a real one adds up.
    v1::SetTransformRequest nudge;
    nudge.set_session_id(session);
    nudge.set_index(1);
    nudge.mutable_nudge()->set_rotation_deg(std::nan(""));
    const auto nan = daemon_.stub().SetTransform(context().get(), nudge, &registration);
    EXPECT_EQ(nan.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(nan.error_message().find("slice 1: nudge rotation_deg must be a finite number"),
              std::string::npos)
        << nan.error_message();
    nudge.mutable_nudge()->set_rotation_deg(0);
    nudge.mutable_nudge()->set_scale_x(-1);  // scale_x 1 -> 0: singular
    EXPECT_EQ(daemon_.stub().SetTransform(context().get(), nudge, &registration).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    nudge.mutable_nudge()->set_scale_x(0);
    nudge.mutable_nudge()->set_tx(1);
    ASSERT_TRUE(daemon_.stub().SetTransform(context().get(), nudge, &registration).ok());
    EXPECT_DOUBLE_EQ(nlohmann::json::parse(registration.transform_json())["tx"].get<double>(), 4.0);
}

// Purpose: the blink comparator draws a slice over the one it is registered to.
TEST_F(SliceEditingTest, TheBlinkComparatorIsDrawnOnTheReferenceSlicesCanvas) {
    const std::int64_t session = sessionWithTwoImports();
    v1::BlinkSlicesRequest blink;
    blink.set_session_id(session);
    blink.set_index(1);
    blink.set_mode("checkerboard");
    v1::BlinkImage image;
    ASSERT_TRUE(daemon_.stub().BlinkSlices(context().get(), blink, &image).ok());
    // Drawn on the canvas of the slice it is registered to (slice 0).
    const cv::Mat reference = decode(fileBytes(sampleFiles()[0]));
    EXPECT_EQ(decode(image.png()).size(), reference.size());
}

// Purpose: a slice of another size cannot join the stack: it is marked failed with the reason,
// the volume keeps the slices it had, and the next section joins it. Example failure: one odd
// file stopping the series.
TEST_F(SliceEditingTest, ASliceOfAnotherSizeFailsAndHoldsUpNoneAfterIt) {
    const std::int64_t session = sessionWithTwoImports();
    const auto files = sampleFiles();
    v1::ImportSliceRequest import;
    import.set_session_id(session);
    v1::Slice slice;
    // A slice of another size cannot join the stack: it is marked failed with the reason, and
    // the volume keeps the slices it had.
    cv::Mat half;
    cv::resize(decode(fileBytes(files[2])), half, cv::Size(256, 168));
    std::vector<unsigned char> png;
    ASSERT_TRUE(cv::imencode(".png", half, png));
    import.set_name("half.png");
    import.set_image(std::string(png.begin(), png.end()));
    ASSERT_TRUE(daemon_.stub().ImportSlice(context().get(), import, &slice).ok());
    ASSERT_TRUE(waitUntil(session, [](const v1::Session& s) { return s.slices_failed() == 1; }));
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse listed;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &listed).ok());
    ASSERT_EQ(listed.slices_size(), 3);
    EXPECT_NE(listed.slices(2).status().find("slice 2: 256x168"), std::string::npos)
        << listed.slices(2).status();
    const cv::Mat first = decode(fileBytes(files[0]));
    EXPECT_NE(listed.slices(2).status().find(
                  fmt::format("does not match the stack's {}x{}", first.cols, first.rows)),
              std::string::npos)
        << listed.slices(2).status();
    v1::GetSessionRequest get;
    get.set_id(session);
    v1::Session state;
    ASSERT_TRUE(daemon_.stub().GetSession(context().get(), get, &state).ok());
    EXPECT_EQ(state.volume_slices(), 2u);
    // ... and it holds up none after it: the next section joins the volume.
    import.set_name(files[2].filename().string());
    import.set_image(fileBytes(files[2]));
    ASSERT_TRUE(daemon_.stub().ImportSlice(context().get(), import, &slice).ok());
    EXPECT_EQ(slice.index(), 3);
    ASSERT_TRUE(waitUntil(session, [](const v1::Session& s) {
        return s.volume_slices() == 3 && s.slices_failed() == 1;
    }));
}

// Purpose: continuous capture turns every frame into a slice, reports the frame the camera lost
// as a "dropped" event, and holds the session: another client's capture is refused naming the
// holder, the holder stops it with a summary. Example failure: two clients interleaving slices.
TEST_F(SliceEditingTest, ContinuousCaptureDroppedFramesAndOneClientPerSession) {
    const std::int64_t session = createSession("?fault=drop@2");
    grpc::ClientContext watchContext;
    v1::WatchEventsRequest watch;
    watch.set_session_id(session);
    auto events = daemon_.stub().WatchEvents(&watchContext, watch);
    v1::Event event;
    ASSERT_TRUE(events->Read(&event));  // "watching": nothing after this is missed
    v1::StartCaptureRequest start;
    start.set_session_id(session);
    start.set_thickness_um(50);
    start.set_count(5);
    v1::Session state;
    ASSERT_TRUE(daemon_.stub().StartCapture(as("station-a").get(), start, &state).ok());
    v1::CaptureSliceRequest other;
    other.set_session_id(session);
    v1::Slice slice;
    const auto refused = daemon_.stub().CaptureSlice(as("station-b").get(), other, &slice);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_NE(refused.error_message().find("'station-a'"), std::string::npos)
        << refused.error_message();
    std::uint64_t dropped = 0;
    bool complete = false;
    while (!complete && events->Read(&event)) {
        dropped += event.kind() == "dropped" ? event.count() : 0;
        complete = event.kind() == "volume" && event.count() == 5;
    }
    watchContext.TryCancel();
    (void)events->Finish();
    ASSERT_TRUE(complete);
    EXPECT_EQ(dropped, 1u);  // the frame the replay camera lost
    v1::StopCaptureRequest stop;
    stop.set_session_id(session);
    v1::CaptureSummary summary;
    ASSERT_TRUE(daemon_.stub().StopCapture(as("station-a").get(), stop, &summary).ok());
    EXPECT_EQ(summary.captured(), 5u);
    EXPECT_EQ(summary.stopped_because(), "count reached");
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse slices;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &slices).ok());
    ASSERT_EQ(slices.slices_size(), 5);
    EXPECT_EQ(slices.slices(2).sequence(), 3u);  // frame 2 never arrived
    // After the run the holder may capture on; the other client still may not (the lease lasts
    // a while after the holder's last capture).
    EXPECT_TRUE(daemon_.stub().CaptureSlice(as("station-a").get(), other, &slice).ok());
    const auto stillHeld = daemon_.stub().CaptureSlice(as("station-b").get(), other, &slice);
    EXPECT_EQ(stillHeld.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
}

// Purpose: captures and imports that race each other each get their own index, and no grabbed
// frame is refused: the camera's frames are stored without a gap. Example failure: two captures
// picking one index, the second refused AlreadyExists after it had taken a frame.
TEST_F(SliceEditingTest, ConcurrentCapturesAndImportsNeverWasteAFrame) {
    const std::int64_t session = createSession();
    constexpr int kCapturers = 3;
    constexpr int kCapturesEach = 4;
    constexpr int kImports = 3;
    const auto first = pipeline::expandSliceInputs({fs::path(MICROVOL_SAMPLE_SERIES)})->front();
    const std::string png = fileBytes(first);
    std::atomic<int> failures{0};
    std::vector<std::thread> threads;
    for (int t = 0; t < kCapturers; ++t) {
        threads.emplace_back([&] {
            for (int k = 0; k < kCapturesEach; ++k) {
                v1::CaptureSliceRequest request;
                request.set_session_id(session);
                v1::Slice slice;
                const auto status =
                    daemon_.stub().CaptureSlice(as("tester").get(), request, &slice);
                if (!status.ok()) {
                    ++failures;
                    ADD_FAILURE() << status.error_message();
                }
            }
        });
    }
    threads.emplace_back([&] {
        for (int k = 0; k < kImports; ++k) {
            v1::ImportSliceRequest request;
            request.set_session_id(session);
            request.set_name("first.png");
            request.set_image(png);
            v1::Slice slice;
            const auto status = daemon_.stub().ImportSlice(as("tester").get(), request, &slice);
            if (!status.ok()) {
                ++failures;
                ADD_FAILURE() << status.error_message();
            }
        }
    });
    for (auto& thread : threads) {
        thread.join();
    }
    EXPECT_EQ(failures, 0);
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse slices;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &slices).ok());
    ASSERT_EQ(slices.slices_size(), kCapturers * kCapturesEach + kImports);
    std::set<std::uint64_t> sequences;
    for (int k = 0; k < slices.slices_size(); ++k) {
        EXPECT_EQ(slices.slices(k).index(), k);
        if (!slices.slices(k).camera().starts_with("import:")) {
            sequences.insert(slices.slices(k).sequence());
        }
    }
    // Every frame the camera numbered is a stored slice: 0, 1, ... without a gap.
    ASSERT_EQ(sequences.size(), static_cast<std::size_t>(kCapturers * kCapturesEach));
    EXPECT_EQ(*sequences.begin(), 0u);
    EXPECT_EQ(*sequences.rbegin(), static_cast<std::uint64_t>(kCapturers * kCapturesEach - 1));
}

// Purpose: a frame that arrives corrupt does not fail a capture: it is discarded (a "dropped"
// event) and the next frame taken, so a batch of captures completes, and the session reports the
// camera's counters. Example failure: one bad frame on a lossy link ending the batch.
TEST_F(SliceEditingTest, ACorruptFrameIsDiscardedAndTheNextOneTaken) {
    const std::int64_t session = createSession("?fault=corrupt@2,corrupt@5");
    grpc::ClientContext watchContext;
    auto events = watchFrom(session, watchContext);
    ASSERT_TRUE(events);
    v1::Event event;
    capture(session, 8);
    v1::ListSlicesRequest list;
    list.set_session_id(session);
    v1::ListSlicesResponse slices;
    ASSERT_TRUE(daemon_.stub().ListSlices(context().get(), list, &slices).ok());
    ASSERT_EQ(slices.slices_size(), 8);
    std::vector<std::uint64_t> sequences;
    for (const auto& slice : slices.slices()) {
        sequences.push_back(slice.sequence());
    }
    EXPECT_EQ(sequences, (std::vector<std::uint64_t>{0, 1, 3, 4, 6, 7, 8, 9}));
    int discarded = 0;
    while (discarded < 2 && events->Read(&event)) {
        if (event.kind() == "dropped") {
            EXPECT_NE(event.message().find("arrived corrupt; discarded, taking the next frame"),
                      std::string::npos)
                << event.message();
            ++discarded;
        }
    }
    watchContext.TryCancel();
    (void)events->Finish();
    EXPECT_EQ(discarded, 2);
    v1::GetSessionRequest get;
    get.set_id(session);
    v1::Session state;
    ASSERT_TRUE(daemon_.stub().GetSession(context().get(), get, &state).ok());
    EXPECT_EQ(state.camera().frames_delivered(), 8u);
    EXPECT_EQ(state.camera().errors(), 2u);
    EXPECT_EQ(state.camera().sequence_gaps(), 2u);  // 2 and 5 were never delivered
}

// Purpose: a camera that vanished and was opened again numbers its frames from 0 again, and the
// daemon says so instead of carrying on as if nothing was lost. Example failure: no event, or a
// "dropped" count computed from the wrapped-around sequence.
TEST_F(SliceEditingTest, AReopenedCameraRestartingItsSequenceIsReported) {
    const std::int64_t session = createSession("?fault=disconnect@2");
    grpc::ClientContext watchContext;
    auto events = watchFrom(session, watchContext);
    ASSERT_TRUE(events);
    v1::Event event;
    capture(session, 2);  // frames 0 and 1
    v1::CaptureSliceRequest request;
    request.set_session_id(session);
    v1::Slice slice;
    const auto lost = daemon_.stub().CaptureSlice(as("tester").get(), request, &slice);
    EXPECT_EQ(lost.error_code(), grpc::StatusCode::UNAVAILABLE) << lost.error_message();
    ASSERT_TRUE(daemon_.stub().CaptureSlice(as("tester").get(), request, &slice).ok());
    EXPECT_EQ(slice.index(), 2);
    EXPECT_EQ(slice.sequence(), 0u);  // the reopened camera's first frame
    std::string restarted;
    while (restarted.empty() && events->Read(&event)) {
        if (event.kind() == "dropped") {
            EXPECT_EQ(event.count(), 0u) << "a restart cannot count what it lost";
            EXPECT_EQ(event.slice_index(), 2);
            restarted = event.message();
        }
    }
    watchContext.TryCancel();
    (void)events->Finish();
    EXPECT_NE(restarted.find("sequence restarted (0 after 1)"), std::string::npos) << restarted;
}

// Purpose: processing parameters are stored with the session, a change rebuilds the volume with
// them, and an unknown value is refused naming the parameter. Example failure: new parameters
// stored but the volume left as it was.
TEST_F(SliceEditingTest, ProcessingParametersRebuildTheVolume) {
    v1::CreateSessionRequest create;
    create.set_specimen("x");
    create.set_pixel_size_um(4);
    create.set_default_thickness_um(50);
    create.set_camera_uri("replay:" + std::string(MICROVOL_SAMPLE_SERIES));
    create.mutable_processing()->set_contrast("sharpen");
    v1::Session session;
    const auto bad = daemon_.stub().CreateSession(context().get(), create, &session);
    EXPECT_EQ(bad.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(bad.error_message().find("contrast: method 'sharpen' is unknown"), std::string::npos)
        << bad.error_message();
    create.mutable_processing()->set_contrast("none");
    create.mutable_processing()->set_registration("bspline");
    const auto badModel = daemon_.stub().CreateSession(context().get(), create, &session);
    EXPECT_EQ(badModel.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(badModel.error_message().find("registration 'bspline' is unknown (valid: none, "
                                            "translation, rigid, similarity, affine, elastic)"),
              std::string::npos)
        << badModel.error_message();
    create.mutable_processing()->clear_registration();
    ASSERT_TRUE(daemon_.stub().CreateSession(context().get(), create, &session).ok());
    EXPECT_EQ(session.processing().registration(), "affine");
    capture(session.id(), 3);
    ASSERT_TRUE(
        waitUntil(session.id(), [](const v1::Session& s) { return s.volume_slices() == 3; }));
    v1::SetProcessingRequest change;
    change.set_session_id(session.id());
    change.mutable_processing()->set_registration("none");
    change.mutable_processing()->set_median(5);
    v1::Session changed;
    ASSERT_TRUE(daemon_.stub().SetProcessing(context().get(), change, &changed).ok());
    EXPECT_EQ(changed.processing().registration(), "none");
    EXPECT_EQ(changed.processing().median(), 5);
    // Rebuilt: the volume again of three slices, published once, whole (no partly rebuilt
    // stack in between).
    ASSERT_TRUE(waitUntil(session.id(), [](const v1::Session& s) {
        return s.volume_version() >= 4 && s.volume_slices() == 3;
    }));
    v1::GetSessionRequest get;
    get.set_id(session.id());
    v1::Session rebuilt;
    ASSERT_TRUE(daemon_.stub().GetSession(context().get(), get, &rebuilt).ok());
    EXPECT_EQ(rebuilt.volume_version(), 4);
    for (const auto& event : events_) {
        if (event.kind() == "volume" && event.volume_version() > 3) {
            EXPECT_EQ(event.count(), 3) << "version " << event.volume_version();
        }
    }
    change.mutable_processing()->set_median(4);
    EXPECT_EQ(daemon_.stub().SetProcessing(context().get(), change, &changed).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
    // The registration rules: stored with the session, the unset ones at their defaults, a rule
    // out of range refused with its name; the CLI sets the same fields.
    EXPECT_DOUBLE_EQ(rebuilt.processing().max_scale(), 1.25);
    EXPECT_TRUE(rebuilt.processing().mirror());
    change.mutable_processing()->set_median(3);
    change.mutable_processing()->set_max_anisotropy(1.05);
    change.mutable_processing()->set_mirror(false);
    ASSERT_TRUE(daemon_.stub().SetProcessing(context().get(), change, &changed).ok());
    EXPECT_DOUBLE_EQ(changed.processing().max_anisotropy(), 1.05);
    EXPECT_FALSE(changed.processing().mirror());
    EXPECT_DOUBLE_EQ(changed.processing().min_scale(), 0.8);
    change.mutable_processing()->set_max_skew(-1);
    const auto skew = daemon_.stub().SetProcessing(context().get(), change, &changed);
    EXPECT_EQ(skew.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(skew.error_message().find("maximum skew must be within 0..10, got -1"),
              std::string::npos)
        << skew.error_message();
    const std::string cli = std::string(MICROVOL_CLI) + " --socket " + daemon_.socket();
    const auto set = testing::runCommand(cli + " session set " + std::to_string(session.id()) +
                                         " --registration similarity --max-scale 1.1 --no-mirror");
    ASSERT_EQ(set.exitCode, 0) << set.output;
    const auto shown = nlohmann::json::parse(set.output);
    EXPECT_EQ(shown["processing"]["registration"], "similarity");
    EXPECT_DOUBLE_EQ(shown["processing"]["max_scale"].get<double>(), 1.1);
    EXPECT_EQ(shown["processing"]["mirror"], false);
    v1::ListCamerasResponse cameras;
    EXPECT_TRUE(daemon_.stub().ListCameras(context().get(), {}, &cameras).ok());
}

}  // namespace
}  // namespace microvol
