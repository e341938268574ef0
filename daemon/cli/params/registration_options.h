#pragma once

// The registration rules shared by `register`, `build` and `session create|set` (one definition,
// one set of defaults, the same option names everywhere).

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
