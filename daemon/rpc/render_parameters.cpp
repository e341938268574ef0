#include "daemon/rpc/render_parameters.h"

#include "daemon/api/parameter_table.h"
#include "daemon/volume_parameters/render_fields.h"
#include "pipeline/render/classifier_json.h"

namespace microvol::daemon {

Result<ResolvedRender> renderParamsFrom(const v1::RenderParameters& r,
                                        const std::optional<pipeline::TissueLevels>& levels) {
    pipeline::RenderParams p;
    auto fields = api::fromApi(api::renderFields(), r, p);
    if (!fields) {
        return tl::unexpected(fields.error());
    }
    const auto set = api::classifierFieldsAmong(*fields);
    if (p.width > kMaxRenderSide || p.height > kMaxRenderSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "render: {}x{} exceeds the daemon's limit of {} px per side", p.width, p.height,
                    kMaxRenderSide);
    }
    bool fitted = false;
    if (!r.classifier_json().empty()) {
        if (set.kind || set.parameter) {
            return fail(ErrorCode::InvalidArgument,
                        "render: give classifier_json or the classifier and its single fields, "
                        "not both");
        }
        auto classifier = pipeline::classifierFromJson(r.classifier_json());
        if (!classifier) {
            return tl::unexpected(classifier.error().withContext("render"));
        }
        p.classifier = *classifier;
    } else if (!set.parameter && levels) {
        p.classifier = pipeline::fittedClassifier(p.classifier.kind, *levels);
        fitted = true;
    }
    if (auto ok = pipeline::validate(p); !ok) {
        return tl::unexpected(ok.error().withContext("render"));
    }
    return ResolvedRender{p, fitted};
}

}  // namespace microvol::daemon
