#include "pipeline/register/series_registrar.h"

#include <algorithm>

#include <fmt/format.h>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

Status validate(const SeriesRegistrarParams& params) {
    if (auto ok = validate(params.registration); !ok) {
        return ok;
    }
    return validate(params.stack);
}

SeriesRegistrar::SeriesRegistrar(SeriesRegistrarParams params) : params_(std::move(params)) {}

namespace {

// Whether two affine transforms of a canvas move none of its corners apart by `tolerance` px.
bool closeOnCanvas(const Transform2D& a, const Transform2D& b, cv::Size canvas, double tolerance) {
    for (const cv::Point2d corner :
         {cv::Point2d(0, 0), cv::Point2d(canvas.width - 1, 0), cv::Point2d(0, canvas.height - 1),
          cv::Point2d(canvas.width - 1, canvas.height - 1)}) {
        if (cv::norm(a.apply(corner) - b.apply(corner)) >= tolerance) {
            return false;
        }
    }
    return true;
}

// `placement` with the provenance, score and review of the solve's transform for the slice.
Transform2D withFlagsOf(const Transform2D& solved, Transform2D placement) {
    placement.provenance = solved.provenance;
    placement.score = solved.score;
    placement.needsReview = solved.needsReview;
    placement.review = solved.review;
    return placement;
}

}  // namespace

const cv::Mat& SeriesRegistrar::image(std::size_t i) const {
    return recent_[recent_.size() - (size() - i)];
}

Status SeriesRegistrar::accepts(const cv::Mat& image) const {
    if (image.empty()) {
        return fail(ErrorCode::InvalidArgument, "the image is empty");
    }
    return accepts(image.size(), image.type());
}

Status SeriesRegistrar::accepts(cv::Size size, int type) const {
    if (firstType_ >= 0 && (size != firstSize_ || type != firstType_)) {
        return fail(ErrorCode::InvalidArgument, "{}x{} {} does not match the stack's {}x{} {}",
                    size.width, size.height, pixelFormatName(pixelFormatOfType(type)),
                    firstSize_.width, firstSize_.height,
                    pixelFormatName(pixelFormatOfType(firstType_)));
    }
    return {};
}

bool SeriesRegistrar::holdsImage(std::size_t i) const {
    return i < size() && size() - i <= recent_.size() && !image(i).empty();
}

Status SeriesRegistrar::restoreImage(std::size_t i, const cv::Mat& image) {
    if (i >= size() || size() - i > recent_.size()) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: not within the registrar's window (slices {} to {})", i,
                    size() - recent_.size(), size() - 1);
    }
    if (auto ok = accepts(image); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", i)));
    }
    recent_[recent_.size() - (size() - i)] = image;
    return {};
}

Result<SeriesRegistrar::Added> SeriesRegistrar::add(
    const cv::Mat& image, const std::optional<Transform2D>& expertToPrevious,
    const std::vector<std::optional<Transform2D>>& known) {
    if (auto ok = accepts(image); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", size())));
    }
    SeriesRegistrar next = *this;  // nothing changes on error, wherever it happens
    auto added = next.append(image, image.size(), image.type(), expertToPrevious, known);
    if (added) {
        *this = std::move(next);
    }
    return added;
}

Result<SeriesRegistrar::Added> SeriesRegistrar::addWithoutImage(
    cv::Size size, int type, const std::optional<Transform2D>& expertToPrevious,
    const std::vector<std::optional<Transform2D>>& known) {
    const int n = static_cast<int>(this->size());
    if (auto ok = accepts(size, type); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", n)));
    }
    if (params_.registration.elastic) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: an elastic registration needs the slice's image", n);
    }
    const auto reach = static_cast<std::size_t>(
        std::min(params_.stack.neighbours, static_cast<int>(recent_.size())));
    const bool allKnown =
        known.size() >= reach && std::all_of(known.begin(), known.begin() + reach,
                                             [](const auto& link) { return link.has_value(); });
    if (!expertToPrevious && params_.automatic && !allKnown) {
        return fail(ErrorCode::InvalidArgument,
                    "slice {}: without its image every registration to its {} neighbours must be "
                    "given",
                    n, reach);
    }
    SeriesRegistrar next = *this;  // nothing changes on error, wherever it happens
    auto added = next.append(cv::Mat(), size, type, expertToPrevious, known);
    if (added) {
        *this = std::move(next);
    }
    return added;
}

