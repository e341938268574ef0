#include "pipeline/register/register.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <numbers>
#include <numeric>
#include <optional>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "pipeline/io/image.h"
#include "pipeline/register/elastic.h"
#include "pipeline/register/tissue_signal.h"

namespace microvol::pipeline {

namespace {

using namespace detail;  // the tissue signal and its score, shared with elastic.cpp

// Pyramid of both slices with one common scale per level (coarsest first). Images are reduced
// before conversion to float, and each level is made from the next finer one, so the cost is
// dominated by one area-averaging pass over the full-resolution slice. `mirrorMoving` turns the
// moving slice over first (y -> rows − 1 − y, see mirrorOf).
std::vector<std::pair<Level, Level>> pyramid(const cv::Mat& reference, const cv::Mat& moving,
                                             int workingSide, int levels,
                                             bool mirrorMoving = false) {
    const int longest = std::max({reference.cols, reference.rows, moving.cols, moving.rows});
    const double finest = std::min(1.0, static_cast<double>(workingSide) / longest);
    const auto chain = [&](const cv::Mat& image, bool mirror) {
        cv::Mat gray = grayOf(image);
        if (mirror) {
            cv::flip(gray, gray, 0);
        }
        std::vector<Level> out(static_cast<std::size_t>(levels));
        cv::Mat current = gray;
        for (int l = 0; l < levels; ++l) {  // finest first
            const double s = finest / std::pow(2.0, l);
            const cv::Size size(std::max(8, static_cast<int>(std::lround(gray.cols * s))),
                                std::max(8, static_cast<int>(std::lround(gray.rows * s))));
            if (current.size() != size) {
                cv::resize(current, current, size, 0, 0, cv::INTER_AREA);
            }
            out[static_cast<std::size_t>(levels - 1 - l)] = levelOf(current, s);
        }
        return out;
    };
    const auto refLevels = chain(reference, false);
    const auto movLevels = chain(moving, mirrorMoving);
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

// The flip that turns a section of `rows` rows over: (x, y) -> (x, rows − 1 − y), pixel centres
// at integers (what cv::flip(…, 0) does to the image).
cv::Matx23d mirrorOf(int rows) {
    return cv::Matx23d(1, 0, 0, 0, -1, rows - 1.0);
}

// A level turned over, for the mirrored half of the global search.
Level mirrored(const Level& level) {
    Level out;  // fresh buffers: a copy of `level` would share (and flip) its pixels
    out.scale = level.scale;
    cv::flip(level.signal, out.signal, 0);
    cv::flip(level.mask, out.mask, 0);
    return out;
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

// Projects a matrix onto the degrees of freedom of `model` (keeps translation). The matrices here
// are never mirrored: a mirrored hypothesis turns the moving image over instead.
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
// (moving) coordinates, the inverse of our convention. Returns ECC's final correlation, or
// nothing when ECC does not converge (then `movingToRef` is left as it was).
std::optional<double> refineWithEcc(const Level& ref, const Level& mov, cv::Matx23d& movingToRef,
                                    TransformModel model, int iterations) {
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
    double correlation = 0;
    try {
        correlation = cv::findTransformECC(ref.signal(box), mov.signal, warp, eccMotion(model),
                                           criteria, movingMask, 5);
    } catch (const cv::Exception&) {
        return std::nullopt;  // diverged or degenerate at this level
    }
    cv::Matx23d estimate;
    warp.convertTo(cv::Mat(2, 3, CV_64F, estimate.val), CV_64F);
    const cv::Matx33d refToMoving = toHomogeneous(estimate) * boxToRef.inv();
    movingToRef = projectToModel(fromHomogeneous(refToMoving.inv()), model);
    return correlation;
}

// One candidate of the global search, in coarse-level coordinates of the (possibly turned over)
// moving slice.
struct Hypothesis {
    bool mirrored = false;
    double angleDeg = 0;
    double searchScore = 0;  // smoothed normalised correlation at the coarse level
    double eccScore = -1;    // ECC correlation after the rigid refinement; -1: diverged
    cv::Matx23d matrix;
};

// Upright: not turned over and turned by at most 90°. A sectioned series is normally mounted this
// way; anything else must be earned by the content (turnMargin).
bool upright(const Hypothesis& h) {
    return !h.mirrored && std::abs(h.angleDeg) <= 90.0;
}

// Every angle of the search for one side of the section: the moving tissue centroid rotated onto
// the reference centroid and scored. The best-scoring angles (`shifted` of them) also get the
// residual shift phase correlation finds, kept only when it scores better (phase correlation can
// lock onto a periodic texture); a shift for every angle would cost 3x as much for the same
// choices.
void searchAngles(const Level& ref, const Level& mov, bool isMirrored, const RegistrationParams& p,
                  std::size_t shifted, std::vector<Hypothesis>& out) {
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
    cv::Mat warped;
    const auto correlation = [&](const cv::Matx23d& candidate) {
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
    std::vector<Hypothesis> side;
    const int steps = static_cast<int>(std::floor(p.maxRotationDeg / p.rotationStepDeg));
    for (int i = -steps; i <= steps; ++i) {
        const double angle = i * p.rotationStepDeg;
        if (angle <= -180.0 + 1e-9 && p.maxRotationDeg >= 180.0) {
            continue;  // -180° is +180°
        }
        const double theta = angle * std::numbers::pi / 180.0;
        const double c = std::cos(theta);
        const double s = std::sin(theta);
        // x_ref = R (x_mov − cm) + cr
        Hypothesis h;
        h.mirrored = isMirrored;
        h.angleDeg = angle;
        h.matrix = cv::Matx23d(c, -s, cr.x - (c * cm.x - s * cm.y),  //
                               s, c, cr.y - (s * cm.x + c * cm.y));
        h.searchScore = correlation(h.matrix);
        side.push_back(h);
    }
    std::vector<std::size_t> order(side.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
        return side[a].searchScore > side[b].searchScore;
    });
    for (std::size_t k = 0; k < std::min(shifted, order.size()); ++k) {
        Hypothesis& h = side[order[k]];
        (void)correlation(h.matrix);  // leaves the warped candidate in `warped`
        const cv::Point2d shift = cv::phaseCorrelate(refSmooth, warped);
        cv::Matx23d moved = h.matrix;
        moved(0, 2) -= shift.x;  // phaseCorrelate: how far `warped` lies from the reference
        moved(1, 2) -= shift.y;
        if (const double score = correlation(moved); score > h.searchScore) {
            h.searchScore = score;
            h.matrix = moved;
        }
    }
    out.insert(out.end(), side.begin(), side.end());
}

double angularDistanceDeg(double a, double b) {
    const double d = std::fmod(std::abs(a - b), 360.0);
    return std::min(d, 360.0 - d);
}

// The global search: both sides of the section, the best distinct candidates refined rigidly,
// the winner chosen with the upright preference.
Hypothesis globalSearch(const Level& ref, const Level& mov, const RegistrationParams& p) {
    const auto shifted = static_cast<std::size_t>(4 * p.hypotheses);
    const Level turned = p.considerMirror ? mirrored(mov) : Level{};
    std::vector<Hypothesis> all;
    searchAngles(ref, mov, false, p, shifted, all);
    if (p.considerMirror) {
        searchAngles(ref, turned, true, p, shifted, all);
    }
    // Stable: equal scores keep the search order, so the choice does not depend on the sort.
    std::stable_sort(all.begin(), all.end(), [](const Hypothesis& a, const Hypothesis& b) {
        return a.searchScore > b.searchScore;
    });
    const double separation = std::max(15.0, 3.0 * p.rotationStepDeg);
    std::vector<Hypothesis> chosen;
    for (const auto& h : all) {
        if (static_cast<int>(chosen.size()) == p.hypotheses) {
            break;
        }
        const bool distinct = std::all_of(chosen.begin(), chosen.end(), [&](const Hypothesis& c) {
            return c.mirrored != h.mirrored ||
                   angularDistanceDeg(c.angleDeg, h.angleDeg) > separation;
        });
        if (distinct) {
            chosen.push_back(h);
        }
    }
    // The upright reading is always among the candidates, so that a turn has something to beat.
    if (std::none_of(chosen.begin(), chosen.end(), upright)) {
        if (auto it = std::find_if(all.begin(), all.end(), upright); it != all.end()) {
            chosen.push_back(*it);
        }
    }
    for (auto& h : chosen) {
        h.eccScore = refineWithEcc(ref, h.mirrored ? turned : mov, h.matrix, TransformModel::Rigid,
                                   std::max(5, p.iterations / 2))
                         .value_or(-1.0);
    }
    const auto worse = [](const Hypothesis& a, const Hypothesis& b) {
        return a.eccScore < b.eccScore;
    };
    const Hypothesis best = *std::max_element(chosen.begin(), chosen.end(), worse);
    if (upright(best)) {
        return best;
    }
    std::vector<Hypothesis> uprights;
    std::copy_if(chosen.begin(), chosen.end(), std::back_inserter(uprights), upright);
    if (uprights.empty()) {
        return best;
    }
    const Hypothesis bestUpright = *std::max_element(uprights.begin(), uprights.end(), worse);
    // A flip must also beat every unflipped reading (turned ones included) by the margin: a
    // mirror is the rarer mounting error, and a symmetric section fits both ways. And a reading
    // that is not upright must fit well in its own right: a poor fit is no evidence for a turn.
    Hypothesis candidate = best;
    if (best.mirrored) {
        std::vector<Hypothesis> unflipped;
        std::copy_if(chosen.begin(), chosen.end(), std::back_inserter(unflipped),
                     [](const Hypothesis& h) { return !h.mirrored; });
        const Hypothesis bestUnflipped =
            *std::max_element(unflipped.begin(), unflipped.end(), worse);
        if (best.eccScore < bestUnflipped.eccScore + p.turnMargin) {
            candidate = bestUnflipped;
        }
    }
    const bool earned = candidate.eccScore >= bestUpright.eccScore + p.turnMargin &&
                        candidate.eccScore >= p.acceptScore;
    return upright(candidate) || earned ? candidate : bestUpright;
}

// Whether a simpler model (score `simpler`) does as well as a richer one (`richer`): within
// `gain` of its score and, unless the two are within 0.001 anyway, leaving no more than twice
// its misfit (1 − score). The misfit rule matters near a perfect fit, where a 1.5 % anisotropic
// stretch costs a rigid fit only 0.005 in score but 1-2 px at the corners (measured on synthetic
// stacks of real sections); the 0.001 keeps noise-level gains from buying parameters.
bool simplerSuffices(double simpler, double richer, double gain) {
    const bool close = simpler >= richer - 0.001;
    return simpler >= richer - gain && (close || 1.0 - simpler <= 2.0 * (1.0 - richer));
}

// The models a fit may fall back to, simplest first, ending with the requested one.
std::vector<TransformModel> modelLadder(TransformModel most) {
    switch (most) {
        case TransformModel::Translation:
            return {TransformModel::Translation};
        case TransformModel::Rigid:
            return {TransformModel::Rigid};
        case TransformModel::Similarity:
            return {TransformModel::Rigid, TransformModel::Similarity};
        case TransformModel::Affine:
            break;
    }
    return {TransformModel::Rigid, TransformModel::Similarity, TransformModel::Affine};
}

// ECC over the whole pyramid for one model, from `start` (level coordinates at `startScale`).
// Coarse levels do the travelling and get the budget; each finer level only polishes (an ECC
// iteration costs 4x more per level), so it gets a quarter of the previous budget.
struct PyramidFit {
    cv::Matx23d finest;  // finest-level coordinates
    bool converged = true;
};
PyramidFit fitPyramid(const std::vector<std::pair<Level, Level>>& levels, cv::Matx23d current,
                      double startScale, TransformModel model, int iterations) {
    PyramidFit fit;
    double previousScale = startScale;
    for (const auto& [ref, mov] : levels) {
        current = atScale(fromScale(current, previousScale), ref.scale);
        previousScale = ref.scale;
        fit.converged =
            refineWithEcc(ref, mov, current, model, iterations).has_value() && fit.converged;
        iterations = std::max(5, iterations / 4);
    }
    fit.finest = current;
    return fit;
}

Status checkInputs(const cv::Mat& reference, const cv::Mat& moving) {
    if (auto ok = checkImage(reference, "registration: reference"); !ok) {
        return ok;
    }
    if (auto ok = checkImage(moving, "registration: moving"); !ok) {
        return ok;
    }
    for (const auto& [image, what] : {std::pair{&reference, "reference"}, {&moving, "moving"}}) {
        if (image->cols < 16 || image->rows < 16) {
            return fail(ErrorCode::InvalidArgument,
                        "registration: {} image is {}x{} px, needs at least 16x16", what,
                        image->cols, image->rows);
        }
    }
    return {};
}

}  // namespace

std::string implausibility(const Transform2D& t, const PlausibilityBounds& b) {
    const TransformParams p = t.params();
    const double sx = std::abs(p.scaleX);
    const double sy = std::abs(p.scaleY);
    for (const auto& [value, name] : {std::pair{sx, "scale_x"}, {sy, "scale_y"}}) {
        if (!(value >= b.minScale && value <= b.maxScale)) {
            return fmt::format("{} {:.3f} is outside {}..{}", name, value, b.minScale, b.maxScale);
        }
    }
    if (const double anisotropy = std::max(sx, sy) / std::min(sx, sy);
        !(anisotropy <= b.maxAnisotropy)) {
        return fmt::format("anisotropy {:.3f} exceeds {}", anisotropy, b.maxAnisotropy);
    }
    if (!(std::abs(p.skew) <= b.maxSkew)) {
        return fmt::format("skew {:.3f} exceeds ±{}", p.skew, b.maxSkew);
    }
    return {};
}

Status validate(const PlausibilityBounds& b) {
    if (!(b.minScale > 0 && b.minScale <= 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: minimum scale must be within (0, 1], got {}", b.minScale);
    }
    if (!(b.maxScale >= 1 && b.maxScale <= 10)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: maximum scale must be within 1..10, got {}", b.maxScale);
    }
    if (!(b.maxAnisotropy >= 1 && b.maxAnisotropy <= 10)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: maximum anisotropy must be within 1..10, got {}",
                    b.maxAnisotropy);
    }
    if (!(b.maxSkew >= 0 && b.maxSkew <= 10)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: maximum skew must be within 0..10, got {}", b.maxSkew);
    }
    return {};
}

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
    if (p.hypotheses < 1 || p.hypotheses > 16) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: search hypotheses must be within 1..16, got {}", p.hypotheses);
    }
    if (!(p.turnMargin >= 0 && p.turnMargin <= 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: turn margin must be within 0..1, got {}", p.turnMargin);
    }
    if (!(p.modelGain >= 0 && p.modelGain <= 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: model gain must be within 0..1, got {}", p.modelGain);
    }
    if (p.iterations < 1 || p.iterations > 1000) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: iterations must be within 1..1000, got {}", p.iterations);
    }
    if (!(p.acceptScore >= -1 && p.acceptScore <= 1)) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: acceptance score must be within [-1, 1], got {}", p.acceptScore);
    }
    if (auto ok = validate(p.elasticParams); !ok) {
        return ok;
    }
    return validate(p.bounds);
}

Status applyModelName(std::string_view name, RegistrationParams& params) {
    if (name == "elastic") {
        params.model = TransformModel::Affine;
        params.elastic = true;
        return {};
    }
    auto model = parseTransformModel(name);
    if (!model) {
        return fail(ErrorCode::InvalidArgument,
                    "registration: model '{}' is unknown (valid: translation, rigid, similarity, "
                    "affine, elastic)",
                    name);
    }
    params.model = *model;
    params.elastic = false;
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
        if (auto inv = initial->affine().inverse(); !inv) {
            return tl::unexpected(inv.error().withContext("registration: initial transform"));
        }
    }
    const cv::Matx33d flip = toHomogeneous(mirrorOf(moving.rows));  // its own inverse
    auto levels = pyramid(reference, moving, params.workingSide, params.pyramidLevels);
    double startScale = levels.front().first.scale;
    cv::Matx23d start;
    bool isMirrored = false;
    if (initial != nullptr) {
        // A mirrored initial transform: the same turn of the moving image as a mirrored search
        // result, then the rest of the transform on the turned image.
        isMirrored = initial->mirrored();
        const cv::Matx33d full =
            isMirrored ? initial->homogeneous() * flip : initial->homogeneous();
        start = atScale(fromHomogeneous(full), startScale);
    } else {
        RegistrationParams search = params;
        if (params.model == TransformModel::Translation) {
            search.maxRotationDeg = 0;  // the model can hold neither a rotation nor a mirror
            search.considerMirror = false;
        }
        const auto& [ref, mov] = levels.front();
        const Hypothesis best = globalSearch(ref, mov, search);
        isMirrored = best.mirrored;
        start = best.matrix;
    }
    if (isMirrored) {
        levels = pyramid(reference, moving, params.workingSide, params.pyramidLevels, true);
    }
    const auto& finest = levels.back();
    const auto toFull = [&](const cv::Matx23d& level) {
        const cv::Matx23d onTurned = fromScale(level, finest.first.scale);
        return isMirrored ? fromHomogeneous(toHomogeneous(onTurned) * flip) : onTurned;
    };

