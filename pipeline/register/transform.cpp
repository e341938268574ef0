#include "pipeline/register/transform.h"

#include <cmath>
#include <numbers>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "pipeline/core/enum_names.h"
#include "pipeline/core/frame.h"
#include "pipeline/core/json_nesting.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kModelNames{std::array<std::pair<TransformModel, std::string_view>, 4>{{
    {TransformModel::Translation, "translation"},
    {TransformModel::Rigid, "rigid"},
    {TransformModel::Similarity, "similarity"},
    {TransformModel::Affine, "affine"},
}}};

constexpr double kDegPerRad = 180.0 / std::numbers::pi;

cv::Matx23d fromHomogeneous(const cv::Matx33d& h) {
    return cv::Matx23d(h(0, 0), h(0, 1), h(0, 2), h(1, 0), h(1, 1), h(1, 2));
}

}  // namespace

std::string_view transformModelName(TransformModel model) {
    return kModelNames.name(model);
}

Result<TransformModel> parseTransformModel(std::string_view name) {
    return kModelNames.parse(name, "registration: model");
}

Transform2D::Transform2D(const cv::Matx23d& matrix, TransformModel m) : model(m), matrix_(matrix) {}

Transform2D Transform2D::fromParams(const TransformParams& p, TransformModel m) {
    const double theta = p.rotationDeg / kDegPerRad;
    const double cs = std::cos(theta);
    const double sn = std::sin(theta);
    // R * S * K with S = diag(sx, sy), K = [[1, k], [0, 1]]: S*K = [[sx, sx*k], [0, sy]].
    const double u00 = p.scaleX;
    const double u01 = p.scaleX * p.skew;
    const double u11 = p.scaleY;
    return Transform2D(cv::Matx23d(cs * u00, cs * u01 - sn * u11, p.tx,  //
                                   sn * u00, sn * u01 + cs * u11, p.ty),
                       m);
}

Transform2D Transform2D::translation(double tx, double ty) {
    return Transform2D(cv::Matx23d(1, 0, tx, 0, 1, ty), TransformModel::Translation);
}

cv::Matx33d Transform2D::homogeneous() const {
    const auto& m = matrix_;
    return cv::Matx33d(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2), 0, 0, 1);
}

TransformParams Transform2D::params() const {
    // QR-style split of the linear part: the first column fixes rotation and scale_x; the
    // rest is the upper-triangular factor [[sx, sx*k], [0, sy]].
    const double a = matrix_(0, 0);
    const double b = matrix_(0, 1);
    const double c = matrix_(1, 0);
    const double d = matrix_(1, 1);
    TransformParams p;
    p.scaleX = std::hypot(a, c);
    const double theta = std::atan2(c, a);
    p.rotationDeg = theta * kDegPerRad;
    const double cs = std::cos(theta);
    const double sn = std::sin(theta);
    const double u01 = cs * b + sn * d;  // R^T applied to the second column
    p.scaleY = -sn * b + cs * d;
    p.skew = p.scaleX > 0 ? u01 / p.scaleX : 0.0;
    p.tx = matrix_(0, 2);
    p.ty = matrix_(1, 2);
    return p;
}

cv::Point2d Transform2D::apply(const cv::Point2d& q) const {
    const auto& m = matrix_;
    return {m(0, 0) * q.x + m(0, 1) * q.y + m(0, 2), m(1, 0) * q.x + m(1, 1) * q.y + m(1, 2)};
}

namespace {

// Where warping with `t` samples its moving image for target point p: A⁻¹(p + d(p)).
cv::Point2d sourceOf(const Transform2D& t, const cv::Matx33d& inverseMatrix, cv::Point2d p) {
    if (t.elastic) {
        p += t.elastic->at(p);
    }
    return {inverseMatrix(0, 0) * p.x + inverseMatrix(0, 1) * p.y + inverseMatrix(0, 2),
            inverseMatrix(1, 0) * p.x + inverseMatrix(1, 1) * p.y + inverseMatrix(1, 2)};
}

}  // namespace

Transform2D Transform2D::compose(const Transform2D& other) const {
    Transform2D out(fromHomogeneous(homogeneous() * other.homogeneous()),
                    std::max(model, other.model));
    out.provenance = provenance == Provenance::Manual || other.provenance == Provenance::Manual
                         ? Provenance::Manual
                         : Provenance::Automatic;
    if (!elastic && !other.elastic) {
        return out;
    }
    // At every node p of the result's grid: the point of other's source both warps sample, s,
    // and the displacement that makes the composed matrix C sample there: C(s) − p.
    const DisplacementField& layout = elastic ? *elastic : *other.elastic;
    const cv::Matx33d thisInverse = homogeneous().inv();
    const cv::Matx33d otherInverse = other.homogeneous().inv();
    cv::Mat grid(DisplacementField::gridSize(layout.canvas(), layout.spacing()), CV_32FC2);
    for (int r = 0; r < grid.rows; ++r) {
        for (int c = 0; c < grid.cols; ++c) {
            const cv::Point2d p(c * layout.spacing(), r * layout.spacing());
            const cv::Point2d source =
                sourceOf(other, otherInverse, sourceOf(*this, thisInverse, p));
            const cv::Point2d d = out.apply(source) - p;
            grid.at<cv::Vec2f>(r, c) = cv::Vec2f(static_cast<float>(d.x), static_cast<float>(d.y));
        }
    }
    // Finite by construction (finite matrices and fields), and of the layout's size.
    out.elastic = std::make_shared<const DisplacementField>(
        *DisplacementField::create(layout.canvas(), layout.spacing(), grid));
    return out;
}

