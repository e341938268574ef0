#pragma once

// The session's processing parameters, each scalar once: its name — the same in the API's
// ProcessingParameters message and in the catalog's JSON — and where it lives. The catalog's
// JSON (processingJson / processingFromJson below) and the API's message (daemon/rpc/convert.h,
// through protobuf reflection by these names) are both converted by walking this table, so a
// field added here reaches both at once; the two nested groups (segmentation, zones) are
// messages of their own, converted beside it. Defaults are ProcessingParameters' own.

#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "daemon/store/slice_store.h"

namespace microvol::daemon {

template <typename T>
using ProcessingFieldRef = T& (*)(ProcessingParameters&);

struct ProcessingField {
    std::string_view name;  // the API field and the catalog key
    std::variant<ProcessingFieldRef<int>, ProcessingFieldRef<double>, ProcessingFieldRef<bool>,
                 ProcessingFieldRef<std::string>>
        ref;
};

// median, contrast, registration, min_scale, max_scale, max_anisotropy, max_skew, mirror,
// accept_score.
const std::vector<ProcessingField>& processingFields();

// The catalog's form: every field (defaults included), then segmentation and zones when set.
std::string processingJson(const ProcessingParameters& parameters);
// Keys missing from an older catalog take the defaults; text that is not a JSON object gives the
// defaults.
ProcessingParameters processingFromJson(const std::string& text);

}  // namespace microvol::daemon
