// The session's processing parameters: one table of fields (daemon/store/processing_fields.h)
// converts them to and from the API's message (by name, through protobuf reflection) and the
// catalog's JSON. These tests hold the table to the message — every scalar of the message is in
// it, with its type — and check that no value is lost or changed on either way.

#include <set>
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

template <typename Record>
FieldDescriptor::CppType cppTypeOf(const RecordField<Record>& field) {
    return std::visit(
        [](auto ref) {
            return api::cppTypeOf<
                std::remove_reference_t<decltype(ref(std::declval<Record&>()))>>();
        },
        field.ref);
}

// Every field of `table` is a field of `message` with its type, and every scalar of `message`
// but those in `besides` is in `table`.
template <typename Record>
void expectTableMatches(const std::vector<RecordField<Record>>& table,
                        const google::protobuf::Descriptor* message,
                        const std::set<std::string>& besides) {
    for (const auto& field : table) {
        const auto* f = message->FindFieldByName(std::string(field.api));
        ASSERT_NE(f, nullptr) << field.api << " is not a field of " << message->name();
        EXPECT_EQ(f->cpp_type(), cppTypeOf(field)) << field.api;
    }
    for (int k = 0; k < message->field_count(); ++k) {
        const auto* f = message->field(k);
        if (f->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE || besides.contains(f->name())) {
            continue;  // nested groups and optional fields: converted beside the table
        }
        bool listed = false;
        for (const auto& field : table) {
            listed = listed || field.api == f->name();
        }
        EXPECT_TRUE(listed) << f->name() << " of " << message->name()
                            << " is missing from its table";
    }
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
    expectTableMatches(processingFields(), v1::ProcessingParameters::descriptor(), {});
    expectTableMatches(segmentationFields(), v1::SegmentationParameters::descriptor(),
                       {"threshold"});  // optional: unset is Otsu's suggestion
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
    // The catalog keeps its own key where the API's name differs (older catalogs stay readable).
    EXPECT_NE(processingJson(original).find(R"("disk":5)"), std::string::npos)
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
    EXPECT_TRUE(*p.segmentation == (SegmentationParameters{77, "dab", true, 5, 9, 200}));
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