Transform2D Transform2D::affine() const {
    Transform2D out = *this;
    out.elastic.reset();
    return out;
}

Result<Transform2D> Transform2D::inverse() const {
    if (elastic) {
        return fail(ErrorCode::InvalidArgument,
                    "transform: an elastic transform has no closed-form inverse");
    }
    const double det = matrix_(0, 0) * matrix_(1, 1) - matrix_(0, 1) * matrix_(1, 0);
    if (!(std::abs(det) >= 1e-12)) {
        return fail(ErrorCode::InvalidArgument, "transform: matrix is singular (det = {})", det);
    }
    Transform2D out(fromHomogeneous(homogeneous().inv()), model);
    out.provenance = provenance;
    out.score = score;
    out.needsReview = needsReview;
    out.review = review;
    return out;
}

bool Transform2D::mirrored() const {
    return matrix_(0, 0) * matrix_(1, 1) - matrix_(0, 1) * matrix_(1, 0) < 0;
}

std::string toJson(const Transform2D& t) {
    const auto& m = t.matrix();
    const auto p = t.params();
    nlohmann::ordered_json j;
    j["model"] = transformModelName(t.model);
    j["provenance"] = t.provenance == Provenance::Manual ? "manual" : "automatic";
    j["matrix"] = {{m(0, 0), m(0, 1), m(0, 2)}, {m(1, 0), m(1, 1), m(1, 2)}};
    j["scale_x"] = p.scaleX;
    j["scale_y"] = p.scaleY;
    j["rotation_deg"] = p.rotationDeg;
    j["skew"] = p.skew;
    j["tx"] = p.tx;
    j["ty"] = p.ty;
    j["mirrored"] = t.mirrored();
    j["score"] = t.score;
    j["needs_review"] = t.needsReview;
    if (!t.review.empty()) {
        j["review"] = t.review;
    }
    if (t.elastic) {
        const cv::Mat& grid = t.elastic->grid();
        nlohmann::ordered_json dx = nlohmann::ordered_json::array();
        nlohmann::ordered_json dy = nlohmann::ordered_json::array();
        // The grid holds values rounded to 0.001 px: printed as such, they read back exactly.
        const auto printable = [](float v) { return std::round(double(v) * 1000.0) / 1000.0; };
        for (int r = 0; r < grid.rows; ++r) {
            nlohmann::ordered_json rowX = nlohmann::ordered_json::array();
            nlohmann::ordered_json rowY = nlohmann::ordered_json::array();
            for (int c = 0; c < grid.cols; ++c) {
                const auto v = grid.at<cv::Vec2f>(r, c);
                rowX.push_back(printable(v[0]));
                rowY.push_back(printable(v[1]));
            }
            dx.push_back(std::move(rowX));
            dy.push_back(std::move(rowY));
        }
        nlohmann::ordered_json e;
        e["canvas"] = {t.elastic->canvas().width, t.elastic->canvas().height};
        e["spacing"] = t.elastic->spacing();
        e["dx"] = std::move(dx);
        e["dy"] = std::move(dy);
        j["elastic"] = std::move(e);
    }
    return j.dump();
}

namespace {

Result<DisplacementField> elasticFromJson(const nlohmann::json& e) {
    const auto bad = [](std::string_view rule) {
        return fail(ErrorCode::InvalidArgument, "transform: \"elastic\" {}", rule);
    };
    if (!e.is_object()) {
        return bad("must be an object {\"canvas\", \"spacing\", \"dx\", \"dy\"}");
    }
    const auto isCount = [](const nlohmann::json& v, std::int64_t most) {
        return v.is_number_integer() && v.get<std::int64_t>() >= 1 && v.get<std::int64_t>() <= most;
    };
    if (!e.contains("canvas") || !e["canvas"].is_array() || e["canvas"].size() != 2 ||
        !isCount(e["canvas"][0], kMaxImageSide) || !isCount(e["canvas"][1], kMaxImageSide)) {
        return bad(fmt::format("\"canvas\" must be [width, height], 1..{} px", kMaxImageSide));
    }
    if (!e.contains("spacing") || !isCount(e["spacing"], kMaxImageSide)) {
        return bad(fmt::format("\"spacing\" must be an integer within 1..{} px", kMaxImageSide));
    }
    const cv::Size canvas(e["canvas"][0].get<int>(), e["canvas"][1].get<int>());
    const int spacing = e["spacing"].get<int>();
    const cv::Size size = DisplacementField::gridSize(canvas, spacing);
    // The shape first: the grid is allocated only for as many numbers as the JSON holds.
    for (const char* key : {"dx", "dy"}) {
        const auto& rows = e.contains(key) ? e[key] : nlohmann::json();
        bool shaped = rows.is_array() && rows.size() == static_cast<std::size_t>(size.height);
        for (std::size_t r = 0; shaped && r < rows.size(); ++r) {
            shaped = rows[r].is_array() && rows[r].size() == static_cast<std::size_t>(size.width);
        }
        if (!shaped) {
            return bad(
                fmt::format("\"{}\" must be {} rows of {} numbers (px) for a {}x{} canvas "
                            "at spacing {}",
                            key, size.height, size.width, canvas.width, canvas.height, spacing));
        }
    }
    cv::Mat grid(size, CV_32FC2);
    for (int k = 0; k < 2; ++k) {
        const char* key = k == 0 ? "dx" : "dy";
        for (int r = 0; r < size.height; ++r) {
            const auto& row = e[key][static_cast<std::size_t>(r)];
            for (int c = 0; c < size.width; ++c) {
                const auto& v = row[static_cast<std::size_t>(c)];
                if (!v.is_number() || !std::isfinite(v.get<double>())) {
                    return bad(
                        fmt::format("\"{}\"[{}][{}] must be a finite number (px)", key, r, c));
                }
                grid.at<cv::Vec2f>(r, c)[k] = static_cast<float>(v.get<double>());
            }
        }
    }
    return DisplacementField::create(canvas, spacing, grid);
}

}  // namespace

