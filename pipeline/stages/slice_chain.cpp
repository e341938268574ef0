#include "pipeline/stages/slice_chain.h"

#include <fmt/format.h>

namespace microvol::pipeline {

Result<ProcessedSlice> processSlice(const cv::Mat& raw, const SliceChainParams& params,
                                    int sliceIndex, const ZoneInput* zones) {
    const auto inSlice = [sliceIndex](const Error& e) {
        return e.withContext(fmt::format("slice {}", sliceIndex));
    };
    auto filtered = median(raw, params.median);
    if (!filtered) {
        return tl::unexpected(inSlice(filtered.error()));
    }
    auto enhanced = contrast(*filtered, params.contrast);
    if (!enhanced) {
        return tl::unexpected(inSlice(enhanced.error()));
    }
    ProcessedSlice result;
    if (params.segment) {
        auto mask = segmentNuclei(*enhanced, *params.segment);
        if (!mask) {
            return tl::unexpected(inSlice(mask.error()));
        }
        result.mask = std::move(*mask);
    }
    cv::Mat base = *enhanced;
    if (zones != nullptr) {
        auto zoned = mapZones(*enhanced, zones->labels, zones->table);
        if (!zoned) {
            return tl::unexpected(inSlice(zoned.error()));
        }
        base = std::move(*zoned);
    }
    if (result.mask.empty()) {
        result.image = base;
        return result;
    }
    MergeParams merge = params.merge;
    merge.sliceIndex = sliceIndex;
    auto merged = mergeMask(base, result.mask, merge);
    if (!merged) {
        return tl::unexpected(inSlice(merged.error()));
    }
    result.image = std::move(*merged);
    return result;
}

}  // namespace microvol::pipeline
