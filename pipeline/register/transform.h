#pragma once

// The 2D transform between neighbouring sections (METHOD.md stage 4).
//
// Convention: the matrix maps a point of the MOVING image to the REFERENCE image,
//     [x_ref, y_ref]^T = [[a, b], [c, d]] [x_mov, y_mov]^T + [tx, ty]^T,
// with x to the right, y down, pixel centres at integer coordinates and the origin at the centre
// of the top-left pixel. So a moving slice whose content sits 5 px left of where it sits in the
// reference has tx = +5.
//
// Decomposition (and back, exactly): [[a, b], [c, d]] = R(rotation) * [[scale_x, 0], [0, scale_y]]
// * [[1, skew], [0, 1]], with R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]] (θ > 0 turns x toward y,
// i.e. clockwise on screen). scale_x > 0; a mirrored section has scale_y < 0.

#include <memory>
#include <string>
#include <string_view>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/displacement_field.h"

namespace microvol::pipeline {

// Degrees of freedom a registration may use.
enum class TransformModel {
    Translation,  // tx, ty
    Rigid,        // + rotation
    Similarity,   // + one isotropic scale
    Affine,       // + separate scales and skew
};

std::string_view transformModelName(TransformModel model);
// Parses "translation", "rigid", "similarity" or "affine".
Result<TransformModel> parseTransformModel(std::string_view name);

// Who made the transform: the automatic registration or an expert (manual or nudged).
enum class Provenance { Automatic, Manual };

struct TransformParams {
    double scaleX = 1.0;
    double scaleY = 1.0;
    double rotationDeg = 0.0;
    double skew = 0.0;
    double tx = 0.0;
    double ty = 0.0;
};

class Transform2D {
  public:
    Transform2D() = default;  // identity
    explicit Transform2D(const cv::Matx23d& matrix, TransformModel model = TransformModel::Affine);

    static Transform2D fromParams(const TransformParams& params,
                                  TransformModel model = TransformModel::Affine);
    static Transform2D translation(double tx, double ty);

    const cv::Matx23d& matrix() const { return matrix_; }
    cv::Matx33d homogeneous() const;
    TransformParams params() const;

    // Maps a moving-image point into the reference image.
    cv::Point2d apply(const cv::Point2d& moving) const;

    // this ∘ other: first `other`, then this (maps other's source into this one's target). When
    // either has a displacement field, the result's field is sampled on the grid of this one's
    // (or other's, when this has none; the frames' canvases are then taken to be the same size)
    // so that warping with the result equals warping with both in turn, to the grid's
    // interpolation.
    Transform2D compose(const Transform2D& other) const;
    // Fails for singular matrices (|det| < 1e-12) and for elastic transforms (a displacement
    // field has no closed-form inverse; invert affine() where the affine part is what is meant).
    Result<Transform2D> inverse() const;
    // This transform without its displacement field.
    Transform2D affine() const;

    // True when the section is turned over (det < 0): scale_y < 0 in the decomposition.
    bool mirrored() const;

    TransformModel model = TransformModel::Affine;
    Provenance provenance = Provenance::Automatic;
    double score = 0.0;        // alignment quality in [-1, 1] (normalised correlation), 0 = unknown
    bool needsReview = false;  // the automatic result is doubtful (see review)
    std::string review;        // why it needs review; empty when it does not
    // The elastic refinement after the matrix (displacement_field.h); null = affine only.
    std::shared_ptr<const DisplacementField> elastic;

  private:
    cv::Matx23d matrix_ = cv::Matx23d(1, 0, 0, 0, 1, 0);
};

// JSON form: {"model": "affine", "provenance": "automatic", "matrix": [[a, b, tx], [c, d, ty]],
// "scale_x": ..., "scale_y": ..., "rotation_deg": ..., "skew": ..., "tx": ..., "ty": ...,
// "mirrored": false, "score": ..., "needs_review": false[, "review": "why"][, "elastic": {"canvas":
// [w, h], "spacing": px, "dx": [[...row 0...], ...], "dy": [[...], ...]}]}. Parsing reads
// "matrix" (the decomposed fields and "mirrored" are derived and ignored) and "elastic", and
// validates them and the types of the other fields.
std::string toJson(const Transform2D& transform);
Result<Transform2D> transformFromJson(std::string_view json);

// Where the stack's common frame is.
struct ReferenceChoice {
    enum class Kind { First, Middle, Index } kind = Kind::Middle;
    int index = 0;  // for Kind::Index
};

// The slice index a choice names in a stack of `count` slices; OutOfRange outside 0..count-1.
Result<int> referenceIndex(const ReferenceChoice& reference, int count);

}  // namespace microvol::pipeline
