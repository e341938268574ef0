#pragma once

// Automatic registration of a moving section to its reference (METHOD.md stage 4), coarse to fine:
//  1. both slices become "tissue signal" images (1 − gray, clipped to its 0.5..99.5 % percentiles:
//     tissue bright, glass dark, printed marks and dust do not dominate) at a working resolution,
//     with tissue masks from Otsu's threshold;
//  2. without an initial transform, a global search over rotation — upright and, when allowed,
//     mirrored (a section turned over when it was mounted) — at the coarsest level: each angle
//     rotates the moving tissue centroid onto the reference centroid, phase correlation adds the
//     residual shift, the smoothed signals' normalised correlation scores it. The best few
//     distinct candidates are each refined rigidly by ECC at that level and the one ECC
//     correlates best wins; a mirrored or more-than-90°-turned candidate must beat the best
//     upright one by `turnMargin` (content must support a flip; stains alone never do);
//  3. ECC (OpenCV's enhanced correlation coefficient, invariant to brightness and contrast
//     differences between stains) refines the requested model level by level; a fit outside the
//     plausibility bounds is replaced by the next simpler model fitted from the same start
//     (affine -> similarity -> rigid); a plausible fit's projections onto the simpler models (and
//     the identity) compete, and the simplest within `modelGain` of its score (and with at most
//     twice its misfit, 1 − score, when that is not within 0.001) is kept, so extra
//     parameters stay only when they pay;
//  4. the result is scored (normalised correlation over the tissue of both slices) and flagged
//     needsReview, with the reason, when the score is below the acceptance threshold, ECC did not
//     converge, or the model kept is still implausible;
//  5. with `elastic`, the affine result is refined by a displacement field (elastic.h); the flags
//     stay those of the affine fit (a field can make a wrong fit look better, never right).
// Deterministic: no random sampling; the same inputs give the same transform on any thread count.
// Measured on the ANHIR lung-lesion-3 pairs (all 20 ordered pairs of 5 stains): bench/README.md.

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/elastic.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

// What a pairwise fit may do to a section (cutting and mounting compress and stretch a section
// by a few per cent, never by a fifth). Scales are the decomposition's (transform.h), mirror sign
// removed.
struct PlausibilityBounds {
    double minScale = 0.8;        // each axis scale >= this (0 < minScale <= 1)
    double maxScale = 1.25;       // each axis scale <= this (>= 1)
    double maxAnisotropy = 1.15;  // max(sx, sy) / min(sx, sy) <= this (>= 1)
    double maxSkew = 0.15;        // |skew| <= this (>= 0)

    bool operator==(const PlausibilityBounds&) const = default;
};

// Empty when `transform` is within `bounds`; otherwise why not ("scale_y 0.45 is outside
// 0.8..1.25").
std::string implausibility(const Transform2D& transform, const PlausibilityBounds& bounds);
Status validate(const PlausibilityBounds& bounds);

struct RegistrationParams {
    TransformModel model = TransformModel::Affine;  // the most the fit may use
    int workingSide = 384;        // longest side of the finest pyramid level, px (64..4096)
    int pyramidLevels = 3;        // ECC levels, each half the size of the next (1..6)
    double maxRotationDeg = 180;  // global search range, ± degrees (0 = no search)
    double rotationStepDeg = 5;   // global search step (> 0)
    bool considerMirror = true;   // the global search also tries the section turned over
    int hypotheses = 4;           // distinct search candidates refined before choosing (1..16)
    double turnMargin = 0.05;     // ECC correlation a mirrored / > 90° turned fit needs over the
                                  // best upright one (0..1)
    double modelGain = 0.005;     // score gain that keeps a model's extra parameters (0..1)
    int iterations = 60;          // ECC iterations per level (1..1000)
    double acceptScore = 0.6;     // below: needsReview
    PlausibilityBounds bounds;    // beyond: a simpler model, then needsReview
    // After the affine, an elastic refinement (elastic.h; `--model elastic`): the transform then
    // carries a displacement field when it pays.
    bool elastic = false;
    ElasticParams elasticParams;
};

Status validate(const RegistrationParams& params);

// Sets `model` and `elastic` from a model name: "translation", "rigid", "similarity", "affine" (the
// most the fit may use) or "elastic" (affine, then the elastic refinement). Unknown names fail,
// listing the valid ones.
Status applyModelName(std::string_view name, RegistrationParams& params);

// Registers `moving` to `reference` (any pipeline image types, sizes may differ). `initial`, when
// given, replaces the global search (e.g. the expert's rough alignment or the previous slice's
// result). The transform maps moving -> reference in full-resolution pixels; provenance Automatic.
Result<Transform2D> registerSlices(const cv::Mat& reference, const cv::Mat& moving,
                                   const RegistrationParams& params = {},
                                   const Transform2D* initial = nullptr);

// The score registerSlices reports, for any transform (an expert's included).
Result<double> alignmentScore(const cv::Mat& reference, const cv::Mat& moving,
                              const Transform2D& transform, int workingSide = 384);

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
