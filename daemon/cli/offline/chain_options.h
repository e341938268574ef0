#pragma once

// The 2D-chain options shared by `segment` and `process` (one definition, one set of defaults).

#include <optional>
#include <string>

#include <CLI/CLI.hpp>

#include "pipeline/core/error.h"
#include "pipeline/stages/slice_chain.h"

namespace microvol::cli {

struct ChainOptions {
    int median = 3;
    std::string contrast = "none";
    std::optional<int> threshold;  // nullopt: Otsu's suggestion on the (first) slice
    bool invert = false;
    std::string channel = "luma";
    int diskDiameter = 3;
    int minSize = 0;
    int mark = 0;
};

void addChainOptions(CLI::App& command, ChainOptions& options);

// Parameters for the chain; the threshold comes from the options or, when absent, from Otsu's
// method on `thresholdSlice` as the threshold will see it (after median and contrast).
struct ResolvedChain {
    pipeline::SliceChainParams params;
    bool thresholdSuggested = false;
};
Result<ResolvedChain> resolveChain(const ChainOptions& options, const cv::Mat& thresholdSlice);

}  // namespace microvol::cli
