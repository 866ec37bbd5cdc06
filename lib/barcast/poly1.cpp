#include "poly1.h"

#include <algorithm>
#include <utility>

namespace barcast {

namespace {

template <int... D>
[[gnu::always_inline]] inline Interval dispatch(int degree, const double* c, CentredSpan s, double err, std::integer_sequence<int, D...>) {
  Interval r;
  bool done = ((degree == D + 3 ? (r = detail::taylor_bound<D + 3>(c, s, err), true) : false) || ...);
  if (!done) r = detail::taylor_bound<Poly1::kMaxDegree>(c, s, err);  // zero-padded below
  return r;
}

/// Poly1::bound's body, inlined into both entry points so that negative_on() computes only the
/// upper end (the compiler drops the lower end's arithmetic, which nothing reads there).
[[gnu::always_inline]] inline Interval bound_of(const Poly1& p, double a, double b) {
  const int degree = p.degree;
  const auto& c = p.c;
  const double coefficient_error = p.coefficient_error;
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
  double padded[Poly1::kMaxDegree + 1];
  for (int i = 0; i <= Poly1::kMaxDegree; ++i) padded[i] = i <= degree ? c[i] : 0;
  return detail::taylor_bound<Poly1::kMaxDegree>(padded, s, coefficient_error);
}

}  // namespace

Interval Poly1::bound(double a, double b) const { return bound_of(*this, a, b); }

bool Poly1::negative_on_any_degree(double a, double b) const { return bound_of(*this, a, b).hi < 0; }

}  // namespace barcast
