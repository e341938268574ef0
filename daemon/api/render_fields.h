#pragma once

// Every render parameter once: its command-line option, its field in the API's
// RenderParameters (none: offline only), its help, and where it lives in pipeline::RenderParams.
// The CLI declares its render options from this table, and both the online CLI (writing the
// message) and the daemon (reading it) convert by walking it with protobuf reflection, so a
// parameter added here reaches all three at once. RenderParams' defaults are the defaults
// everywhere: a field the message leaves unset (without presence: zero or empty) keeps them.
// What the message carries besides (classifier_json) and how a render runs (RenderSchedule:
// threads) are not parameters of the picture and are not here.

#include <functional>
#include <string_view>
#include <variant>
#include <vector>

#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"
#include "pipeline/render/renderer.h"

namespace microvol::api {

template <typename T>
using RenderRef = T& (*)(pipeline::RenderParams&);

// A switch: on|off on the command line, or, as a flag, given or not (--preview).
struct RenderSwitch {
    RenderRef<bool> ref;
    bool flag = false;
};

// An enumeration, written by the names the pipeline parses (e.g. parseProjection).
struct RenderChoice {
    std::string_view (*name)(const pipeline::RenderParams&);
    Status (*set)(pipeline::RenderParams&, std::string_view name);
};

enum class RenderRole {
    View,                 // what the picture shows and how it is lit and sampled
    ClassifierKind,       // which classifier; a classifier file (JSON) replaces it
    ClassifierParameter,  // one classifier parameter: any given, the classifier is not fitted
};

struct RenderField {
    std::string_view option;  // the command line's long option, without "--"
    std::string_view api;     // RenderParameters' field; empty: offline only
    std::string_view help;
    std::variant<RenderRef<int>, RenderRef<double>, RenderSwitch, RenderChoice> value;
    RenderRole role = RenderRole::View;
};

const std::vector<RenderField>& renderFields();

// Sets `field` of `params` from its command-line text (a switch or a choice; numbers are bound
// directly): "render: shading must be on or off, got 'x'", the pipeline's message for a name.
Status setFromText(const RenderField& field, pipeline::RenderParams& params, std::string_view text);
// The command-line text of a switch or a choice (its default, for the help).
std::string textOf(const RenderField& field, const pipeline::RenderParams& params);

// Writes the fields that the API carries and `include` accepts into `message`.
void toApi(const pipeline::RenderParams& params,
           const std::function<bool(const RenderField&)>& include, v1::RenderParameters* message);

// Which classifier fields a message set.
struct ClassifierFieldsSet {
    bool kind = false;       // the classifier's name
    bool parameter = false;  // any single classifier parameter
};

// Reads every field of the table that `message` sets into `params` (the rest keep their
// values); an unknown name fails with InvalidArgument. No validation beyond the names.
Result<ClassifierFieldsSet> fromApi(const v1::RenderParameters& message,
                                    pipeline::RenderParams& params);

}  // namespace microvol::api
