#include "pipeline/render/camera.h"

#include <cmath>
#include <numbers>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "pipeline/core/enum_names.h"

namespace microvol::pipeline {

namespace {

constexpr EnumNames kProjectionNames{std::array<std::pair<Projection, std::string_view>, 2>{{
    {Projection::Orthographic, "ortho"},
    {Projection::Perspective, "perspective"},
}}};

double radians(double degrees) {
    return degrees * std::numbers::pi / 180.0;
}

glm::dvec3 rotate(const glm::dvec3& v, const glm::dvec3& axis, double angleDeg) {
    const glm::dmat4 r = glm::rotate(glm::dmat4(1.0), radians(angleDeg), axis);
    return glm::dvec3(r * glm::dvec4(v, 0.0));
}

}  // namespace

std::string_view projectionName(Projection p) {
    return kProjectionNames.name(p);
}
Result<Projection> parseProjection(std::string_view name) {
    return kProjectionNames.parse(name, "render: projection");
}

Status validate(const CameraParams& p) {
    for (double angle : {p.azimuthDeg, p.elevationDeg, p.rollDeg}) {
        if (!std::isfinite(angle)) {
            return fail(ErrorCode::InvalidArgument, "render: camera angles must be finite");
        }
    }
    if (!std::isfinite(p.zoom) || p.zoom <= 0 || p.zoom > 1000) {
        return fail(ErrorCode::InvalidArgument, "render: zoom must be within (0, 1000], got {}",
                    p.zoom);
    }
    if (!(p.fieldOfViewDeg > 1 && p.fieldOfViewDeg < 150)) {
        return fail(ErrorCode::InvalidArgument,
                    "render: field of view must be within (1, 150)°, got {}", p.fieldOfViewDeg);
    }
    return {};
}

Camera::Camera(const CameraParams& p, const glm::dvec3& extent, int width, int height)
    : projection_(p.projection),
      centre_(extent * 0.5),
      aspect_(static_cast<double>(width) / height),
      radius_(0.5 * glm::length(extent)),
      width_(width),
      height_(height) {
    // Start looking along +z with image right = +x and image down = +y, then orbit.
    glm::dvec3 forward(0, 0, 1);
    glm::dvec3 right(1, 0, 0);
    glm::dvec3 down(0, 1, 0);
    forward = rotate(forward, down, -p.azimuthDeg);
    right = rotate(right, down, -p.azimuthDeg);
    // Positive elevation lifts the camera toward the slices' top edge (−y) to look down on them.
    forward = rotate(forward, right, -p.elevationDeg);
    down = rotate(down, right, -p.elevationDeg);
    right = rotate(right, forward, p.rollDeg);
    down = rotate(down, forward, p.rollDeg);
    forward_ = glm::normalize(forward);
    right_ = glm::normalize(right);
    down_ = glm::normalize(down);
    if (projection_ == Projection::Orthographic) {
        halfHeight_ = radius_ / p.zoom;
        eye_ = centre_ - forward_ * (2.0 * radius_);
    } else {
        const double half = radians(p.fieldOfViewDeg) / 2.0;
        halfHeight_ = std::tan(half) / p.zoom;
        eye_ = centre_ - forward_ * (radius_ / std::sin(half));  // the sphere fits at zoom 1
    }
}

Ray Camera::ray(double x, double y) const {
    const double u = (2.0 * x / width_ - 1.0) * aspect_;
    const double v = 2.0 * y / height_ - 1.0;
    if (projection_ == Projection::Orthographic) {
        return {eye_ + right_ * (u * halfHeight_) + down_ * (v * halfHeight_), forward_};
    }
    return {eye_,
            glm::normalize(forward_ + right_ * (u * halfHeight_) + down_ * (v * halfHeight_))};
}

double Camera::observerDistance(double t) const {
    if (projection_ == Projection::Perspective) {
        return t;  // rays start at the eye with unit direction
    }
    return t - radius_;  // ortho rays start 2R before the centre; the near side is at R
}

}  // namespace microvol::pipeline
