#include "pipeline/register/stack_alignment.h"

#include <algorithm>
#include <cmath>

namespace microvol::pipeline {

namespace {

// Weight of an expert's link relative to an automatic one that fits: the solve moves the
// neighbours to it, not it to them.
constexpr double kExpertWeight = 100.0;

// How much an automatic link counts: score^4 (floored at 0.05^4), so a pair that fits worse
// than its neighbours' pairs counts less — a torn section's links at 0.6 count 1/7 of links at
// 0.99 and cannot drag the slices registered well to it. The expert's links count kExpertWeight.
double evidence(const StackLink& link) {
    if (link.transform.provenance == Provenance::Manual) {
        return kExpertWeight;
    }
    const double s = std::clamp(link.transform.score, 0.05, 1.0);
    return s * s * s * s;
}

// The rigid motion (rotation + translation, with the reflection of `m` kept) that best maps the
// points p to m p in least squares (Procrustes).
Transform2D nearestRigid(const Transform2D& m, const std::vector<cv::Point2d>& points) {
    const bool reflect = m.mirrored();
    cv::Point2d sourceMean(0, 0);
    cv::Point2d targetMean(0, 0);
    std::vector<cv::Point2d> source;
    std::vector<cv::Point2d> target;
    for (const auto& p : points) {
        source.emplace_back(p.x, reflect ? -p.y : p.y);
        target.push_back(m.apply(p));
        sourceMean += source.back();
        targetMean += target.back();
    }
    sourceMean *= 1.0 / static_cast<double>(points.size());
    targetMean *= 1.0 / static_cast<double>(points.size());
    double sxx = 0;  // Σ dot, Σ cross of the centred point pairs
    double sxy = 0;
    for (std::size_t k = 0; k < points.size(); ++k) {
        const cv::Point2d s = source[k] - sourceMean;
        const cv::Point2d t = target[k] - targetMean;
        sxx += s.x * t.x + s.y * t.y;
        sxy += s.x * t.y - s.y * t.x;
    }
    const double theta = std::atan2(sxy, sxx);
    const double c = std::cos(theta);
    const double s = std::sin(theta);
    // x -> R F x + t with F the reflection (or identity) and t = mean(target) − R mean(source).
    const double f = reflect ? -1.0 : 1.0;
    const cv::Point2d t(targetMean.x - (c * sourceMean.x - s * sourceMean.y),
                        targetMean.y - (s * sourceMean.x + c * sourceMean.y));
    return Transform2D(cv::Matx23d(c, -s * f, t.x, s, c * f, t.y));
}

// The same transform with its area scale brought to 1 about the slice centre `centre`:
// A'(p) = A(centre + (p − centre) / sqrt|det|).
Transform2D areaPreserved(const Transform2D& t, const cv::Point2d& centre) {
    const auto& m = t.matrix();
    const double det = std::abs(m(0, 0) * m(1, 1) - m(0, 1) * m(1, 0));
    if (!(det > 1e-12)) {
        return t;
    }
    const double k = 1.0 / std::sqrt(det);
    return t.compose(Transform2D(cv::Matx23d(k, 0, centre.x * (1 - k), 0, k, centre.y * (1 - k))));
}

}  // namespace

Status validate(const StackAlignmentParams& p) {
    if (p.neighbours < 1 || p.neighbours > 5) {
        return fail(ErrorCode::InvalidArgument, "stack: neighbours must be within 1..5, got {}",
                    p.neighbours);
    }
    if (p.window < 1 || p.window > 64) {
        return fail(ErrorCode::InvalidArgument, "stack: window must be within 1..64, got {}",
                    p.window);
    }
    if (!(p.rigidity >= 0 && p.rigidity <= 10)) {
        return fail(ErrorCode::InvalidArgument, "stack: rigidity must be within 0..10, got {}",
                    p.rigidity);
    }
    if (p.iterations < 1 || p.iterations > 50) {
        return fail(ErrorCode::InvalidArgument, "stack: iterations must be within 1..50, got {}",
                    p.iterations);
    }
    if (!(p.robustPx >= 0 && std::isfinite(p.robustPx))) {
        return fail(ErrorCode::InvalidArgument, "stack: robust scale must be >= 0 px, got {}",
                    p.robustPx);
    }
    return {};
}

StackAligner::StackAligner(cv::Size sliceSize, StackAlignmentParams params)
    : size_(sliceSize), params_(params) {
    for (int j = 0; j < 3; ++j) {
        for (int i = 0; i < 3; ++i) {
            points_.emplace_back(0.5 * i * (size_.width - 1), 0.5 * j * (size_.height - 1));
        }
    }
    if (params_.robustPx <= 0) {
        params_.robustPx = 0.01 * std::hypot(size_.width, size_.height);
    }
}

Result<int> StackAligner::add(const std::vector<StackLink>& links) {
    const int n = static_cast<int>(toFirst_.size());
    std::vector<StackLink> accepted;
    std::vector<StackLink> flagged;
    std::vector<StackLink> expert;
    for (const auto& link : links) {
        if (link.moving != n || link.reference < 0 || link.reference >= n) {
            return fail(ErrorCode::InvalidArgument,
                        "stack: link {} -> {} does not join slice {} to an earlier slice",
                        link.moving, link.reference, n);
        }
        if (link.transform.provenance == Provenance::Manual) {
            expert.push_back(link);
        } else {
            (link.transform.needsReview ? flagged : accepted).push_back(link);
        }
    }
    // An expert's placement replaces the automatic ones. Otherwise flagged links stand in only
    // when nothing better is there: the best-scored one. A slice given no link at all is
    // stacked as captured by request (registration off), not for want of evidence.
    const bool unsupported = expert.empty() && accepted.empty() && !flagged.empty();
    if (!expert.empty()) {
        accepted = std::move(expert);
    } else if (accepted.empty() && !flagged.empty()) {
        accepted.push_back(*std::max_element(flagged.begin(), flagged.end(),
                                             [](const StackLink& a, const StackLink& b) {
                                                 return a.transform.score < b.transform.score;
                                             }));
    }
    if (n == 0) {
        raw_.emplace_back();
    } else if (accepted.empty()) {
        raw_.push_back(raw_.back());  // no evidence: where its predecessor lies
    } else {
        // Start from the nearest accepted neighbour's chain.
        const auto& nearest = *std::max_element(
            accepted.begin(), accepted.end(),
            [](const StackLink& a, const StackLink& b) { return a.reference < b.reference; });
        raw_.push_back(
            raw_[static_cast<std::size_t>(nearest.reference)].compose(nearest.transform));
    }
    links_.push_back(std::move(accepted));
    unsupported_.push_back(n > 0 && unsupported);
    toFirst_.emplace_back();
    const int first = std::max(1, n - params_.window + 1);
    if (n > 0) {
        solveWindow(first);
    }
    const cv::Point2d centre((size_.width - 1) / 2.0, (size_.height - 1) / 2.0);
    int changed = n;
    for (int i = std::min(first, n); i <= n; ++i) {
        const auto k = static_cast<std::size_t>(i);
        Transform2D next(
            (params_.preserveArea && i > 0 ? areaPreserved(raw_[k], centre) : raw_[k]).matrix());
        next.provenance = Provenance::Automatic;
        for (const auto& link : links_[k]) {
            if (link.transform.provenance == Provenance::Manual) {
                // Exactly where the expert put it over its (final) reference: what the blink
                // comparator showed, whatever the area constraint did to the reference.
                next = Transform2D(toFirst_[static_cast<std::size_t>(link.reference)]
                                       .compose(link.transform)
                                       .matrix());
                next.provenance = Provenance::Manual;
            }
        }
        next.needsReview = unsupported_[k];
        next.review = unsupported_[k] ? "placed without an accepted registration" : "";
        bool same = i < n;
        for (int e = 0; e < 6 && same; ++e) {
            same = std::abs(next.matrix().val[e] - toFirst_[k].matrix().val[e]) < 1e-9;
        }
        if (!same) {
            changed = std::min(changed, i);
        }
        toFirst_[k] = next;
    }
    return changed;
}

void StackAligner::solveWindow(int first) {
    const int last = static_cast<int>(raw_.size()) - 1;
    const int count = last - first + 1;
    const int unknowns = 3 * count;  // per row of the matrix (x and y rows solve separately)
    const double c2 = params_.robustPx * params_.robustPx;
    const double pointWeight = 1.0 / static_cast<double>(points_.size());
    for (int round = 0; round < params_.iterations; ++round) {
        cv::Mat normal = cv::Mat::zeros(unknowns, unknowns, CV_64F);
        cv::Mat rhs = cv::Mat::zeros(unknowns, 2, CV_64F);
        // Adds w (a·u_i − b·u_j − known)² for one point: a, b the points' homogeneous rows, i, j
        // window positions (−1: held slice, its contribution `known` moved to the right side).
        const auto addTerm = [&](int i, const cv::Point2d& a, int j, const cv::Point2d& b,
                                 const cv::Point2d& known, double w) {
            const double va[3] = {a.x, a.y, 1.0};
            const double vb[3] = {b.x, b.y, 1.0};
            for (int r = 0; r < 3; ++r) {
                for (int s = 0; s < 3; ++s) {
                    normal.at<double>(3 * i + r, 3 * i + s) += w * va[r] * va[s];
                    if (j >= 0) {
                        normal.at<double>(3 * i + r, 3 * j + s) -= w * va[r] * vb[s];
                        normal.at<double>(3 * j + r, 3 * i + s) -= w * vb[r] * va[s];
                        normal.at<double>(3 * j + r, 3 * j + s) += w * vb[r] * vb[s];
                    }
                }
                rhs.at<double>(3 * i + r, 0) += w * va[r] * known.x;
                rhs.at<double>(3 * i + r, 1) += w * va[r] * known.y;
                if (j >= 0) {
                    rhs.at<double>(3 * j + r, 0) -= w * vb[r] * known.x;
                    rhs.at<double>(3 * j + r, 1) -= w * vb[r] * known.y;
                }
            }
        };
        for (int m = first; m <= last; ++m) {
            const int i = m - first;
            for (const auto& link : links_[static_cast<std::size_t>(m)]) {
                const int j = link.reference >= first ? link.reference - first : -1;
                const auto& am = raw_[static_cast<std::size_t>(m)];
                const auto& ar = raw_[static_cast<std::size_t>(link.reference)];
                double residual = 0;
                for (const auto& p : points_) {
                    const cv::Point2d d = am.apply(p) - ar.apply(link.transform.apply(p));
                    residual += d.dot(d);
                }
                residual *= pointWeight;
                // An expert's link holds (it is not down-weighted as an outlier).
                const double w = link.transform.provenance == Provenance::Manual
                                     ? pointWeight * kExpertWeight
                                     : pointWeight * evidence(link) * c2 / (c2 + residual);
                for (const auto& p : points_) {
                    const cv::Point2d q = link.transform.apply(p);
                    const cv::Point2d known = j >= 0 ? cv::Point2d(0, 0) : ar.apply(q);
                    addTerm(i, p, j, q, known, w);
                }
            }
            // The pull toward rigid is relative to the slice's own evidence, so that a series
            // of low-scoring (cross-stain) pairs is not held more rigid than one of good pairs;
            // none for a slice an expert placed (its links are the expert's alone).
            const auto& own = links_[static_cast<std::size_t>(m)];
            double meanEvidence = own.empty() ? 1.0 : 0.0;
            for (const auto& link : own) {
                if (link.transform.provenance != Provenance::Manual) {
                    meanEvidence += evidence(link) / static_cast<double>(own.size());
                }
            }
            const Transform2D rigid = nearestRigid(raw_[static_cast<std::size_t>(m)], points_);
            for (const auto& p : points_) {
                addTerm(i, p, -1, p, rigid.apply(p), pointWeight * params_.rigidity * meanEvidence);
            }
        }
        cv::Mat solution;
        if (!cv::solve(normal, rhs, solution, cv::DECOMP_CHOLESKY)) {
            cv::solve(normal, rhs, solution, cv::DECOMP_SVD);
        }
        for (int i = 0; i < count; ++i) {
            cv::Matx23d a;
            for (int s = 0; s < 3; ++s) {
                a(0, s) = solution.at<double>(3 * i + s, 0);
                a(1, s) = solution.at<double>(3 * i + s, 1);
            }
            raw_[static_cast<std::size_t>(first + i)] = Transform2D(a);
        }
    }
}

}  // namespace microvol::pipeline
