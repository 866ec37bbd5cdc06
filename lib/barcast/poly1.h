#pragma once
/// Univariate polynomials: what every object becomes along one pixel's ray in work space M, where the
/// ray is the line (x, y) = const (the seed's one-pixel "slice" test with fewer coefficients).
#include <array>
#include <cmath>
#include <utility>

#include "box.h"
#include "interval.h"

namespace barcast {

struct Poly1 {
  static constexpr int kMaxDegree = 24;
  int degree = 0;
  std::array<double, kMaxDegree + 1> c;  ///< ascending powers; only [0, degree] is meaningful
  /// Bound on the error of the coefficients themselves (from forming them at a pixel), valid for
  /// |t| <= 1, which is all of work space M; added to every bound.
  double coefficient_error = 0;

  double eval(double t) const {
    double v = c[degree];
    for (int i = degree - 1; i >= 0; --i) v = v * t + c[i];
    return v;
  }
  /// sum |c_i| |t|^i: what the rounding of eval(t)'s Horner chain is proportional to.
  double magnitude(double t) const {
    const double at = std::fabs(t);
    double m = 0;
    for (int i = degree; i >= 0; --i) m = m * at + std::fabs(c[i]);
    return m;
  }
  /// The derivative polynomial (degree 0 and zero for a constant).
  Poly1 derivative() const {
    Poly1 d;
    d.degree = degree > 0 ? degree - 1 : 0;
    d.c[0] = 0;
    for (int i = 1; i <= degree; ++i) d.c[i - 1] = i * c[i];
    return d;
  }
  /// Conservative range over [a, b]: Taylor form at the centre, with the linear and quadratic terms
  /// bounded together exactly (they dominate on short spans), the higher terms term by term, and the
  /// whole widened by an a-posteriori bound of the rounding error.
  Interval bound(double a, double b) const;
};

/// The roots r1 <= r2 of a t^2 + b t + k (a != 0, discriminant disc = b^2 - 4ak >= 0), by the
/// cancellation-free pair of formulas.
inline void quadratic_roots(double a, double b, double k, double disc, double& r1, double& r2) {
  const double t = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  r1 = t / a, r2 = t != 0 ? k / t : r1;
  if (r1 > r2) std::swap(r1, r2);
}

/// Exact range of g*d + q*d^2 over d in [-h, h]: the linear-plus-quadratic part of a centred form.
inline void linear_quadratic_range(double g, double q, double h, double& lo, double& hi) {
  const double qh = q * h * h, gh = std::fabs(g) * h;
  lo = qh - gh;
  hi = qh + gh;
  // The vertex d = -g / 2q lies strictly inside when |g| < 2 |q| h; only then divide.
  if (std::fabs(g) < 2 * std::fabs(q) * h) {
    double v = -g * g / (4 * q);
    if (q > 0) lo = v;
    else hi = v;
  }
}

}  // namespace barcast
