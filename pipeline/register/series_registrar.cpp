#include "pipeline/register/series_registrar.h"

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

const std::vector<Transform2D>& SeriesRegistrar::toFirst() const {
    return aligner_ ? aligner_->toFirst() : none_;
}

const cv::Mat& SeriesRegistrar::image(std::size_t i) const {
    return recent_[recent_.size() - (size() - i)];
}

Status SeriesRegistrar::accepts(const cv::Mat& image) const {
    if (image.empty()) {
        return fail(ErrorCode::InvalidArgument, "the image is empty");
    }
    if (!recent_.empty() &&
        (image.size() != recent_.front().size() || image.type() != recent_.front().type())) {
        const cv::Mat& first = recent_.front();
        return fail(ErrorCode::InvalidArgument, "{}x{} {} does not match the stack's {}x{} {}",
                    image.cols, image.rows, pixelFormatName(pixelFormatOf(image)), first.cols,
                    first.rows, pixelFormatName(pixelFormatOf(first)));
    }
    return {};
}

Result<SeriesRegistrar::Added> SeriesRegistrar::add(
    const cv::Mat& image, const std::optional<Transform2D>& expertToPrevious,
    const std::vector<std::optional<Transform2D>>& known) {
    const int n = static_cast<int>(size());
    if (auto ok = accepts(image); !ok) {
        return tl::unexpected(ok.error().withContext(fmt::format("slice {}", n)));
    }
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
            auto t = registerSlices(reference, image, params_.registration);
            if (!t) {
                return tl::unexpected(
                    t.error().withContext(fmt::format("slice {} -> {}", n, n - k)));
            }
            added.links.push_back({n, n - k, *t});
        }
    }
    if (!aligner_) {
        aligner_.emplace(image.size(), params_.stack);
    }
    auto changed = aligner_->add(added.links);
    if (!changed) {
        return tl::unexpected(changed.error());
    }
    added.firstChanged = *changed;
    recent_.push_back(image);
    const auto keep =
        static_cast<std::size_t>(std::max(params_.stack.neighbours, params_.stack.window));
    while (recent_.size() > keep) {
        recent_.pop_front();
    }
    return added;
}

Result<SeriesRegistration> registerSeries(const std::vector<cv::Mat>& slices,
                                          const RegistrationParams& params,
                                          const ReferenceChoice& reference,
                                          const StackAlignmentParams& stack) {
    if (slices.empty()) {
        return fail(ErrorCode::InvalidArgument, "registration: the series has no slices");
    }
    const SeriesRegistrarParams registrarParams{true, params, stack};
    if (auto ok = validate(registrarParams); !ok) {
        return tl::unexpected(ok.error());
    }
    auto r = referenceIndex(reference, static_cast<int>(slices.size()));
    if (!r) {
        return tl::unexpected(r.error());
    }
    SeriesRegistrar registrar(registrarParams);
    SeriesRegistration out;
    for (const auto& slice : slices) {
        auto added = registrar.add(slice);
        if (!added) {
            return tl::unexpected(added.error());
        }
        out.toPrevious.push_back(added->links.empty() ? Transform2D::translation(0, 0)
                                                      : added->links.front().transform);
        out.links.insert(out.links.end(), added->links.begin(), added->links.end());
    }
    const auto& toFirst = registrar.toFirst();
    auto firstToReference = toFirst[static_cast<std::size_t>(*r)].inverse();
    if (!firstToReference) {
        return tl::unexpected(firstToReference.error().withContext("stack"));
    }
    for (const auto& t : toFirst) {
        Transform2D toReference = firstToReference->compose(t);
        toReference.needsReview = t.needsReview;
        toReference.review = t.review;
        toReference.provenance = t.provenance;
        out.toReference.push_back(toReference);
    }
    return out;
}

}  // namespace microvol::pipeline
