// microvol build: slices -> 2D chain -> the series builder (registration, zones; the daemon's
// live volume uses the same) -> volume (OME-TIFF or OME-Zarr) in the reference slice's frame, in
// one process. The volume is written slice by slice as the slices settle, so only the solve's
// window is held whichever slice is the reference: the slices before it that settle first wait
// on disk (a SliceSpill beside the output, or in --spill-dir) until its transform is known
// (`microvol batch` runs the same as jobs).

#include <algorithm>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/common/terminal_progress.h"
#include "daemon/cli/offline/build_options.h"
#include "daemon/cli/offline/series_volume.h"
#include "pipeline/build/series_builder.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/file_list.h"
#include "pipeline/io/section_file.h"
#include "pipeline/volume/slice_spill.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::cli {

namespace {

// Where slices wait for the reference slice: --spill-dir, else beside the output, whose file
// system has room for the volume (/tmp may be memory, a tmpfs).
std::filesystem::path spillDirectoryFor(const BuildOptions& o) {
    if (!o.spillDir.empty()) {
        return o.spillDir;
    }
    std::filesystem::path path(o.output);
    while (!path.empty() && !path.has_filename()) {  // "x.ome.zarr/": the store itself
        path = path.parent_path();
    }
    return path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
}

int runBuild(const BuildOptions& o) {
    constexpr std::string_view kName = "build";
    if (auto ok = checkVolumeOutput(o.output); !ok) {
        return reportError(kName, ok.error());
    }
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
    // The volume is written as the slices settle (below); each slice is taken from the builder
    // once.
    const auto referenceSlice = static_cast<std::size_t>(*r);
    std::optional<ResolvedChain> chain;
    std::optional<SeriesOutlines> outlines;
    std::optional<pipeline::SeriesBuilder> builder;
    std::vector<pipeline::Transform2D> toPrevious;  // [k]: slice k's, as the series places it
    std::vector<std::string> zonesSources;
    std::size_t added = 0;  // sections in the builder
    // The next section: read, the 2D chain, then the builder (registration, zones).
    const auto addNext = [&]() -> Status {
        const std::size_t k = added;
        const int index = static_cast<int>(k);
        const std::string file = (*files)[k].string();
        auto section =
            pipeline::readSection((*files)[k], 0, o.pixelSize);  // a slide at --pixel-size
        if (!section) {
            return tl::unexpected(section.error());
        }
        if (!chain) {  // the series' chain, its threshold suggested on the first slice
            auto resolved = buildChain(o, section->image);
            if (!resolved) {
                return tl::unexpected(resolved.error());
            }
            chain = std::move(*resolved);
        }
        auto half = pipeline::prepareSlice(section->image, chain->params, index);
        auto processed = half ? pipeline::finishSlice(*half, chain->params, index)
                              : Result<pipeline::ProcessedSlice>(tl::unexpected(half.error()));
        if (!processed) {
            return tl::unexpected(processed.error().withContext(file));
        }
        if (!builder) {
            if (o.zones.enabled()) {
                auto read = seriesOutlines(o.zones, slices, processed->image);
                if (!read) {
                    return tl::unexpected(read.error());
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
                return tl::unexpected(own.error());
            }
            slice.ownZones = std::move(*own);
        }
        auto pending = builder->add(slice);
        if (!pending) {
            return tl::unexpected(pending.error().withContext(file));
        }
        toPrevious.push_back(pipeline::toPreviousOf(pending->added));
        zonesSources.push_back(pending->zonesSource);
        builder->commit(std::move(*pending));
        ++added;
        progress.update("building, slice", added, slices);
        return {};
    };
    // The slices taken from the builder, in the reference frame: [k] until it is placed.
    std::vector<pipeline::StackSlice> stack(slices);
    std::vector<pipeline::Transform2D> finalToFirst;         // the builder's, once it is gone
    std::vector<pipeline::Transform2D> toReference(slices);  // [k]: for the report
    std::size_t taken = 0;
    // A slice's transform stops changing once it has left the solve's window (stack_alignment.h).
    const auto settled = [&](std::size_t i) {
        return added == slices || i + builder->windowKeep() < added;
    };
    // Slices that settle before the reference slice has wait here, on disk, not in memory. Made
    // before the first section is read: a directory that cannot take it costs no work. Only a
    // later reference makes slices wait (a slice settles no earlier than those before it).
    std::optional<pipeline::SliceSpill> spill;
    if (referenceSlice > 0) {
        auto made = pipeline::SliceSpill::create(spillDirectoryFor(o));
        if (!made) {
            return failed(Error(
                made.error().code(),
                fmt::format("{} (--spill-dir names another directory)", made.error().message())));
        }
        spill.emplace(std::move(*made));
    }
    const auto setAsideSettled = [&]() -> Status {
        for (; taken < added && settled(taken) && !settled(referenceSlice); ++taken) {
            if (auto ok = spill->put(taken, builder->stackSlice(taken)); !ok) {
                return ok;
            }
            builder->release(taken);
        }
        return {};
    };
    // Takes the slices before `end` from the builder (each then held only by `stack`); once every
    // section is in, all the rest, and the builder goes with its registration images.
    const auto takeUpTo = [&](std::size_t end) {
        end = added == slices ? slices : end;
        for (; taken < end; ++taken) {
            stack[taken] = builder->stackSlice(taken);
            builder->release(taken);
        }
        if (taken == slices && builder) {
            finalToFirst = builder->toFirst();
            builder.reset();
        }
    };
    // Slice z is placed and written once it and the reference slice have settled.
    if (auto ok = addNext(); !ok) {
        return failed(ok.error());
    }
    SeriesVolumeShape shape{
        {}, 0, o.pixelSize, *thicknesses, seriesLabelChannels(o.segment, outlines.has_value())};
    {  // not held on to: slice 0 is let go once written, like any other
        const cv::Mat first = builder->stackSlice(0).image;
        shape.canvas = first.size();  // every slice's (the builder accepts no other)
        shape.type = first.type();
    }
    const auto written =
        writeSeriesVolume(o.output, shape, [&](int z) -> Result<pipeline::StackSlice> {
            const auto i = static_cast<std::size_t>(z);
            while (!settled(i) || !settled(referenceSlice)) {
                if (auto ok = addNext(); !ok) {
                    return tl::unexpected(ok.error());
                }
                if (auto ok = setAsideSettled(); !ok) {
                    return tl::unexpected(ok.error());
                }
            }
            takeUpTo(i + 1);
            pipeline::StackSlice slice;
            if (spill && spill->holds(i)) {
                auto back = spill->take(i);
                if (!back) {
                    return tl::unexpected(back.error());
                }
                slice = std::move(*back);
            } else {
                slice = std::move(stack[i]);
            }
            auto inFrame =
                pipeline::inFrameOf(builder ? builder->toFirst() : finalToFirst, referenceSlice, i);
            if (!inFrame) {
                return tl::unexpected(inFrame.error());
            }
            toReference[i] = *inFrame;
            slice.thicknessUm = (*thicknesses)[i];
            slice.toReference = std::move(*inFrame);
            return slice;
        });
    if (!written) {
        return failed(written.error());
    }
    progress.end();  // the review notes below go on lines of their own
    std::vector<SliceReport> report;
    for (std::size_t k = 0; params.registration.automatic && k < slices; ++k) {
        report.push_back({(*files)[k].string(), (*thicknesses)[k], toPrevious[k], toReference[k],
                          outlines ? std::optional<std::string>(zonesSources[k]) : std::nullopt});
    }
    printReviewNotes(report, "microvol build");
    if (!o.transformsOut.empty()) {
        if (auto ok = pipeline::writeTextFile(o.transformsOut, transformsReport(report)); !ok) {
            return failed(ok.error());
        }
    }
    const double meanThickness = pipeline::meanThicknessOf(*thicknesses);
    fmt::print("{}\n", nlohmann::json{{"volume", o.output},
                                      {"size", {shape.canvas.width, shape.canvas.height, slices}},
                                      {"channels", seriesVolumeChannels(o.output, shape)},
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
    sub->add_option("--spill-dir", o->spillDir,
                    "Where the slices before the reference slice wait, uncompressed, until it is "
                    "placed (default: the output's directory)")
        ->check(CLI::ExistingDirectory);
    return Command{sub, [o] { return runBuild(*o); }};
}

}  // namespace microvol::cli
