#include "daemon/cli/offline/chain_options.h"

#include "daemon/parameters/processing_pipeline.h"

namespace microvol::cli {

void addChainOptions(CLI::App& command, ChainOptions& o) {
    addParameterOptions(command, daemon::chainFields(), o.processing, o.texts);
    command.add_option("--threshold", o.threshold,
                       "Objects are gray <= T (>= T with --invert); default: Otsu's suggestion");
    addParameterOptions(command, daemon::segmentationFields(), o.segmentation, o.segmentationTexts);
    addFormerDiskOption(command, o.segmentation);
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
        // Without a threshold the chain has no segmentation yet: Otsu's suggestion on it.
        auto suggested = pipeline::suggestSliceThreshold(
            thresholdSlice, daemon::chainParamsOf(parameters), o.segmentation.channel, 0);
        if (!suggested) {
            return tl::unexpected(suggested.error());
        }
        parameters.segmentation->threshold = *suggested;
        chain.thresholdSuggested = true;
    }
    chain.params = daemon::chainParamsOf(parameters);
    return chain;
}

}  // namespace microvol::cli
