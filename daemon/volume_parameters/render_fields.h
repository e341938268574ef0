#pragma once

// Every render parameter once (daemon/parameters/parameter_field.h): the render command's options,
// the API's RenderParameters, and pipeline::RenderParams. What the message carries besides
// (classifier_json: the whole classifier) and how a render runs (RenderSchedule: threads) are
// not parameters of the picture and are not here.

#include <vector>

#include "daemon/parameters/parameter_field.h"
#include "pipeline/render/renderer.h"

namespace microvol::api {

enum class RenderRole {
    View,                 // what the picture shows and how it is lit and sampled
    ClassifierKind,       // which classifier; a classifier file (JSON) replaces it
    ClassifierParameter,  // one classifier parameter: any given, the classifier is not fitted
};

using RenderField = ParameterField<pipeline::RenderParams, RenderRole>;

const std::vector<RenderField>& renderFields();

// Which classifier fields are among `fields` (those a message set, or an invocation gave).
struct ClassifierFieldsSet {
    bool kind = false;       // the classifier's name
    bool parameter = false;  // any single classifier parameter
};
ClassifierFieldsSet classifierFieldsAmong(const std::vector<const RenderField*>& fields);

}  // namespace microvol::api
