// The session's parameters: one table of fields per group (daemon/parameters/: processing, its
// segmentation, the camera settings) gives the CLI's options and converts the record to and from
// the API's message (by name, through protobuf reflection) and the catalog's JSON (by its keys).
// These tests hold the tables to the message — every scalar of the message is in them, with its
// type — and check that no value is lost or changed on any way.

#include <gtest/gtest.h>

#include "daemon/api/session_messages.h"
#include "daemon/parameters/processing_json.h"
#include "tests/unit/parameter_table_checks.h"

namespace microvol::daemon {
namespace {

using namespace api::table_checks;

// Names for the choices, each off its default: contrast and registration; the channel.
constexpr std::initializer_list<const char*> kProcessingNames{"clahe", "rigid"};
constexpr std::initializer_list<const char*> kSegmentationNames{"dab"};

// Every value moved off its default (and both nested groups set), so that a field dropped or
// swapped on the way shows.
ProcessingParameters everyProcessingValueChanged() {
    ProcessingParameters p = everyValueChanged(processingFields(), kProcessingNames);
    p.segmentation = everyValueChanged(segmentationFields(), kSegmentationNames);
    p.segmentation->threshold = 77;
    p.zones = ZoneParameters{R"({"zones":[]})"};
    return p;
}

TEST(ProcessingFields, MatchTheMessage) {
    expectTableMatchesMessage(processingFields(), v1::ProcessingParameters::descriptor(),
                              {"segmentation", "zones"});  // the groups, converted beside
    expectTableMatchesMessage(segmentationFields(), v1::SegmentationParameters::descriptor(),
                              {"threshold"});  // optional: unset is Otsu's suggestion
}

TEST(ProcessingFields, EveryValueSurvivesTheApi) {
    expectEveryValueSurvives<ProcessingParameters, api::CatalogKey, v1::ProcessingParameters>(
        processingFields(), kProcessingNames);
    expectEveryValueSurvives<SegmentationParameters, api::CatalogKey, v1::SegmentationParameters>(
        segmentationFields(), kSegmentationNames);
}

TEST(ProcessingFields, TheWholeRecordSurvivesTheApiAndTheCatalog) {
    const ProcessingParameters original = everyProcessingValueChanged();
    ASSERT_FALSE(original == ProcessingParameters{});
    v1::ProcessingParameters message;
    toProto(original, &message);
    EXPECT_EQ(message.median(), ProcessingParameters{}.medianSize + 1);  // independent of the table
    EXPECT_EQ(message.contrast(), "clahe");
    EXPECT_EQ(message.registration(), "rigid");
    EXPECT_EQ(message.segmentation().channel(), "dab");
    EXPECT_EQ(message.segmentation().threshold(), 77);
    auto read = processingFrom(message);
    ASSERT_TRUE(read) << read.error().message();
    EXPECT_TRUE(*read == original);
    EXPECT_TRUE(processingFromJson(processingJson(original)) == original);
    // The catalog keeps its own key where the API's name differs (older catalogs stay readable).
    const int disk = original.segmentation->diskDiameter;
    EXPECT_NE(processingJson(original).find(R"("disk":)" + std::to_string(disk)), std::string::npos)
        << processingJson(original);
}

// The catalog's keys are a stored format: a session written by an earlier version reads back.
TEST(ProcessingFields, ReadsTheCatalogsStoredForm) {
    const auto p =
        processingFromJson(R"({"median":5,"mirror":false,"segmentation":{"channel":"dab","disk":5,)"
                           R"("invert":true,"mark_value":200,"min_size":9,"threshold":77}})");
    EXPECT_EQ(p.medianSize, 5);
    EXPECT_FALSE(p.considerMirror);
    ASSERT_TRUE(p.segmentation);
    EXPECT_TRUE(*p.segmentation ==
                (SegmentationParameters{77, pipeline::GrayChannel::Dab, true, 5, 9, 200}));
}

// A name the pipeline does not know is refused where the message is read, with the valid ones.
TEST(ProcessingFields, UnknownNamesAreRefusedWithTheValidOnes) {
    v1::ProcessingParameters message;
    message.set_registration("bspline");
    auto read = processingFrom(message);
    ASSERT_FALSE(read);
    EXPECT_EQ(read.error().code(), ErrorCode::InvalidArgument);
    EXPECT_EQ(read.error().message(),
              "session parameters: registration 'bspline' is unknown (valid: none, translation, "
              "rigid, similarity, affine, elastic)");
    message.clear_registration();
    message.mutable_segmentation()->set_channel("eosin");
    read = processingFrom(message);
    ASSERT_FALSE(read);
    EXPECT_NE(read.error().message().find("segmentation: channel 'eosin' is unknown"),
              std::string::npos)
        << read.error().message();
}

// The disk has presence in the API: 0 means no open/close there as on the command line and in
// the record, and only an unset one takes the default.
TEST(ProcessingFields, AGivenZeroDiskIsNoMorphologyAndAnUnsetOneTheDefault) {
    v1::SegmentationParameters message;
    auto unset = segmentationFrom(message);
    ASSERT_TRUE(unset);
    EXPECT_EQ(unset->diskDiameter, SegmentationParameters{}.diskDiameter);
    message.set_disk_diameter(0);
    auto zero = segmentationFrom(message);
    ASSERT_TRUE(zero);
    EXPECT_EQ(zero->diskDiameter, 0);
    ProcessingParameters none;
    none.segmentation = SegmentationParameters{};
    none.segmentation->diskDiameter = 0;
    v1::ProcessingParameters written;
    toProto(none, &written);
    ASSERT_TRUE(written.segmentation().has_disk_diameter());
    auto back = processingFrom(written);
    ASSERT_TRUE(back);
    EXPECT_TRUE(*back == none);
}

TEST(ProcessingFields, WhatIsNotGivenKeepsItsDefault) {
    auto empty = processingFrom(v1::ProcessingParameters{});
    ASSERT_TRUE(empty);
    EXPECT_TRUE(*empty == ProcessingParameters{});
    // A catalog written before most keys existed.
    const auto old = processingFromJson(R"({"median":5,"contrast":"clahe"})");
    ProcessingParameters expected;
    expected.medianSize = 5;
    expected.contrast = pipeline::ContrastMethod::Clahe;
    EXPECT_TRUE(old == expected);
    EXPECT_TRUE(processingFromJson("not json") == ProcessingParameters{});
}

TEST(CameraSettingsFields, MatchTheMessageAndSurviveTheApiAndTheCatalog) {
    expectTableMatchesMessage(cameraSettingsFields(), v1::CameraSettings::descriptor(), {});
    expectEveryValueSurvives<CameraSettings, api::CatalogKey, v1::CameraSettings>(
        cameraSettingsFields(), {});
    const CameraSettings original = everyValueChanged(cameraSettingsFields(), {});
    v1::CameraSettings message;
    toProto(original, &message);
    EXPECT_EQ(message.exposure_us(), original.exposureUs);  // independent of the table
    auto read = cameraSettingsFrom(message);
    ASSERT_TRUE(read);
    EXPECT_TRUE(*read == original);
    EXPECT_TRUE(cameraSettingsFromJson(cameraSettingsJson(original)) == original);
    // The stored form (a catalog written by an earlier version), and what is not JSON.
    const auto stored = cameraSettingsFromJson(
        R"({"format":"Mono16","width":640,"height":480,"frame_rate":5,"exposure_us":12000,)"
        R"("gain_db":3})");
    EXPECT_TRUE(stored == (CameraSettings{"Mono16", 640, 480, 5, 12000, 3}));
    EXPECT_TRUE(cameraSettingsFromJson("[]") == CameraSettings{});
}

}  // namespace
}  // namespace microvol::daemon
