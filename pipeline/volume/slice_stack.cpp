#include "pipeline/volume/slice_stack.h"

#include <utility>

namespace microvol::pipeline {

Result<PlacedPlanes> placeOnCanvas(const StackSlice& slice, const StackParams& params) {
    auto warped = warpToReference(slice.image, slice.toReference, params.canvas,
                                  {params.interpolation, -1.0});
    if (!warped) {
        return tl::unexpected(warped.error());
    }
    PlacedPlanes placed{std::move(*warped), {}, {}};
    for (auto [labels, out] :
         {std::pair{&slice.nuclei, &placed.nuclei}, {&slice.zones, &placed.zones}}) {
        if (labels->empty()) {
            continue;
        }
        auto warpedLabels = warpToReference(*labels, slice.toReference, params.canvas,
                                            {Interpolation::Nearest, 0.0});
        if (!warpedLabels) {
            return tl::unexpected(warpedLabels.error());
        }
        *out = std::move(*warpedLabels);
    }
    return placed;
}

}  // namespace microvol::pipeline
