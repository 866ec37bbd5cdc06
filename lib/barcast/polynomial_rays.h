#pragma once
/// A polynomial that is a sum of univariate ones, p(L) = sum_v q_v(L_v), along the rays
/// L = e + t D that leave one point e: a perspective camera's eye, in the polynomial's own frame.
///
/// Each q_v is Taylor-shifted to e_v once, to Q_v(s) = q_v(e_v + s); a ray's restriction is then
/// sum_v Q_v(t D_v), a few products per ray. In work space M the same polynomial seen in perspective
/// has mixed terms (W(m)^d p(N/W)), and its restriction to a pixel's ray is a pass over all of them.
/// Along these rays distance is linear in t, where in M it is a rational function of depth.
#include <glm/vec3.hpp>

#include "poly1.h"
#include "polynomial.h"

namespace barcast {

class PolynomialRays {
 public:
  PolynomialRays() = default;
  /// `p` must be separable (Polynomial::separable()).
  PolynomialRays(const Polynomial& p, const glm::dvec3& eye);

  /// The restriction t -> p(eye + t D), with a coefficient_error that bounds the rounding of its
  /// coefficients (the shifts' and this ray's) for |t| <= 1.
  void along(const glm::dvec3& D, Poly1& out) const;
  /// along() of two rays at once, lane by lane the same operations: the same restrictions bit for bit.
  void along2(const glm::dvec3& D0, const glm::dvec3& D1, Poly1& out0, Poly1& out1) const;

 private:
  int degree_ = 0;
  double q_[3][Poly1::kMaxDegree + 1] = {};  ///< Q_v's coefficients (zero above the degree)
  /// A ray's rounding bound is sum_v sum_e g_[v][e] |D_v|^e (see along()).
  double g_[3][Poly1::kMaxDegree + 1] = {};
};

}  // namespace barcast
