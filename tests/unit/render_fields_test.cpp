// The render parameters: one table (daemon/api/render_fields.h) declares the CLI's options and
// converts the API's RenderParameters both ways. These tests hold the table to the message —
// every field of the message is in it with its type, every name it gives is in the message — and
// check that no value is lost on the way, and the daemon's rules on top (renderParamsFrom).

#include <algorithm>
#include <set>
#include <string>
#include <type_traits>
#include <variant>

#include <gtest/gtest.h>

#include "daemon/api/message_fields.h"
#include "daemon/api/render_fields.h"
#include "daemon/rpc/render_parameters.h"
#include "pipeline/render/classifier_json.h"

namespace microvol::api {
namespace {

FieldDescriptor::CppType apiTypeOf(const RenderField& field) {
    return std::visit(
        [](const auto& value) {
            using V = std::remove_cvref_t<decltype(value)>;
            if constexpr (std::is_same_v<V, RenderChoice>) {
                return cppTypeOf<std::string>();
            } else if constexpr (std::is_same_v<V, RenderSwitch>) {
                return cppTypeOf<bool>();
            } else {
                return cppTypeOf<std::remove_reference_t<decltype(value(
                    std::declval<pipeline::RenderParams&>()))>>();
            }
        },
        field.value);
}

TEST(RenderFields, EveryApiNameIsInTheMessageWithItsType) {
    const auto* descriptor = v1::RenderParameters::descriptor();
    std::set<std::string_view> options;
    for (const RenderField& field : renderFields()) {
        EXPECT_TRUE(options.insert(field.option).second) << "--" << field.option << " twice";
        if (field.api.empty()) {
            continue;
        }
        const auto* f = descriptor->FindFieldByName(std::string(field.api));
        ASSERT_NE(f, nullptr) << field.api << " is not a RenderParameters field";
        EXPECT_EQ(f->cpp_type(), apiTypeOf(field)) << field.api;
    }
}

TEST(RenderFields, EveryFieldOfTheMessageIsInTheTable) {
    std::set<std::string> named;
    for (const RenderField& field : renderFields()) {
        named.insert(std::string(field.api));
    }
    const auto* descriptor = v1::RenderParameters::descriptor();
    for (int i = 0; i < descriptor->field_count(); ++i) {
        const std::string name = descriptor->field(i)->name();
        if (name != "classifier_json") {  // the whole classifier, not one parameter
            EXPECT_TRUE(named.contains(name)) << name << " is in the API but not in the table";
        }
    }
}

const pipeline::RenderParams kDefaults{};

// Every value moved off its default, so that a field dropped or swapped on the way shows.
pipeline::RenderParams everyValueChanged() {
    pipeline::RenderParams p;
    int step = 1;
    for (const RenderField& field : renderFields()) {
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, RenderChoice>) {
                    const std::string before(value.name(p));
                    for (const char* name : {"perspective", "levoy", "zones"}) {
                        if (value.name(p) == before) {
                            (void)value.set(p, name);  // names of other choices fail, unchanged
                        }
                    }
                    EXPECT_NE(value.name(p), before) << field.option;
                } else if constexpr (std::is_same_v<V, RenderSwitch>) {
                    value.ref(p) = !value.ref(p);
                } else {
                    auto& number = value(p);
                    number += static_cast<std::remove_reference_t<decltype(number)>>(step) +
                              static_cast<std::remove_reference_t<decltype(number)>>(0.25);
                }
            },
            field.value);
        ++step;
    }
    return p;
}

// A field's value as text, for comparing two records field by field.
std::string describe(const pipeline::RenderParams& params, const RenderField& field) {
    pipeline::RenderParams p = params;
    if (const auto* number = std::get_if<RenderRef<double>>(&field.value)) {
        return std::to_string((*number)(p));
    }
    if (const auto* number = std::get_if<RenderRef<int>>(&field.value)) {
        return std::to_string((*number)(p));
    }
    return textOf(field, p);
}

TEST(RenderFields, EveryValueSurvivesTheApi) {
    const pipeline::RenderParams changed = everyValueChanged();
    v1::RenderParameters message;
    toApi(
        changed, [](const RenderField&) { return true; }, &message);
    pipeline::RenderParams read;
    auto set = fromApi(message, read);
    ASSERT_TRUE(set) << set.error().message();
    EXPECT_TRUE(set->kind);
    EXPECT_TRUE(set->parameter);
    for (const RenderField& field : renderFields()) {
        if (field.api.empty()) {  // offline only: not carried, so the default stays
            EXPECT_EQ(describe(read, field), describe(kDefaults, field)) << field.option;
        } else {
            EXPECT_EQ(describe(read, field), describe(changed, field)) << field.option;
            EXPECT_NE(describe(read, field), describe(kDefaults, field)) << field.option;
        }
    }
}

TEST(RenderFields, OnlyTheFieldsIncludedAreWritten) {
    v1::RenderParameters message;
    toApi(
        everyValueChanged(), [](const RenderField& f) { return f.option == "iso"; }, &message);
    v1::RenderParameters expected;
    expected.set_iso_value(everyValueChanged().classifier.levoy.surfaces.front().value);
    EXPECT_EQ(message.SerializeAsString(), expected.SerializeAsString());
}

TEST(RenderFields, AnEmptyMessageKeepsTheDefaultsAndSetsNoClassifierField) {
    pipeline::RenderParams read;
    auto set = fromApi(v1::RenderParameters{}, read);
    ASSERT_TRUE(set);
    EXPECT_FALSE(set->kind);
    EXPECT_FALSE(set->parameter);
    for (const RenderField& field : renderFields()) {
        EXPECT_EQ(describe(read, field), describe(kDefaults, field)) << field.option;
    }
}

TEST(RenderFields, TheClassifierNameIsNotAClassifierParameter) {
    v1::RenderParameters message;
    message.set_classifier("levoy");
    pipeline::RenderParams read;
    auto set = fromApi(message, read);
    ASSERT_TRUE(set);
    EXPECT_TRUE(set->kind);
    EXPECT_FALSE(set->parameter);
    EXPECT_EQ(read.classifier.kind, pipeline::ClassifierKind::Levoy);
}

TEST(RenderFields, TextsAreCheckedByTheirField) {
    const auto& fields = renderFields();
    const auto field = [&](std::string_view option) {
        return *std::find_if(fields.begin(), fields.end(),
                             [&](const RenderField& f) { return f.option == option; });
    };
    pipeline::RenderParams p;
    auto bad = setFromText(field("shading"), p, "yes");
    ASSERT_FALSE(bad);
    EXPECT_EQ(bad.error().code(), ErrorCode::InvalidArgument);
    EXPECT_EQ(bad.error().message(), "render: shading must be on or off, got 'yes'");
    ASSERT_TRUE(setFromText(field("shading"), p, "off"));
    EXPECT_FALSE(p.shading.enabled);
    auto unknown = setFromText(field("projection"), p, "fisheye");
    ASSERT_FALSE(unknown);
    EXPECT_NE(unknown.error().message().find("fisheye"), std::string::npos)
        << unknown.error().message();
    v1::RenderParameters message;
    message.set_colour("sepia");
    EXPECT_FALSE(fromApi(message, p));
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

}  // namespace
}  // namespace microvol::daemon
