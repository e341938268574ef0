// microvol build: slices -> 2D chain -> registration -> volume (OME-TIFF).
// microvol render: volume -> ray-cast image (PNG), with a timing mode (--repeat).

#include <algorithm>
#include <array>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/chain_options.h"
#include "daemon/cli/commands.h"
#include "daemon/cli/input_file.h"
#include "daemon/cli/live_volume.h"
#include "daemon/cli/registration_options.h"
#include "daemon/cli/report.h"
#include "daemon/cli/series_zones.h"
#include "daemon/cli/terminal_progress.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/series_registrar.h"
#include "pipeline/render/classifier_json.h"
#include "pipeline/render/fitted_classifier.h"
#include "pipeline/render/renderer.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::cli {

namespace {

struct BuildOptions {
    std::vector<std::string> inputs;
    std::string thickness;
    double pixelSize = 0;
    std::string registration = "affine";
    RegistrationRules rules;
    std::string reference = "middle";
    ChainOptions chain;
    bool segment = false;
    ZoneOptions zones;
    std::string output;
    std::string transformsOut;
};

Result<std::vector<double>> parseThicknesses(const std::string& text, std::size_t count) {
    std::vector<double> values;
    std::stringstream in(text);
    std::string item;
    while (std::getline(in, item, ',')) {
        try {
            std::size_t used = 0;
            values.push_back(std::stod(item, &used));
            if (used != item.size()) {
                throw std::invalid_argument(item);
            }
        } catch (const std::exception&) {
            return fail(ErrorCode::InvalidArgument, "thickness '{}' is not a number", item);
        }
    }
    if (values.size() == 1) {
        values.assign(count, values.front());
    }
    if (values.size() != count) {
        return fail(ErrorCode::InvalidArgument,
                    "give one thickness for all slices or one per slice: {} slices, {} thicknesses",
                    count, values.size());
    }
    for (std::size_t k = 0; k < values.size(); ++k) {
        if (!(values[k] > 0) || values[k] > 1000) {
            return fail(ErrorCode::InvalidArgument,
                        "slice {}: thickness must be > 0 µm (and <= 1000), got {}", k, values[k]);
        }
    }
    return values;
}

Result<pipeline::ReferenceChoice> parseReference(const std::string& text) {
    if (text == "first") {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::First, 0};
    }
    if (text == "middle") {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::Middle, 0};
    }
    try {
        return pipeline::ReferenceChoice{pipeline::ReferenceChoice::Kind::Index, std::stoi(text)};
    } catch (const std::exception&) {
        return fail(ErrorCode::InvalidArgument,
                    "reference '{}' must be first, middle or a slice index", text);
    }
}

