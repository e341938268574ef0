#include "pipeline/register/register.h"

#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/io/image.h"

namespace microvol::pipeline {

namespace {

// A slice prepared for registration at one scale of the full-resolution image.
struct Level {
    cv::Mat signal;  // CV_32F, 1 − gray in [0, 1]: tissue bright, glass ~0
    cv::Mat mask;    // CV_8U tissue mask
    double scale;    // level px per full-resolution px
};

cv::Mat signalOf(const cv::Mat& image) {
    cv::Mat gray = grayOf(image);
    cv::Mat signal;
    gray.convertTo(signal, CV_32F, -1.0 / maxValueOf(gray), 1.0);
    return signal;
}

cv::Mat tissueMaskOf(const cv::Mat& signal) {
    cv::Mat eight;
    signal.convertTo(eight, CV_8U, 255.0);
    cv::GaussianBlur(eight, eight, cv::Size(5, 5), 0);
    cv::Mat mask;
    cv::threshold(eight, mask, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
    cv::morphologyEx(mask, mask, cv::MORPH_OPEN,
                     cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(5, 5)));
    return mask;
}

// Full-resolution -> level coordinates with pixel centres at integers: x_l = s x + (s − 1) / 2.
cv::Matx33d scaling(double s) {
    const double o = 0.5 * (s - 1.0);
    return cv::Matx33d(s, 0, o, 0, s, o, 0, 0, 1);
}

cv::Matx33d toHomogeneous(const cv::Matx23d& m) {
    return cv::Matx33d(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), 0, 0, 1);
}

cv::Matx23d fromHomogeneous(const cv::Matx33d& h) {
    return cv::Matx23d(h(0, 0), h(0, 1), h(0, 2), h(1, 0), h(1, 1), h(1, 2));
}

// A full-resolution moving->reference matrix expressed in level coordinates of both images.
cv::Matx23d atScale(const cv::Matx23d& full, double s) {
    return fromHomogeneous(scaling(s) * toHomogeneous(full) * scaling(s).inv());
}

cv::Matx23d fromScale(const cv::Matx23d& level, double s) {
    return fromHomogeneous(scaling(s).inv() * toHomogeneous(level) * scaling(s));
}

// Pyramid of both slices with one common scale per level (coarsest first). Images are reduced
// before conversion to float, and each level is made from the next finer one, so the cost is
// dominated by one area-averaging pass over the full-resolution slice.
std::vector<std::pair<Level, Level>> pyramid(const cv::Mat& reference, const cv::Mat& moving,
                                             int workingSide, int levels) {
    const int longest = std::max({reference.cols, reference.rows, moving.cols, moving.rows});
    const double finest = std::min(1.0, static_cast<double>(workingSide) / longest);
    const auto chain = [&](const cv::Mat& image) {
        const cv::Mat gray = grayOf(image);
        std::vector<Level> out(static_cast<std::size_t>(levels));
        cv::Mat current = gray;
        for (int l = 0; l < levels; ++l) {  // finest first
            const double s = finest / std::pow(2.0, l);
            const cv::Size size(std::max(8, static_cast<int>(std::lround(gray.cols * s))),
                                std::max(8, static_cast<int>(std::lround(gray.rows * s))));
            if (current.size() != size) {
                cv::resize(current, current, size, 0, 0, cv::INTER_AREA);
            }
            Level& level = out[static_cast<std::size_t>(levels - 1 - l)];
            level.scale = s;
            level.signal = signalOf(current);
            level.mask = tissueMaskOf(level.signal);
        }
        return out;
    };
    const auto refLevels = chain(reference);
    const auto movLevels = chain(moving);
    std::vector<std::pair<Level, Level>> out;
    for (int l = 0; l < levels; ++l) {
        out.emplace_back(refLevels[static_cast<std::size_t>(l)],
                         movLevels[static_cast<std::size_t>(l)]);
    }
    return out;
}

cv::Point2d centroidOf(const cv::Mat& mask) {
    const cv::Moments m = cv::moments(mask, true);
    if (m.m00 <= 0) {
        return {mask.cols / 2.0, mask.rows / 2.0};
    }
    return {m.m10 / m.m00, m.m01 / m.m00};
}

// Normalised cross-correlation of the reference and the warped moving signal, both smoothed
// (fine texture differs between sections anyway), over the union of both tissue masks widened
// by a margin of glass, so that outlines count as much as the inner structure.
double scoreAt(const Level& ref, const Level& mov, const cv::Matx23d& movingToRef) {
    cv::Mat warped;
    cv::Mat warpedMask;
    cv::warpAffine(mov.signal, warped, cv::Mat(movingToRef), ref.signal.size(), cv::INTER_LINEAR,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::warpAffine(mov.mask, warpedMask, cv::Mat(movingToRef), ref.signal.size(), cv::INTER_NEAREST,
                   cv::BORDER_CONSTANT, cv::Scalar(0));
    const int margin = std::max(3, std::max(ref.signal.cols, ref.signal.rows) / 40);
    cv::Mat region;
    cv::dilate(
        ref.mask | warpedMask, region,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * margin + 1, 2 * margin + 1)));
    if (cv::countNonZero(region) < 16) {
        return 0.0;
    }
    cv::Mat a;
    cv::Mat b;
    const double sigma = std::max(1.0, std::max(ref.signal.cols, ref.signal.rows) / 256.0);
    cv::GaussianBlur(ref.signal, a, cv::Size(), sigma);
    cv::GaussianBlur(warped, b, cv::Size(), sigma);
    cv::Scalar meanA;
    cv::Scalar stdA;
    cv::Scalar meanB;
    cv::Scalar stdB;
    cv::meanStdDev(a, meanA, stdA, region);
    cv::meanStdDev(b, meanB, stdB, region);
    if (stdA[0] <= 1e-9 || stdB[0] <= 1e-9) {
        return 0.0;
    }
    a -= meanA[0];
    b -= meanB[0];
    const double covariance = cv::mean(a.mul(b), region)[0];
    return covariance / (stdA[0] * stdB[0]);
}

