#pragma once

// A session's processing record (processing_parameters.h) as the pipeline's parameters: the one
// resolution that the live chain, the daemon's previews and the offline commands (`segment`,
// `process`, `register`, `build`, `batch`) share, so that a parameter means the same wherever it
// is given. The record is typed (its names were parsed when it was made), so this cannot fail.

#include "daemon/parameters/processing_parameters.h"
#include "pipeline/register/series_registrar.h"
#include "pipeline/stages/slice_chain.h"

namespace microvol::daemon {

// The 2D chain: median and contrast, and the segmentation and merge once the record has a
// threshold (an unset one is Otsu's suggestion, made by the caller: suggestSliceThreshold).
pipeline::SliceChainParams chainParamsOf(const ProcessingParameters& parameters);
// The segmentation as the pipeline's stage takes it (threshold 0 when unset).
pipeline::SegmentParams segmentParamsOf(const SegmentationParameters& segmentation);
// The registration rules (plausibility bounds, the mirror test, the acceptance score) into
// `params`, its other fields as they are.
void applyRegistrationRules(const ProcessingParameters& parameters,
                            pipeline::RegistrationParams& params);
// How a series is registered and stacked: the model ("none": stacked as captured, except slices
// an expert placed), the rules, and the stack solve's defaults.
pipeline::SeriesRegistrarParams registrarParamsOf(const ProcessingParameters& parameters);

}  // namespace microvol::daemon
