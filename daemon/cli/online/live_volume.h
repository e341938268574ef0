#pragma once

// `microvol render --session N` / `--store PATH`: the offline render command's options sent to
// microvold.

#include <cstdint>
#include <string>

#include "microvol/v1/microvol.pb.h"

namespace microvol::cli {

// Renders what the request names (a session's newest volume, or a store on the daemon's host)
// on the daemon and writes the PNG to `output` (atomic).
int renderThroughDaemon(const v1::RenderRequest& request, const std::string& output);

}  // namespace microvol::cli