int runBuild(const BuildOptions& o) {
    constexpr std::string_view kName = "build";
    std::vector<std::filesystem::path> inputs(o.inputs.begin(), o.inputs.end());
    auto files = pipeline::expandSliceInputs(inputs);
    if (!files) {
        return reportError(kName, files.error());
    }
    auto thicknesses = parseThicknesses(o.thickness, files->size());
    if (!thicknesses) {
        return reportError(kName, thicknesses.error());
    }
    if (!(o.pixelSize > 0) || o.pixelSize > 1000) {
        return reportError(kName,
                           Error(ErrorCode::InvalidArgument,
                                 fmt::format("pixel size must be > 0 µm, got {}", o.pixelSize)));
    }
    auto reference = parseReference(o.reference);
    if (!reference) {
        return reportError(kName, reference.error());
    }
    // On a terminal: each stage's slices done, with the time left at its rate so far.
    TerminalProgress progress("build");
    const auto failed = [&](const Error& error) {
        progress.end();  // the message on a line of its own
        return reportError(kName, error);
    };
    const auto slices = files->size();
    std::vector<cv::Mat> raw;
    for (const auto& file : *files) {
        auto section = pipeline::readSection(file, 0, o.pixelSize);  // a slide at --pixel-size
        if (!section) {
            return failed(section.error());
        }
        raw.push_back(std::move(section->image));
        progress.update("reading, slice", raw.size(), slices);
    }
    auto chain = resolveChain(o.chain, raw.front());
    if (!chain) {
        return failed(chain.error());
    }
    if (!o.segment) {
        chain->params.segment.reset();
    }
    // The chain without zones first: registration sees every slice alike, and zones carried
    // from one slice to the next need the registration (series_zones.h).
    std::vector<pipeline::PreparedSlice> prepared;
    std::vector<pipeline::StackSlice> stack;
    std::vector<cv::Mat> processed;
    for (std::size_t k = 0; k < raw.size(); ++k) {
        const int index = static_cast<int>(k);
        auto half = pipeline::prepareSlice(raw[k], chain->params, index);
        auto slice = half ? pipeline::finishSlice(*half, chain->params, index)
                          : Result<pipeline::ProcessedSlice>(tl::unexpected(half.error()));
        if (!slice) {
            return failed(slice.error().withContext((*files)[k].string()));
        }
        processed.push_back(slice->image);
        stack.push_back({slice->image, slice->mask, {}, (*thicknesses)[k], {}});
        prepared.push_back(std::move(*half));
        progress.update("2D chain, slice", k + 1, slices);
    }
    nlohmann::json report;
    if (o.registration != "none") {
        pipeline::RegistrationParams params;
        if (auto ok = pipeline::applyModelName(o.registration, params); !ok) {
            return failed(ok.error());
        }
        applyRegistrationRules(o.rules, params);
        auto series = pipeline::registerSeries(processed, params, *reference, {},
                                               progress.stage("registration, slice"));
        progress.end();  // the review notes below go on lines of their own
        if (!series) {
            return failed(series.error());
        }
        for (std::size_t k = 0; k < stack.size(); ++k) {
            stack[k].toReference = series->toReference[k];
            const auto& pair = series->toPrevious[k];
            if (k > 0 && pair.needsReview) {
                fmt::print(stderr,
                           "microvol build: slice {} -> {}: score {:.3f}, needs review: {}\n", k,
                           k - 1, pair.score, pair.review);
            }
            if (series->toReference[k].needsReview) {
                fmt::print(stderr, "microvol build: slice {}: {}\n", k,
                           series->toReference[k].review);
            }
            report["slices"].push_back(
                {{"source", (*files)[k].string()},
                 {"thickness_um", (*thicknesses)[k]},
                 {"to_previous", nlohmann::json::parse(pipeline::toJson(pair))},
                 {"to_reference",
                  nlohmann::json::parse(pipeline::toJson(series->toReference[k]))}});
        }
    }
    if (o.zones.enabled()) {
        std::vector<pipeline::Transform2D> toReference;
        for (const auto& slice : stack) {
            toReference.push_back(slice.toReference);
        }
        auto zones = seriesZones(o.zones, processed, toReference);
        if (!zones) {
            return failed(zones.error());
        }
        for (std::size_t k = 0; k < stack.size(); ++k) {
            const int index = static_cast<int>(k);
            auto zoned =
                pipeline::finishSlice(prepared[k], chain->params, index, &zones->inputs[k]);
            if (!zoned) {
                return failed(zoned.error().withContext((*files)[k].string()));
            }
            stack[k].image = zoned->image;
            stack[k].zones = zones->channels[k];
            progress.update("zones, slice", k + 1, slices);
            if (o.registration != "none") {
                report["slices"][k]["zones_source"] = zones->sources[k];
            }
        }
    }
    pipeline::StackParams stackParams;
    auto r = pipeline::referenceIndex(*reference, static_cast<int>(stack.size()));
    if (!r) {
        return failed(r.error());
    }
    stackParams.canvas = stack[static_cast<std::size_t>(*r)].image.size();
    stackParams.pixelSizeUm = o.pixelSize;
    progress.end();
    auto volume = pipeline::assembleVolume(stack, stackParams);
    if (!volume) {
        return failed(volume.error());
    }
    if (auto ok = pipeline::writeOmeTiff(o.output, *volume); !ok) {
        return failed(ok.error());
    }
    if (!o.transformsOut.empty()) {
        if (auto ok = pipeline::writeTextFile(o.transformsOut, report.dump(2)); !ok) {
            return failed(ok.error());
        }
    }
    fmt::print(
        "{}\n",
        nlohmann::json{
            {"volume", o.output},
            {"size", {volume->width(), volume->height(), volume->depth()}},
            {"channels", pipeline::channelNames(*volume)},
            {"spacing_um", {volume->spacingXUm(), volume->spacingYUm(), volume->meanThicknessUm()}}}
            .dump());
    return kExitOk;
}

