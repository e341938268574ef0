#include "pipeline/render/classifier.h"

#include <algorithm>
#include <cmath>

#include "pipeline/core/enum_names.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kClassifierNames{std::array<std::pair<ClassifierKind, std::string_view>, 3>{{
    {ClassifierKind::Density, "density"},
    {ClassifierKind::Levoy, "levoy"},
    {ClassifierKind::Drebin, "drebin"},
}}};

double trapezoid(const Material& m, double f) {
    if (f < m.a || f > m.d) {
        return 0.0;
    }
    if (f < m.b) {
        return m.b > m.a ? (f - m.a) / (m.b - m.a) : 1.0;
    }
    if (f <= m.c) {
        return 1.0;
    }
    return m.d > m.c ? (m.d - f) / (m.d - m.c) : 1.0;
}

Status checkColour(const glm::dvec3& c, std::string_view what) {
    for (int i = 0; i < 3; ++i) {
        if (!(c[i] >= 0 && c[i] <= 1)) {
            return fail(ErrorCode::InvalidArgument, "{}: colour components must be within [0, 1]",
                        what);
        }
    }
    return {};
}

Status checkOpacity(double a, std::string_view what) {
    if (!(a >= 0 && a <= 1)) {
        return fail(ErrorCode::InvalidArgument, "{}: opacity must be within [0, 1], got {}", what,
                    a);
    }
    return {};
}

}  // namespace

std::string_view classifierName(ClassifierKind k) {
    return kClassifierNames.name(k);
}
Result<ClassifierKind> parseClassifier(std::string_view name) {
    return kClassifierNames.parse(name, "render: classifier");
}

std::vector<Material> drebinPaperMaterials() {
    return {
        {"nucleus", 0, 0, 30, 50, 0.9, {0.2, 0.2, 0.22}},
        {"cytoplasm", 30, 50, 120, 150, 0.06, {0.72, 0.72, 0.72}},
        {"membrane", 120, 150, 190, 215, 0.3, {0.92, 0.82, 0.62}},
        {"air", 190, 215, 255, 255, 0.0, {1, 1, 1}},
    };
}

Status validate(const ClassifierParams& p) {
    switch (p.kind) {
        case ClassifierKind::Density: {
            const auto& d = p.density;
            for (double v : {d.lInf, d.lSup, d.l}) {
                if (!(v >= 0 && v <= 255)) {
                    return fail(ErrorCode::InvalidArgument,
                                "density classifier: L_inf, L_sup and L must be within 0..255");
                }
            }
            if (!(d.lSup > d.lInf)) {
                return fail(ErrorCode::InvalidArgument,
                            "density classifier: L_sup must be > L_inf, got {} and {}", d.lSup,
                            d.lInf);
            }
            if (!(d.l > 0) || !(d.expConstant > 0) || !std::isfinite(d.expConstant)) {
                return fail(ErrorCode::InvalidArgument,
                            "density classifier: L and the exponent constant must be > 0");
            }
            if (!(d.opacityScale >= 0 && d.opacityScale <= 1)) {
                return fail(ErrorCode::InvalidArgument,
                            "density classifier: opacity scale must be within [0, 1], got {}",
                            d.opacityScale);
            }
            if (auto ok = checkColour(d.denseColour, "density classifier"); !ok) {
                return ok;
            }
            return checkColour(d.lightColour, "density classifier");
        }
        case ClassifierKind::Levoy: {
            if (p.levoy.surfaces.empty() || p.levoy.surfaces.size() > 16) {
                return fail(ErrorCode::InvalidArgument,
                            "levoy classifier: give 1..16 iso-surfaces, got {}",
                            p.levoy.surfaces.size());
            }
            for (const auto& s : p.levoy.surfaces) {
                if (!(s.value >= 0 && s.value <= 255) || !(s.width > 0) ||
                    !std::isfinite(s.width)) {
                    return fail(ErrorCode::InvalidArgument,
                                "levoy classifier: iso-value must be within 0..255 and width > 0");
                }
                if (auto ok = checkOpacity(s.opacity, "levoy classifier"); !ok) {
                    return ok;
                }
                if (auto ok = checkColour(s.colour, "levoy classifier"); !ok) {
                    return ok;
                }
            }
            if (!(p.levoy.gradientThreshold >= 0) || !std::isfinite(p.levoy.gradientThreshold)) {
                return fail(ErrorCode::InvalidArgument,
                            "levoy classifier: gradient threshold must be >= 0");
            }
            return {};
        }
        case ClassifierKind::Drebin: {
            for (const auto& m : p.drebin.materials) {
                if (!(m.a <= m.b && m.b <= m.c && m.c <= m.d) || m.a < 0 || m.d > 255) {
                    return fail(
                        ErrorCode::InvalidArgument,
                        "drebin classifier: material '{}' needs 0 <= a <= b <= c <= d <= 255",
                        m.name);
                }
                if (auto ok = checkOpacity(m.opacity, "drebin classifier"); !ok) {
                    return ok;
                }
                if (auto ok = checkColour(m.colour, "drebin classifier"); !ok) {
                    return ok;
                }
            }
            return {};
        }
    }
    return {};
}

