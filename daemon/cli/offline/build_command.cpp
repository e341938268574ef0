// microvol build: slices -> 2D chain -> the series builder (registration, zones; the daemon's
// live volume uses the same) -> volume (OME-TIFF or OME-Zarr) in the reference slice's frame, in
// one process that holds the processed series until it is registered, and about one copy of it
// at the peak (`microvol batch` runs the same as jobs, each holding a few sections).

#include <algorithm>
#include <filesystem>
#include <memory>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/build_options.h"
#include "daemon/cli/offline/series_store.h"
#include "pipeline/build/series_builder.h"
#include "pipeline/export/ome_tiff.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/section_file.h"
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
    auto r = pipeline::referenceIndex(*reference, static_cast<int>(slices));
    if (!r) {
        return failed(r.error());
    }
    pipeline::SeriesBuilder::Params params;
    params.registration.automatic = registers(o);
    if (params.registration.automatic) {
        auto registration = buildRegistration(o);
        if (!registration) {
            return failed(registration.error());
        }
        params.registration.registration = *registration;
    }
    // Checked before any section is read: a bad rule costs no read.
    if (auto ok = pipeline::validate(params.registration); !ok) {
        return failed(ok.error());
    }
    // Every slice is kept to the end: the frame is the reference slice's, known once the series
    // is registered.
    params.keepAll = true;
    std::optional<ResolvedChain> chain;
    std::optional<SeriesOutlines> outlines;
    std::optional<pipeline::SeriesBuilder> builder;
    std::vector<pipeline::Transform2D> toPrevious;  // [k]: slice k's, as the series places it
    std::vector<std::string> zonesSources;
    // One slice at a time: read, the 2D chain, then the builder (registration, zones).
    for (std::size_t k = 0; k < slices; ++k) {
        const int index = static_cast<int>(k);
        const std::string file = (*files)[k].string();
        auto section =
            pipeline::readSection((*files)[k], 0, o.pixelSize);  // a slide at --pixel-size
        if (!section) {
            return failed(section.error());
        }
        if (!chain) {  // the series' chain, its threshold suggested on the first slice
            auto resolved = buildChain(o, section->image);
            if (!resolved) {
                return failed(resolved.error());
            }
            chain = std::move(*resolved);
        }
        auto half = pipeline::prepareSlice(section->image, chain->params, index);
        auto processed = half ? pipeline::finishSlice(*half, chain->params, index)
                              : Result<pipeline::ProcessedSlice>(tl::unexpected(half.error()));
        if (!processed) {
            return failed(processed.error().withContext(file));
        }
        if (!builder) {
            if (o.zones.enabled()) {
                auto read = seriesOutlines(o.zones, slices, processed->image);
                if (!read) {
                    return failed(read.error());
                }
                outlines = std::move(*read);
                params.zones = true;
                params.zoneTableJson = outlines->tableJson;
            }
            builder.emplace(params);
        }
        pipeline::SeriesBuilder::Slice slice;
        slice.index = index;
        slice.prepared = &*half;
        slice.processed = &*processed;
        slice.chain = &chain->params;
        if (outlines) {
            auto own = outlinesOf(*outlines, index, processed->image);
            if (!own) {
                return failed(own.error());
            }
            slice.ownZones = std::move(*own);
        }
        auto added = builder->add(slice);
        if (!added) {
            return failed(added.error().withContext(file));
        }
        toPrevious.push_back(pipeline::toPreviousOf(added->added));
        zonesSources.push_back(added->zonesSource);
        builder->commit(std::move(*added));
        progress.update("building, slice", k + 1, slices);
    }
    progress.end();  // the review notes below go on lines of their own
    auto toReference = pipeline::inFrameOf(builder->toFirst(), static_cast<std::size_t>(*r));
    if (!toReference) {
        return failed(toReference.error());
    }
    std::vector<pipeline::StackSlice> stack;
    for (std::size_t k = 0; k < slices; ++k) {
        stack.push_back(builder->stackSlice(k));
        stack[k].thicknessUm = (*thicknesses)[k];
        stack[k].toReference = (*toReference)[k];
    }
    std::vector<SliceReport> report;
    for (std::size_t k = 0; params.registration.automatic && k < slices; ++k) {
        report.push_back({(*files)[k].string(), (*thicknesses)[k], toPrevious[k], (*toReference)[k],
                          outlines ? std::optional<std::string>(zonesSources[k]) : std::nullopt});
    }
    printReviewNotes(report, "microvol build");
    const cv::Mat& referenceImage = stack[static_cast<std::size_t>(*r)].image;
    SeriesStoreShape shape{
        referenceImage.size(), referenceImage.type(), o.pixelSize, static_cast<int>(slices), {}};
    // A label channel where any slice has one, as assembleVolume makes it.
    for (const auto channel : pipeline::kLabelChannels) {
        if (std::any_of(stack.begin(), stack.end(), [&](const pipeline::StackSlice& s) {
                return !(channel == pipeline::LabelChannel::Nuclei ? s.nuclei : s.zones).empty();
            })) {
            shape.labels.push_back(channel);
        }
    }
    // From here `stack` holds the only references to the slices, and each is let go once it is
    // placed: the series is never held unplaced and placed at once.
    builder.reset();
    std::vector<std::string> channels;
    if (writesOmeZarr(o.output)) {
        const auto written = writeSeriesStore(o.output, shape, [&](int z) {
            return Result<pipeline::StackSlice>(std::move(stack[static_cast<std::size_t>(z)]));
        });
        if (!written) {
            return failed(written.error());
        }
        channels.emplace_back("density");  // the store keeps no colours (ome_zarr.h)
        for (const auto channel : shape.labels) {
            channels.emplace_back(pipeline::labelChannelName(channel));
        }
    } else {
        auto volume = pipeline::assembleVolume(std::move(stack), {shape.canvas, o.pixelSize});
        if (!volume) {
            return failed(volume.error());
        }
        if (auto ok = pipeline::writeOmeTiff(o.output, *volume); !ok) {
            return failed(ok.error());
        }
        channels = pipeline::channelNames(*volume);
    }
    if (!o.transformsOut.empty()) {
        if (auto ok = pipeline::writeTextFile(o.transformsOut, transformsReport(report)); !ok) {
            return failed(ok.error());
        }
    }
    const double meanThickness = std::accumulate(thicknesses->begin(), thicknesses->end(), 0.0) /
                                 static_cast<double>(slices);
    fmt::print("{}\n", nlohmann::json{{"volume", o.output},
                                      {"size", {shape.canvas.width, shape.canvas.height, slices}},
                                      {"channels", channels},
                                      {"spacing_um", {o.pixelSize, o.pixelSize, meanThickness}}}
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
