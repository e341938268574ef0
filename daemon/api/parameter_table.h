#pragma once

// A parameter table (daemon/parameters/parameter_field.h) to and from the API's message: the
// online CLI writes a request and the daemon reads it by walking the table with protobuf
// reflection, by each field's API name.

#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "daemon/api/message_fields.h"
#include "daemon/parameters/parameter_field.h"

namespace microvol::api {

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