double correctOpacity(double alpha, double stepVoxels) {
    return alpha >= 1.0 ? 1.0 : 1.0 - std::pow(1.0 - alpha, stepVoxels);
}

Rgba classifyDensity(const DensityParams& p, double f) {
    double d = 0.0;
    if (f < p.lInf) {
        d = 1.0;
    } else if (f < p.lSup) {
        d = (p.lSup - f) / std::abs(p.lSup - p.lInf);
    }
    const double alpha = f <= 1.0 ? 1.0 : std::exp(-f * f / (p.expConstant * p.l / 2.0));
    const glm::dvec3 c = d * p.denseColour + (1.0 - d) * p.lightColour;
    return {static_cast<float>(c.r), static_cast<float>(c.g), static_cast<float>(c.b),
            static_cast<float>(p.opacityScale * d * alpha)};
}

Rgba classifyDrebin(const std::vector<Material>& materials, double f) {
    double total = 0.0;
    for (const auto& m : materials) {
        total += trapezoid(m, f);
    }
    const double norm = total > 1.0 ? 1.0 / total : 1.0;
    double alpha = 0.0;
    glm::dvec3 colour(0.0);
    for (const auto& m : materials) {
        const double w = trapezoid(m, f) * norm * m.opacity;
        alpha += w;
        colour += w * m.colour;
    }
    if (alpha > 0) {
        colour /= alpha;
    }
    return {static_cast<float>(colour.r), static_cast<float>(colour.g),
            static_cast<float>(colour.b), static_cast<float>(std::min(alpha, 1.0))};
}

Rgba classifyLevoy(const LevoyParams& p, double f, double g) {
    if (g < p.gradientThreshold) {
        return {};
    }
    double transparency = 1.0;
    double weight = 0.0;
    glm::dvec3 colour(0.0);
    for (const auto& s : p.surfaces) {
        double a = 0.0;
        const double distance = std::abs(s.value - f);
        if (g > 0 && distance <= s.width * g) {
            a = s.opacity * (1.0 - distance / (s.width * g));
        } else if (g == 0 && distance == 0) {
            a = s.opacity;
        }
        transparency *= 1.0 - a;
        weight += a;
        colour += a * s.colour;
    }
    if (weight > 0) {
        colour /= weight;
    }
    return {static_cast<float>(colour.r), static_cast<float>(colour.g),
            static_cast<float>(colour.b), static_cast<float>(1.0 - transparency)};
}

ClassTable::ClassTable(const ClassifierParams& params, double stepVoxels) : table_(kEntries) {
    const auto materials =
        params.drebin.materials.empty() ? drebinPaperMaterials() : params.drebin.materials;
    for (int i = 0; i < kEntries; ++i) {
        const double level = static_cast<double>(i) / kLevelSteps;
        Rgba c = params.kind == ClassifierKind::Drebin ? classifyDrebin(materials, level)
                                                       : classifyDensity(params.density, level);
        c.a = static_cast<float>(correctOpacity(c.a, stepVoxels));
        table_[static_cast<std::size_t>(i)] = c;
    }
    // Sparse table: sparseMax_[k][i] = max opacity over entries [i, i + 2^k).
    sparseMax_.emplace_back(kEntries);
    for (int i = 0; i < kEntries; ++i) {
        sparseMax_[0][static_cast<std::size_t>(i)] = table_[static_cast<std::size_t>(i)].a;
    }
    for (int k = 1; (1 << k) <= kEntries; ++k) {
        const auto& previous = sparseMax_.back();
        std::vector<float> level(static_cast<std::size_t>(kEntries - (1 << k) + 1));
        for (std::size_t i = 0; i < level.size(); ++i) {
            level[i] = std::max(previous[i], previous[i + (1u << (k - 1))]);
        }
        sparseMax_.push_back(std::move(level));
    }
}

float ClassTable::maxOpacity(float lo, float hi) const {
    const int a = std::clamp(static_cast<int>(std::floor(lo * kLevelSteps)), 0, kEntries - 1);
    const int b = std::clamp(static_cast<int>(std::ceil(hi * kLevelSteps)), 0, kEntries - 1);
    if (b < a) {
        return 0.0f;
    }
    const int length = b - a + 1;
    int k = 0;
    while ((2 << k) <= length) {
        ++k;
    }
    return std::max(
        sparseMax_[static_cast<std::size_t>(k)][static_cast<std::size_t>(a)],
        sparseMax_[static_cast<std::size_t>(k)][static_cast<std::size_t>(b - (1 << k) + 1)]);
}

}  // namespace microvol::pipeline