    // The requested model first. When it is implausible, the next simpler one is fitted from the
    // same start (affine -> similarity -> rigid). When it is plausible, its projections onto the
    // simpler models compete: the simplest whose score is within modelGain of it is kept, so
    // extra parameters stay only when they pay.
    const auto ladder = modelLadder(params.model);
    // A search result is already refined rigidly at the coarse level: half the budget is enough
    // there (measured on the ANHIR pairs: same TRE to 0.01 px).
    const int fitIterations =
        initial != nullptr ? params.iterations : std::max(5, params.iterations / 2);
    std::optional<PyramidFit> kept;
    TransformModel keptModel = ladder.front();
    double keptScore = -2;
    std::string rejected;  // why a richer model was not kept, when it was implausible
    for (auto model = ladder.rbegin(); model != ladder.rend(); ++model) {
        PyramidFit fit = fitPyramid(levels, start, startScale, *model, fitIterations);
        const double score = scoreAt(finest.first, finest.second, fit.finest);
        const std::string why = implausibility(Transform2D(toFull(fit.finest)), params.bounds);
        if (!why.empty() && std::next(model) != ladder.rend()) {
            rejected = fmt::format("{} fit implausible ({})", transformModelName(*model), why);
            continue;
        }
        kept = fit;
        keptModel = *model;
        keptScore = score;
        for (auto simpler = std::next(model); simpler != ladder.rend(); ++simpler) {
            const cv::Matx23d projected = projectToModel(fit.finest, *simpler);
            if (const double s = scoreAt(finest.first, finest.second, projected);
                simplerSuffices(s, score, params.modelGain)) {
                kept->finest = projected;
                keptModel = *simpler;
                keptScore = s;
            }
        }
        break;
    }
    // A registration that cannot improve an alignment leaves it alone: the identity competes as
    // the simplest model of all (its score within modelGain / 5 of the fit's keeps it).
    if (!isMirrored && initial == nullptr) {
        const cv::Matx23d identity(1, 0, 0, 0, 1, 0);  // the same at every scale
        if (const double s = scoreAt(finest.first, finest.second, identity);
            simplerSuffices(s, keptScore, params.modelGain / 5)) {
            kept->finest = identity;
            keptModel = ladder.front();
            keptScore = s;
        }
    }

    Transform2D result(toFull(kept->finest), keptModel);
    result.provenance = Provenance::Automatic;
    result.score = keptScore;
    std::vector<std::string> reasons;
    if (!kept->converged) {
        reasons.push_back("ECC did not converge");
    }
    if (result.score < params.acceptScore) {
        reasons.push_back(fmt::format("score {:.3f} below {}", result.score, params.acceptScore));
    }
    if (auto why = implausibility(result, params.bounds); !why.empty()) {
        reasons.push_back(
            fmt::format("{} fit implausible ({})", transformModelName(keptModel), why));
    }
    result.needsReview = !reasons.empty();
    if (result.needsReview && !rejected.empty()) {
        reasons.push_back(rejected);
    }
    result.review = fmt::format("{}", fmt::join(reasons, "; "));
    if (params.elastic) {
        return refineElastic(reference, moving, result, params.elasticParams);
    }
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
    return scoreAt(ref, mov, transform);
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
    out.elastic = transform.elastic;  // on the reference canvas: it stays where it was
    return out;
}

}  // namespace microvol::pipeline
