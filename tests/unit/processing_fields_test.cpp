// The session's processing parameters: one table of fields (daemon/store/processing_fields.h)
// converts them to and from the API's message (by name, through protobuf reflection) and the
// catalog's JSON. These tests hold the table to the message — every scalar of the message is in
// it, with its type — and check that no value is lost or changed on either way.

#include <string>
#include <type_traits>
#include <variant>

#include <gtest/gtest.h>

#include "daemon/api/message_fields.h"
#include "daemon/rpc/convert.h"
#include "daemon/store/processing_fields.h"

namespace microvol::daemon {
namespace {

using google::protobuf::FieldDescriptor;

FieldDescriptor::CppType cppTypeOf(const ProcessingField& field) {
    return std::visit(
        [](auto ref) {
            return api::cppTypeOf<
                std::remove_reference_t<decltype(ref(std::declval<ProcessingParameters&>()))>>();
        },
        field.ref);
}

// Every value moved off its default (and both nested groups set), so that a field dropped or
// swapped on the way shows.
ProcessingParameters everyValueChanged() {
    ProcessingParameters p;
    int step = 1;
    for (const ProcessingField& field : processingFields()) {
        std::visit(
            [&](auto ref) {
                auto& value = ref(p);
                using T = std::remove_reference_t<decltype(value)>;
                if constexpr (std::is_same_v<T, bool>) {
                    value = !value;
                } else if constexpr (std::is_same_v<T, std::string>) {
                    value += "-" + std::to_string(step);
                } else {
                    value += static_cast<T>(step) + static_cast<T>(0.25);  // unlike any other
                }
            },
            field.ref);
        ++step;
    }
    p.segmentation = SegmentationParameters{77, "dab", true, 5, 9, 200};
    p.zones = ZoneParameters{R"({"zones":[]})"};
    return p;
}

TEST(ProcessingFields, EveryOneIsInTheApiWithItsType) {
    const auto* message = v1::ProcessingParameters::descriptor();
    for (const ProcessingField& field : processingFields()) {
        const auto* f = message->FindFieldByName(std::string(field.name));
        ASSERT_NE(f, nullptr) << field.name << " is not a field of v1.ProcessingParameters";
        EXPECT_EQ(f->cpp_type(), cppTypeOf(field)) << field.name;
    }
    // And the other way: every scalar of the message is in the table.
    for (int k = 0; k < message->field_count(); ++k) {
        const auto* f = message->field(k);
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
            continue;  // segmentation, zones: converted beside the table
        }
        bool listed = false;
        for (const ProcessingField& field : processingFields()) {
            listed = listed || field.name == f->name();
        }
        EXPECT_TRUE(listed) << f->name() << " is missing from processingFields()";
    }
}

TEST(ProcessingFields, EveryValueSurvivesTheApiAndTheCatalog) {
    const ProcessingParameters original = everyValueChanged();
    ASSERT_FALSE(original == ProcessingParameters{});
    v1::ProcessingParameters message;
    toProto(original, &message);
    EXPECT_EQ(message.median(), ProcessingParameters{}.medianSize + 1);  // independent of the table
    EXPECT_EQ(message.contrast(), ProcessingParameters{}.contrast + "-2");
    EXPECT_EQ(message.segmentation().channel(), "dab");
    EXPECT_TRUE(processingFrom(message) == original);
    EXPECT_TRUE(processingFromJson(processingJson(original)) == original);
}

TEST(ProcessingFields, WhatIsNotGivenKeepsItsDefault) {
    EXPECT_TRUE(processingFrom(v1::ProcessingParameters{}) == ProcessingParameters{});
    // A catalog written before most keys existed.
    const auto old = processingFromJson(R"({"median":5,"contrast":"clahe"})");
    ProcessingParameters expected;
    expected.medianSize = 5;
    expected.contrast = "clahe";
    EXPECT_TRUE(old == expected);
    EXPECT_TRUE(processingFromJson("not json") == ProcessingParameters{});
}

}  // namespace
}  // namespace microvol::daemon
