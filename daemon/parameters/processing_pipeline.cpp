#include "daemon/parameters/processing_pipeline.h"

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
    using pipeline::TransformModel;
    pipeline::SeriesRegistrarParams params;
    params.automatic = parameters.registration != Registration::None;
    auto& registration = params.registration;
    registration.elastic = parameters.registration == Registration::Elastic;
    switch (parameters.registration) {
        case Registration::Translation:
            registration.model = TransformModel::Translation;
            break;
        case Registration::Rigid:
            registration.model = TransformModel::Rigid;
            break;
        case Registration::Similarity:
            registration.model = TransformModel::Similarity;
            break;
        case Registration::None:  // the model is not used
        case Registration::Affine:
        case Registration::Elastic:
            registration.model = TransformModel::Affine;
            break;
    }
    applyRegistrationRules(parameters, registration);
    return params;
}

}  // namespace microvol::daemon
