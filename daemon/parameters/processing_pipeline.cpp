#include "daemon/parameters/processing_pipeline.h"

#include "pipeline/stages/contrast.h"
#include "pipeline/stages/stain.h"

namespace microvol::daemon {

Result<pipeline::SliceChainParams> chainParamsOf(const ProcessingParameters& parameters) {
    auto contrast = pipeline::parseContrastMethod(parameters.contrast);
    if (!contrast) {
        return tl::unexpected(contrast.error());
    }
    pipeline::SliceChainParams params;
    params.median.size = parameters.medianSize;
    params.contrast.method = *contrast;
    params.segment.reset();
    if (const auto& g = parameters.segmentation; g && g->threshold) {
        auto segment = segmentParamsOf(*g);
        if (!segment) {
            return tl::unexpected(segment.error());
        }
        params.segment = *segment;
        params.merge.markValue = g->markValue;
    }
    return params;
}

Result<pipeline::SegmentParams> segmentParamsOf(const SegmentationParameters& g) {
    auto channel = pipeline::parseGrayChannel(g.channel);
    if (!channel) {
        return tl::unexpected(channel.error());
    }
    pipeline::SegmentParams segment;
    segment.threshold = g.threshold.value_or(0);
    segment.invert = g.invert;
    segment.diskDiameter = g.diskDiameter;
    segment.minSize = g.minSize;
    segment.channel = *channel;
    return segment;
}

void applyRegistrationRules(const ProcessingParameters& parameters,
                            pipeline::RegistrationParams& params) {
    params.bounds = parameters.bounds;
    params.considerMirror = parameters.considerMirror;
    params.acceptScore = parameters.acceptScore;
}

Result<pipeline::SeriesRegistrarParams> registrarParamsOf(const ProcessingParameters& parameters) {
    pipeline::SeriesRegistrarParams params;
    params.automatic = parameters.registration != "none";
    if (params.automatic) {
        if (auto ok = pipeline::applyModelName(parameters.registration, params.registration); !ok) {
            return tl::unexpected(ok.error());
        }
    }
    applyRegistrationRules(parameters, params.registration);
    return params;
}

}  // namespace microvol::daemon
