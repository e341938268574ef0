#pragma once

// A parameter family described once: each field's command-line option, its field in the API's
// message (none: offline only), its help, and where it lives in the pipeline's parameter record.
// The CLI declares its options from such a table (daemon/cli/tables/parameter_options.h), the
// online CLI writes the API message and the daemon reads it by walking the same table with
// protobuf reflection, so a field added to a table reaches all three at once. The record's
// defaults are the defaults everywhere: a field the message leaves unset (one without presence:
// zero or empty) keeps them. The tables: render_fields.h, mesh_fields.h.

#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "daemon/api/message_fields.h"
#include "pipeline/core/error.h"

namespace microvol::api {

template <typename Params, typename Role = std::monostate>
struct ParameterField {
    template <typename T>
    using Ref = T& (*)(Params&);
    // A switch: on|off on the command line, or, as a flag, given or not.
    struct Switch {
        Ref<bool> ref;
        bool flag = false;
    };
    // An enumeration, written by the names the pipeline parses (e.g. parseProjection).
    struct Choice {
        std::string_view (*name)(const Params&);
        Status (*set)(Params&, std::string_view name);
    };

    std::string_view option;  // the command line's long option, without "--"
    std::string_view api;     // the message's field; empty: offline only
    std::string_view help;
    std::variant<Ref<int>, Ref<double>, Switch, Choice> value;
    Role role{};
};

// Sets a choice from its parsed name (for a table's Choice::set).
template <typename T>
Status assignParsed(Result<T> parsed, T& into) {
    if (!parsed) {
        return tl::unexpected(parsed.error());
    }
    into = *parsed;
    return {};
}

// Sets a switch or a choice from its command-line text (numbers are bound directly):
// "shading must be on or off, got 'x'", or the pipeline's message for an unknown name.
template <typename Params, typename Role>
Status setFromText(const ParameterField<Params, Role>& field, Params& params,
                   std::string_view text) {
    using Field = ParameterField<Params, Role>;
    if (const auto* choice = std::get_if<typename Field::Choice>(&field.value)) {
        return choice->set(params, text);
    }
    if (const auto* onOff = std::get_if<typename Field::Switch>(&field.value)) {
        if (text != "on" && text != "off") {
            return fail(ErrorCode::InvalidArgument, "{} must be on or off, got '{}'", field.option,
                        text);
        }
        onOff->ref(params) = text == "on";
        return {};
    }
    return fail(ErrorCode::Internal, "--{} is a number, not text", field.option);
}

// The command-line text of a switch or a choice (its default, for the help); empty for numbers.
template <typename Params, typename Role>
std::string textOf(const ParameterField<Params, Role>& field, const Params& params) {
    using Field = ParameterField<Params, Role>;
    if (const auto* choice = std::get_if<typename Field::Choice>(&field.value)) {
        return std::string(choice->name(params));
    }
    if (const auto* onOff = std::get_if<typename Field::Switch>(&field.value)) {
        Params copy = params;  // the table's references are to a mutable record
        return onOff->ref(copy) ? "on" : "off";
    }
    return {};
}

// Writes `fields` (of a table; those the message carries) into `message`.
template <typename Params, typename Role>
void toApi(const std::vector<const ParameterField<Params, Role>*>& fields, const Params& params,
           Message* message) {
    using Field = ParameterField<Params, Role>;
    Params p = params;  // the table's references are to a mutable record
    const auto* descriptor = message->GetDescriptor();
    for (const Field* field : fields) {
        const auto* f =
            field->api.empty() ? nullptr : descriptor->FindFieldByName(std::string(field->api));
        if (f == nullptr) {
            continue;  // offline only (each table's tests hold its names to the message)
        }
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Choice>) {
                    writeField(message, f, std::string(value.name(p)));
                } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    writeField(message, f, value.ref(p));
                } else {
                    writeField(message, f, value(p));
                }
            },
            field->value);
    }
}

// Every field of a table, for toApi.
template <typename Params, typename Role>
std::vector<const ParameterField<Params, Role>*> allOf(
    const std::vector<ParameterField<Params, Role>>& table) {
    std::vector<const ParameterField<Params, Role>*> fields;
    for (const auto& field : table) {
        fields.push_back(&field);
    }
    return fields;
}

// Reads every field of the table that `message` sets into `params` (the rest keep their values)
// and returns those fields; an unknown name fails with InvalidArgument. No validation beyond
// the names: that is the record's validate().
template <typename Params, typename Role>
Result<std::vector<const ParameterField<Params, Role>*>> fromApi(
    const std::vector<ParameterField<Params, Role>>& table, const Message& message,
    Params& params) {
    using Field = ParameterField<Params, Role>;
    std::vector<const Field*> set;
    const auto* descriptor = message.GetDescriptor();
    const auto* reflection = message.GetReflection();
    for (const Field& field : table) {
        const auto* f =
            field.api.empty() ? nullptr : descriptor->FindFieldByName(std::string(field.api));
        // Without presence HasField says "not zero or empty": the tables' fields without
        // presence all take zero as "the default" (width 0) or have it as their default.
        if (f == nullptr || !reflection->HasField(message, f)) {
            continue;
        }
        Status read = std::visit(
            [&](const auto& value) -> Status {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Choice>) {
                    std::string name;
                    readField(message, f, name);
                    return value.set(params, name);
                } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    readField(message, f, value.ref(params));
                    return {};
                } else {
                    readField(message, f, value(params));
                    return {};
                }
            },
            field.value);
        if (!read) {
            return tl::unexpected(read.error());
        }
        set.push_back(&field);
    }
    return set;
}

}  // namespace microvol::api