Result<SeriesRegistrar::Added> SeriesRegistrar::append(
    const cv::Mat& image, cv::Size size, int type,
    const std::optional<Transform2D>& expertToPrevious,
    const std::vector<std::optional<Transform2D>>& known) {
    const int n = static_cast<int>(this->size());
    if (expertToPrevious && n == 0) {
        return fail(ErrorCode::InvalidArgument,
                    "slice 0: an expert's transform needs a previous slice");
    }
    Added added;
    if (expertToPrevious) {
        Transform2D expert = *expertToPrevious;
        expert.provenance = Provenance::Manual;
        added.links.push_back({n, n - 1, expert});
    } else if (params_.automatic) {
        const int reach = std::min(params_.stack.neighbours, static_cast<int>(recent_.size()));
        for (int k = 1; k <= reach; ++k) {
            const auto cached = static_cast<std::size_t>(k - 1);
            if (cached < known.size() && known[cached]) {
                added.links.push_back({n, n - k, *known[cached]});
                continue;
            }
            const cv::Mat& reference = recent_[recent_.size() - static_cast<std::size_t>(k)];
            if (reference.empty()) {
                return fail(ErrorCode::FailedPrecondition,
                            "slice {} -> {}: slice {}'s image is not held (it was added without "
                            "it)",
                            n, n - k, n - k);
            }
            auto t = registerSlices(reference, image, pairwiseRegistration(params_.registration));
            if (!t) {
                return tl::unexpected(
                    t.error().withContext(fmt::format("slice {} -> {}", n, n - k)));
            }
            added.links.push_back({n, n - k, *t});
        }
    }
    if (!aligner_) {
        aligner_.emplace(size, params_.stack);
        firstSize_ = size;
        firstType_ = type;
    }
    auto changed = aligner_->add(added.links);
    if (!changed) {
        return tl::unexpected(changed.error());
    }
    added.firstChanged = *changed;
    recent_.push_back(image);
    const auto keep =
        static_cast<std::size_t>(std::max(params_.stack.neighbours, params_.stack.window + 1));
    while (recent_.size() > keep) {
        recent_.pop_front();
    }
    expert_.push_back(expertToPrevious);
    refined_.emplace_back();
    if (auto ok = place(static_cast<std::size_t>(added.firstChanged)); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", n)));
    }
    if (refined_.back() && refined_.back()->elastic) {
        added.elasticToPrevious = refined_.back();
    }
    return added;
}

Status SeriesRegistrar::place(std::size_t first) {
    const auto& affine = aligner_->toFirst();
    placed_.resize(affine.size());
    for (std::size_t i = first; i < affine.size(); ++i) {
        placed_[i] = affine[i];
        if (expert_[i]) {
            if (expert_[i]->elastic) {  // the expert approved the field with the placement
                placed_[i] = withFlagsOf(affine[i], affine[i - 1].compose(*expert_[i]));
            }
            continue;
        }
        if (!params_.registration.elastic || i == 0) {
            continue;
        }
        auto previousInverse = affine[i - 1].inverse();
        if (!previousInverse) {
            return tl::unexpected(previousInverse.error());
        }
        const Transform2D relation = previousInverse->compose(affine[i]);
        const cv::Mat& moving = image(i);
        auto& cached = refined_[i];
        if (!cached || !closeOnCanvas(cached->affine(), relation, moving.size(), 0.25)) {
            auto refined =
                refineElastic(image(i - 1), moving, relation, params_.registration.elasticParams);
            if (!refined) {
                return tl::unexpected(refined.error());
            }
            cached = *refined;
        }
        if (cached->elastic) {
            Transform2D withField = relation;
            withField.elastic = cached->elastic;
            placed_[i] = withFlagsOf(affine[i], affine[i - 1].compose(withField));
        }
    }
    return {};
}

