#pragma once
/// Phong shading of a surface point under the scene's lights (no shadows).
#include <algorithm>
#include <cmath>
#include <vector>

#include <glm/geometric.hpp>

#include <glm/vec3.hpp>

#include "scene.h"

namespace barcast {

/// The scene's lights prepared once per frame (unit directions), and the shading of one point.
class PhongShader {
 public:
  explicit PhongShader(const Scene& scene);
  /// `n` is the unit normal facing the viewer, `to_eye` the unit vector towards the viewer.
  glm::dvec3 shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& to_eye) const;

 private:
  struct PreparedLight {
    bool directional;
    glm::dvec3 to_light;  ///< directional: unit vector towards the light
    glm::dvec3 position;
    glm::dvec3 radiance;  ///< colour * intensity
  };
  std::vector<PreparedLight> lights_;
  glm::dvec3 ambient_;
};

/// x^e for x in [0, 1]: exact repeated squaring for integer exponents (the usual case), pow otherwise.
inline double specular_power(double x, double e) {
  if (e == std::floor(e) && e <= 1024) {
    double r = 1;
    for (unsigned k = unsigned(e); k; k >>= 1, x *= x)
      if (k & 1) r *= x;
    return r;
  }
  return std::pow(x, e);
}

inline glm::dvec3 PhongShader::shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n,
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
