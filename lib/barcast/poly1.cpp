#include "poly1.h"

#include <algorithm>

namespace barcast {

Interval Poly1::bound(double a, double b) const {
  CentredSpan s(a, b);
  if (degree <= 2) {
    // Exact range of a quadratic: value at the centre plus the linear-quadratic part.
    double c0 = c[0] + s.c * (c[1] + s.c * c[2]);
    double g = c[1] + 2 * c[2] * s.c;
    double lo, hi;
    linear_quadratic_range(g, c[2], s.h, lo, hi);
    double ac = std::fabs(s.c) + s.h;
    double mag = std::fabs(c[0]) + ac * (std::fabs(c[1]) + ac * std::fabs(c[2]));
    return widen({c0 + lo, c0 + hi}, mag * 0x1p-48 + coefficient_error);
  }
  // Taylor shift to the centre (synthetic division, O(n^2)).
  double t[kMaxDegree + 1];
  for (int i = 0; i <= degree; ++i) t[i] = c[i];
  for (int i = 0; i < degree; ++i)
    for (int j = degree - 1; j >= i; --j) t[j] += s.c * t[j + 1];
  double lo, hi;
  linear_quadratic_range(t[1], t[2], s.h, lo, hi);
  lo += t[0];
  hi += t[0];
  double hp = s.h * s.h;
  for (int i = 3; i <= degree; ++i) {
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
  for (int i = degree; i >= 0; --i) mag = mag * ac + std::fabs(c[i]);
  return widen({lo, hi}, mag * (4.0 * (degree + 2) * degree) * 0x1p-53 + coefficient_error);
}

}  // namespace barcast
