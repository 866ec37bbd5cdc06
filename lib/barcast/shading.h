#pragma once
/// Phong shading of a surface point under the scene's lights (no shadows).
#include <vector>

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
double specular_power(double x, double e);

}  // namespace barcast
