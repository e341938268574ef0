#pragma once

// Stack-level alignment (issue 14): every slice's transform into the stack's frame, solved from
// pairwise registrations to more than one earlier neighbour, so that one bad pair or one torn
// section does not propagate along the chain.
//
// The frame is the first slice's (slice 0 is the identity), the rule a growing stack can keep (a
// middle slice moves while it grows). SeriesRegistrar (series_registrar.h) feeds it for both the
// offline build and the daemon's live volume. Slices are added in stack order; each addition
// re-solves the last `window` slices together (least squares over point correspondences of their
// links, earlier slices held), so the cost of a new slice is bounded whatever the length of the
// stack, and a slice's transform stops changing once it has left the window.
//
// The solve, per window:
//  - each link (slice m registered to slice r < m, transform T) asks A_m p = A_r T p for a 3x3
//    grid of points p over the slice;
//  - a pull of weight `rigidity` toward each slice's nearest rigid motion (TrakEM2's
//    regularisation; re-linearised over `iterations` rounds), so that scale and skew errors of
//    the pairs do not accumulate;
//  - each link weighted by its evidence, score^4 (a pair that fits worse counts less; the pull
//    toward rigid is scaled by the slice's mean evidence), and by robust weights (Cauchy, scale
//    `robustPx`) so that a link inconsistent with the others counts less (a pair registered
//    wrongly but not flagged);
//  - links flagged needsReview are left out, unless a slice has no other; a slice with no link
//    at all is placed where its predecessor is (stacked as captured);
//  - an expert's link (provenance Manual) replaces the slice's automatic links and is weighted
//    100x in the solve; the slice is placed exactly by it over its reference's final transform;
//  - when `preserveArea` is set, each slice's area scale is brought back to 1 about its centre
//    (Fiji's shrinkage constraint): the stack cannot shrink or grow along its length.
// Deterministic: no sampling; same inputs, same transforms.

#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

struct StackLink {
    int moving = 0;         // the slice registered
    int reference = 0;      // the earlier slice it was registered to (reference < moving)
    Transform2D transform;  // maps moving into reference (register.h)
};

struct StackAlignmentParams {
    int neighbours = 2;     // earlier slices each slice is registered to (1..5)
    int window = 8;         // slices re-solved when one is added (1..64)
    double rigidity = 0.1;  // weight of the pull toward rigid, relative to a link (0..10)
    int iterations = 6;     // re-linearisation rounds (1..50)
    double robustPx = 0;    // Cauchy scale of link residuals, px; 0 = 1 % of the slice diagonal
    bool preserveArea = true;
};

Status validate(const StackAlignmentParams& params);

class StackAligner {
  public:
    // `sliceSize`: the slices' size in px (all slices are registered at this size).
    StackAligner(cv::Size sliceSize, StackAlignmentParams params);

    // Adds the next slice (index size()) with its links to earlier slices; links to other
    // indices are an error. Returns the smallest index whose transform changed (size() - 1 when
    // only the new one did).
    Result<int> add(const std::vector<StackLink>& links);

    std::size_t size() const { return toFirst_.size(); }
    // [i] maps slice i into slice 0's frame.
    const std::vector<Transform2D>& toFirst() const { return toFirst_; }
    // Whether slice i was placed from flagged links only (or none): worth an expert's look.
    bool unsupported(std::size_t i) const { return unsupported_[i]; }

  private:
    void solveWindow(int first);

    cv::Size size_;
    StackAlignmentParams params_;
    std::vector<cv::Point2d> points_;
    std::vector<Transform2D> toFirst_;  // the solved transforms (area-preserved when asked)
    std::vector<Transform2D> raw_;      // the solved transforms before the area constraint
    std::vector<std::vector<StackLink>> links_;  // [m]: the links used for slice m
    std::vector<bool> unsupported_;
};

}  // namespace microvol::pipeline
