// The parameter tables (daemon/parameters/parameter_field.h): one table per family declares the
// CLI's options and converts the API's message both ways. These tests hold each table to its
// message — every field of the message is in it with its type, every name it gives is in the
// message — and check that no value is lost on the way; then the daemon's rules on top
// (renderParamsFrom, exportJobFrom).

#include <algorithm>
#include <string>

#include <gtest/gtest.h>

#include "daemon/rpc/export_parameters.h"
#include "daemon/rpc/render_parameters.h"
#include "daemon/volume_parameters/mesh_fields.h"
#include "daemon/volume_parameters/render_fields.h"
#include "pipeline/render/classifier_json.h"
#include "tests/unit/parameter_table_checks.h"

namespace microvol::api {
namespace {

using namespace table_checks;

const RenderField& renderField(std::string_view option) {
    const auto& fields = renderFields();
    return *std::find_if(fields.begin(), fields.end(),
                         [&](const RenderField& f) { return f.option == option; });
}

TEST(RenderFields, MatchTheMessage) {
    expectTableMatchesMessage(renderFields(), v1::RenderParameters::descriptor(),
                              {"classifier_json"});  // the whole classifier, not one parameter
}

TEST(RenderFields, EveryValueSurvivesTheApi) {
    expectEveryValueSurvives<pipeline::RenderParams, RenderRole, v1::RenderParameters>(
        renderFields(), {"perspective", "levoy", "zones"});
}

TEST(RenderFields, OnlyTheFieldsGivenAreWritten) {
    const auto changed = everyValueChanged(renderFields(), {"perspective", "levoy", "zones"});
    v1::RenderParameters message;
    toApi(std::vector<const RenderField*>{&renderField("iso")}, changed, &message);
    v1::RenderParameters expected;
    expected.set_iso_value(changed.classifier.levoy.surfaces.front().value);
    EXPECT_EQ(message.SerializeAsString(), expected.SerializeAsString());
}

TEST(RenderFields, TheClassifierNameIsNotAClassifierParameter) {
    v1::RenderParameters message;
    message.set_classifier("levoy");
    pipeline::RenderParams read;
    auto set = fromApi(renderFields(), message, read);
    ASSERT_TRUE(set);
    EXPECT_TRUE(classifierFieldsAmong(*set).kind);
    EXPECT_FALSE(classifierFieldsAmong(*set).parameter);
    EXPECT_EQ(read.classifier.kind, pipeline::ClassifierKind::Levoy);
    message.set_gradient_threshold(2);
    set = fromApi(renderFields(), message, read);
    ASSERT_TRUE(set);
    EXPECT_TRUE(classifierFieldsAmong(*set).parameter);
}

TEST(RenderFields, TextsAreCheckedByTheirField) {
    pipeline::RenderParams p;
    auto bad = setFromText(renderField("shading"), p, "yes");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code(), ErrorCode::InvalidArgument);
    EXPECT_EQ(bad.error().message(), "shading must be on or off, got 'yes'");
    ASSERT_TRUE(setFromText(renderField("shading"), p, "off"));
    EXPECT_FALSE(p.shading.enabled);
    auto unknown = setFromText(renderField("projection"), p, "fisheye");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("fisheye"), std::string::npos)
        << unknown.error().message();
    v1::RenderParameters message;
    message.set_colour("sepia");
    EXPECT_FALSE(fromApi(renderFields(), message, p));
}

TEST(MeshFields, MatchTheMessage) {
    expectTableMatchesMessage(meshFields(), v1::MeshParameters::descriptor(), {});
}

TEST(MeshFields, EveryValueSurvivesTheApi) {
    expectEveryValueSurvives<pipeline::MeshParams, std::monostate, v1::MeshParameters>(
        meshFields(), {"labels", "above"});
}

}  // namespace
}  // namespace microvol::api

namespace microvol::daemon {
namespace {

const pipeline::TissueLevels kLevels{40, 90, 200, 0.5};

TEST(RenderParamsFrom, FitsTheClassifierOnlyWhenNoParameterIsGiven) {
    v1::RenderParameters none;
    none.set_classifier("levoy");
    auto fitted = renderParamsFrom(none, kLevels);
    ASSERT_TRUE(fitted) << fitted.error().message();
    EXPECT_TRUE(fitted->fittedClassifier);
    EXPECT_EQ(fitted->params.classifier.kind, pipeline::ClassifierKind::Levoy);
    v1::RenderParameters one = none;
    one.set_iso_value(77);
    auto given = renderParamsFrom(one, kLevels);
    ASSERT_TRUE(given) << given.error().message();
    EXPECT_FALSE(given->fittedClassifier);
    EXPECT_EQ(given->params.classifier.levoy.surfaces.front().value, 77);
}

TEST(RenderParamsFrom, RefusesAClassifierTwiceAndImagesBeyondTheLimit) {
    v1::RenderParameters twice;
    twice.set_classifier_json(pipeline::toJson(pipeline::ClassifierParams{}));
    twice.set_classifier("density");
    auto refused = renderParamsFrom(twice);
    ASSERT_FALSE(refused);
    EXPECT_EQ(refused.error().code(), ErrorCode::InvalidArgument);
    v1::RenderParameters large;
    large.set_width(kMaxRenderSide + 1);
    auto tooLarge = renderParamsFrom(large);
    ASSERT_FALSE(tooLarge);
    EXPECT_EQ(tooLarge.error().code(), ErrorCode::ResourceExhausted);
    v1::RenderParameters negative;
    negative.set_height(-3);
    auto invalid = renderParamsFrom(negative);
    ASSERT_FALSE(invalid);
    EXPECT_EQ(invalid.error().code(), ErrorCode::InvalidArgument);
    EXPECT_NE(invalid.error().message().find("512x-3"), std::string::npos)
        << invalid.error().message();
}

TEST(ExportJobFrom, ReadsTheMeshAndKeepsItsRules) {
    v1::ExportRequest request;
    request.set_format("stl");
    request.mutable_mesh()->set_source("labels");
    request.mutable_mesh()->set_label(3);
    auto job = exportJobFrom(request);
    ASSERT_TRUE(job) << job.error().message();
    EXPECT_EQ(job->format, pipeline::ExportFormat::Stl);
    EXPECT_EQ(job->mesh.source, pipeline::MeshSource::Labels);
    EXPECT_EQ(job->mesh.label, 3);
    EXPECT_EQ(job->mesh.decimate, 1);  // unset: the default
    request.mutable_mesh()->set_decimate(pipeline::kMaxMeshDecimate + 1);
    auto coarse = exportJobFrom(request);
    ASSERT_FALSE(coarse);
    EXPECT_EQ(coarse.error().code(), ErrorCode::InvalidArgument);
    request.mutable_mesh()->set_decimate(1);
    request.mutable_mesh()->set_inside("sideways");
    auto unknown = exportJobFrom(request);
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("sideways"), std::string::npos)
        << unknown.error().message();
}

}  // namespace
}  // namespace microvol::daemon
