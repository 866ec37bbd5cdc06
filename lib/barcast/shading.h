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

/// A scene light prepared once per frame, for surfaces and fog alike.
struct PreparedLight {
  explicit PreparedLight(const Light& l);
  bool directional;
  glm::dvec3 to_light;  ///< directional: unit vector towards the light
  glm::dvec3 position;  ///< point
  glm::dvec3 radiance;  ///< colour * intensity
  /// The unit vector from p towards the light and the radiance arriving at p (point lights fall off
  /// as 1 / distance^2); false at a point light's own position.
  bool arriving(const glm::dvec3& p, glm::dvec3& to, glm::dvec3& r) const {
    to = to_light, r = radiance;
    if (directional) return true;
    const glm::dvec3 d = position - p;
    const double d2 = glm::dot(d, d);
    if (!(d2 > 0)) return false;
    to = d / std::sqrt(d2);
    r /= d2;
    return true;
  }
};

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
  std::vector<PreparedLight> lights_;
  glm::dvec3 ambient_;
};

/// x^e for x in [0, 1]: exact repeated squaring for integer exponents (the usual case), pow otherwise.
/// (Integral by a conversion, not std::floor, which is a libm call on baseline x86-64: about 1% of a
/// shaded frame's instructions.)
inline double specular_power(double x, double e) {
  if (e >= 0 && e <= 1024 && e == double(unsigned(e))) {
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
    glm::dvec3 to_light, radiance;
    if (!lights_[k].arriving(p, to_light, radiance)) continue;
    double ndl = glm::dot(n, to_light);
    if (ndl <= 0) continue;
    double rv = glm::dot(2 * ndl * n - to_light, to_eye);
    double spec = rv > 0 && m.specular > 0 ? specular_power(rv, m.shininess) : 0.0;
    c += transmittance(k) * radiance * (m.diffuse * ndl * m.color + m.specular * spec);
  }
  return c;
}

}  // namespace barcast
