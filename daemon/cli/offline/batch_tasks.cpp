#include "daemon/cli/offline/batch_tasks.h"

#include <optional>
#include <string>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/input_file.h"
#include "daemon/cli/offline/series_volume.h"
#include "daemon/cli/offline/series_zones.h"
#include "pipeline/build/series_builder.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::cli {

namespace {

using Links = std::vector<std::optional<pipeline::Transform2D>>;

// FailedPrecondition naming the task unless slice `index`'s chain task has run.
Status chainTaskRan(const BatchPlan& plan, int index) {
    if (!plan.done(BatchStage::Chain, index)) {
        return fail(ErrorCode::FailedPrecondition, "slice {}: its chain task has not run (no {})",
                    index, plan.processedPath(index).string());
    }
    return {};
}

// A result of an earlier task, or FailedPrecondition naming the task.
Result<cv::Mat> processedSlice(const BatchPlan& plan, int index) {
    if (auto ran = chainTaskRan(plan, index); !ran) {
        return tl::unexpected(ran.error());
    }
    return pipeline::readImage(plan.processedPath(index));
}

Status runChain(const BatchPlan& plan, int index) {
    const auto& input = plan.inputs[static_cast<std::size_t>(index)];
    auto raw = pipeline::readSection(input, 0, plan.options.pixelSize);
    if (!raw) {
        return tl::unexpected(raw.error());
    }
    // The plan carries the threshold: this resolves nothing from the slice itself.
    auto chain = buildChain(plan.options, raw->image);
    if (!chain) {
        return tl::unexpected(chain.error());
    }
    auto half = pipeline::prepareSlice(raw->image, chain->params, index);
    auto slice = half ? pipeline::finishSlice(*half, chain->params, index)
                      : Result<pipeline::ProcessedSlice>(tl::unexpected(half.error()));
    if (!slice) {
        return tl::unexpected(slice.error().withContext(input.string()));
    }
    // The mask (and, with zones, the half the stack task finishes with them) first: the
    // processed slice is what says the task is done.
    if (plan.options.segment) {
        if (auto ok = pipeline::writeImage(plan.nucleiPath(index), slice->mask); !ok) {
            return ok;
        }
    }
    if (plan.zones()) {
        if (auto ok = pipeline::writeImage(plan.enhancedPath(index), half->enhanced); !ok) {
            return ok;
        }
    }
    return pipeline::writeImage(plan.processedPath(index), slice->image);
}

Status runPairs(const BatchPlan& plan, int index) {
    auto params = buildRegistration(plan.options);
    if (!params) {
        return tl::unexpected(params.error());
    }
    auto moving = processedSlice(plan, index);
    if (!moving) {
        return tl::unexpected(moving.error());
    }
    const int reach = std::min(pipeline::StackAlignmentParams{}.neighbours, index);
    nlohmann::json links = nlohmann::json::array();
    for (int k = 1; k <= reach; ++k) {
        auto reference = processedSlice(plan, index - k);
        if (!reference) {
            return tl::unexpected(reference.error());
        }
        auto t =
            pipeline::registerSlices(*reference, *moving, pipeline::pairwiseRegistration(*params));
        if (!t) {
            return tl::unexpected(
                t.error().withContext(fmt::format("slice {} -> {}", index, index - k)));
        }
        links.push_back(nlohmann::json::parse(pipeline::toJson(*t)));
    }
    return pipeline::writeTextFile(plan.pairsPath(index),
                                   nlohmann::json{{"slice", index}, {"links", links}}.dump(2));
}

Result<Links> knownLinks(const BatchPlan& plan, int index) {
    if (index == 0) {
        return Links{};
    }
    if (!plan.done(BatchStage::Pairs, index)) {
        return fail(ErrorCode::FailedPrecondition, "slice {}: its pairs task has not run (no {})",
                    index, plan.pairsPath(index).string());
    }
    auto text = readInputFile(plan.pairsPath(index).string());
    if (!text) {
        return tl::unexpected(text.error());
    }
    Links links;
    try {
        // Parsed into a local first: a range over a member of the temporary parse() returns
        // would read it after it is destroyed (found by AddressSanitizer).
        const nlohmann::json pairs = nlohmann::json::parse(*text);
        for (const auto& link : pairs.at("links")) {
            auto t = pipeline::transformFromJson(link.dump());
            if (!t) {
                return tl::unexpected(t.error().withContext(plan.pairsPath(index).string()));
            }
            links.emplace_back(std::move(*t));
        }
    } catch (const nlohmann::json::exception& e) {
        return fail(ErrorCode::DataLoss, "{}: {}", plan.pairsPath(index).string(), e.what());
    }
    return links;
}

// Pass 1 of the stack task: every slice through the series builder, in order, as `build` adds
// them (registration from the pairs, zones by the series' rule). With zones, each zoned slice
// and its zone labels go to the work directory (the volume's frame, the reference slice's, is
// known only once every slice is registered); only the builder's window is held.
struct BuiltSeries {
    std::vector<pipeline::Transform2D> toReference;  // [i]: slice i into the volume's frame
    std::vector<pipeline::Transform2D> toPrevious;   // [i]: as the series places it
    std::vector<std::string> zonesSources;           // [i]: SeriesBuilder::Pending's
    cv::Size canvas;  // every slice's size (the series builder accepts no other)
    int type = 0;     // every slice's pixel format, as it stacks
};
Result<BuiltSeries> buildSeries(const BatchPlan& plan, int reference) {
    BuiltSeries out;
    const int n = plan.slices();
    pipeline::SeriesBuilder::Params params;
    params.registration.automatic = plan.registers();
    if (params.registration.automatic) {
        auto registration = buildRegistration(plan.options);
        if (!registration) {
            return tl::unexpected(registration.error());
        }
        params.registration.registration = *registration;
    }
    if (auto ok = pipeline::validate(params.registration); !ok) {
        return tl::unexpected(ok.error());
    }
    auto first = processedSlice(plan, 0);
    if (!first) {
        return tl::unexpected(first.error());
    }
    // The plan carries the threshold: the chain is the chain tasks' (its merge finishes zones).
    auto chain = buildChain(plan.options, *first);
    if (!chain) {
        return tl::unexpected(chain.error());
    }
    std::optional<SeriesOutlines> outlines;
    if (plan.zones()) {
        auto read = seriesOutlines(plan.options.zones, static_cast<std::size_t>(n), *first);
        if (!read) {
            return tl::unexpected(read.error());
        }
        outlines = std::move(*read);
        params.zones = true;
        params.zoneTableJson = outlines->tableJson;
        first->release();  // the loop reads the chain's first half instead: not held on to
    }
    pipeline::SeriesBuilder builder(params);
    for (int i = 0; i < n; ++i) {
        if (auto ran = chainTaskRan(plan, i); !ran) {
            return tl::unexpected(ran.error());
        }
        // What the chain task stored: with zones, the chain's first half (the builder finishes
        // it with the zones; the slice without them is that half finished again, not a second
        // file read); else the processed slice, all the builder takes. Read before the mask:
        // the other order made glibc return and fault in the image's pages again for every
        // slice (+15 % for the task at 24 × 2048², measured).
        // Without zones, slice 0's is the image read above: not read twice.
        auto stored = i == 0 && !outlines ? std::move(first)
                                          : pipeline::readImage(outlines ? plan.enhancedPath(i)
                                                                         : plan.processedPath(i));
        if (!stored) {
            return tl::unexpected(stored.error());
        }
        cv::Mat mask;
        if (plan.options.segment) {
            auto read = pipeline::readImage(plan.nucleiPath(i));
            if (!read) {
                return tl::unexpected(read.error());
            }
            mask = std::move(*read);
        }
        const pipeline::PreparedSlice prepared{*stored, mask};
        auto processed = outlines ? pipeline::finishSlice(prepared, chain->params, i)
                                  : pipeline::ProcessedSlice{*stored, mask};
        if (!processed) {
            return tl::unexpected(processed.error());
        }
        pipeline::SeriesBuilder::Slice slice;
        slice.index = i;
        slice.prepared = &prepared;
        slice.processed = &*processed;
        slice.chain = &chain->params;
        if (outlines) {
            auto own = outlinesOf(*outlines, i, processed->image);
            if (!own) {
                return tl::unexpected(own.error());
            }
            slice.ownZones = std::move(*own);
        }
        if (params.registration.automatic) {
            auto known = knownLinks(plan, i);
            if (!known) {
                return tl::unexpected(known.error());
            }
            slice.known = std::move(*known);
        }
        auto added = builder.add(slice);
        if (!added) {
            return tl::unexpected(added.error());
        }
        out.toPrevious.push_back(pipeline::toPreviousOf(added->added));
        out.zonesSources.push_back(added->zonesSource);
        builder.commit(std::move(*added));
        const auto stacked = builder.stackSlice(static_cast<std::size_t>(i));
        out.canvas = stacked.image.size();
        out.type = stacked.image.type();  // with zones, the zoned slice's (zones map gray levels)
        if (outlines) {
            if (auto ok = pipeline::writeImage(plan.zoneLabelsPath(i), stacked.zones); !ok) {
                return tl::unexpected(ok.error());
            }
            if (auto ok = pipeline::writeImage(plan.zonedPath(i), stacked.image); !ok) {
                return tl::unexpected(ok.error());
            }
        }
        builder.release(static_cast<std::size_t>(i));
    }
    auto toReference = pipeline::inFrameOf(builder.toFirst(), static_cast<std::size_t>(reference));
    if (!toReference) {
        return tl::unexpected(toReference.error());
    }
    out.toReference = std::move(*toReference);
    return out;
}

// build's --transforms-out report and review notes, for a registered series.
Status reportTransforms(const BatchPlan& plan, const BuiltSeries& series) {
    std::vector<SliceReport> report;
    for (std::size_t k = 0; plan.registers() && k < series.toReference.size(); ++k) {
        report.push_back(
            {plan.inputs[k].string(), plan.thicknesses[k], series.toPrevious[k],
             series.toReference[k],
             plan.zones() ? std::optional<std::string>(series.zonesSources[k]) : std::nullopt});
    }
    printReviewNotes(report, "microvol batch");
    if (plan.options.transformsOut.empty()) {
        return {};
    }
    return pipeline::writeTextFile(plan.options.transformsOut, transformsReport(report));
}

// Slice `index` as it stacks: zoned (pass 1) with zones, else as the chain task left it.
Result<cv::Mat> stackedImage(const BatchPlan& plan, int index) {
    return plan.zones() ? pipeline::readImage(plan.zonedPath(index)) : processedSlice(plan, index);
}

Status runStack(const BatchPlan& plan) {
    const int n = plan.slices();
    auto reference = parseReference(plan.options.reference);
    if (!reference) {
        return tl::unexpected(reference.error());
    }
    auto r = pipeline::referenceIndex(*reference, n);
    if (!r) {
        return tl::unexpected(r.error());
    }
    auto series = buildSeries(plan, *r);
    if (!series) {
        return tl::unexpected(series.error());
    }
    // Before the store: a finished stack task (its store) has its report too.
    if (auto ok = reportTransforms(plan, *series); !ok) {
        return ok;
    }
    const auto& toReference = series->toReference;
    const SeriesVolumeShape shape{series->canvas, series->type, plan.options.pixelSize,
                                  plan.thicknesses,
                                  seriesLabelChannels(plan.options.segment, plan.zones())};
    return writeSeriesVolume(plan.output(), shape, [&](int z) -> Result<pipeline::StackSlice> {
        auto image = stackedImage(plan, z);
        if (!image) {
            return tl::unexpected(image.error());
        }
        const auto labels = [&](bool present,
                                const std::filesystem::path& file) -> Result<cv::Mat> {
            return present ? pipeline::readImage(file) : Result<cv::Mat>(cv::Mat{});
        };
        auto nuclei = labels(plan.options.segment, plan.nucleiPath(z));
        auto zones = labels(plan.zones(), plan.zoneLabelsPath(z));
        if (!nuclei || !zones) {
            return tl::unexpected(!nuclei ? nuclei.error() : zones.error());
        }
        return pipeline::StackSlice{std::move(*image), std::move(*nuclei), std::move(*zones),
                                    plan.thicknesses[static_cast<std::size_t>(z)],
                                    toReference[static_cast<std::size_t>(z)]};
    });
}

}  // namespace

Status runBatchTask(const BatchPlan& plan, BatchStage stage, int index) {
    const int last = stage == BatchStage::Stack ? 0 : plan.slices() - 1;
    if (index < (stage == BatchStage::Pairs ? 1 : 0) || index > last) {
        return fail(ErrorCode::OutOfRange, "{} task {}: the plan has {} slices",
                    batchStageName(stage), index, plan.slices());
    }
    if (plan.done(stage, index)) {
        return {};
    }
    switch (stage) {
        case BatchStage::Chain:
            return runChain(plan, index);
        case BatchStage::Pairs:
            return runPairs(plan, index);
        case BatchStage::Stack:
            return runStack(plan);
    }
    return {};
}

}  // namespace microvol::cli
