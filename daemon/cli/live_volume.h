#pragma once

// `microvol render --session N`: the offline render command's options sent to microvold.

#include <cstdint>
#include <string>

#include "microvol/v1/microvol.pb.h"

namespace microvol::cli {

// Renders the session's newest volume on the daemon and writes the PNG to `output` (atomic).
int renderThroughDaemon(std::int64_t session, const v1::RenderParameters& parameters,
                        const std::string& output);

}  // namespace microvol::cli