Result<Transform2D> transformFromJson(std::string_view text) {
    if (auto ok = checkJsonNesting(text, "transform"); !ok) {
        return tl::unexpected(ok.error());
    }
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        return fail(ErrorCode::InvalidArgument, "transform: malformed JSON: {}", e.what());
    }
    if (!j.is_object() || !j.contains("matrix") || !j["matrix"].is_array() ||
        j["matrix"].size() != 2) {
        return fail(ErrorCode::InvalidArgument,
                    "transform: \"matrix\" must be [[a, b, tx], [c, d, ty]]");
    }
    cv::Matx23d m;
    for (int r = 0; r < 2; ++r) {
        const auto& row = j["matrix"][static_cast<std::size_t>(r)];
        if (!row.is_array() || row.size() != 3) {
            return fail(ErrorCode::InvalidArgument,
                        "transform: \"matrix\" must be [[a, b, tx], [c, d, ty]]");
        }
        for (int c = 0; c < 3; ++c) {
            const auto& v = row[static_cast<std::size_t>(c)];
            if (!v.is_number() || !std::isfinite(v.get<double>())) {
                return fail(ErrorCode::InvalidArgument,
                            "transform: matrix entry [{}][{}] must be a finite number", r, c);
            }
            m(r, c) = v.get<double>();
        }
    }
    Transform2D t(m);
    if (j.contains("model")) {
        if (!j["model"].is_string()) {
            return fail(ErrorCode::InvalidArgument, "transform: \"model\" must be a string");
        }
        auto model = parseTransformModel(j["model"].get<std::string>());
        if (!model) {
            return tl::unexpected(model.error());
        }
        t.model = *model;
    }
    for (const char* key : {"provenance", "review"}) {
        if (j.contains(key) && !j[key].is_string()) {
            return fail(ErrorCode::InvalidArgument, "transform: \"{}\" must be a string", key);
        }
    }
    if (j.contains("score") &&
        (!j["score"].is_number() || !std::isfinite(j["score"].get<double>()))) {
        return fail(ErrorCode::InvalidArgument, "transform: \"score\" must be a finite number");
    }
    if (j.contains("needs_review") && !j["needs_review"].is_boolean()) {
        return fail(ErrorCode::InvalidArgument,
                    "transform: \"needs_review\" must be true or false");
    }
    const std::string provenance = j.value("provenance", "manual");
    if (provenance != "manual" && provenance != "automatic") {
        return fail(ErrorCode::InvalidArgument,
                    "transform: provenance '{}' is unknown (valid: automatic, manual)", provenance);
    }
    t.provenance = provenance == "automatic" ? Provenance::Automatic : Provenance::Manual;
    t.score = j.value("score", 0.0);
    t.needsReview = j.value("needs_review", false);
    t.review = j.value("review", "");
    if (auto inv = t.inverse(); !inv) {
        return tl::unexpected(inv.error());
    }
    if (j.contains("elastic")) {
        auto field = elasticFromJson(j["elastic"]);
        if (!field) {
            return tl::unexpected(field.error());
        }
        t.elastic = std::make_shared<const DisplacementField>(std::move(*field));
    }
    return t;
}

Result<int> referenceIndex(const ReferenceChoice& reference, int count) {
    int r = 0;
    switch (reference.kind) {
        case ReferenceChoice::Kind::First:
            r = 0;
            break;
        case ReferenceChoice::Kind::Middle:
            r = (count - 1) / 2;
            break;
        case ReferenceChoice::Kind::Index:
            r = reference.index;
            break;
    }
    if (r < 0 || r >= count) {
        return fail(ErrorCode::OutOfRange, "stack: reference slice {} is outside 0..{}", r,
                    count - 1);
    }
    return r;
}

}  // namespace microvol::pipeline
