// microvol build: slices -> 2D chain -> registration -> volume (OME-TIFF or OME-Zarr), in one
// process with the whole series in memory (`microvol batch` runs the same as jobs).

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/build_options.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/series_registrar.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::cli {

namespace {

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
    if (auto ok = checkPixelSize(o.pixelSize); !ok) {
        return reportError(kName, ok.error());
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
    auto chain = buildChain(o, raw.front());
    if (!chain) {
        return failed(chain.error());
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
    if (registers(o)) {
        auto params = buildRegistration(o);
        if (!params) {
            return failed(params.error());
        }
        auto series = pipeline::registerSeries(processed, *params, *reference, {},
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
            if (registers(o)) {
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
    const auto written = writesOmeZarr(o.output) ? pipeline::writeOmeZarr(o.output, *volume)
                                                 : pipeline::writeOmeTiff(o.output, *volume);
    if (!written) {
        return failed(written.error());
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

}  // namespace

Command addBuildCommand(CLI::App& app) {
    auto o = std::make_shared<BuildOptions>();
    CLI::App* sub = app.add_subcommand(
        "build", "Slices -> 2D processing -> registration -> OME-TIFF or OME-Zarr volume");
    addBuildOptions(*sub, *o);
    sub->add_option("-o,--output", o->output,
                    "Volume (.ome.tif, or an .ome.zarr store): density, and the nuclei and zones "
                    "channels with --segment and --outlines")
        ->check(outputPath())
        ->required();
    sub->add_option("--transforms-out", o->transformsOut, "Write every slice's transforms as JSON")
        ->check(outputPath());
    return Command{sub, [o] { return runBuild(*o); }};
}

}  // namespace microvol::cli
