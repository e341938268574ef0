#pragma once

// RenderParameters (the API's message) -> the renderer's RenderParams, with the request bounds:
// an image side beyond kMaxRenderSide is ResourceExhausted (it would hold the daemon's memory),
// unknown names and broken renderer rules are InvalidArgument. Unset fields take the renderer's
// defaults (shading on, attenuation off). The classifier: `classifier_json` (the JSON form of
// classifier_json.h) or the single fields (not both); when the request sets none of them, the
// classifier is fitted to the volume (fitted_classifier.h) where `volumeLevels` allows.

#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"
#include "pipeline/core/limits.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"

namespace microvol::daemon {

struct ResolvedRender {
    pipeline::RenderParams params;
    bool fittedClassifier = false;  // fitted to the volume, not given by the request
};

Result<ResolvedRender> renderParamsFrom(
    const v1::RenderParameters& request,
    const std::optional<pipeline::TissueLevels>& volumeLevels = std::nullopt);

}  // namespace microvol::daemon
