#include "daemon/parameters/processing_pipeline.h"

#include <cassert>

namespace microvol::daemon {

pipeline::SliceChainParams chainParamsOf(const ProcessingParameters& parameters) {
    pipeline::SliceChainParams params;
    params.median.size = parameters.medianSize;
    params.contrast.method = parameters.contrast;
    params.segment.reset();
    if (const auto& g = parameters.segmentation; g && g->threshold) {
        params.segment = segmentParamsOf(*g);
        params.merge.markValue = g->markValue;
    }
    return params;
}

pipeline::SegmentParams segmentParamsOf(const SegmentationParameters& g) {
    pipeline::SegmentParams segment;
    segment.threshold = g.threshold.value_or(0);
    segment.invert = g.invert;
    segment.diskDiameter = g.diskDiameter;
    segment.minSize = g.minSize;
    segment.channel = g.channel;
    return segment;
}

void applyRegistrationRules(const ProcessingParameters& parameters,
                            pipeline::RegistrationParams& params) {
    params.bounds = parameters.bounds;
    params.considerMirror = parameters.considerMirror;
    params.acceptScore = parameters.acceptScore;
}

pipeline::SeriesRegistrarParams registrarParamsOf(const ProcessingParameters& parameters) {
    pipeline::SeriesRegistrarParams params;
    params.automatic = parameters.registration != Registration::None;
    if (params.automatic) {
        // The session's names are the registrar's model names: one rule for what each means
        // ("elastic": affine, then refined). A name from the enum cannot be refused.
        [[maybe_unused]] const Status named = pipeline::applyModelName(
            registrationName(parameters.registration), params.registration);
        assert(named);
    }
    applyRegistrationRules(parameters, params.registration);
    return params;
}

}  // namespace microvol::daemon
