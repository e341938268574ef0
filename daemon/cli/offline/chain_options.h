#pragma once

// The 2D-chain options of `segment`, `process` and `build` (`batch` through build's): the
// session's processing fields of the chain and of its segmentation
// (daemon/parameters/processing_parameters.h — one definition, the names and defaults of
// `session create|set`), and --threshold; resolved into the pipeline's parameters as the live
// chain resolves a session's (daemon/parameters/processing_pipeline.h).

#include <optional>

#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include "daemon/cli/tables/processing_options.h"
#include "pipeline/core/error.h"
#include "pipeline/stages/slice_chain.h"

namespace microvol::cli {

// The record's chain fields (median, contrast) and segmentation; `build` binds its registration
// options to the record too.
struct ChainOptions : ProcessingRecordOptions {
    std::optional<int> threshold;  // nullopt: Otsu's suggestion on the (first) slice
};

void addChainOptions(CLI::App& command, ChainOptions& options);

// Parameters for the chain, always with the segmentation; the threshold comes from the options
// or, when absent, from Otsu's method on `thresholdSlice` as the threshold will see it
// (pipeline::suggestSliceThreshold).
struct ResolvedChain {
    pipeline::SliceChainParams params;
    bool thresholdSuggested = false;
};
Result<ResolvedChain> resolveChain(const ChainOptions& options, const cv::Mat& thresholdSlice);

}  // namespace microvol::cli
