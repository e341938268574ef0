#pragma once

// Register-and-stack, one slice at a time (issue 14): the one implementation the offline build
// (registerSeries below, `microvol build`) and the daemon's live volume (SessionProcessor) share.
//
// Each added slice is registered to up to `stack.neighbours` slices before it (registerSlices,
// every pair with its own global search) and the stack is re-solved (StackAligner: the last
// `stack.window` slices together, in the first slice's frame). The cost of a slice is bounded
// whatever the length of the stack: `neighbours` registrations and one window solve; only the
// images of the window are kept (a caller re-warps the moved slices from them).
//
// The frame is the first slice's and stays so: a growing stack cannot use its middle slice (it
// moves while the stack grows), and the area constraint of the solve keeps the first slice's
// scale for the whole stack. A slice's transform changes only while it is within the window of
// the newest slice; `add` says from which slice on they changed, so a caller that has warped the
// earlier ones re-warps only those.
//
// Elastic (registration.elastic): after the solve, each moved slice i is refined onto slice i − 1
// (refineElastic, starting from the solved affine relation between the two) and placed by
// slice i − 1's affine transform and that field. A field joins a slice to its neighbour's affine
// placement, not to the neighbour's own deformed image, so fields never accumulate along the
// stack (no drift of the volume's shape); the price is that two neighbours' fields are not made
// consistent with each other. A slice an expert placed is refined by nothing but the expert's
// own field, if the approved transform has one; a field is reused while the affine relation it
// refines moves < 0.25 px.

#include <deque>
#include <functional>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "pipeline/core/error.h"
#include "pipeline/core/progress.h"
#include "pipeline/register/register.h"
#include "pipeline/register/stack_alignment.h"
#include "pipeline/register/transform.h"

namespace microvol::pipeline {

struct SeriesRegistrarParams {
    // false: nothing is registered automatically; slices are stacked as captured except where an
    // expert placed them (the session's registration "none").
    bool automatic = true;
    RegistrationParams registration;
    StackAlignmentParams stack;
};

Status validate(const SeriesRegistrarParams& params);

class SeriesRegistrar {
  public:
    explicit SeriesRegistrar(SeriesRegistrarParams params);

    // What one slice brought.
    struct Added {
        int firstChanged = 0;  // the smallest slice whose transform (toFirst) changed
        // The registrations made or reused for it, nearest neighbour first: [k - 1] joins it to
        // slice size() - 1 - k. Cache them to re-solve without registering again (`known`).
        std::vector<StackLink> links;
        // Elastic only: the slice's transform into the previous slice as the stack places it (the
        // solved affine relation and its field), when a field paid.
        std::optional<Transform2D> elasticToPrevious;
    };

    // Whether `image` can be the next slice: not empty, and of the first slice's size and type
    // (else an error naming both; no slice index, the caller names the slice).
    Status accepts(const cv::Mat& image) const;

    // Adds the next slice (index size()): `image` is its processed image (accepts(), else the
    // error with "slice N"). `expertToPrevious`: an expert's transform into
    // the previous slice (provenance Manual); it replaces the automatic registrations. `known`:
    // registrations computed before for the same images and parameters, [k - 1] to the k-th slice
    // back (empty entries are registered). On error nothing changes.
    Result<Added> add(const cv::Mat& image,
                      const std::optional<Transform2D>& expertToPrevious = std::nullopt,
                      const std::vector<std::optional<Transform2D>>& known = {});

    // Adds the next slice without its image, for a caller that holds the slice's placement
    // already (a restart's placed planes kept on disk): of `size` and `type` (as accepts()
    // checks an image), every registration it needs given — the expert's, or all of `known` —
    // and the registration not elastic (fields are refined from images), else InvalidArgument.
    // The transforms are add()'s for the same slices. The window then lacks its image:
    // registering a later slice against it, or re-placing it elastically, needs restoreImage().
    Result<Added> addWithoutImage(cv::Size size, int type,
                                  const std::optional<Transform2D>& expertToPrevious,
                                  const std::vector<std::optional<Transform2D>>& known);
    // Whether slice i's image is held (i within the window: i >= size() - the images kept).
    bool holdsImage(std::size_t i) const;
    // Gives back slice i's image (within the window) where it was added without one; an image
    // of another size or type than the stack's is InvalidArgument.
    Status restoreImage(std::size_t i, const cv::Mat& image);

