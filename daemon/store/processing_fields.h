#pragma once

// The session's processing parameters, each scalar once: its name in the API's message, its key
// in the catalog's JSON, and where it lives. The catalog's JSON (processingJson /
// processingFromJson below) and the API's messages (daemon/rpc/convert.h, through protobuf
// reflection by these names) are both converted by walking these tables, so a field added here
// reaches both at once. Two tables: the scalars of ProcessingParameters, and those of its
// segmentation group (whose optional threshold and presence are converted beside it, as is the
// zones group's one table). Defaults are the records' own.

#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "daemon/store/slice_store.h"

namespace microvol::daemon {

template <typename Record>
struct RecordField {
    template <typename T>
    using Ref = T& (*)(Record&);
    std::string_view api;      // the field in the API's message
    std::string_view catalog;  // the key in the catalog's JSON
    std::variant<Ref<int>, Ref<double>, Ref<bool>, Ref<std::string>> ref;
};

using ProcessingField = RecordField<ProcessingParameters>;
using SegmentationField = RecordField<SegmentationParameters>;

// median, contrast, registration, min_scale, max_scale, max_anisotropy, max_skew, mirror,
// accept_score (the same names in both).
const std::vector<ProcessingField>& processingFields();
// channel, invert, disk_diameter ("disk" in the catalog), min_size, mark_value.
const std::vector<SegmentationField>& segmentationFields();

// The catalog's form: every field (defaults included), then segmentation and zones when set.
std::string processingJson(const ProcessingParameters& parameters);
// Keys missing from an older catalog take the defaults; text that is not a JSON object gives the
// defaults.
ProcessingParameters processingFromJson(const std::string& text);

}  // namespace microvol::daemon
