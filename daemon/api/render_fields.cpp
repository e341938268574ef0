#include "daemon/api/render_fields.h"

#include <string>
#include <type_traits>

#include "daemon/api/message_fields.h"

namespace microvol::api {

namespace {

using pipeline::RenderParams;
using P = RenderParams;

template <typename T>
Status assign(Result<T> parsed, T& into) {
    if (!parsed) {
        return tl::unexpected(parsed.error());
    }
    into = *parsed;
    return {};
}

}  // namespace

const std::vector<RenderField>& renderFields() {
    using R = RenderRole;
    static const std::vector<RenderField> fields{
        {"width", "width", "image width, px", +[](P& p) -> int& { return p.width; }},
        {"height", "height", "image height, px", +[](P& p) -> int& { return p.height; }},
        {"azimuth", "azimuth_deg", "degrees", +[](P& p) -> double& { return p.camera.azimuthDeg; }},
        {"elevation", "elevation_deg", "degrees",
         +[](P& p) -> double& { return p.camera.elevationDeg; }},
        {"roll", "roll_deg", "degrees", +[](P& p) -> double& { return p.camera.rollDeg; }},
        {"zoom", "zoom", "> 1 magnifies", +[](P& p) -> double& { return p.camera.zoom; }},
        {"projection", "projection", "ortho|perspective",
         RenderChoice{+[](const P& p) { return pipeline::projectionName(p.camera.projection); },
                      +[](P& p, std::string_view name) {
                          return assign(pipeline::parseProjection(name), p.camera.projection);
                      }}},
        {"fov", "field_of_view_deg", "perspective field of view, degrees",
         +[](P& p) -> double& { return p.camera.fieldOfViewDeg; }},
        {"classifier", "classifier", "density|levoy|drebin",
         RenderChoice{+[](const P& p) { return pipeline::classifierName(p.classifier.kind); },
                      +[](P& p, std::string_view name) {
                          return assign(pipeline::parseClassifier(name), p.classifier.kind);
                      }},
         R::ClassifierKind},
        {"colour", "colour", "classifier|slices (RGB sections)|labels (the nuclei)|zones",
         RenderChoice{+[](const P& p) { return pipeline::colourSourceName(p.colourSource); },
                      +[](P& p, std::string_view name) {
                          return assign(pipeline::parseColourSource(name), p.colourSource);
                      }}},
        {"step", "step_voxels", "sample distance, voxels",
         +[](P& p) -> double& { return p.stepVoxels; }},
        {"shading", "shading", "on|off",
         RenderSwitch{+[](P& p) -> bool& { return p.shading.enabled; }}},
        {"attenuation", "attenuation", "on|off",
         RenderSwitch{+[](P& p) -> bool& { return p.attenuation.enabled; }}},
        {"attenuation-constant", "attenuation_constant", "eq. 7's constant, voxels²",
         +[](P& p) -> double& { return p.attenuation.constant; }},
        {"preview", "preview", "Half resolution, double step (interactive use)",
         RenderSwitch{+[](P& p) -> bool& { return p.preview; }, true}},
        {"l-inf", "density_l_inf", "density: L_inf",
         +[](P& p) -> double& { return p.classifier.density.lInf; }, R::ClassifierParameter},
        {"l-sup", "density_l_sup", "density: L_sup",
         +[](P& p) -> double& { return p.classifier.density.lSup; }, R::ClassifierParameter},
        {"l", "density_l", "density: L of eq. 2",
         +[](P& p) -> double& { return p.classifier.density.l; }, R::ClassifierParameter},
        {"exp-constant", "density_exp_constant", "density: the constant of eq. 2 (paper 10)",
         +[](P& p) -> double& { return p.classifier.density.expConstant; }, R::ClassifierParameter},
        {"opacity-scale", "opacity_scale", "density: scales every opacity",
         +[](P& p) -> double& { return p.classifier.density.opacityScale; },
         R::ClassifierParameter},
        {"iso", "iso_value", "levoy: iso-value",
         +[](P& p) -> double& { return p.classifier.levoy.surfaces.front().value; },
         R::ClassifierParameter},
        {"iso-opacity", "iso_opacity", "levoy: alpha_v",
         +[](P& p) -> double& { return p.classifier.levoy.surfaces.front().opacity; },
         R::ClassifierParameter},
        {"iso-width", "iso_width", "levoy: r, voxels",
         +[](P& p) -> double& { return p.classifier.levoy.surfaces.front().width; },
         R::ClassifierParameter},
        {"gradient-threshold", "gradient_threshold", "levoy: gray levels per voxel",
         +[](P& p) -> double& { return p.classifier.levoy.gradientThreshold; },
         R::ClassifierParameter},
        // Offline only: the Phong coefficients.
        {"ambient", "", "Phong: Ka", +[](P& p) -> double& { return p.shading.ambient; }},
        {"diffuse", "", "Phong: Kd", +[](P& p) -> double& { return p.shading.diffuse; }},
        {"specular", "", "Phong: Ks", +[](P& p) -> double& { return p.shading.specular; }},
        {"specular-exponent", "", "Phong: n", +[](P& p) -> double& { return p.shading.exponent; }},
    };
    return fields;
}

Status setFromText(const RenderField& field, RenderParams& params, std::string_view text) {
    if (const auto* choice = std::get_if<RenderChoice>(&field.value)) {
        return choice->set(params, text);
    }
    if (const auto* onOff = std::get_if<RenderSwitch>(&field.value)) {
        if (text != "on" && text != "off") {
            return fail(ErrorCode::InvalidArgument, "render: {} must be on or off, got '{}'",
                        field.option, text);
        }
        onOff->ref(params) = text == "on";
        return {};
    }
    return fail(ErrorCode::Internal, "render: --{} is a number, not text", field.option);
}

std::string textOf(const RenderField& field, const RenderParams& params) {
    if (const auto* choice = std::get_if<RenderChoice>(&field.value)) {
        return std::string(choice->name(params));
    }
    if (const auto* onOff = std::get_if<RenderSwitch>(&field.value)) {
        RenderParams copy = params;  // the table's references are to a mutable record
        return onOff->ref(copy) ? "on" : "off";
    }
    return {};
}

void toApi(const RenderParams& params, const std::function<bool(const RenderField&)>& include,
           v1::RenderParameters* message) {
    RenderParams p = params;  // the table's references are to a mutable record
    const auto* descriptor = message->GetDescriptor();
    for (const RenderField& field : renderFields()) {
        const auto* f =
            field.api.empty() ? nullptr : descriptor->FindFieldByName(std::string(field.api));
        if (f == nullptr || !include(field)) {
            continue;  // offline only (RenderFields.EveryApiNameIsInTheMessage keeps names right)
        }
        std::visit(
            [&](const auto& value) {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, RenderChoice>) {
                    writeField(message, f, std::string(value.name(p)));
                } else if constexpr (std::is_same_v<V, RenderSwitch>) {
                    writeField(message, f, value.ref(p));
                } else {
                    writeField(message, f, value(p));
                }
            },
            field.value);
    }
}

