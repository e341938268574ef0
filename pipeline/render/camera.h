#pragma once

// The orbit camera of the renderer. World coordinates are physical µm of the volume: x along
// slice columns, y along slice rows (down), z through the stack (slice 0 at z = 0). At azimuth,
// elevation and roll 0 the camera looks along +z, with image x = +x and image y (down) = +y, so
// the render shows the stack as the slices look. Azimuth turns the camera about the image's
// vertical axis, elevation about its horizontal axis, roll about the view direction (degrees).
// zoom 1 fits the volume's bounding sphere into the image height.

#include <string_view>

#include <glm/vec3.hpp>

#include "pipeline/core/error.h"

namespace microvol::pipeline {

enum class Projection { Orthographic, Perspective };
std::string_view projectionName(Projection projection);
// Parses "ortho" or "perspective".
Result<Projection> parseProjection(std::string_view name);

struct CameraParams {
    double azimuthDeg = 0.0;
    double elevationDeg = 0.0;
    double rollDeg = 0.0;
    double zoom = 1.0;  // > 0
    Projection projection = Projection::Orthographic;
    double fieldOfViewDeg = 30.0;  // perspective: vertical field of view at zoom 1, (1, 150)
};

Status validate(const CameraParams& params);

struct Ray {
    glm::dvec3 origin;     // µm
    glm::dvec3 direction;  // unit
};

class Camera {
  public:
    // `extent`: the volume's size in µm; width/height: image size in px.
    Camera(const CameraParams& params, const glm::dvec3& extent, int width, int height);

    // The ray through pixel (x, y) of the image, pixel centres at integer + 0.5.
    Ray ray(double x, double y) const;

    // Distance from the observer of the point at parameter t (µm) along a ray, for distance
    // attenuation: from the eye
    // (perspective) or from the plane through the near side of the bounding sphere (ortho).
    double observerDistance(double t) const;

    const glm::dvec3& forward() const { return forward_; }
    const glm::dvec3& right() const { return right_; }
    const glm::dvec3& down() const { return down_; }

  private:
    Projection projection_;
    glm::dvec3 centre_;
    glm::dvec3 forward_;
    glm::dvec3 right_;
    glm::dvec3 down_;
    glm::dvec3 eye_;           // perspective
    double halfHeight_ = 1.0;  // ortho: half the view height, µm; perspective: tan(half fov)
    double aspect_ = 1.0;
    double radius_ = 1.0;
    int width_ = 1;
    int height_ = 1;
};

}  // namespace microvol::pipeline
