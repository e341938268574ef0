#include "daemon/parameters/processing_parameters.h"

#include "pipeline/core/enum_names.h"
#include "pipeline/stages/zones.h"

namespace microvol::daemon {

namespace {

using P = ProcessingParameters;
using S = SegmentationParameters;

constexpr EnumNames<Registration, 6> kRegistrationNames{{{
    {Registration::None, "none"},
    {Registration::Translation, "translation"},
    {Registration::Rigid, "rigid"},
    {Registration::Similarity, "similarity"},
    {Registration::Affine, "affine"},
    {Registration::Elastic, "elastic"},
}}};

ProcessingField registrationModelField() {
    return {"registration",
            "registration",
            "affine|elastic|similarity|rigid|translation|none",
            ProcessingField::Choice{+[](const P& p) { return registrationName(p.registration); },
                                    +[](P& p, std::string_view name) {
                                        return api::assignParsed(parseRegistration(name),
                                                                 p.registration);
                                    }},
            {"registration"}};
}

}  // namespace

std::string_view registrationName(Registration registration) {
    return kRegistrationNames.name(registration);
}

Result<Registration> parseRegistration(std::string_view name) {
    return kRegistrationNames.parse(name, "registration");
}

const std::vector<ProcessingField>& chainFields() {
    static const std::vector<ProcessingField> fields{
        {"median",
         "median",
         "median window side (0 = off)",
         +[](P& p) -> int& { return p.medianSize; },
         {"median"}},
        {"contrast",
         "contrast",
         "none|stretch|equalize|clahe",
         ProcessingField::Choice{
             +[](const P& p) { return pipeline::contrastMethodName(p.contrast); },
             +[](P& p, std::string_view name) {
                 return api::assignParsed(pipeline::parseContrastMethod(name), p.contrast);
             }},
         {"contrast"}},
    };
    return fields;
}

const std::vector<ProcessingField>& registrationRuleFields() {
    using Switch = ProcessingField::Switch;
    static const std::vector<ProcessingField> fields{
        {"min-scale",
         "min_scale",
         "registration: plausible minimum of each scale",
         +[](P& p) -> double& { return p.bounds.minScale; },
         {"min_scale"}},
        {"max-scale",
         "max_scale",
         "registration: plausible maximum of each scale",
         +[](P& p) -> double& { return p.bounds.maxScale; },
         {"max_scale"}},
        {"max-anisotropy",
         "max_anisotropy",
         "registration: plausible maximum of max(scale_x, scale_y) / min(scale_x, scale_y)",
         +[](P& p) -> double& { return p.bounds.maxAnisotropy; },
         {"max_anisotropy"}},
        {"max-skew",
         "max_skew",
         "registration: plausible maximum of |skew|",
         +[](P& p) -> double& { return p.bounds.maxSkew; },
         {"max_skew"}},
        {"mirror",
         "mirror",
         "registration: consider a section turned over (mirrored)",
         Switch{+[](P& p) -> bool& { return p.considerMirror; }, true},
         {"mirror"}},
        {"accept-score",
         "accept_score",
         "registration: below this score a slice needs review",
         +[](P& p) -> double& { return p.acceptScore; },
         {"accept_score"}},
    };
    return fields;
}

const std::vector<ProcessingField>& processingFields() {
    static const std::vector<ProcessingField> fields = [] {
        std::vector<ProcessingField> all = chainFields();
        all.push_back(registrationModelField());
        all.insert(all.end(), registrationRuleFields().begin(), registrationRuleFields().end());
        return all;
    }();
    return fields;
}

const std::vector<SegmentationField>& segmentationFields() {
    using Switch = SegmentationField::Switch;
    static const std::vector<SegmentationField> fields{
        {"channel",
         "channel",
         "segmentation: what RGB slices are thresholded on, luma|red|green|blue|hematoxylin|dab",
         SegmentationField::Choice{+[](const S& s) { return pipeline::grayChannelName(s.channel); },
                                   +[](S& s, std::string_view name) {
                                       return api::assignParsed(pipeline::parseGrayChannel(name),
                                                                s.channel);
                                   }},
         {"channel"}},
        {"invert",
         "invert",
         "segmentation: nuclei brighter than the threshold",
         Switch{+[](S& s) -> bool& { return s.invert; }, true},
         {"invert"}},
        {"disk",
         "disk_diameter",
         "segmentation: open/close disk diameter, px (0 or 1 = none)",
         +[](S& s) -> int& { return s.diskDiameter; },
         {"disk"}},
        {"min-size",
         "min_size",
         "segmentation: remove smaller components, px",
         +[](S& s) -> int& { return s.minSize; },
         {"min_size"}},
        {"mark",
         "mark_value",
         "segmentation: gray value merged into nuclei",
         +[](S& s) -> int& { return s.markValue; },
         {"mark_value"}},
    };
    return fields;
}

Status validate(const ProcessingParameters& p) {
    if (p.medianSize < 0 || p.medianSize > 255 || (p.medianSize > 1 && p.medianSize % 2 == 0)) {
        return fail(ErrorCode::InvalidArgument,
                    "session parameters: median must be 0, 1 or odd (3..255), got {}",
                    p.medianSize);
    }
    pipeline::RegistrationParams rules;
    rules.bounds = p.bounds;
    rules.acceptScore = p.acceptScore;
    if (auto ok = pipeline::validate(rules); !ok) {
        return tl::unexpected(ok.error().withContext("session parameters"));
    }
    if (p.zones && !p.zones->tableJson.empty()) {
        auto table = pipeline::parseZoneTable(p.zones->tableJson);
        if (!table) {
            return tl::unexpected(table.error().withContext("session parameters: zones"));
        }
        if (auto ok = pipeline::validate(*table, 65535); !ok) {
            return tl::unexpected(ok.error().withContext("session parameters: zones"));
        }
    }
    if (const auto& g = p.segmentation) {
        if (g->threshold && (*g->threshold < 0 || *g->threshold > 65535)) {
            return fail(ErrorCode::InvalidArgument,
                        "session parameters: segmentation threshold must be within 0..65535, "
                        "got {}",
                        *g->threshold);
        }
        if (g->diskDiameter < 0 || g->diskDiameter > 255) {
            return fail(ErrorCode::InvalidArgument,
                        "session parameters: segmentation disk must be within 0..255 px, got {}",
                        g->diskDiameter);
        }
        if (g->minSize < 0) {
            return fail(ErrorCode::InvalidArgument,
                        "session parameters: segmentation min size must be >= 0 px, got {}",
                        g->minSize);
        }
        if (g->markValue < 0 || g->markValue > 65535) {
            return fail(ErrorCode::InvalidArgument,
                        "session parameters: segmentation mark value must be within 0..65535, "
                        "got {}",
                        g->markValue);
        }
    }
    return {};
}

}  // namespace microvol::daemon
