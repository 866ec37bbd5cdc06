#include "freeform.h"

namespace barcast {

double Freeform::eval(const glm::dvec3& x) const {
  double v = base.eval(x);
  for (const auto& p : perturbations) {
    double q = p.support.eval(x);
    if (q > 0) v += p.weight * q * q * q;
  }
  return v;
}

glm::dvec3 Freeform::gradient(const glm::dvec3& x) const {
  glm::dvec3 g = base.gradient(x);
  for (const auto& p : perturbations) {
    double q = p.support.eval(x);
    if (q > 0) g += (3 * p.weight * q * q) * p.support.gradient(x);
  }
  return g;
}

Freeform Freeform::mapped(const glm::dmat4& g) const {
  Freeform f{base.mapped(g), {}};
  for (const auto& p : perturbations) f.perturbations.push_back({p.weight, p.support.mapped(g)});
  return f;
}

}  // namespace barcast
