// microvol segment IN -o OUT: the 2D chain on one image file (median, contrast, nuclei
// segmentation, merge), with optional mask and preview outputs. Prints a one-line JSON summary.

#include <memory>
#include <string>

#include <fmt/core.h>
#include <opencv2/imgproc.hpp>

#include "daemon/cli/common/commands.h"
#include "daemon/cli/common/report.h"
#include "daemon/cli/offline/chain_options.h"
#include "pipeline/io/image_file.h"
#include "pipeline/io/section_file.h"

namespace microvol::cli {

namespace {

struct SegmentOptions {
    std::string input;
    std::string output;
    ChainOptions chain;
    int sliceIndex = 0;
    std::string maskOut;
    std::string previewOut;
};

int runSegment(const SegmentOptions& o) {
    constexpr std::string_view kName = "segment";
    auto section = pipeline::readSection(o.input);  // a whole slide: its finest level that fits
    if (!section) {
        return reportError(kName, section.error());
    }
    const cv::Mat& raw = section->image;
    auto chain = resolveChain(o.chain, raw);
    if (!chain) {
        return reportError(kName, chain.error());
    }
    auto processed = pipeline::processSlice(raw, chain->params, o.sliceIndex);
    if (!processed) {
        return reportError(kName, processed.error());
    }
    if (auto ok = pipeline::writeImage(o.output, processed->image); !ok) {
        return reportError(kName, ok.error());
    }
    if (!o.maskOut.empty()) {
        if (auto ok = pipeline::writeImage(o.maskOut, processed->mask); !ok) {
            return reportError(kName, ok.error());
        }
    }
    if (!o.previewOut.empty()) {
        auto preview = pipeline::segmentationPreview(raw, processed->mask, {});
        if (!preview) {
            return reportError(kName, preview.error());
        }
        if (auto ok = pipeline::writeImage(o.previewOut, *preview); !ok) {
            return reportError(kName, ok.error());
        }
    }
    cv::Mat labels;
    const int objects = cv::connectedComponents(processed->mask, labels, 8, CV_32S) - 1;
    fmt::print(
        "{{\"threshold\": {}, \"threshold_source\": \"{}\", \"objects\": {}, "
        "\"object_pixels\": {}}}\n",
        chain->params.segment->threshold, chain->thresholdSuggested ? "otsu" : "given", objects,
        cv::countNonZero(processed->mask));
    return kExitOk;
}

}  // namespace

Command addSegmentCommand(CLI::App& app) {
    auto options = std::make_shared<SegmentOptions>();
    CLI::App* sub = app.add_subcommand(
        "segment", "Segment nuclei in one slice image and merge the mask into it");
    sub->add_option("IN", options->input, "Input image (8/16-bit gray or RGB TIFF/PNG/JPEG)")
        ->required();
    sub->add_option("-o,--output", options->output, "Merged output image")
        ->check(outputPath())
        ->required();
    addChainOptions(*sub, options->chain);
    sub->add_option("--mask-out", options->maskOut, "Also write the 0/255 mask here")
        ->check(outputPath());
    sub->add_option("--preview-out", options->previewOut,
                    "Also write the mask overlaid on the slice here")
        ->check(outputPath());
    sub->add_option("--slice-index", options->sliceIndex,
                    "Slice index (RGB marks: red on odd, yellow on even)")
        ->capture_default_str();
    return Command{sub, [options] { return runSegment(*options); }};
}

}  // namespace microvol::cli
