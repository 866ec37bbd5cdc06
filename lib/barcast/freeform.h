#pragma once
/// Freeforms: a base quadric deformed by local quadric perturbation functions (the seed's model).
///
/// F(X) = Q0(X) + sum_i f_i R_i(X), with R_i = Q_i^3 where Q_i >= 0 and 0 elsewhere: each
/// perturbation acts only inside its own quadric and joins the base C2-smoothly. A handful of them
/// shape smooth organic surfaces, and a bar where Q_i < 0 everywhere drops that perturbation.
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "quadric.h"

namespace barcast {

struct Perturbation {
  double weight = 0;  ///< f_i: positive bulges the surface out, negative dents it
  Quadric support;    ///< Q_i, positive inside its (usually ellipsoidal) region of influence
};

struct Freeform {
  Quadric base;
  std::vector<Perturbation> perturbations;

  double eval(const glm::dvec3& x) const;
  glm::dvec3 gradient(const glm::dvec3& x) const;
  /// Every quadric mapped by m -> G m (homogeneous); see WorkScene for how W rescales the terms.
  Freeform mapped(const glm::dmat4& g) const;
};

/// R(q) = max(q, 0)^3 over an interval of q (monotone, so the bounds map directly).
inline Interval perturbation_range(Interval q) {
  return cube(Interval{std::max(q.lo, 0.0), std::max(q.hi, 0.0)});
}

}  // namespace barcast
