#pragma once
/// Univariate polynomials: what every object becomes along one pixel's ray in work space M, where the
/// ray is the line (x, y) = const (the seed's one-pixel "slice" test with fewer coefficients).
#include <array>
#include <cmath>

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
  double derivative(double t) const {
    double v = 0;
    for (int i = degree; i >= 1; --i) v = v * t + i * c[i];
    return v;
  }
  /// Conservative range over [a, b]: Taylor form at the centre, with the linear and quadratic terms
  /// bounded together exactly (they dominate on short spans), the higher terms term by term, and the
  /// whole widened by an a-posteriori bound of the rounding error.
  Interval bound(double a, double b) const;
};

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
