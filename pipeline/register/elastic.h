#pragma once

// Elastic refinement after the affine registration (issue 14): sections stretch, fold and tear
// when they are cut and mounted, so after the best affine fit the structures of neighbouring
// sections are still a few pixels apart, differently in different places. The refinement
// estimates a smooth displacement field (displacement_field.h) that closes that gap:
//  1. both slices become tissue signals (tissue_signal.h) at a working resolution of about
//     `workingPixels`, the moving one warped onto the reference by the affine;
//  2. each signal is normalised locally (minus its local mean, over its local deviation): two
//     stains of one structure then look alike, as dense optical flow needs;
//  3. Farnebäck's dense optical flow (OpenCV) between the two, coarse to fine;
//  4. the flow is regularised by a Gaussian of `smoothing` working px weighted by the tissue of
//     both slices (glass carries no evidence, so tissue's flow fills it) and sampled on a grid of
//     `gridSpacing` working px, each node limited to `maxDisplacement` of the canvas diagonal;
//  5. the field is kept only when it raises the alignment score (registerSlices' normalised
//     correlation over tissue) by `minGain`: elastic parameters, too, stay only when they pay.
// Deterministic: every step is a fixed computation per pixel; the same inputs give the same field
// bytes on any thread count. Measured on the ANHIR pairs: bench/README.md.

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

struct ElasticParams {
    int workingPixels = 300'000;  // area of the working resolution, px (16,384..4,194,304)
    double smoothing = 6.0;       // σ of the field's regularisation, working px (1..64)
    int gridSpacing = 8;          // working px between stored nodes (1..64)
    double maxDisplacement =
        0.04;                // most a node may move, fraction of the canvas diagonal (0..0.5]
    double minGain = 0.005;  // score gain that keeps the field (0..1)
};

Status validate(const ElasticParams& params);

// Refines `affine` (moving -> reference, any matrix; its own field, if any, is replaced) with a
// displacement field on the reference canvas (reference.size()). Returns `affine` with the field
// and the score it reaches, or `affine` unchanged (no field) when the field does not pay; the
// review flags are kept. Images: any pipeline types, sizes may differ.
Result<Transform2D> refineElastic(const cv::Mat& reference, const cv::Mat& moving,
                                  const Transform2D& affine, const ElasticParams& params = {});

}  // namespace microvol::pipeline
