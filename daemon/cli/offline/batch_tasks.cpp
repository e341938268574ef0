#include "daemon/cli/offline/batch_tasks.h"

#include <optional>
#include <vector>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include "daemon/cli/common/input_file.h"
#include "pipeline/export/ome_zarr.h"
#include "pipeline/io/atomic_file.h"
#include "pipeline/io/image.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"
#include "pipeline/register/series_registrar.h"
#include "pipeline/volume/slice_stack.h"

namespace microvol::cli {

namespace {

using Links = std::vector<std::optional<pipeline::Transform2D>>;

// A result of an earlier task, or FailedPrecondition naming the task.
Result<cv::Mat> processedSlice(const BatchPlan& plan, int index) {
    if (!plan.done(BatchStage::Chain, index)) {
        return fail(ErrorCode::FailedPrecondition, "slice {}: its chain task has not run (no {})",
                    index, plan.processedPath(index).string());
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
    // The mask first: the processed slice is what says the task is done.
    if (plan.options.segment) {
        if (auto ok = pipeline::writeImage(plan.nucleiPath(index), slice->mask); !ok) {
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
    std::vector<pipeline::Transform2D> toReference(static_cast<std::size_t>(n));
    if (plan.registers()) {
        auto params = buildRegistration(plan.options);
        if (!params) {
            return tl::unexpected(params.error());
        }
        auto series = pipeline::registerSeries(
            n, [&](int i) { return processedSlice(plan, i); },
            [&](int i) { return knownLinks(plan, i); }, *params, *reference);
        if (!series) {
            return tl::unexpected(series.error());
        }
        toReference = std::move(series->toReference);
    }
    auto first = processedSlice(plan, *r);
    if (!first) {
        return tl::unexpected(first.error());
    }
    const pipeline::StackParams stack{first->size(), plan.options.pixelSize};
    pipeline::ZarrVolumeShape shape{first->cols,
                                    first->rows,
                                    first->type() == CV_16UC1 ? 16 : 8,
                                    plan.options.pixelSize,
                                    plan.options.pixelSize,
                                    n,
                                    {}};
    if (plan.options.segment) {
        shape.labels.push_back(pipeline::LabelChannel::Nuclei);
    }
    const int type = first->type();
    return pipeline::writeOmeZarr(
        plan.output(), shape, [&](int z) -> Result<pipeline::ZarrSection> {
            auto image = processedSlice(plan, z);
            if (!image) {
                return tl::unexpected(image.error());
            }
            if (image->type() != type) {
                return fail(ErrorCode::InvalidArgument,
                            "slice {}: pixel format differs from slice {} (one series, one format)",
                            z, *r);
            }
            cv::Mat nuclei;
            if (plan.options.segment) {
                auto mask = pipeline::readImage(plan.nucleiPath(z));
                if (!mask) {
                    return tl::unexpected(mask.error());
                }
                nuclei = std::move(*mask);
            }
            const double thickness = plan.thicknesses[static_cast<std::size_t>(z)];
            auto placed = pipeline::placeOnCanvas(
                {*image, nuclei, {}, thickness, toReference[static_cast<std::size_t>(z)]}, stack);
            if (!placed) {
                return tl::unexpected(placed.error().withContext(fmt::format("slice {}", z)));
            }
            pipeline::ZarrSection section{pipeline::grayOf(placed->image), thickness, {}};
            section.labels[static_cast<std::size_t>(pipeline::LabelChannel::Nuclei)] =
                placed->nuclei;
            return section;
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
