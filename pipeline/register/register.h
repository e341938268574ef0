#pragma once

// Automatic registration of a moving section to its reference (METHOD.md stage 4), coarse to fine:
//  1. both slices become "tissue signal" images (1 − gray: tissue bright, glass dark) at a working
//     resolution, with tissue masks from Otsu's threshold;
//  2. without an initial transform, a global search over rotation (tissue centroids aligned)
//     scored by normalised cross-correlation at a coarse level finds the basin;
//  3. ECC (OpenCV's enhanced correlation coefficient, invariant to brightness and contrast
//     differences between stains) refines the model level by level on a pyramid, masked to the
//     moving slice's tissue;
//  4. the result is scored (normalised correlation over the tissue of both slices) and flagged
//     needsReview when the score is below the acceptance threshold.
// Deterministic: no random sampling; the same inputs give the same transform on any thread count.

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

struct RegistrationParams {
    TransformModel model = TransformModel::Affine;
    int workingSide = 384;        // longest side of the finest pyramid level, px (64..4096)
    int pyramidLevels = 3;        // ECC levels, each half the size of the next (1..6)
    double maxRotationDeg = 180;  // global search range, ± degrees (0 = no search)
    double rotationStepDeg = 3;   // global search step (> 0)
    int iterations = 60;          // ECC iterations per level (1..1000)
    double acceptScore = 0.6;     // below: needsReview
};

Status validate(const RegistrationParams& params);

// Registers `moving` to `reference` (any pipeline image types, sizes may differ). `initial`, when
// given, replaces the global search (e.g. the expert's rough alignment or the previous slice's
// result). The transform maps moving -> reference in full-resolution pixels; provenance Automatic.
Result<Transform2D> registerSlices(const cv::Mat& reference, const cv::Mat& moving,
                                   const RegistrationParams& params = {},
                                   const Transform2D* initial = nullptr);

// The score registerSlices reports, for any transform (an expert's included).
Result<double> alignmentScore(const cv::Mat& reference, const cv::Mat& moving,
                              const Transform2D& transform, int workingSide = 384);

// Registers a series: each slice to the one before it (the previous result seeds nothing: every
// pair gets its own global search), then composes the pairwise transforms to `reference`.
// Returns one transform per slice into the reference slice's frame; pairwise scores and review
// flags are carried by the transforms of the moving slices (index 0 of the pairs is the reference
// itself, always identity).
struct SeriesRegistration {
    std::vector<Transform2D> toPrevious;   // [i] maps slice i into slice i - 1; [0] identity
    std::vector<Transform2D> toReference;  // [i] maps slice i into the reference slice
};
Result<SeriesRegistration> registerSeries(const std::vector<cv::Mat>& slices,
                                          const RegistrationParams& params,
                                          const ReferenceChoice& reference);

// Expert correction: increments to the decomposed parameters (transform.h), all 0 by default.
struct TransformNudge {
    double scaleX = 0.0;
    double scaleY = 0.0;
    double rotationDeg = 0.0;
    double skew = 0.0;
    double tx = 0.0;  // reference px
    double ty = 0.0;
};

// Applies the increments and marks the result Manual (model Affine, as any parameter may move).
// Re-score it with alignmentScore.
Transform2D nudge(const Transform2D& transform, const TransformNudge& increments);

}  // namespace microvol::pipeline
