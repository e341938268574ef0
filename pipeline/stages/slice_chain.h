#pragma once

// The whole 2D chain for one slice, in the paper's order: median -> contrast -> nuclei
// segmentation (on the enhanced slice) -> optional tissue zones -> merge of the mask into the
// (zoned) slice. A pure function of (slice, parameters), like the stages it composes; the daemon's
// workers run it, one slice per call, on their own threads.

#include <optional>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/stages/contrast.h"
#include "pipeline/stages/median.h"
#include "pipeline/stages/merge.h"
#include "pipeline/stages/segment.h"
#include "pipeline/stages/zones.h"

namespace microvol::pipeline {

struct ZoneInput {
    cv::Mat labels;  // label image of the slice (see mapZones)
    ZoneTable table;
};

struct SliceChainParams {
    MedianParams median;
    ContrastParams contrast;
    std::optional<SegmentParams> segment;  // nullopt: no nuclei segmentation
    MergeParams merge;                     // its sliceIndex is overwritten by the call's
};

struct ProcessedSlice {
    cv::Mat image;  // processed slice with nuclei merged (gray when zones were applied)
    cv::Mat mask;   // 0/255 nuclei mask; empty without segmentation
};

// Errors carry the slice index: "slice 4: segment: threshold must be within 0..255 ...".
Result<ProcessedSlice> processSlice(const cv::Mat& raw, const SliceChainParams& params,
                                    int sliceIndex, const ZoneInput* zones = nullptr);

// The same chain in two halves, for a caller that finishes one slice more than once (the
// daemon maps zones only after registering the slice without them): prepareSlice runs median,
// contrast and the segmentation, finishSlice the zones and the merge. processSlice(raw, p, i, z)
// equals finishSlice(*prepareSlice(raw, p, i), p, i, z).
struct PreparedSlice {
    cv::Mat enhanced;  // after median and contrast
    cv::Mat mask;      // 0/255 nuclei mask; empty without segmentation
};
Result<PreparedSlice> prepareSlice(const cv::Mat& raw, const SliceChainParams& params,
                                   int sliceIndex);
Result<ProcessedSlice> finishSlice(const PreparedSlice& prepared, const SliceChainParams& params,
                                   int sliceIndex, const ZoneInput* zones = nullptr);

// Otsu's threshold (suggestThreshold) on `channel` of `raw` as the chain's segmentation sees it:
// after its median and contrast, whatever `params.segment` says. The one suggestion of the
// offline commands, the live chain and the daemon's segmentation preview.
Result<int> suggestSliceThreshold(const cv::Mat& raw, const SliceChainParams& params,
                                  GrayChannel channel, int sliceIndex);

}  // namespace microvol::pipeline
