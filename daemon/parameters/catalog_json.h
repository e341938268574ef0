#pragma once

// A stored family's record (a table whose role is CatalogKey, parameter_field.h) to and from the
// catalog's JSON, each field under its key; used inside microvol_parameters.

#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "daemon/parameters/parameter_field.h"

namespace microvol::api {

// Every field of `table` into `j` under its catalog key (a choice by its name).
template <typename Record>
void writeCatalogJson(const std::vector<ParameterField<Record, CatalogKey>>& table,
                      const Record& record, nlohmann::json& j) {
    using Field = ParameterField<Record, CatalogKey>;
    Record r = record;  // the table's references are to a mutable record
    for (const Field& field : table) {
        auto& to = j[std::string(field.role.key)];
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Choice>) {
                    to = std::string(value.name(r));
                } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    to = value.ref(r);
                } else {
                    to = value(r);
                }
            },
            field.value);
    }
}

// The fields of `table` that `j` holds. A key missing, of another type, or a name the program
// no longer knows: the record's value stays (an older or newer catalog still opens).
template <typename Record>
void readCatalogJson(const std::vector<ParameterField<Record, CatalogKey>>& table,
                     const nlohmann::json& j, Record& record) {
    using Field = ParameterField<Record, CatalogKey>;
    for (const Field& field : table) {
        const auto stored = j.find(std::string(field.role.key));
        if (stored == j.end()) {
            continue;
        }
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Choice>) {
                    if (stored->is_string()) {
                        (void)value.set(record, stored->template get<std::string>());
                    }
                } else if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    value.ref(record) =
                        stored->is_boolean() ? stored->template get<bool>() : value.ref(record);
                } else {
                    auto& member = value(record);
                    using T = std::remove_reference_t<decltype(member)>;
                    const bool fits =
                        std::is_same_v<T, std::string> ? stored->is_string() : stored->is_number();
                    member = fits ? stored->template get<T>() : member;
                }
            },
            field.value);
    }
}

}  // namespace microvol::api
