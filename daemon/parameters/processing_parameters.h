#pragma once

// How a session's slices are processed into its live volume: the record the store keeps, the
// daemon runs and the online CLI edits, and its fields described once (parameter_field.h), each
// with its option, its name in the API's ProcessingParameters and its key in the catalog's JSON.
// Two tables: the scalars of ProcessingParameters, and those of its segmentation group; the
// optional threshold and the zones group (one text) are converted beside them.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/parameters/parameter_field.h"
#include "pipeline/core/error.h"
#include "pipeline/register/register.h"
#include "pipeline/stages/contrast.h"
#include "pipeline/stages/stain.h"

namespace microvol::daemon {

// How a session's slices are registered: not at all (stacked as captured, except where an expert
// placed them), by one transform model (the most the fit may use), or elastic (affine, then a
// displacement field per slice).
enum class Registration { None, Translation, Rigid, Similarity, Affine, Elastic };
std::string_view registrationName(Registration registration);
// "registration 'x' is unknown (valid: none, translation, rigid, similarity, affine, elastic)".
Result<Registration> parseRegistration(std::string_view name);

// The paper's nuclei segmentation in the live chain (segment.h, merge.h).
struct SegmentationParameters {
    // Gray level (the image's scale); unset: Otsu's suggestion on the first slice of the series,
    // then recorded here so that every slice of the series uses the same one.
    std::optional<int> threshold;
    pipeline::GrayChannel channel = pipeline::GrayChannel::Luma;  // what RGB slices are
                                                                  // thresholded on
    bool invert = false;   // true: nuclei brighter than the threshold
    int diskDiameter = 3;  // open/close disk, px (0/1 = none)
    int minSize = 0;       // smaller components removed, px
    int markValue = 0;     // gray slices: value merged into nuclei pixels

    bool operator==(const SegmentationParameters&) const = default;
};

struct ZoneParameters {
    std::string tableJson;  // the session's zone table (zones.h JSON); empty: each outline's own
                            // table, else the paper's Table 1

    bool operator==(const ZoneParameters&) const = default;
};

struct ProcessingParameters {
    int medianSize = 3;  // 0/1 = off, else odd
    pipeline::ContrastMethod contrast = pipeline::ContrastMethod::None;
    Registration registration = Registration::Affine;
    // The registration's rules for each pair (register.h): plausibility bounds, whether a
    // section may have been turned over, the score below which a pair needs review.
    pipeline::PlausibilityBounds bounds;
    bool considerMirror = true;
    double acceptScore = pipeline::RegistrationParams{}.acceptScore;
    std::optional<SegmentationParameters> segmentation;  // unset: no segmentation
    // Tissue zones in the live chain: each slice's own stored outlines, else the previous slice's
    // carried over through their registration; unset: no zones.
    std::optional<ZoneParameters> zones;

    bool operator==(const ProcessingParameters&) const = default;
};

// Errors name the parameter: "session parameters: median must be 0, 1 or odd (3..255), got 4".
Status validate(const ProcessingParameters& parameters);

using ProcessingField = api::ParameterField<ProcessingParameters, api::CatalogKey>;
using SegmentationField = api::ParameterField<SegmentationParameters, api::CatalogKey>;

// Every scalar of the record: chainFields(), the registration model, registrationRuleFields().
const std::vector<ProcessingField>& processingFields();
// Parts of it, for the offline commands that take only those options: median, contrast (the
// 2D chain's; `segment`, `process`, `build`); the plausibility bounds, mirror and accept_score
// (`register`, `build`, whose model options are their own: --model, --register).
const std::vector<ProcessingField>& chainFields();
const std::vector<ProcessingField>& registrationRuleFields();
// channel, invert, disk_diameter ("disk" in the catalog), min_size, mark_value.
const std::vector<SegmentationField>& segmentationFields();

}  // namespace microvol::daemon
