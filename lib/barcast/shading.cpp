#include "shading.h"

#include <algorithm>
#include <cmath>

#include <glm/geometric.hpp>

namespace barcast {

glm::dvec3 shade_phong(const Scene& scene, const Material& m, const glm::dvec3& p, const glm::dvec3& n,
                       const glm::dvec3& to_eye) {
  glm::dvec3 c = m.ambient * m.color * scene.ambient_light;
  for (const Light& l : scene.lights) {
    glm::dvec3 to_light;
    double power = l.intensity;
    if (l.type == Light::Type::Directional) {
      to_light = -glm::normalize(l.direction);
    } else {
      glm::dvec3 d = l.position - p;
      double d2 = glm::dot(d, d);
      to_light = d / std::sqrt(d2);
      power /= d2;
    }
    double ndl = glm::dot(n, to_light);
    if (ndl <= 0) continue;
    glm::dvec3 refl = 2 * ndl * n - to_light;
    double rv = glm::dot(refl, to_eye);
    double spec = rv > 0 ? std::pow(rv, m.shininess) : 0.0;
    c += power * l.color * (m.diffuse * ndl * m.color + m.specular * spec);
  }
  return c;
}

}  // namespace barcast
