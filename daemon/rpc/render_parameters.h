#pragma once

// RenderParameters (the API's message) -> the renderer's RenderParams, with the request bounds:
// an image side beyond kMaxRenderSide is ResourceExhausted (it would hold the daemon's memory),
// unknown names and broken renderer rules are InvalidArgument. Unset fields take the renderer's
// defaults (shading on, attenuation off).

#include "microvol/v1/microvol.pb.h"
#include "pipeline/core/error.h"
#include "pipeline/render/renderer.h"

namespace microvol::daemon {

inline constexpr int kMaxRenderSide = 4096;

Result<pipeline::RenderParams> renderParamsFrom(const v1::RenderParameters& request);

}  // namespace microvol::daemon
