#include "pipeline/render/classifier_json.h"

#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "pipeline/core/json_nesting.h"

namespace microvol::pipeline {

namespace {

using nlohmann::json;

json colourJson(const glm::dvec3& c) {
    return json::array({c.r, c.g, c.b});
}

// Reads optional fields of one object, naming the path of a wrong one.
class Reader {
  public:
    Reader(const json& object, std::string path) : object_(object), path_(std::move(path)) {}

    Status number(const char* key, double& into) const {
        if (!object_.contains(key)) {
            return {};
        }
        const auto& v = object_[key];
        if (!v.is_number() || !std::isfinite(v.get<double>())) {
            return bad(key, "must be a finite number");
        }
        into = v.get<double>();
        return {};
    }
    Status colour(const char* key, glm::dvec3& into) const {
        if (!object_.contains(key)) {
            return {};
        }
        const auto& v = object_[key];
        if (!v.is_array() || v.size() != 3) {
            return bad(key, "must be [r, g, b] within 0..1");
        }
        for (std::size_t i = 0; i < 3; ++i) {
            if (!v[i].is_number() || !(v[i].get<double>() >= 0 && v[i].get<double>() <= 1)) {
                return bad(key, "must be [r, g, b] within 0..1");
            }
            into[static_cast<int>(i)] = v[i].get<double>();
        }
        return {};
    }
    Status text(const char* key, std::string& into) const {
        if (!object_.contains(key)) {
            return {};
        }
        if (!object_[key].is_string()) {
            return bad(key, "must be a string");
        }
        into = object_[key].get<std::string>();
        return {};
    }

  private:
    Status bad(const char* key, std::string_view rule) const {
        return fail(ErrorCode::InvalidArgument, "classifier: {}.{} {}", path_, key, rule);
    }
    const json& object_;
    std::string path_;
};

// The first failed status of several, or OK.
Status firstError(std::initializer_list<Status> statuses) {
    for (const auto& s : statuses) {
        if (!s) {
            return s;
        }
    }
    return {};
}

// The array `key` of `section`, each element an object; empty when absent.
Result<std::vector<json>> objects(const json& section, const char* key, const std::string& path) {
    std::vector<json> out;
    if (!section.contains(key)) {
        return out;
    }
    const auto& list = section[key];
    if (!list.is_array() || list.empty()) {
        return fail(ErrorCode::InvalidArgument, "classifier: {}.{} must be a non-empty array", path,
                    key);
    }
    for (std::size_t i = 0; i < list.size(); ++i) {
        if (!list[i].is_object()) {
            return fail(ErrorCode::InvalidArgument, "classifier: {}.{}[{}] must be an object", path,
                        key, i);
        }
        out.push_back(list[i]);
    }
    return out;
}

}  // namespace

std::string toJson(const ClassifierParams& p) {
    json j;
    j["kind"] = classifierName(p.kind);
    switch (p.kind) {
        case ClassifierKind::Density: {
            const auto& d = p.density;
            j["density"] = {{"l_inf", d.lInf},
                            {"l_sup", d.lSup},
                            {"l", d.l},
                            {"exp_constant", d.expConstant},
                            {"opacity_scale", d.opacityScale},
                            {"dense_colour", colourJson(d.denseColour)},
                            {"light_colour", colourJson(d.lightColour)}};
            break;
        }
        case ClassifierKind::Levoy: {
            json surfaces = json::array();
            for (const auto& s : p.levoy.surfaces) {
                surfaces.push_back({{"value", s.value},
                                    {"opacity", s.opacity},
                                    {"width", s.width},
                                    {"colour", colourJson(s.colour)}});
            }
            j["levoy"] = {{"gradient_threshold", p.levoy.gradientThreshold},
                          {"surfaces", std::move(surfaces)}};
            break;
        }
        case ClassifierKind::Drebin: {
            json materials = json::array();
            const auto list =
                p.drebin.materials.empty() ? drebinPaperMaterials() : p.drebin.materials;
            for (const auto& m : list) {
                materials.push_back({{"name", m.name},
                                     {"a", m.a},
                                     {"b", m.b},
                                     {"c", m.c},
                                     {"d", m.d},
                                     {"opacity", m.opacity},
                                     {"colour", colourJson(m.colour)}});
            }
            j["drebin"] = {{"materials", std::move(materials)}};
            break;
        }
    }
    return j.dump();
}

Result<ClassifierParams> classifierFromJson(std::string_view text) {
    if (auto ok = checkJsonNesting(text, "classifier"); !ok) {
        return tl::unexpected(ok.error());
    }
    json j;
    try {
        j = json::parse(text);
    } catch (const json::exception& e) {
        return fail(ErrorCode::InvalidArgument, "classifier: malformed JSON: {}", e.what());
    }
    if (!j.is_object() || !j.contains("kind") || !j["kind"].is_string()) {
        return fail(ErrorCode::InvalidArgument,
                    "classifier: \"kind\" must be one of density, levoy, drebin");
    }
    auto kind = parseClassifier(j["kind"].get<std::string>());
    if (!kind) {
        return tl::unexpected(kind.error());
    }
    ClassifierParams p;
    p.kind = *kind;
    const std::string section(classifierName(*kind));
    const json empty = json::object();
    if (j.contains(section) && !j[section].is_object()) {
        return fail(ErrorCode::InvalidArgument, "classifier: \"{}\" must be an object", section);
    }
    const json& s = j.contains(section) ? j[section] : empty;
    const Reader r(s, section);
    Status ok;
    switch (*kind) {
        case ClassifierKind::Density: {
            auto& d = p.density;
            ok = firstError(
                {r.number("l_inf", d.lInf), r.number("l_sup", d.lSup), r.number("l", d.l),
                 r.number("exp_constant", d.expConstant), r.number("opacity_scale", d.opacityScale),
                 r.colour("dense_colour", d.denseColour), r.colour("light_colour", d.lightColour)});
            break;
        }
        case ClassifierKind::Levoy: {
            ok = r.number("gradient_threshold", p.levoy.gradientThreshold);
            auto surfaces = objects(s, "surfaces", section);
            if (!surfaces) {
                return tl::unexpected(surfaces.error());
            }
            if (!surfaces->empty()) {
                p.levoy.surfaces.clear();
            }
            for (std::size_t i = 0; ok && i < surfaces->size(); ++i) {
                IsoSurface surface;
                const Reader e((*surfaces)[i], fmt::format("{}.surfaces[{}]", section, i));
                ok = firstError(
                    {e.number("value", surface.value), e.number("opacity", surface.opacity),
                     e.number("width", surface.width), e.colour("colour", surface.colour)});
                p.levoy.surfaces.push_back(surface);
            }
            break;
        }
        case ClassifierKind::Drebin: {
            auto materials = objects(s, "materials", section);
            if (!materials) {
                return tl::unexpected(materials.error());
            }
            for (std::size_t i = 0; ok && i < materials->size(); ++i) {
                Material m;
                const Reader e((*materials)[i], fmt::format("{}.materials[{}]", section, i));
                ok = firstError({e.text("name", m.name), e.number("a", m.a), e.number("b", m.b),
                                 e.number("c", m.c), e.number("d", m.d),
                                 e.number("opacity", m.opacity), e.colour("colour", m.colour)});
                p.drebin.materials.push_back(m);
            }
            break;
        }
    }
    if (!ok) {
        return tl::unexpected(ok.error());
    }
    if (auto valid = validate(p); !valid) {
        return tl::unexpected(valid.error());
    }
    return p;
}

}  // namespace microvol::pipeline
