#include "daemon/cli/offline/chain_options.h"

namespace microvol::cli {

void addChainOptions(CLI::App& command, ChainOptions& o) {
    command.add_option("--median", o.median, "Median window side, 0 = off")->capture_default_str();
    command.add_option("--contrast", o.contrast, "none|stretch|equalize|clahe")
        ->capture_default_str();
    command.add_option("--threshold", o.threshold,
                       "Objects are gray <= T (>= T with --invert); default: Otsu's suggestion");
    command.add_flag("--invert", o.invert, "Segment bright objects instead of dark ones");
    command
        .add_option("--channel", o.channel,
                    "What RGB slices are thresholded on: luma|red|green|blue|hematoxylin|dab")
        ->capture_default_str();
    command
        .add_option("--disk-diameter", o.diskDiameter,
                    "Disk for opening then closing, px; 0 = no morphology")
        ->capture_default_str();
    command.add_option("--min-size", o.minSize, "Remove components smaller than N px")
        ->capture_default_str();
    command.add_option("--mark", o.mark, "Value of segmented pixels on gray slices")
        ->capture_default_str();
}

Result<ResolvedChain> resolveChain(const ChainOptions& o, const cv::Mat& thresholdSlice) {
    auto method = pipeline::parseContrastMethod(o.contrast);
    if (!method) {
        return tl::unexpected(method.error());
    }
    auto channel = pipeline::parseGrayChannel(o.channel);
    if (!channel) {
        return tl::unexpected(channel.error());
    }
    ResolvedChain chain;
    chain.params.median.size = o.median;
    chain.params.contrast.method = *method;
    chain.params.merge.markValue = o.mark;
    pipeline::SegmentParams segment{0, o.invert, o.diskDiameter, o.minSize, *channel};
    if (o.threshold) {
        segment.threshold = *o.threshold;
    } else {
        auto suggested = pipeline::suggestSliceThreshold(thresholdSlice, chain.params, *channel, 0);
        if (!suggested) {
            return tl::unexpected(suggested.error());
        }
        segment.threshold = *suggested;
        chain.thresholdSuggested = true;
    }
    chain.params.segment = segment;
    return chain;
}

}  // namespace microvol::cli
