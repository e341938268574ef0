#include "daemon/cli/offline/chain_options.h"

#include "daemon/parameters/processing_pipeline.h"

namespace microvol::cli {

void addChainOptions(CLI::App& command, ChainOptions& o) {
    addParameterOptions(command, daemon::chainFields(), o.processing, o.texts);
    command.add_option("--threshold", o.threshold,
                       "Objects are gray <= T (>= T with --invert); default: Otsu's suggestion");
    addParameterOptions(command, daemon::segmentationFields(), o.segmentation, o.segmentationTexts);
    // The name these commands had before they took the session's (--disk).
    command.add_option("--disk-diameter", o.segmentation.diskDiameter)->group("");
}

Result<ResolvedChain> resolveChain(const ChainOptions& options, const cv::Mat& thresholdSlice) {
    ChainOptions o = options;
    if (auto ok = o.readTexts(); !ok) {
        return tl::unexpected(ok.error());
    }
    daemon::ProcessingParameters parameters = o.processing;
    parameters.segmentation = o.segmentation;
    parameters.segmentation->threshold = o.threshold;
    ResolvedChain chain;
    if (!o.threshold) {
        auto enhance = daemon::chainParamsOf(parameters);  // without a threshold: no segmentation
        auto segment = daemon::segmentParamsOf(o.segmentation);
        if (!enhance || !segment) {
            return tl::unexpected(!enhance ? enhance.error() : segment.error());
        }
        auto suggested =
            pipeline::suggestSliceThreshold(thresholdSlice, *enhance, segment->channel, 0);
        if (!suggested) {
            return tl::unexpected(suggested.error());
        }
        parameters.segmentation->threshold = *suggested;
        chain.thresholdSuggested = true;
    }
    auto params = daemon::chainParamsOf(parameters);
    if (!params) {
        return tl::unexpected(params.error());
    }
    chain.params = *params;
    return chain;
}

}  // namespace microvol::cli