// Global search: rotate the moving tissue about its centroid onto the reference centroid, for
// every angle in the range; keep the best-correlating one. Candidates are compared by the
// normalised correlation of the smoothed signals over the whole coarse canvas (glass is ~0 in
// both), one warp per angle. Returns a level-coordinate matrix.
cv::Matx23d globalSearch(const Level& ref, const Level& mov, const RegistrationParams& p) {
    const cv::Point2d cr = centroidOf(ref.mask);
    const cv::Point2d cm = centroidOf(mov.mask);
    cv::Mat refSmooth;
    cv::Mat movSmooth;
    cv::GaussianBlur(ref.signal, refSmooth, cv::Size(5, 5), 0);
    cv::GaussianBlur(mov.signal, movSmooth, cv::Size(5, 5), 0);
    cv::Scalar refMean;
    cv::Scalar refStd;
    cv::meanStdDev(refSmooth, refMean, refStd);
    const double n = static_cast<double>(refSmooth.total());
    const auto correlation = [&](const cv::Matx23d& candidate) {
        cv::Mat warped;
        cv::warpAffine(movSmooth, warped, cv::Mat(candidate), refSmooth.size(), cv::INTER_LINEAR,
                       cv::BORDER_CONSTANT, cv::Scalar(0));
        cv::Scalar mean;
        cv::Scalar stddev;
        cv::meanStdDev(warped, mean, stddev);
        if (stddev[0] <= 1e-9 || refStd[0] <= 1e-9) {
            return 0.0;
        }
        const double covariance = refSmooth.dot(warped) / n - refMean[0] * mean[0];
        return covariance / (refStd[0] * stddev[0]);
    };
    cv::Matx23d best(1, 0, cr.x - cm.x, 0, 1, cr.y - cm.y);
    double bestScore = correlation(best);
    const int steps = static_cast<int>(std::floor(p.maxRotationDeg / p.rotationStepDeg));
    for (int i = -steps; i <= steps; ++i) {
        if (i == 0) {
            continue;
        }
        const double theta = i * p.rotationStepDeg * std::numbers::pi / 180.0;
        const double c = std::cos(theta);
        const double s = std::sin(theta);
        // x_ref = R (x_mov − cm) + cr
        const cv::Matx23d candidate(c, -s, cr.x - (c * cm.x - s * cm.y),  //
                                    s, c, cr.y - (s * cm.x + c * cm.y));
        const double score = correlation(candidate);
        if (score > bestScore) {  // strict: ties keep the angle found first
            bestScore = score;
            best = candidate;
        }
    }
    return best;
}

