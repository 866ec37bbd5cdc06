#pragma once
/// Poly1::negative_on() of two polynomials at once, one in each SIMD lane: the eye blocks certify
/// their pixels' spans in pairs (a quartic's certificate was a sixth of a perspective tanglecube's
/// instructions, one at a time). The same operations in the same order as detail::taylor_bound's
/// upper end, lane by lane (Lanes2 operations are the scalar IEEE ones), so each answer is
/// Poly1::negative_on's bit for bit.
#include "lanes2.h"
#include "poly1.h"

namespace barcast {

namespace detail {

/// round_up() in each lane.
inline Lanes2 round_up2(Lanes2 x) { return x + (abs2(x) * 0x1p-52 + 0x1p-1022); }

/// The upper end of taylor_bound<D> over [a, b] of the polynomials with coefficients c0 and c1
/// (lane 0 and lane 1), coefficient errors `error`.
template <int D>
Lanes2 taylor_upper2(const double* c0, const double* c1, Lanes2 a, Lanes2 b, Lanes2 error) {
  // CentredSpan, lane-wise.
  const Lanes2 sc = 0.5 * a + 0.5 * b, r = max2(b - sc, sc - a);
  const Lanes2 h = r == 0 ? splat2(0) : round_up2(r);
  Lanes2 t[D + 1];
  for (int i = 0; i <= D; ++i) t[i] = Lanes2{c0[i], c1[i]};
  for (int i = 0; i < D; ++i)
    for (int j = D - 1; j >= i; --j) t[j] += sc * t[j + 1];
  // linear_quadratic_range's upper end.
  const Lanes2 g = t[1], q = t[2], qh = q * h * h, gh = abs2(g) * h;
  Lanes2 hi = qh + gh;
  const Mask2 vertex = (abs2(g) < 2 * abs2(q) * h) & ~(q > 0);  // inside, and not q > 0
  if (vertex[0] || vertex[1]) hi = vertex ? -g * g / (4 * q) : hi;
  hi += t[0];
  Lanes2 hp = h * h;
  for (int i = 3; i <= D; ++i) {
    hp *= h;
    const Lanes2 v = t[i] * hp;
    if (i % 2 == 0) hi = v < 0 ? hi : hi + v;
    else hi += abs2(v);
  }
  const Lanes2 ac = abs2(sc) + h;
  Lanes2 mag = splat2(0);
  for (int i = D; i >= 0; --i) mag = mag * ac + abs2(Lanes2{c0[i], c1[i]});
  return round_up2(hi + (mag * (4.0 * (D + 2) * D) * 0x1p-53 + error));
}

}  // namespace detail

/// p.negative_on(pa, pb) into out[0] and q.negative_on(qa, qb) into out[1]; in lanes when both are
/// of one degree from 3 to 8, else one at a time.
inline void negative_on2(const Poly1& p, double pa, double pb, const Poly1& q, double qa, double qb, bool out[2]) {
  Lanes2 hi;
  const Lanes2 a{pa, qa}, b{pb, qb}, error{p.coefficient_error, q.coefficient_error};
  switch (p.degree == q.degree ? p.degree : -1) {
    case 3: hi = detail::taylor_upper2<3>(p.c.data(), q.c.data(), a, b, error); break;
    case 4: hi = detail::taylor_upper2<4>(p.c.data(), q.c.data(), a, b, error); break;
    case 5: hi = detail::taylor_upper2<5>(p.c.data(), q.c.data(), a, b, error); break;
    case 6: hi = detail::taylor_upper2<6>(p.c.data(), q.c.data(), a, b, error); break;
    case 7: hi = detail::taylor_upper2<7>(p.c.data(), q.c.data(), a, b, error); break;
    case 8: hi = detail::taylor_upper2<8>(p.c.data(), q.c.data(), a, b, error); break;
    default:
      out[0] = p.negative_on(pa, pb), out[1] = q.negative_on(qa, qb);
      return;
  }
  out[0] = hi[0] < 0, out[1] = hi[1] < 0;
}

}  // namespace barcast
