#include "daemon/cli/offline/registration_options.h"

namespace microvol::cli {

void addRegistrationRules(CLI::App& command, RegistrationRules& rules) {
    command.add_flag("--no-mirror", rules.noMirror,
                     "Do not consider a section turned over (mirrored)");
    command.add_option("--min-scale", rules.bounds.minScale, "Plausible minimum of each scale")
        ->capture_default_str();
    command.add_option("--max-scale", rules.bounds.maxScale, "Plausible maximum of each scale")
        ->capture_default_str();
    command
        .add_option("--max-anisotropy", rules.bounds.maxAnisotropy,
                    "Plausible maximum of max(scale_x, scale_y) / min(scale_x, scale_y)")
        ->capture_default_str();
    command.add_option("--max-skew", rules.bounds.maxSkew, "Plausible maximum of |skew|")
        ->capture_default_str();
    command.add_option("--accept-score", rules.acceptScore, "Below this score: needs review")
        ->capture_default_str();
}

void applyRegistrationRules(const RegistrationRules& rules, pipeline::RegistrationParams& params) {
    params.considerMirror = !rules.noMirror;
    params.bounds = rules.bounds;
    params.acceptScore = rules.acceptScore;
}

}  // namespace microvol::cli