struct RenderOptions {
    std::string input;
    std::int64_t session = 0;  // > 0: render the session's live volume on microvold
    std::string output;
    pipeline::RenderParams params;
    std::string projection = "ortho";
    std::string classifier = "density";
    std::string colourSource = "classifier";
    std::string shading = "on";
    std::string attenuation = "off";
    std::string classifierFile;  // the classifier as JSON (classifier_json.h)
    int repeat = 1;
};

// The options that set classifier parameters one by one; when none of them (and no
// --classifier-file) is given, the classifier is fitted to the volume.
constexpr std::array kClassifierOptions{
    "--l-inf", "--l-sup",       "--l",         "--exp-constant",      "--opacity-scale",
    "--iso",   "--iso-opacity", "--iso-width", "--gradient-threshold"};

bool classifierOptionGiven(const CLI::App& command) {
    return std::any_of(kClassifierOptions.begin(), kClassifierOptions.end(),
                       [&](const char* name) { return command.get_option(name)->count() > 0; });
}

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

// The render options the API carries; the rest (shading coefficients, threads, repeat) are
// offline only.
bool carriedByTheApi(const std::string& option) {
    static const std::set<std::string> carried{"--output",
                                               "--width",
                                               "--height",
                                               "--azimuth",
                                               "--elevation",
                                               "--roll",
                                               "--zoom",
                                               "--projection",
                                               "--fov",
                                               "--classifier",
                                               "--colour",
                                               "--step",
                                               "--shading",
                                               "--attenuation",
                                               "--preview",
                                               "--session",
                                               "--attenuation-constant",
                                               "--l-inf",
                                               "--l-sup",
                                               "--l",
                                               "--exp-constant",
                                               "--opacity-scale",
                                               "--iso",
                                               "--iso-opacity",
                                               "--iso-width",
                                               "--gradient-threshold",
                                               "--classifier-file"};
    return carried.count(option) > 0;
}

int runRenderOnline(const RenderOptions& o, const CLI::App& command) {
    for (const CLI::Option* option : command.get_options()) {
        if (option->count() > 0 && !option->get_lnames().empty() &&
            !carriedByTheApi("--" + option->get_lnames().front())) {
            return reportError("render",
                               Error(ErrorCode::InvalidArgument,
                                     fmt::format("--{} is not available with --session (render the "
                                                 "exported volume offline for it)",
                                                 option->get_lnames().front())));
        }
    }
    if (!o.input.empty()) {
        return reportError("render", Error(ErrorCode::InvalidArgument,
                                           "give either a VOLUME file or --session, not both"));
    }
    v1::RenderParameters p;
    if (!o.classifierFile.empty()) {
        auto text = readClassifierFile(o.classifierFile);
        if (!text) {
            return reportError("render", text.error());
        }
        p.set_classifier_json(*text);
    }
    p.set_width(o.params.width);
    p.set_height(o.params.height);
    p.set_azimuth_deg(o.params.camera.azimuthDeg);
    p.set_elevation_deg(o.params.camera.elevationDeg);
    p.set_roll_deg(o.params.camera.rollDeg);
    p.set_zoom(o.params.camera.zoom);
    p.set_projection(o.projection);
    p.set_field_of_view_deg(o.params.camera.fieldOfViewDeg);
    if (command.get_option("--classifier")->count() > 0 || o.classifierFile.empty()) {
        p.set_classifier(o.classifier);
    }
    p.set_colour(o.colourSource);
    p.set_step_voxels(o.params.stepVoxels);
    p.set_shading(o.shading == "on");
    p.set_attenuation(o.attenuation == "on");
    p.set_preview(o.params.preview);
    // Classifier and attenuation parameters travel only when given (unset = daemon default).
    using Setter = void (v1::RenderParameters::*)(double);
    const auto& density = o.params.classifier.density;
    const auto& levoy = o.params.classifier.levoy;
    const std::tuple<const char*, double, Setter> optional[] = {
        {"--attenuation-constant", o.params.attenuation.constant,
         &v1::RenderParameters::set_attenuation_constant},
        {"--l-inf", density.lInf, &v1::RenderParameters::set_density_l_inf},
        {"--l-sup", density.lSup, &v1::RenderParameters::set_density_l_sup},
        {"--l", density.l, &v1::RenderParameters::set_density_l},
        {"--exp-constant", density.expConstant, &v1::RenderParameters::set_density_exp_constant},
        {"--opacity-scale", density.opacityScale, &v1::RenderParameters::set_opacity_scale},
        {"--iso", levoy.surfaces.front().value, &v1::RenderParameters::set_iso_value},
        {"--iso-opacity", levoy.surfaces.front().opacity, &v1::RenderParameters::set_iso_opacity},
        {"--iso-width", levoy.surfaces.front().width, &v1::RenderParameters::set_iso_width},
        {"--gradient-threshold", levoy.gradientThreshold,
         &v1::RenderParameters::set_gradient_threshold},
    };
    for (const auto& [name, value, set] : optional) {
        if (command.get_option(name)->count() > 0) {
            (p.*set)(value);
        }
    }
    for (const auto& [value, what] :
         {std::pair{o.shading, "shading"}, std::pair{o.attenuation, "attenuation"}}) {
        if (auto ok = parseOnOff(value, what); !ok) {
            return reportError("render", ok.error());
        }
    }
    return renderThroughDaemon(o.session, p, o.output);
}

