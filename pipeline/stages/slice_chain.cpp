#include "pipeline/stages/slice_chain.h"

#include <fmt/format.h>

namespace microvol::pipeline {

namespace {

Error inSlice(const Error& e, int sliceIndex) {
    return e.withContext(fmt::format("slice {}", sliceIndex));
}

}  // namespace

Result<PreparedSlice> prepareSlice(const cv::Mat& raw, const SliceChainParams& params,
                                   int sliceIndex) {
    auto filtered = median(raw, params.median);
    if (!filtered) {
        return tl::unexpected(inSlice(filtered.error(), sliceIndex));
    }
    auto enhanced = contrast(*filtered, params.contrast);
    if (!enhanced) {
        return tl::unexpected(inSlice(enhanced.error(), sliceIndex));
    }
    PreparedSlice prepared{std::move(*enhanced), {}};
    if (params.segment) {
        auto mask = segmentNuclei(prepared.enhanced, *params.segment);
        if (!mask) {
            return tl::unexpected(inSlice(mask.error(), sliceIndex));
        }
        prepared.mask = std::move(*mask);
    }
    return prepared;
}

Result<int> suggestSliceThreshold(const cv::Mat& raw, const SliceChainParams& params,
                                  GrayChannel channel, int sliceIndex) {
    SliceChainParams enhance = params;
    enhance.segment.reset();
    auto prepared = prepareSlice(raw, enhance, sliceIndex);
    if (!prepared) {
        return tl::unexpected(prepared.error());
    }
    auto threshold = suggestThreshold(prepared->enhanced, channel);
    if (!threshold) {
        return tl::unexpected(inSlice(threshold.error(), sliceIndex));
    }
    return threshold;
}

Result<ProcessedSlice> finishSlice(const PreparedSlice& prepared, const SliceChainParams& params,
                                   int sliceIndex, const ZoneInput* zones) {
    ProcessedSlice result;
    result.mask = prepared.mask;
    cv::Mat base = prepared.enhanced;
    if (zones != nullptr) {
        auto zoned = mapZones(prepared.enhanced, zones->labels, zones->table);
        if (!zoned) {
            return tl::unexpected(inSlice(zoned.error(), sliceIndex));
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
        return tl::unexpected(inSlice(merged.error(), sliceIndex));
    }
    result.image = std::move(*merged);
    return result;
}

Result<ProcessedSlice> processSlice(const cv::Mat& raw, const SliceChainParams& params,
                                    int sliceIndex, const ZoneInput* zones) {
    auto prepared = prepareSlice(raw, params, sliceIndex);
    if (!prepared) {
        return tl::unexpected(prepared.error());
    }
    return finishSlice(*prepared, params, sliceIndex, zones);
}

}  // namespace microvol::pipeline
