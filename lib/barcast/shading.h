#pragma once
/// Phong shading of a surface point under the scene's lights (no shadows of surfaces; fog may
/// attenuate the light, see VolumeIntegrator::transmittance_to_light).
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
  /// `n` is the unit normal facing the viewer, `to_eye` the unit vector towards the viewer;
  /// `transmittance(k)`, when given, is what reaches p of light k (fog in between).
  template <class Transmittance>
  glm::dvec3 shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& to_eye,
                   Transmittance&& transmittance) const;
  glm::dvec3 shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& to_eye) const {
    return shade(m, p, n, to_eye, [](size_t) { return glm::dvec3(1); });
  }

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

template <class Transmittance>
glm::dvec3 PhongShader::shade(const Material& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& to_eye,
                              Transmittance&& transmittance) const {
  glm::dvec3 c = m.ambient * m.color * ambient_;
  for (size_t k = 0; k < lights_.size(); ++k) {
    const PreparedLight& l = lights_[k];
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
    c += transmittance(k) * radiance * (m.diffuse * ndl * m.color + m.specular * spec);
  }
  return c;
}

}  // namespace barcast