int runRender(RenderOptions o, const CLI::App& command) {
    constexpr std::string_view kName = "render";
    if (o.input.empty()) {
        return reportError(kName, Error(ErrorCode::InvalidArgument,
                                        "give a VOLUME file, or --session for microvold's live "
                                        "volume"));
    }
    auto volume = pipeline::readOmeTiff(o.input);
    if (!volume) {
        return reportError(kName, volume.error());
    }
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
        auto rendered = renderer.render(o.params, &stats);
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
    if (o.repeat > 1) {
        std::sort(times.begin(), times.end());
        report["renders"] = o.repeat;
        report["median_ms"] = times[times.size() / 2];
    }
    fmt::print("{}\n", report.dump());
    return kExitOk;
}

}  // namespace

Command addBuildCommand(CLI::App& app) {
    auto o = std::make_shared<BuildOptions>();
    CLI::App* sub =
        app.add_subcommand("build", "Slices -> 2D processing -> registration -> OME-TIFF volume");
    sub->add_option("INPUTS", o->inputs, "Slice images in stack order, or directories of them")
        ->required();
    sub->add_option("--thickness", o->thickness,
                    "Section thickness in µm: one value, or one per slice separated by commas")
        ->required();
    sub->add_option("--pixel-size", o->pixelSize,
                    "Pixel size in the specimen plane, µm (whole-slide files are read at it)")
        ->required();
    sub->add_option("--register", o->registration,
                    "none|translation|rigid|similarity|affine|elastic")
        ->capture_default_str();
    addRegistrationRules(*sub, o->rules);
    sub->add_option("--reference", o->reference, "Reference slice: first, middle or an index")
        ->capture_default_str();
    addChainOptions(*sub, o->chain);
    sub->add_flag("--segment", o->segment,
                  "Segment nuclei, merge them into the slices and keep them as the volume's "
                  "nuclei channel");
    addZoneOptions(*sub, o->zones);
    sub->add_option("-o,--output", o->output,
                    "Volume file (.ome.tif): density, and the nuclei and zones channels with "
                    "--segment and --outlines")
        ->required();
    sub->add_option("--transforms-out", o->transformsOut, "Write every slice's transforms as JSON");
    return Command{sub, [o] { return runBuild(*o); }};
}

Command addRenderCommand(CLI::App& app) {
    auto o = std::make_shared<RenderOptions>();
    auto& p = o->params;
    CLI::App* sub = app.add_subcommand("render", "Ray-cast a volume into an RGBA PNG");
    sub->add_option("VOLUME", o->input, "OME-TIFF volume (or --session)");
    sub->add_option("--session", o->session,
                    "Render this session's live volume on microvold instead of a file");
    sub->add_option("-o,--output", o->output, "Output image (.png)")->required();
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
    sub->add_option("--threads", p.threads, "0 = all cores")->capture_default_str();
    sub->add_option("--repeat", o->repeat,
                    "Render R times (orbiting 1° each) and print the median time as JSON")
        ->capture_default_str();
    return Command{
        sub, [o, sub] { return o->session > 0 ? runRenderOnline(*o, *sub) : runRender(*o, *sub); }};
}

}  // namespace microvol::cli