int eccMotion(TransformModel model) {
    switch (model) {
        case TransformModel::Translation:
            return cv::MOTION_TRANSLATION;
        case TransformModel::Rigid:
            return cv::MOTION_EUCLIDEAN;
        case TransformModel::Similarity:
        case TransformModel::Affine:
            break;
    }
    return cv::MOTION_AFFINE;
}

// Closest similarity (least squares on the linear part) to an affine matrix.
cv::Matx23d projectToSimilarity(const cv::Matx23d& m) {
    const double a = 0.5 * (m(0, 0) + m(1, 1));
    const double b = 0.5 * (m(1, 0) - m(0, 1));
    return cv::Matx23d(a, -b, m(0, 2), b, a, m(1, 2));
}

// Projects a matrix onto the degrees of freedom of `model` (keeps translation).
cv::Matx23d projectToModel(const cv::Matx23d& m, TransformModel model) {
    switch (model) {
        case TransformModel::Translation:
            return cv::Matx23d(1, 0, m(0, 2), 0, 1, m(1, 2));
        case TransformModel::Rigid: {
            const double theta = std::atan2(m(1, 0) - m(0, 1), m(0, 0) + m(1, 1));
            return cv::Matx23d(std::cos(theta), -std::sin(theta), m(0, 2), std::sin(theta),
                               std::cos(theta), m(1, 2));
        }
        case TransformModel::Similarity:
            return projectToSimilarity(m);
        case TransformModel::Affine:
            break;
    }
    return m;
}

// One ECC refinement at a level. ECC's warp maps template (reference) coordinates to input
// (moving) coordinates, the inverse of our convention. Returns false when ECC does not converge
// (the caller keeps the previous estimate).
bool refineWithEcc(const Level& ref, const Level& mov, cv::Matx23d& movingToRef,
                   const RegistrationParams& p, int iterations) {
    // ECC runs over the reference's tissue bounding box (plus a margin of glass): outside it the
    // template is empty glass that carries no information but costs as much per pixel.
    const cv::Rect all(0, 0, ref.signal.cols, ref.signal.rows);
    cv::Rect box = cv::boundingRect(ref.mask);
    const int margin = std::max(4, std::max(all.width, all.height) / 20);
    box = box.empty() ? all
                      : (cv::Rect(box.x - margin, box.y - margin, box.width + 2 * margin,
                                  box.height + 2 * margin) &
                         all);
    // Template coordinates are reference coordinates shifted by the box origin.
    const cv::Matx33d boxToRef(1, 0, box.x, 0, 1, box.y, 0, 0, 1);
    const cv::Matx33d templateToMoving = toHomogeneous(movingToRef).inv() * boxToRef;
    cv::Mat warp;
    cv::Mat(fromHomogeneous(templateToMoving)).convertTo(warp, CV_32F);
    cv::Mat movingMask;
    cv::dilate(mov.mask, movingMask, cv::Mat::ones(7, 7, CV_8U));
    const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, iterations,
                                    1e-5);
    try {
        cv::findTransformECC(ref.signal(box), mov.signal, warp, eccMotion(p.model), criteria,
                             movingMask, 5);
    } catch (const cv::Exception&) {
        return false;  // diverged or degenerate at this level
    }
    cv::Matx23d estimate;
    warp.convertTo(cv::Mat(2, 3, CV_64F, estimate.val), CV_64F);
    const cv::Matx33d refToMoving = toHomogeneous(estimate) * boxToRef.inv();
    movingToRef = projectToModel(fromHomogeneous(refToMoving.inv()), p.model);
    return true;
}

Status checkInputs(const cv::Mat& reference, const cv::Mat& moving) {
    if (auto ok = checkImage(reference, "registration: reference"); !ok) {
        return ok;
    }
    if (auto ok = checkImage(moving, "registration: moving"); !ok) {
        return ok;
    }
    return {};
}

}  // namespace

