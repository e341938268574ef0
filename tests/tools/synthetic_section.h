#pragma once

// Synthetic stained sections with known ground truth, for tests and benchmarks: light tissue on
// brighter glass, dark elliptical nuclei (the ground-truth mask), and the artifacts real sections
// carry — sensor noise, uneven illumination, a tissue fold (a darker double layer) and a microtome
// blade line (a thin dark streak). Deterministic: the same options give the same pixels.

#include <cstdint>

#include <opencv2/core.hpp>

#include "pipeline/core/pixel_format.h"

namespace microvol::testing {

struct SyntheticOptions {
    int width = 512;
    int height = 512;
    PixelFormat format = PixelFormat::Mono8;
    std::uint64_t seed = 1;
    int nucleusCount = 80;
    double minRadius = 5.0;  // px, semi-axes of the nuclei
    double maxRadius = 9.0;
    // Intensities as fractions of the full scale, before illumination and noise.
    double glassLevel = 0.95;
    double tissueLevel = 0.78;
    double nucleusLevel = 0.25;
    double noiseSigma = 0.03;             // Gaussian, fraction of full scale
    double illuminationAmplitude = 0.15;  // multiplicative left-to-right gradient, +- this
    bool fold = true;
    bool bladeLine = true;
};

struct SyntheticSection {
    cv::Mat image;         // the pipeline image type for options.format
    cv::Mat nucleiMask;    // CV_8UC1, 255 = nucleus (ground truth)
    cv::Mat tissueMask;    // CV_8UC1, 255 = tissue (including nuclei), 0 = glass
    cv::Mat artifactMask;  // CV_8UC1, 255 = fold or blade line
};

// A threshold that separates nuclei from tissue for these options, in the image's scale:
// halfway between the tissue and nucleus levels.
int separatingThreshold(const SyntheticOptions& options);

SyntheticSection makeSyntheticSection(const SyntheticOptions& options);

}  // namespace microvol::testing
