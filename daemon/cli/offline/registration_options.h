#pragma once

// The registration rules of `register` and `build` (one definition, one set of defaults). A
// session's rules are fields of its processing table (daemon/parameters/processing_parameters.h)
// under the same option names, with the same defaults (pipeline::PlausibilityBounds,
// RegistrationParams).

#include <CLI/CLI.hpp>

#include "pipeline/register/register.h"

namespace microvol::cli {

struct RegistrationRules {
    bool noMirror = false;
    pipeline::PlausibilityBounds bounds;
    double acceptScore = pipeline::RegistrationParams{}.acceptScore;
};

// --no-mirror, --min-scale, --max-scale, --max-anisotropy, --max-skew, --accept-score.
void addRegistrationRules(CLI::App& command, RegistrationRules& rules);

// The rules carried into `params` (the other fields stay).
void applyRegistrationRules(const RegistrationRules& rules, pipeline::RegistrationParams& params);

}  // namespace microvol::cli