Result<ClassifierFieldsSet> fromApi(const v1::RenderParameters& message, RenderParams& params) {
    ClassifierFieldsSet set;
    const auto* descriptor = message.GetDescriptor();
    const auto* reflection = message.GetReflection();
    for (const RenderField& field : renderFields()) {
        const auto* f =
            field.api.empty() ? nullptr : descriptor->FindFieldByName(std::string(field.api));
        // Without presence HasField says "not zero or empty": every such field's zero means
        // "the default" (width 0, zoom 0) or is the default (azimuth 0, preview off).
        if (f == nullptr || !reflection->HasField(message, f)) {
            continue;
        }
        Status read = std::visit(
            [&](const auto& value) -> Status {
                using V = std::remove_cvref_t<decltype(value)>;
                if constexpr (std::is_same_v<V, RenderChoice>) {
                    std::string name;
                    readField(message, f, name);
                    return value.set(params, name);
                } else if constexpr (std::is_same_v<V, RenderSwitch>) {
                    readField(message, f, value.ref(params));
                    return {};
                } else {
                    readField(message, f, value(params));
                    return {};
                }
            },
            field.value);
        if (!read) {
            return tl::unexpected(read.error());
        }
        set.kind = set.kind || field.role == RenderRole::ClassifierKind;
        set.parameter = set.parameter || field.role == RenderRole::ClassifierParameter;
    }
    return set;
}

}  // namespace microvol::api
