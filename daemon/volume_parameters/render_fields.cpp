#include "daemon/volume_parameters/render_fields.h"

namespace microvol::api {

namespace {

using P = pipeline::RenderParams;
using Choice = RenderField::Choice;
using Switch = RenderField::Switch;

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
         Choice{+[](const P& p) { return pipeline::projectionName(p.camera.projection); },
                +[](P& p, std::string_view name) {
                    return assignParsed(pipeline::parseProjection(name), p.camera.projection);
                }}},
        {"fov", "field_of_view_deg", "perspective field of view, degrees",
         +[](P& p) -> double& { return p.camera.fieldOfViewDeg; }},
        {"classifier", "classifier", "density|levoy|drebin",
         Choice{+[](const P& p) { return pipeline::classifierName(p.classifier.kind); },
                +[](P& p, std::string_view name) {
                    return assignParsed(pipeline::parseClassifier(name), p.classifier.kind);
                }},
         R::ClassifierKind},
        {"colour", "colour", "classifier|slices (RGB sections)|labels (the nuclei)|zones",
         Choice{+[](const P& p) { return pipeline::colourSourceName(p.colourSource); },
                +[](P& p, std::string_view name) {
                    return assignParsed(pipeline::parseColourSource(name), p.colourSource);
                }}},
        {"step", "step_voxels", "sample distance, voxels",
         +[](P& p) -> double& { return p.stepVoxels; }},
        {"shading", "shading", "on|off", Switch{+[](P& p) -> bool& { return p.shading.enabled; }}},
        {"attenuation", "attenuation", "on|off",
         Switch{+[](P& p) -> bool& { return p.attenuation.enabled; }}},
        {"attenuation-constant", "attenuation_constant", "eq. 7's constant, voxels²",
         +[](P& p) -> double& { return p.attenuation.constant; }},
        {"preview", "preview", "Half resolution, double step (interactive use)",
         Switch{+[](P& p) -> bool& { return p.preview; }, true}},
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

ClassifierFieldsSet classifierFieldsAmong(const std::vector<const RenderField*>& fields) {
    ClassifierFieldsSet set;
    for (const RenderField* field : fields) {
        set.kind = set.kind || field->role == RenderRole::ClassifierKind;
        set.parameter = set.parameter || field->role == RenderRole::ClassifierParameter;
    }
    return set;
}

}  // namespace microvol::api