Status validate(const RegistrationParams& p) {
    if (p.workingSide < 64 || p.workingSide > 4096) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: working side must be within 64..4096 px, got {}", p.workingSide);
    }
    if (p.pyramidLevels < 1 || p.pyramidLevels > 6) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: pyramid levels must be within 1..6, got {}", p.pyramidLevels);
    }
    if (!(p.maxRotationDeg >= 0 && p.maxRotationDeg <= 180)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: rotation search range must be within 0..180°, got {}",
                    p.maxRotationDeg);
    }
    if (!(p.rotationStepDeg > 0 && p.rotationStepDeg <= 90)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: rotation step must be within (0, 90]°, got {}",
                    p.rotationStepDeg);
    }
    if (p.iterations < 1 || p.iterations > 1000) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: iterations must be within 1..1000, got {}", p.iterations);
    }
    if (!(p.acceptScore >= -1 && p.acceptScore <= 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: acceptance score must be within [-1, 1], got {}", p.acceptScore);
    }
    return {};
}

Result<Transform2D> registerSlices(const cv::Mat& reference, const cv::Mat& moving,
                                   const RegistrationParams& params, const Transform2D* initial) {
    if (auto ok = validate(params); !ok) {
        return tl::unexpected(ok.error());
    }
    if (auto ok = checkInputs(reference, moving); !ok) {
        return tl::unexpected(ok.error());
    }
    if (initial != nullptr) {
        if (auto inv = initial->inverse(); !inv) {
            return tl::unexpected(inv.error().withContext("registration: initial transform"));
        }
    }
    const auto levels = pyramid(reference, moving, params.workingSide, params.pyramidLevels);
    const auto& coarse = levels.front();
    RegistrationParams search = params;
    if (params.model == TransformModel::Translation) {
        search.maxRotationDeg = 0;  // the model cannot hold a rotation
    }
    cv::Matx23d current = initial != nullptr ? atScale(initial->matrix(), coarse.first.scale)
                                             : globalSearch(coarse.first, coarse.second, search);
    bool converged = true;
    double previousScale = coarse.first.scale;
    // Coarse levels do the travelling and get the full iteration budget; each finer level only
    // polishes (an ECC iteration costs 4x more per level), so it gets half the previous budget.
    int iterations = params.iterations;
    for (const auto& [ref, mov] : levels) {
        current = atScale(fromScale(current, previousScale), ref.scale);
        previousScale = ref.scale;
        converged = refineWithEcc(ref, mov, current, params, iterations) && converged;
        iterations = std::max(5, iterations / 4);
    }
    const auto& finest = levels.back();
    Transform2D result(fromScale(current, finest.first.scale), params.model);
    result.provenance = Provenance::Automatic;
    result.score = scoreAt(finest.first, finest.second, current);
    result.needsReview = !converged || result.score < params.acceptScore;
    return result;
}

Result<double> alignmentScore(const cv::Mat& reference, const cv::Mat& moving,
                              const Transform2D& transform, int workingSide) {
    if (auto ok = checkInputs(reference, moving); !ok) {
        return tl::unexpected(ok.error());
    }
    if (workingSide < 64 || workingSide > 4096) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: working side must be within 64..4096 px, got {}", workingSide);
    }
    const auto levels = pyramid(reference, moving, workingSide, 1);
    const auto& [ref, mov] = levels.back();
    return scoreAt(ref, mov, atScale(transform.matrix(), ref.scale));
}

Result<SeriesRegistration> registerSeries(const std::vector<cv::Mat>& slices,
                                          const RegistrationParams& params,
                                          const ReferenceChoice& reference) {
    if (slices.empty()) {
        return fail(ErrorCode::InvalidArgument, "registration: the series has no slices");
    }
    SeriesRegistration out;
    out.toPrevious.push_back(Transform2D::translation(0, 0));
    for (std::size_t i = 1; i < slices.size(); ++i) {
        auto t = registerSlices(slices[i - 1], slices[i], params);
        if (!t) {
            return tl::unexpected(t.error().withContext(fmt::format("slice {}", i)));
        }
        out.toPrevious.push_back(*t);
    }
    auto composed = composeToReference(out.toPrevious, reference);
    if (!composed) {
        return tl::unexpected(composed.error());
    }
    out.toReference = std::move(*composed);
    return out;
}

Transform2D nudge(const Transform2D& transform, const TransformNudge& d) {
    TransformParams p = transform.params();
    p.scaleX += d.scaleX;
    p.scaleY += d.scaleY;
    p.rotationDeg += d.rotationDeg;
    p.skew += d.skew;
    p.tx += d.tx;
    p.ty += d.ty;
    Transform2D out = Transform2D::fromParams(p, TransformModel::Affine);
    out.provenance = Provenance::Manual;
    return out;
}

}  // namespace microvol::pipeline
