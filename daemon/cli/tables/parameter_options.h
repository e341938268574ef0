#pragma once

// A parameter table's options on a command (daemon/parameters/parameter_field.h): numbers, text
// and flags (--name / --no-name) bound in place in the record, switches and choices kept as typed
// and read into the record through the table (readParameterTexts), so a wrong word gets the
// pipeline's message, not CLI11's. `given` says which of a table's options an invocation named.

#include <map>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include <CLI/CLI.hpp>

#include "daemon/parameters/parameter_field.h"

namespace microvol::cli {

// The text of each switch and choice, by option (stable addresses: CLI11 binds to them).
using ParameterTexts = std::map<std::string_view, std::string>;

template <typename Params, typename Role>
void addParameterOptions(CLI::App& command,
                         const std::vector<api::ParameterField<Params, Role>>& table,
                         Params& params, ParameterTexts& texts) {
    using Field = api::ParameterField<Params, Role>;
    for (const Field& field : table) {
        const std::string name = "--" + std::string(field.option);
        const std::string help(field.help);
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, typename Field::Switch>) {
                    if (value.flag) {
                        bool& flag = value.ref(params);
                        // Shown as on / off (daemon/cli/common/help_formatter.h).
                        command.add_flag(name + ",!--no-" + std::string(field.option), flag, help)
                            ->default_str(flag ? "true" : "false");
                        return;
                    }
                }
                if constexpr (std::is_same_v<V, typename Field::Switch> ||
                              std::is_same_v<V, typename Field::Choice>) {
                    auto& text = texts[field.option];
                    text = api::textOf(field, params);
                    command.add_option(name, text, help)->capture_default_str();
                } else {
                    command.add_option(name, value(params), help)->capture_default_str();
                }
            },
            field.value);
    }
}

// After parsing: every switch and choice from its text (the first wrong one's error).
template <typename Params, typename Role>
Status readParameterTexts(const std::vector<api::ParameterField<Params, Role>>& table,
                          const ParameterTexts& texts, Params& params) {
    for (const auto& field : table) {
        if (auto text = texts.find(field.option); text != texts.end()) {
            if (auto ok = api::setFromText(field, params, text->second); !ok) {
                return ok;
            }
        }
    }
    return {};
}

// Whether `command`'s invocation named `option` ("--name", any of its names).
inline bool optionGiven(const CLI::App& command, const std::string& option) {
    return command.get_option(option)->count() > 0;
}

// The fields of `table` that `command`'s invocation named.
template <typename Params, typename Role>
std::vector<const api::ParameterField<Params, Role>*> givenFields(
    const std::vector<api::ParameterField<Params, Role>>& table, const CLI::App& command) {
    std::vector<const api::ParameterField<Params, Role>*> given;
    for (const auto& field : table) {
        if (optionGiven(command, "--" + std::string(field.option))) {
            given.push_back(&field);
        }
    }
    return given;
}

}  // namespace microvol::cli
