#pragma once

// A parameter family described once: each field's command-line option, its field in the API's
// message (none: offline only), its help, and where it lives in the family's record. The CLI
// declares its options from such a table (daemon/cli/tables/parameter_options.h), the online
// CLI writes the API message and the daemon reads it by walking the same table with protobuf
// reflection (daemon/api/parameter_table.h), and the store keeps a record by it
// (daemon/store/processing_json.h), so a field added to a table reaches all of them at once. The
// record's defaults are the defaults everywhere: a field the message leaves unset (one without
// presence: zero or empty) keeps them. The tables: daemon/volume_parameters/render_fields.h,
// daemon/volume_parameters/mesh_fields.h, processing_parameters.h.

#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "pipeline/core/error.h"

namespace microvol::api {

// `Role` is what the family's own code reads of each field (render: which part of the picture
// it sets; processing: its key in the store's catalog).
template <typename Params, typename Role = std::monostate>
struct ParameterField {
    template <typename T>
    using Ref = T& (*)(Params&);
    // A switch: on|off on the command line, or, as a flag, --name / --no-name.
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
    // Numbers and text are bound directly (text is checked by the record's validate()).
    std::variant<Ref<int>, Ref<double>, Ref<std::string>, Switch, Choice> value;
    Role role{};
};

// The role of a family the store keeps: each field's key in the catalog's JSON (a stored format:
// it stays when an option or an API name changes; catalog_json.h).
struct CatalogKey {
    std::string_view key;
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

// Sets a switch or a choice from its command-line text (numbers and text are bound directly):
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
    return fail(ErrorCode::Internal, "--{} is bound directly, not read from text", field.option);
}

// The command-line text of a switch or a choice (its default, for the help); empty otherwise.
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

// Every field of a table (for toApi).
template <typename Params, typename Role>
std::vector<const ParameterField<Params, Role>*> allOf(
    const std::vector<ParameterField<Params, Role>>& table) {
    std::vector<const ParameterField<Params, Role>*> fields;
    for (const auto& field : table) {
        fields.push_back(&field);
    }
    return fields;
}

}  // namespace microvol::api
