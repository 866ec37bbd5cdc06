#include "poly1.h"

#include <algorithm>
#include <utility>

namespace barcast {

namespace {

/// The Taylor-form bound for a fixed degree D (> 2), so the shift and the term loop unroll.
template <int D>
Interval taylor_bound(const double* c, CentredSpan s, double coefficient_error) {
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

template <int... D>
Interval dispatch(int degree, const double* c, CentredSpan s, double err, std::integer_sequence<int, D...>) {
  Interval r;
  bool done = ((degree == D + 3 ? (r = taylor_bound<D + 3>(c, s, err), true) : false) || ...);
  if (!done) r = taylor_bound<Poly1::kMaxDegree>(c, s, err);  // zero-padded below
  return r;
}

}  // namespace

Interval Poly1::bound(double a, double b) const {
  CentredSpan s(a, b);
  if (degree <= 2) {
    // Exact range of a quadratic: value at the centre plus the linear-quadratic part.
    const double c1 = degree >= 1 ? c[1] : 0, c2 = degree >= 2 ? c[2] : 0;
    double c0 = c[0] + s.c * (c1 + s.c * c2);
    double g = c1 + 2 * c2 * s.c;
    double lo, hi;
    linear_quadratic_range(g, c2, s.h, lo, hi);
    double ac = std::fabs(s.c) + s.h;
    double mag = std::fabs(c[0]) + ac * (std::fabs(c1) + ac * std::fabs(c2));
    return widen({c0 + lo, c0 + hi}, mag * 0x1p-48 + coefficient_error);
  }
  if (degree <= 8) return dispatch(degree, c.data(), s, coefficient_error, std::make_integer_sequence<int, 6>{});
  double padded[kMaxDegree + 1];
  for (int i = 0; i <= kMaxDegree; ++i) padded[i] = i <= degree ? c[i] : 0;
  return taylor_bound<kMaxDegree>(padded, s, coefficient_error);
}

}  // namespace barcast
