#pragma once
/// The first root of a univariate polynomial in a span where it provably rises.
///
/// A search along a ray proves spans outside (p < 0) by bounds, and where a bound fails it halves
/// the span and bounds again, two bounds a level down to the tolerance. Where the ray crosses the
/// surface (rather than grazes it), p rises across the span that holds the root: one bound of p'
/// proves that, after which p has exactly one root there and point values alone halve the bracket
/// to the tolerance. The span from the start to the bracket's outside end is outside because p
/// rises from a value below 0 and is still below 0 there, by more than the rounding of its value.
#include <cmath>

#include "bracket.h"
#include "poly1.h"

namespace barcast {

struct RisingRoot {
  bool found = false;
  double root = 0;      ///< false-position root of the final bracket [a, b]
  double a = 0, b = 0;  ///< p(a) < 0 <= p(b) (point values), b - a within the tolerance
  int point_values = 0, bounds = 0;
};

/// p's coefficients are in error by at most p.coefficient_error in total, and 0 <= t < tb <= 1
/// (the parameter of an eye ray, PolynomialRays). `longer(a, b)`: whether [a, b] is longer than
/// the tolerance. Found only when p(tb) >= 0, p' > 0 over [t, tb] (a bound) and p(t) < 0;
/// then every point of [t, a] is outside for the exact p (given the exact p(t) < 0, which the
/// caller proved) and the exact root lies in [a, b]. Otherwise nothing is decided.
template <class Longer>
RisingRoot rising_root(const Poly1& p, double t, double tb, Longer longer) {
  RisingRoot r;
  ++r.point_values;
  double fb = p.eval(tb);
  if (!(fb >= 0)) return r;
  // p' with the error of its coefficients for t in [0, 1]: the derivative of p's coefficient
  // error (at most degree times it there) and the rounding of the products i c_i.
  Poly1 d = p.derivative();
  double products = 0;
  for (int i = 1; i <= p.degree; ++i) products += i * std::fabs(p.c[size_t(i)]);
  d.coefficient_error = p.degree * p.coefficient_error + products * 0x1p-52;
  ++r.bounds;
  if (!(d.bound(t, tb).lo > 0)) return r;
  double a = t, b = tb, fa = p.eval(t);
  ++r.point_values;
  if (!(fa < 0)) return r;
  auto value = [&](double u) {
    ++r.point_values;
    return p.eval(u);
  };
  if (!halve_while(a, b, fa, fb, value, longer)) return r;
  // p(a) < 0 for the exact p too: by more than its Horner chain's rounding (at most 2 degree ulps
  // of sum |c_i| |a|^i, counted twice) and its coefficients' error.
  if (a > t && !(fa + (4.0 * p.degree + 4) * 0x1p-53 * p.magnitude(a) + p.coefficient_error < 0)) return r;
  r.found = true, r.a = a, r.b = b, r.root = false_position(a, b, fa, fb);
  return r;
}

}  // namespace barcast