RegistrationParams pairwiseRegistration(const RegistrationParams& params) {
    RegistrationParams pairwise = params;
    pairwise.elastic = false;  // fields are made after the solve, from its relations
    return pairwise;
}

Transform2D toPreviousOf(const SeriesRegistrar::Added& added) {
    if (added.links.empty()) {
        return Transform2D::translation(0, 0);
    }
    const Transform2D& pairwise = added.links.front().transform;
    if (!added.elasticToPrevious) {
        return pairwise;
    }
    Transform2D toPrevious = *added.elasticToPrevious;
    toPrevious.needsReview = pairwise.needsReview;
    toPrevious.review = pairwise.review;
    return toPrevious;
}

Result<Transform2D> inFrameOf(const std::vector<Transform2D>& toFirst, std::size_t reference,
                              std::size_t slice) {
    auto firstToReference = toFirst.at(reference).affine().inverse();
    if (!firstToReference) {
        return tl::unexpected(firstToReference.error().withContext("stack"));
    }
    const Transform2D& t = toFirst.at(slice);
    Transform2D toReference = firstToReference->compose(t);
    toReference.needsReview = t.needsReview;
    toReference.review = t.review;
    toReference.provenance = t.provenance;
    return toReference;
}

Result<std::vector<Transform2D>> inFrameOf(const std::vector<Transform2D>& toFirst,
                                           std::size_t reference) {
    std::vector<Transform2D> out;
    out.reserve(toFirst.size());
    for (std::size_t i = 0; i < toFirst.size(); ++i) {
        auto toReference = inFrameOf(toFirst, reference, i);
        if (!toReference) {
            return tl::unexpected(toReference.error());
        }
        out.push_back(std::move(*toReference));
    }
    return out;
}

Result<SeriesRegistration> registerSeries(const std::vector<cv::Mat>& slices,
                                          const RegistrationParams& params,
                                          const ReferenceChoice& reference,
                                          const StackAlignmentParams& stack,
                                          const StepProgress& progress) {
    return registerSeries(
        static_cast<int>(slices.size()),
        [&](int i) -> Result<cv::Mat> { return slices[static_cast<std::size_t>(i)]; },
        [](int) -> Result<std::vector<std::optional<Transform2D>>> {
            return std::vector<std::optional<Transform2D>>{};
        },
        params, reference, stack, progress);
}

Result<SeriesRegistration> registerSeries(int count, const SliceSource& slice,
                                          const KnownLinks& known, const RegistrationParams& params,
                                          const ReferenceChoice& reference,
                                          const StackAlignmentParams& stack,
                                          const StepProgress& progress) {
    if (count < 1) {
        return fail(ErrorCode::InvalidArgument, "registration: the series has no slices");
    }
    const SeriesRegistrarParams registrarParams{true, params, stack};
    if (auto ok = validate(registrarParams); !ok) {
        return tl::unexpected(ok.error());
    }
    auto r = referenceIndex(reference, count);
    if (!r) {
        return tl::unexpected(r.error());
    }
    SeriesRegistrar registrar(registrarParams);
    SeriesRegistration out;
    for (int i = 0; i < count; ++i) {
        auto image = slice(i);
        if (!image) {
            return tl::unexpected(image.error());
        }
        auto links = known(i);
        if (!links) {
            return tl::unexpected(links.error());
        }
        auto added = registrar.add(*image, std::nullopt, *links);
        if (!added) {
            return tl::unexpected(added.error());
        }
        out.toPrevious.push_back(toPreviousOf(*added));
        out.links.insert(out.links.end(), added->links.begin(), added->links.end());
        if (progress) {
            progress(i + 1, count);
        }
    }
    auto toReference = inFrameOf(registrar.toFirst(), static_cast<std::size_t>(*r));
    if (!toReference) {
        return tl::unexpected(toReference.error());
    }
    out.toReference = std::move(*toReference);
    return out;
}

}  // namespace microvol::pipeline
