#include "daemon/rpc/render_parameters.h"

#include "pipeline/render/classifier_json.h"

namespace microvol::daemon {

Result<ResolvedRender> renderParamsFrom(const v1::RenderParameters& r,
                                        const std::optional<pipeline::TissueLevels>& levels) {
    pipeline::RenderParams p;
    if (r.width() < 0 || r.height() < 0) {
        return fail(ErrorCode::InvalidArgument, "render: image size must be positive, got {}x{}",
                    r.width(), r.height());
    }
    p.width = r.width() == 0 ? p.width : r.width();
    p.height = r.height() == 0 ? p.height : r.height();
    if (p.width > kMaxRenderSide || p.height > kMaxRenderSide) {
        return fail(ErrorCode::ResourceExhausted,
                    "render: {}x{} exceeds the daemon's limit of {} px per side", p.width, p.height,
                    kMaxRenderSide);
    }
    p.camera.azimuthDeg = r.azimuth_deg();
    p.camera.elevationDeg = r.elevation_deg();
    p.camera.rollDeg = r.roll_deg();
    if (r.zoom() != 0) {
        p.camera.zoom = r.zoom();
    }
    if (!r.projection().empty()) {
        auto projection = pipeline::parseProjection(r.projection());
        if (!projection) {
            return tl::unexpected(projection.error());
        }
        p.camera.projection = *projection;
    }
    if (r.field_of_view_deg() != 0) {
        p.camera.fieldOfViewDeg = r.field_of_view_deg();
    }
    if (!r.classifier().empty()) {
        auto classifier = pipeline::parseClassifier(r.classifier());
        if (!classifier) {
            return tl::unexpected(classifier.error());
        }
        p.classifier.kind = *classifier;
    }
    if (!r.colour().empty()) {
        auto colour = pipeline::parseColourSource(r.colour());
        if (!colour) {
            return tl::unexpected(colour.error());
        }
        p.colourSource = *colour;
    }
    if (r.step_voxels() != 0) {
        p.stepVoxels = r.step_voxels();
    }
    p.shading.enabled = r.has_shading() ? r.shading() : true;
    p.attenuation.enabled = r.has_attenuation() ? r.attenuation() : false;
    p.preview = r.preview();
    const auto take = [](bool present, double value, double& into) {
        if (present) {
            into = value;
        }
    };
    take(r.has_attenuation_constant(), r.attenuation_constant(), p.attenuation.constant);
    const bool singleFields = r.has_density_l_inf() || r.has_density_l_sup() || r.has_density_l() ||
                              r.has_density_exp_constant() || r.has_opacity_scale() ||
                              r.has_iso_value() || r.has_iso_opacity() || r.has_iso_width() ||
                              r.has_gradient_threshold();
    bool fitted = false;
    if (!r.classifier_json().empty()) {
        if (singleFields || !r.classifier().empty()) {
            return fail(ErrorCode::InvalidArgument,
                        "render: give classifier_json or the classifier and its single fields, "
                        "not both");
        }
        auto classifier = pipeline::classifierFromJson(r.classifier_json());
        if (!classifier) {
            return tl::unexpected(classifier.error().withContext("render"));
        }
        p.classifier = *classifier;
    } else if (!singleFields && levels) {
        p.classifier = pipeline::fittedClassifier(p.classifier.kind, *levels);
        fitted = true;
    }
    auto& density = p.classifier.density;
    take(r.has_density_l_inf(), r.density_l_inf(), density.lInf);
    take(r.has_density_l_sup(), r.density_l_sup(), density.lSup);
    take(r.has_density_l(), r.density_l(), density.l);
    take(r.has_density_exp_constant(), r.density_exp_constant(), density.expConstant);
    take(r.has_opacity_scale(), r.opacity_scale(), density.opacityScale);
    auto& surface = p.classifier.levoy.surfaces.front();
    take(r.has_iso_value(), r.iso_value(), surface.value);
    take(r.has_iso_opacity(), r.iso_opacity(), surface.opacity);
    take(r.has_iso_width(), r.iso_width(), surface.width);
    take(r.has_gradient_threshold(), r.gradient_threshold(), p.classifier.levoy.gradientThreshold);
    if (auto ok = pipeline::validate(p); !ok) {
        return tl::unexpected(ok.error().withContext("render"));
    }
    return ResolvedRender{p, fitted};
}

}  // namespace microvol::daemon
