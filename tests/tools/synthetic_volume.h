#pragma once

// A synthetic section stack for renderer benchmarks and demos: a textured tissue ellipsoid on
// glass with dark spherical nuclei, sampled like a microscope series (fine pixels, thick slices).
// Deterministic.

#include <cstdint>

#include "pipeline/volume/volume.h"

namespace microvol::testing {

struct SyntheticVolumeOptions {
    int width = 640;
    int height = 480;
    int depth = 44;
    double pixelSizeUm = 0.5;
    double thicknessUm = 3.0;
    int nuclei = 300;
    std::uint64_t seed = 1;
};

pipeline::Volume makeSyntheticVolume(const SyntheticVolumeOptions& options);

}  // namespace microvol::testing
