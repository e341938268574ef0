// microvol register REF MOVING: automatic registration of one section to its neighbour, with the
// warped slice and a blink-comparator overlay for the expert, and an expert's transform as the
// starting point (--init).

#include <memory>
#include <optional>
#include <string>

#include <fmt/core.h>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/tables/parameter_options.h"
#include "daemon/parameters/processing_pipeline.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/register.h"
#include "pipeline/register/warp.h"

namespace microvol::cli {

namespace {

struct RegisterOptions {
    std::string reference;
    std::string moving;
    std::string model = "affine";
    std::string output;
    std::string warped;
    std::string overlay;
    std::string blinkMode = "blend";
    double opacity = 0.5;
    std::string interpolation = "linear";
    std::string init;
    int workingSide = 384;
    double maxRotation = 180;
    daemon::ProcessingParameters rules;  // its registration rules
    ParameterTexts ruleTexts;
    bool manual = false;
    pipeline::TransformNudge nudge;
    std::string flicker;
};

// A section image; a whole slide at its finest level that fits (section_file.h).
Result<cv::Mat> readSectionImage(const std::string& path) {
    auto section = pipeline::readSection(path);
    if (!section) {
        return tl::unexpected(section.error());
    }
    return std::move(section->image);
}

Result<pipeline::Transform2D> readTransform(const std::string& path) {
    auto text = readInputFile(path);
    if (!text) {
        return tl::unexpected(text.error());
    }
    auto t = pipeline::transformFromJson(*text);
    if (!t) {
        return tl::unexpected(t.error().withContext(path));
    }
    return t;
}

int runRegister(const RegisterOptions& o) {
    constexpr std::string_view kName = "register";
    auto reference = readSectionImage(o.reference);
    if (!reference) {
        return reportError(kName, reference.error());
    }
    auto moving = readSectionImage(o.moving);
    if (!moving) {
        return reportError(kName, moving.error());
    }
    pipeline::RegistrationParams params;
    if (auto ok = pipeline::applyModelName(o.model, params); !ok) {
        return reportError(kName, ok.error());
    }
    params.workingSide = o.workingSide;
    params.maxRotationDeg = o.maxRotation;
    daemon::ProcessingParameters rules = o.rules;
    if (auto ok = readParameterTexts(daemon::registrationRuleFields(), o.ruleTexts, rules); !ok) {
        return reportError(kName, ok.error());
    }
    daemon::applyRegistrationRules(rules, params);
    std::optional<pipeline::Transform2D> initial;
    if (!o.init.empty()) {
        auto t = readTransform(o.init);
        if (!t) {
            return reportError(kName, t.error());
        }
        initial = *t;
    }
    Result<pipeline::Transform2D> transform = pipeline::Transform2D();
    if (o.manual) {
        // The expert's transform (or the identity), nudged, re-scored; no automatic refinement.
        auto corrected = pipeline::nudge(initial ? *initial : pipeline::Transform2D(), o.nudge);
        auto score = pipeline::alignmentScore(*reference, *moving, corrected, o.workingSide);
        if (!score) {
            return reportError(kName, score.error());
        }
        corrected.score = *score;
        corrected.needsReview = false;  // an expert's decision
        corrected.review.clear();
        transform = corrected;
    } else {
        transform =
            pipeline::registerSlices(*reference, *moving, params, initial ? &*initial : nullptr);
        if (!transform) {
            return reportError(kName, transform.error());
        }
    }
    const std::string json = pipeline::toJson(*transform);
    if (o.output.empty()) {
        fmt::print("{}\n", json);
    } else if (auto ok = pipeline::writeTextFile(o.output, json + "\n"); !ok) {
        return reportError(kName, ok.error());
    }
    if (!o.warped.empty()) {
        auto interpolation = pipeline::parseInterpolation(o.interpolation);
        if (!interpolation) {
            return reportError(kName, interpolation.error());
        }
        auto warped = pipeline::warpToReference(*moving, *transform, reference->size(),
                                                {*interpolation, -1.0});
        if (!warped) {
            return reportError(kName, warped.error());
        }
        if (auto ok = pipeline::writeImage(o.warped, *warped); !ok) {
            return reportError(kName, ok.error());
        }
    }
    if (!o.overlay.empty()) {
        auto mode = pipeline::parseBlinkMode(o.blinkMode);
        if (!mode) {
            return reportError(kName, mode.error());
        }
        auto overlay =
            pipeline::blinkImage(*reference, *moving, *transform, *mode, {o.opacity, 32});
        if (!overlay) {
            return reportError(kName, overlay.error());
        }
        if (auto ok = pipeline::writeImage(o.overlay, *overlay); !ok) {
            return reportError(kName, ok.error());
        }
    }
    if (!o.flicker.empty()) {
        auto pair = pipeline::flickerPair(*reference, *moving, *transform);
        if (!pair) {
            return reportError(kName, pair.error());
        }
        for (const auto& [suffix, image] :
             {std::pair{"-reference.png", pair->first}, std::pair{"-moving.png", pair->second}}) {
            if (auto ok = pipeline::writeImage(o.flicker + suffix, image); !ok) {
                return reportError(kName, ok.error());
            }
        }
    }
    if (transform->mirrored()) {
        fmt::print(stderr, "microvol register: the moving section is mirrored (turned over)\n");
    }
    if (transform->needsReview) {
        fmt::print(stderr, "microvol register: needs review: {} (score {:.3f})\n",
                   transform->review, transform->score);
    }
    return kExitOk;
}

}  // namespace

Command addRegisterCommand(CLI::App& app) {
    auto options = std::make_shared<RegisterOptions>();
    CLI::App* sub = app.add_subcommand(
        "register", "Register a section to its neighbour (moving -> reference transform)");
    sub->add_option("REF", options->reference, "Reference slice image")->required();
    sub->add_option("MOVING", options->moving, "Moving slice image")->required();
    sub->add_option(
           "--model", options->model,
           "translation|rigid|similarity|affine|elastic (affine, then a displacement field)")
        ->capture_default_str();
    sub->add_option("-o,--output", options->output,
                    "Write the transform JSON here (default: stdout)")
        ->check(outputPath());
    sub->add_option("--warped", options->warped, "Write the moving slice warped onto the reference")
        ->check(outputPath());
    sub->add_option("--overlay", options->overlay, "Write a blink-comparator image")
        ->check(outputPath());
    sub->add_option("--blink-mode", options->blinkMode, "blend|checkerboard|difference")
        ->capture_default_str();
    sub->add_option("--opacity", options->opacity, "Blend: opacity of the moving slice")
        ->capture_default_str();
    sub->add_option("--interpolation", options->interpolation, "nearest|linear|cubic|lanczos")
        ->capture_default_str();
    sub->add_option("--init", options->init,
                    "Start from this transform JSON instead of the global search");
    sub->add_option("--working-side", options->workingSide,
                    "Longest side of the finest registration level, px")
        ->capture_default_str();
    sub->add_option("--max-rotation", options->maxRotation,
                    "Global search range, +- degrees (0 = none)")
        ->capture_default_str();
    addParameterOptions(*sub, daemon::registrationRuleFields(), options->rules, options->ruleTexts);
    sub->add_flag("--manual", options->manual,
                  "Expert correction: take --init (or the identity), apply the --nudge-* "
                  "increments, re-score; no automatic registration");
    sub->add_option("--nudge-rotate", options->nudge.rotationDeg, "degrees");
    sub->add_option("--nudge-scale-x", options->nudge.scaleX, "added to scale_x");
    sub->add_option("--nudge-scale-y", options->nudge.scaleY, "added to scale_y");
    sub->add_option("--nudge-skew", options->nudge.skew, "added to skew");
    sub->add_option("--nudge-tx", options->nudge.tx, "reference px");
    sub->add_option("--nudge-ty", options->nudge.ty, "reference px");
    sub->add_option("--flicker", options->flicker,
                    "Write PREFIX-reference.png and PREFIX-moving.png on one canvas, to alternate");
    return Command{sub, [options] { return runRegister(*options); }};
}

}  // namespace microvol::cli
