#include "shading.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

namespace barcast {

PreparedLight::PreparedLight(const Light& l)
    : directional(l.type == Light::Type::Directional),
      to_light(directional ? -glm::normalize(l.direction) : glm::dvec3(0)),
      position(l.position),
      radiance(l.intensity * l.color) {}

PhongShader::PhongShader(const Scene& scene) : ambient_(scene.ambient_light) {
  for (const Light& l : scene.lights) lights_.emplace_back(l);
}



}  // namespace barcast
