#pragma once
/// Phong shading of a surface point under the scene's lights (no shadows).
#include <glm/vec3.hpp>

#include "scene.h"

namespace barcast {

/// `n` is the unit normal facing the viewer, `to_eye` the unit vector towards the viewer.
glm::dvec3 shade_phong(const Scene& scene, const Material& m, const glm::dvec3& p, const glm::dvec3& n,
                       const glm::dvec3& to_eye);

}  // namespace barcast
