// microvol render: volume (OME-TIFF, or an OME-Zarr store at one level) -> ray-cast image (PNG),
// with a timing mode (--repeat).

#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/input_file.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/offline/volume_input.h"
#include "daemon/cli/online/live_volume.h"
#include "pipeline/io/image_file.h"
#include "pipeline/render/classifier_json.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"

namespace microvol::cli {

namespace {

struct RenderOptions {
    VolumeInputOptions input;  // the VOLUME file or store (offline)
    std::int64_t session = 0;  // > 0: render the session's live volume on microvold
    std::string store;         // an OME-Zarr store on microvold's host, rendered there
    std::string output;
    pipeline::RenderParams params;
    pipeline::RenderSchedule schedule;  // --threads
    std::string projection = "ortho";
    std::string classifier = "density";
    std::string colourSource = "classifier";
    std::string shading = "on";
    std::string attenuation = "off";
    std::string classifierFile;  // the classifier as JSON (classifier_json.h)
    int repeat = 1;
};

// A classifier file is small: a few surfaces or materials.
Result<std::string> readClassifierFile(const std::string& path) {
    return readInputFile(path, 1'000'000);
}

Result<bool> parseOnOff(const std::string& text, std::string_view what) {
    if (text == "on") {
        return true;
    }
    if (text == "off") {
        return false;
    }
    return fail(ErrorCode::InvalidArgument, "render: {} must be on or off, got '{}'", what, text);
}

// How an option given on the command line reaches the API's RenderParameters.
using ToApi = void (*)(const RenderOptions&, v1::RenderParameters&);
struct ApiOption {
    enum class Sent {
        Always,
        WhenGiven,   // unset in the request unless given (the daemon's default then)
        Classifier,  // a classifier parameter: when given; with none, the classifier is fitted
    };
    const char* name;
    ToApi copy;  // null: carried by the request itself (the target, the output, the file)
    Sent sent = Sent::Always;
};

// Every render option the API carries, and how; the rest (shading coefficients, threads,
// repeat, --level, --max-memory) are offline only — one list, so that an option cannot be
// accepted with --session and then dropped on the way.
const std::vector<ApiOption>& apiOptions() {
    using P = v1::RenderParameters;
    using O = RenderOptions;
    static const std::vector<ApiOption> options{
        {"--output", nullptr},
        {"--session", nullptr},
        {"--store", nullptr},
        {"--classifier-file", nullptr},
        {"--classifier", nullptr},  // sent unless the classifier comes from a file
        {"--width", [](const O& o, P& p) { p.set_width(o.params.width); }},
        {"--height", [](const O& o, P& p) { p.set_height(o.params.height); }},
        {"--azimuth", [](const O& o, P& p) { p.set_azimuth_deg(o.params.camera.azimuthDeg); }},
        {"--elevation",
         [](const O& o, P& p) { p.set_elevation_deg(o.params.camera.elevationDeg); }},
        {"--roll", [](const O& o, P& p) { p.set_roll_deg(o.params.camera.rollDeg); }},
        {"--zoom", [](const O& o, P& p) { p.set_zoom(o.params.camera.zoom); }},
        {"--projection", [](const O& o, P& p) { p.set_projection(o.projection); }},
        {"--fov",
         [](const O& o, P& p) { p.set_field_of_view_deg(o.params.camera.fieldOfViewDeg); }},
        {"--colour", [](const O& o, P& p) { p.set_colour(o.colourSource); }},
        {"--step", [](const O& o, P& p) { p.set_step_voxels(o.params.stepVoxels); }},
        {"--shading", [](const O& o, P& p) { p.set_shading(o.shading == "on"); }},
        {"--attenuation", [](const O& o, P& p) { p.set_attenuation(o.attenuation == "on"); }},
        {"--preview", [](const O& o, P& p) { p.set_preview(o.params.preview); }},
        {"--attenuation-constant",
         [](const O& o, P& p) { p.set_attenuation_constant(o.params.attenuation.constant); },
         ApiOption::Sent::WhenGiven},
        {"--l-inf", [](const O& o, P& p) { p.set_density_l_inf(o.params.classifier.density.lInf); },
         ApiOption::Sent::Classifier},
        {"--l-sup", [](const O& o, P& p) { p.set_density_l_sup(o.params.classifier.density.lSup); },
         ApiOption::Sent::Classifier},
        {"--l", [](const O& o, P& p) { p.set_density_l(o.params.classifier.density.l); },
         ApiOption::Sent::Classifier},
        {"--exp-constant",
         [](const O& o, P& p) {
             p.set_density_exp_constant(o.params.classifier.density.expConstant);
         },
         ApiOption::Sent::Classifier},
        {"--opacity-scale",
         [](const O& o, P& p) { p.set_opacity_scale(o.params.classifier.density.opacityScale); },
         ApiOption::Sent::Classifier},
        {"--iso",
         [](const O& o, P& p) {
             p.set_iso_value(o.params.classifier.levoy.surfaces.front().value);
         },
         ApiOption::Sent::Classifier},
        {"--iso-opacity",
         [](const O& o, P& p) {
             p.set_iso_opacity(o.params.classifier.levoy.surfaces.front().opacity);
         },
         ApiOption::Sent::Classifier},
        {"--iso-width",
         [](const O& o, P& p) {
             p.set_iso_width(o.params.classifier.levoy.surfaces.front().width);
         },
         ApiOption::Sent::Classifier},
        {"--gradient-threshold",
         [](const O& o, P& p) {
             p.set_gradient_threshold(o.params.classifier.levoy.gradientThreshold);
         },
         ApiOption::Sent::Classifier},
    };
    return options;
}

// Whether any option that sets a classifier parameter one by one was given; when none was (and
// no --classifier-file), the classifier is fitted to the volume.
bool classifierOptionGiven(const CLI::App& command) {
    const auto& options = apiOptions();
    return std::any_of(options.begin(), options.end(), [&](const ApiOption& o) {
        return o.sent == ApiOption::Sent::Classifier && command.get_option(o.name)->count() > 0;
    });
}

const ApiOption* apiOption(const std::string& name) {
    const auto& options = apiOptions();
    const auto found = std::find_if(options.begin(), options.end(),
                                    [&](const ApiOption& o) { return name == o.name; });
    return found == options.end() ? nullptr : &*found;
}

int runRenderOnline(const RenderOptions& o, const CLI::App& command) {
    for (const CLI::Option* option : command.get_options()) {
        if (option->count() > 0 && !option->get_lnames().empty() &&
            apiOption("--" + option->get_lnames().front()) == nullptr) {
            return reportError("render",
                               Error(ErrorCode::InvalidArgument,
                                     fmt::format("--{} is not available through microvold "
                                                 "(--session, --store): render a volume file "
                                                 "offline for it",
                                                 option->get_lnames().front())));
        }
    }
    if (!o.input.path.empty() || (o.session > 0 && !o.store.empty())) {
        return reportError("render",
                           Error(ErrorCode::InvalidArgument,
                                 "give one of a VOLUME file, --session and --store, not several"));
    }
    for (const auto& [value, what] :
         {std::pair{o.shading, "shading"}, std::pair{o.attenuation, "attenuation"}}) {
        if (auto ok = parseOnOff(value, what); !ok) {
            return reportError("render", ok.error());
        }
    }
    v1::RenderRequest request;
    request.set_session_id(o.session);
    // The daemon resolves the path on its host (the socket is local, so that is this host).
    request.set_store_path(
        o.store.empty() ? "" : std::filesystem::absolute(o.store).lexically_normal().string());
    v1::RenderParameters& p = *request.mutable_parameters();
    if (!o.classifierFile.empty()) {
        auto text = readClassifierFile(o.classifierFile);
        if (!text) {
            return reportError("render", text.error());
        }
        p.set_classifier_json(*text);
    }
    if (command.get_option("--classifier")->count() > 0 || o.classifierFile.empty()) {
        p.set_classifier(o.classifier);
    }
    for (const ApiOption& option : apiOptions()) {
        if (option.copy != nullptr && (option.sent == ApiOption::Sent::Always ||
                                       command.get_option(option.name)->count() > 0)) {
            option.copy(o, p);
        }
    }
    return renderThroughDaemon(request, o.output);
}

int runRender(RenderOptions o, const CLI::App& command) {
    constexpr std::string_view kName = "render";
    if (o.input.path.empty()) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "give a VOLUME file, or --session for microvold's live "
                                        "volume"));
    }
    auto input = readVolumeInput(o.input);
    if (!input) {
        return reportError(kName, input.error());
    }
    const pipeline::Volume* volume = &input->volume;
    auto projection = pipeline::parseProjection(o.projection);
    auto classifier = pipeline::parseClassifier(o.classifier);
    auto colour = pipeline::parseColourSource(o.colourSource);
    auto shading = parseOnOff(o.shading, "shading");
    auto attenuation = parseOnOff(o.attenuation, "attenuation");
    for (const Error* e :
         {projection ? nullptr : &projection.error(), classifier ? nullptr : &classifier.error(),
          colour ? nullptr : &colour.error(), shading ? nullptr : &shading.error(),
          attenuation ? nullptr : &attenuation.error()}) {
        if (e != nullptr) {
            return reportError(kName, *e);
        }
    }
    if (o.repeat < 1 || o.repeat > 10000) {
        return reportError(kName,
                           Error(ErrorCode::InvalidArgument,
                                 fmt::format("repeat must be within 1..10000, got {}", o.repeat)));
    }
    o.params.camera.projection = *projection;
    o.params.classifier.kind = *classifier;
    // The classifier: a file, the single options, or fitted to the volume (the same rule as
    // the Render RPC, render_parameters.h).
    bool fitted = false;
    if (!o.classifierFile.empty()) {
        if (classifierOptionGiven(command) || command.get_option("--classifier")->count() > 0) {
            return reportError(kName, Error(ErrorCode::InvalidArgument,
                                            "give --classifier-file or --classifier and its "
                                            "options, not both"));
        }
        auto text = readClassifierFile(o.classifierFile);
        auto fromFile = text ? pipeline::classifierFromJson(*text)
                             : Result<pipeline::ClassifierParams>(tl::unexpected(text.error()));
        if (!fromFile) {
            return reportError(kName, fromFile.error().withContext(o.classifierFile));
        }
        o.params.classifier = *fromFile;
    } else if (!classifierOptionGiven(command)) {
        if (auto levels = pipeline::tissueLevels(pipeline::grayHistogram(*volume))) {
            o.params.classifier = pipeline::fittedClassifier(*classifier, *levels);
            fitted = true;
        }
    }
    o.params.colourSource = *colour;
    o.params.shading.enabled = *shading;
    o.params.attenuation.enabled = *attenuation;
    const pipeline::VolumeRenderer renderer(*volume);
    std::vector<double> times;
    std::uint64_t samples = 0;
    cv::Mat image;
    for (int i = 0; i < o.repeat; ++i) {
        pipeline::RenderStats stats;
        auto rendered = renderer.render(o.params, &stats, {}, o.schedule);
        if (!rendered) {
            return reportError(kName, rendered.error());
        }
        if (i == 0) {
            image = *rendered;
        }
        times.push_back(stats.milliseconds);
        samples = stats.samples;
        o.params.camera.azimuthDeg += 1.0;  // --repeat orbits one degree per frame
    }
    if (auto ok = pipeline::writeImage(o.output, image); !ok) {
        return reportError(kName, ok.error());
    }
    nlohmann::json report{
        {"image", o.output},
        {"width", o.params.width},
        {"height", o.params.height},
        {"samples", samples},
        {"classifier", nlohmann::json::parse(pipeline::toJson(o.params.classifier))},
        {"classifier_fitted", fitted}};
    report.update(describeVolumeInput(*input));
    if (o.repeat > 1) {
        std::sort(times.begin(), times.end());
        report["renders"] = o.repeat;
        report["median_ms"] = times[times.size() / 2];
    }
    fmt::print("{}\n", report.dump());
    return kExitOk;
}

}  // namespace

