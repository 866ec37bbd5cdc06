#include "shading.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

namespace barcast {

PhongShader::PhongShader(const Scene& scene) : ambient_(scene.ambient_light) {
  for (const Light& l : scene.lights) {
    PreparedLight p;
    p.directional = l.type == Light::Type::Directional;
    p.to_light = p.directional ? -glm::normalize(l.direction) : glm::dvec3(0);
    p.position = l.position;
    p.radiance = l.intensity * l.color;
    lights_.push_back(p);
  }
}



}  // namespace barcast