    std::size_t size() const { return placed_.size(); }
    // [i] maps slice i into slice 0's frame, with its displacement field when elastic (review
    // flags: StackAligner::unsupported).
    const std::vector<Transform2D>& toFirst() const { return placed_; }
    // The image added as slice i, for i within the window (the slices add() may move:
    // i >= Added::firstChanged).
    const cv::Mat& image(std::size_t i) const;

  private:
    // `image` empty: added without it (addWithoutImage), of `size` and `type`.
    Result<Added> append(const cv::Mat& image, cv::Size size, int type,
                         const std::optional<Transform2D>& expertToPrevious,
                         const std::vector<std::optional<Transform2D>>& known);
    Status accepts(cv::Size size, int type) const;
    // Re-places slices first..size()-1 from the solve, refining them when elastic.
    Status place(std::size_t first);

    SeriesRegistrarParams params_;
    std::optional<StackAligner> aligner_;  // made with the first slice's size
    // The last max(neighbours, window + 1) images, newest last (empty: added without it).
    std::deque<cv::Mat> recent_;
    cv::Size firstSize_;  // every slice's size and type: the first slice's
    int firstType_ = -1;
    std::vector<Transform2D> placed_;                  // toFirst()
    std::vector<std::optional<Transform2D>> expert_;   // [i]: the expert's transform of slice i
    std::vector<std::optional<Transform2D>> refined_;  // [i]: its last elastic refinement
};

// The slice's relation to the previous as the stack places it (what a build reports as
// `to_previous` and the blink comparator shows): the pairwise registration, or with elastic the
// stack's relation and its field (Added::elasticToPrevious), with the pairwise registration's
// score and review; identity for the first slice.
Transform2D toPreviousOf(const SeriesRegistrar::Added& added);

// `toFirst` re-expressed in slice `reference`'s frame (a change of frame only: the alignment is
// the same for any choice), each keeping its review flags and provenance. Errors: a reference
// transform that cannot be inverted.
Result<std::vector<Transform2D>> inFrameOf(const std::vector<Transform2D>& toFirst,
                                           std::size_t reference);
// The same for slice `slice` alone.
Result<Transform2D> inFrameOf(const std::vector<Transform2D>& toFirst, std::size_t reference,
                              std::size_t slice);

// Registers a whole series with a SeriesRegistrar, then expresses the transforms in the frame of
// `reference` (a change of frame only: the alignment is the same for any choice). The pairwise
// results (slice i to i − 1) carry the scores and review flags. `progress`: after each slice.
struct SeriesRegistration {
    // [i] maps slice i into slice i - 1 ([0] identity): the pairwise registration, or with
    // elastic the stack's relation and its field (Added::elasticToPrevious) where one paid.
    std::vector<Transform2D> toPrevious;
    std::vector<Transform2D> toReference;  // [i] maps slice i into the reference slice
    std::vector<StackLink> links;          // every pairwise registration the solve used
};
Result<SeriesRegistration> registerSeries(const std::vector<cv::Mat>& slices,
                                          const RegistrationParams& params,
                                          const ReferenceChoice& reference,
                                          const StackAlignmentParams& stack = {},
                                          const StepProgress& progress = {});

// The same over `count` slices read one at a time (`slice(i)`, in order), with registrations
// made before (`known(i)`: SeriesRegistrar::add's `known` for slice i, e.g. by separate jobs of
// a batch, each with pairwiseRegistration()): only the registrar's window of images is held, and
// the result is registerSeries' for the same images, bit for bit.
using SliceSource = std::function<Result<cv::Mat>(int index)>;
using KnownLinks = std::function<Result<std::vector<std::optional<Transform2D>>>(int index)>;
Result<SeriesRegistration> registerSeries(int count, const SliceSource& slice,
                                          const KnownLinks& known, const RegistrationParams& params,
                                          const ReferenceChoice& reference,
                                          const StackAlignmentParams& stack = {},
                                          const StepProgress& progress = {});

// The parameters SeriesRegistrar registers each pair of neighbours with (`params` without its
// elastic refinement: fields are made after the solve). A registration of slice i to slice i − k
// by registerSlices(slice i − k, slice i, pairwiseRegistration(params)), for k = 1 up to
// stack.neighbours (and i − k ≥ 0), is what add() would make.
RegistrationParams pairwiseRegistration(const RegistrationParams& params);

}  // namespace microvol::pipeline
