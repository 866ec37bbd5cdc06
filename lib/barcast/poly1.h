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
  /// bound(a, b).negative(), bit for bit, without computing the lower end: the certificates and
  /// searches that ask only whether a span is outside. Quartics (the tanglecube's restrictions, the
  /// most frequent caller) are bounded inline; other degrees by negative_on_any_degree().
  bool negative_on(double a, double b) const;
  bool negative_on_any_degree(double a, double b) const;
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

namespace detail {

/// The Taylor-form bound for a fixed degree D (> 2), so the shift and the term loop unroll.
template <int D>
[[gnu::always_inline]] inline Interval taylor_bound(const double* c, CentredSpan s, double coefficient_error) {
  double t[D + 1];
  for (int i = 0; i <= D; ++i) t[i] = c[i];
  // Taylor shift to the centre (synthetic division, O(D^2)).
  for (int i = 0; i < D; ++i)
    for (int j = D - 1; j >= i; --j) t[j] += s.c * t[j + 1];
  double lo, hi;
  linear_quadratic_range(t[1], t[2], s.h, lo, hi);
  lo += t[0];
  hi += t[0];
  double hp = s.h * s.h;
  for (int i = 3; i <= D; ++i) {
    hp *= s.h;
    double v = t[i] * hp;
    if (i % 2 == 0) {
      (v < 0 ? lo : hi) += v;
    } else {
      lo -= std::fabs(v);
      hi += std::fabs(v);
    }
  }
  // Rounding: every coefficient of the shifted form is a sum of terms bounded by the polynomial with
  // absolute coefficients at |c| + h; the error is a small multiple of that magnitude.
  double ac = std::fabs(s.c) + s.h, mag = 0;
  for (int i = D; i >= 0; --i) mag = mag * ac + std::fabs(c[i]);
  return widen({lo, hi}, mag * (4.0 * (D + 2) * D) * 0x1p-53 + coefficient_error);
}

}  // namespace detail

inline bool Poly1::negative_on(double a, double b) const {
  if (degree == 4) return detail::taylor_bound<4>(c.data(), CentredSpan(a, b), coefficient_error).hi < 0;
  return negative_on_any_degree(a, b);
}

}  // namespace barcast
