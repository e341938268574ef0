// The parameter tables (daemon/api/parameter_table.h): one table per family declares the CLI's
// options and converts the API's message both ways. These tests hold each table to its message —
// every field of the message is in it with its type, every name it gives is in the message — and
// check that no value is lost on the way; then the daemon's rules on top (renderParamsFrom,
// exportJobFrom).

#include <algorithm>
#include <set>
#include <string>
#include <type_traits>
#include <variant>

#include <gtest/gtest.h>

#include "daemon/api/mesh_fields.h"
#include "daemon/api/message_fields.h"
#include "daemon/api/render_fields.h"
#include "daemon/rpc/export_parameters.h"
#include "daemon/rpc/render_parameters.h"
#include "pipeline/render/classifier_json.h"

namespace microvol::api {
namespace {

template <typename Params, typename Role>
FieldDescriptor::CppType apiTypeOf(const ParameterField<Params, Role>& field) {
    using Field = ParameterField<Params, Role>;
    return std::visit(
        [](const auto& value) {
            using V = std::remove_cvref_t<decltype(value)>;
            if constexpr (std::is_same_v<V, typename Field::Choice>) {
                return cppTypeOf<std::string>();
            } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                return cppTypeOf<bool>();
            } else {
                return cppTypeOf<std::remove_reference_t<std::invoke_result_t<V, Params&>>>();
            }
        },
        field.value);
}

// Every option once; every API name a field of `descriptor` with the field's type; every field of
// `descriptor` but `besides` in the table.
template <typename Params, typename Role>
void expectTableMatchesMessage(const std::vector<ParameterField<Params, Role>>& table,
                               const google::protobuf::Descriptor* descriptor,
                               const std::set<std::string>& besides) {
    std::set<std::string_view> options;
    std::set<std::string> named;
    for (const auto& field : table) {
        EXPECT_TRUE(options.insert(field.option).second) << "--" << field.option << " twice";
        if (field.api.empty()) {
            continue;
        }
        named.insert(std::string(field.api));
        const auto* f = descriptor->FindFieldByName(std::string(field.api));
        ASSERT_NE(f, nullptr) << field.api << " is not a " << descriptor->name() << " field";
        EXPECT_EQ(f->cpp_type(), apiTypeOf(field)) << field.api;
    }
    for (int i = 0; i < descriptor->field_count(); ++i) {
        const std::string name = descriptor->field(i)->name();
        EXPECT_TRUE(named.contains(name) || besides.contains(name))
            << name << " is in " << descriptor->name() << " but not in the table";
    }
}

// Every value moved off the record's default, so that a field dropped or swapped on the way
// shows; a choice takes the first of `names` that is one of its own.
template <typename Params, typename Role>
Params everyValueChanged(const std::vector<ParameterField<Params, Role>>& table,
                         std::initializer_list<const char*> names) {
    using Field = ParameterField<Params, Role>;
    Params p;
    int step = 1;
    for (const Field& field : table) {
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Choice>) {
                    const std::string before(value.name(p));
                    for (const char* name : names) {
                        if (value.name(p) == before) {
                            (void)value.set(p, name);  // another choice's name fails, unchanged
                        }
                    }
                    EXPECT_NE(value.name(p), before) << field.option;
                } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    value.ref(p) = !value.ref(p);
                } else {
                    auto& number = value(p);
                    using T = std::remove_reference_t<decltype(number)>;
                    number += static_cast<T>(step) + static_cast<T>(0.25);
                }
            },
            field.value);
        ++step;
    }
    return p;
}

// A field's value as text, for comparing two records field by field.
template <typename Params, typename Role>
std::string describe(const Params& params, const ParameterField<Params, Role>& field) {
    using Field = ParameterField<Params, Role>;
    Params p = params;
    if (const auto* number = std::get_if<typename Field::template Ref<double>>(&field.value)) {
        return std::to_string((*number)(p));
    }
    if (const auto* number = std::get_if<typename Field::template Ref<int>>(&field.value)) {
        return std::to_string((*number)(p));
    }
    return textOf(field, p);
}

// The record's defaults, made once (a local default-constructed RenderParams trips GCC 12's
// -Wmaybe-uninitialized on the Levoy surfaces' initializer list, a false alarm).
template <typename Params>
const Params& defaultsOf() {
    static const Params defaults{};
    return defaults;
}

// toApi then fromApi with every field: each carried value comes back, each offline-only one keeps
// the default; and an empty message keeps every default and sets no field.
template <typename Params, typename Role, typename Message>
void expectEveryValueSurvives(const std::vector<ParameterField<Params, Role>>& table,
                              std::initializer_list<const char*> names) {
    const Params changed = everyValueChanged(table, names);
    const Params& defaults = defaultsOf<Params>();
    Message message;
    toApi(allOf(table), changed, &message);
    Params read = defaults;
    auto set = fromApi(table, message, read);
    ASSERT_TRUE(set) << set.error().message();
    for (const auto& field : table) {
        if (field.api.empty()) {
            EXPECT_EQ(describe(read, field), describe(defaults, field)) << field.option;
        } else {
            EXPECT_EQ(describe(read, field), describe(changed, field)) << field.option;
            EXPECT_NE(describe(read, field), describe(defaults, field)) << field.option;
            EXPECT_NE(std::find(set->begin(), set->end(), &field), set->end()) << field.option;
        }
    }
    Params untouched = defaults;
    auto none = fromApi(table, Message{}, untouched);
    ASSERT_TRUE(none);
    EXPECT_TRUE(none->empty());
    for (const auto& field : table) {
        EXPECT_EQ(describe(untouched, field), describe(defaults, field)) << field.option;
    }
}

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
