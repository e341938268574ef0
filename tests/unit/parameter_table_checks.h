#pragma once

// Checks that hold a parameter table (daemon/parameters/parameter_field.h) to its API message,
// for any family: every option once, every API name a field of the message with the field's
// type, every field of the message in the table; and every value off its default carried
// through toApi and fromApi.

#include <algorithm>
#include <initializer_list>
#include <set>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/api/message_fields.h"
#include "daemon/api/parameter_table.h"

namespace microvol::api::table_checks {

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
// shows; a choice takes the first of `names` that is one of its own, text gets a suffix.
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
                } else if constexpr (std::is_same_v<V, typename Field::template Ref<std::string>>) {
                    value(p) += "-" + std::to_string(step);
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
    if (const auto* text = std::get_if<typename Field::template Ref<std::string>>(&field.value)) {
        return (*text)(p);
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

}  // namespace microvol::api::table_checks
