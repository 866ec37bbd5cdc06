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

double specular_power(double x, double e) {
  if (e == std::floor(e) && e <= 1024) {
    double r = 1;
    for (unsigned k = unsigned(e); k; k >>= 1, x *= x)
      if (k & 1) r *= x;
    return r;
  }
  return std::pow(x, e);
}

glm::dvec3 PhongShader::shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n,
                              const glm::dvec3& to_eye) const {
  glm::dvec3 c = m.ambient * m.color * ambient_;
  for (const PreparedLight& l : lights_) {
    glm::dvec3 to_light = l.to_light, radiance = l.radiance;
    if (!l.directional) {
      glm::dvec3 d = l.position - p;
      double d2 = glm::dot(d, d);
      to_light = d / std::sqrt(d2);
      radiance /= d2;  // inverse-square falloff
    }
    double ndl = glm::dot(n, to_light);
    if (ndl <= 0) continue;
    double rv = glm::dot(2 * ndl * n - to_light, to_eye);
    double spec = rv > 0 && m.specular > 0 ? specular_power(rv, m.shininess) : 0.0;
    c += radiance * (m.diffuse * ndl * m.color + m.specular * spec);
  }
  return c;
}

}  // namespace barcast
