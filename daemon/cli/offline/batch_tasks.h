#pragma once

// The tasks of a batch reconstruction (batch_plan.h), each what `microvol build` does for its
// part, with its result in the work directory; a task whose result is there does nothing. What a
// task holds in memory does not grow with the series: a slice (chain), a slice and the
// neighbours it is registered to (pairs), the stack solve's window of slices and one placed
// slice (stack).
//   chain N   slice N read (a whole slide at the pixel size) and through the 2D chain
//   pairs N   slice N registered to each of the slices before it that the stack solve links it
//             to (SeriesRegistrar's neighbours), from the chain's results
//   stack     every slice added in order to the series builder (the stack solve from the pairs;
//             zones with --outlines), then the volume written slice by slice into the OME-Zarr
//             store: the store `microvol build -o` writes, byte for byte

#include "daemon/cli/offline/batch_plan.h"
#include "pipeline/core/error.h"

namespace microvol::cli {

// Errors name the slice; FailedPrecondition when a task before it (chain for pairs, pairs for
// stack) has not produced its result.
Status runBatchTask(const BatchPlan& plan, BatchStage stage, int index);

}  // namespace microvol::cli