Command addRenderCommand(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    auto& p = o->params;
    CLI::App* sub = app.add_subcommand("render", "Ray-cast a volume into an RGBA PNG");
    sub->add_option("VOLUME", o->input.path, "OME-TIFF volume or OME-Zarr store (or --session)");
    addVolumeInputOptions(*sub, o->input);
    sub->add_option("--session", o->session,
                    "Render this session's live volume on microvold instead of a file");
    sub->add_option("--store", o->store,
                    "Render this OME-Zarr store on microvold (a path on its host beneath its "
                    "export roots), at the finest level its volume memory budget has room for");
    sub->add_option("-o,--output", o->output, "Output image (.png)")
        ->check(outputPath())
        ->required();
    sub->add_option("--width", p.width)->capture_default_str();
    sub->add_option("--height", p.height)->capture_default_str();
    sub->add_option("--azimuth", p.camera.azimuthDeg, "degrees")->capture_default_str();
    sub->add_option("--elevation", p.camera.elevationDeg, "degrees")->capture_default_str();
    sub->add_option("--roll", p.camera.rollDeg, "degrees")->capture_default_str();
    sub->add_option("--zoom", p.camera.zoom)->capture_default_str();
    sub->add_option("--projection", o->projection, "ortho|perspective")->capture_default_str();
    sub->add_option("--fov", p.camera.fieldOfViewDeg, "perspective field of view, degrees")
        ->capture_default_str();
    sub->add_option("--classifier", o->classifier, "density|levoy|drebin")->capture_default_str();
    sub->add_option("--colour", o->colourSource,
                    "classifier|slices (RGB sections)|labels (the nuclei)|zones")
        ->capture_default_str();
    sub->add_option("--step", p.stepVoxels, "sample distance, voxels")->capture_default_str();
    sub->add_option("--shading", o->shading, "on|off")->capture_default_str();
    sub->add_option("--attenuation", o->attenuation, "on|off")->capture_default_str();
    sub->add_option("--attenuation-constant", p.attenuation.constant)->capture_default_str();
    sub->add_option("--l-inf", p.classifier.density.lInf, "density: L_inf")->capture_default_str();
    sub->add_option("--l-sup", p.classifier.density.lSup, "density: L_sup")->capture_default_str();
    sub->add_option("--l", p.classifier.density.l, "density: L of eq. 2")->capture_default_str();
    sub->add_option("--opacity-scale", p.classifier.density.opacityScale)->capture_default_str();
    sub->add_option("--exp-constant", p.classifier.density.expConstant,
                    "density: the constant of eq. 2 (paper 10)")
        ->capture_default_str();
    sub->add_option("--iso", p.classifier.levoy.surfaces.front().value, "levoy: iso-value")
        ->capture_default_str();
    sub->add_option("--iso-opacity", p.classifier.levoy.surfaces.front().opacity)
        ->capture_default_str();
    sub->add_option("--iso-width", p.classifier.levoy.surfaces.front().width, "levoy: r, voxels")
        ->capture_default_str();
    sub->add_option("--gradient-threshold", p.classifier.levoy.gradientThreshold)
        ->capture_default_str();
    sub->add_option("--classifier-file", o->classifierFile,
                    "The classifier as JSON (several Levoy surfaces, Drebin materials; the form "
                    "a render reports); instead of --classifier and its options");
    sub->add_option("--ambient", p.shading.ambient)->capture_default_str();
    sub->add_option("--diffuse", p.shading.diffuse)->capture_default_str();
    sub->add_option("--specular", p.shading.specular)->capture_default_str();
    sub->add_option("--specular-exponent", p.shading.exponent)->capture_default_str();
    sub->add_flag("--preview", p.preview, "Half resolution, double step (interactive use)");
    sub->add_option("--threads", o->schedule.threads, "0 = all cores")->capture_default_str();
    sub->add_option("--repeat", o->repeat,
                    "Render R times (orbiting 1° each) and print the median time as JSON")
        ->capture_default_str();
    return Command{sub, [o, sub] {
                       return o->session > 0 || !o->store.empty() ? runRenderOnline(*o, *sub)
                                                                  : runRender(*o, *sub);
                   }};
}

}  // namespace microvol::cli
