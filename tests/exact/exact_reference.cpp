// Exact reference computations for barcast accuracy tests (see header).
#include "exact_reference.h"

// The algebraic kernel needs an arithmetic kernel with a big-float interval
// type.  GMP's (Gmpfi) needs libmpfi, which is not a dependency here, so we
// use CGAL's bundled, header-only CORE number types for the kernel and keep
// Gmpq everywhere else.  Linking CGAL::CGAL_Core defines CGAL_USE_CORE; with
// plain CGAL::CGAL we define it here (it only enables extra CORE support
// declarations, GMP stays the preferred exact type everywhere).
#ifndef CGAL_USE_CORE
#define CGAL_USE_CORE 1
#endif

#include <CGAL/Algebraic_kernel_d_1.h>
#include <CGAL/CORE_arithmetic_kernel.h>
#include <CGAL/Gmpz.h>

#include <gmp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

namespace barcast::exact {
namespace {

using Q = CGAL::Gmpq;
using Z = CGAL::Gmpz;
using AK = CGAL::Algebraic_kernel_d_1<CORE::BigInt>;
using IPoly = AK::Polynomial_1;
using Alg = AK::Algebraic_real_1;
using R = AK::Bound;
using QPoly = std::vector<Q>;  // ascending coefficients; empty == zero polynomial
static_assert(std::is_same_v<R, CORE::BigRat>, "expected CORE::BigRat bounds");

// exact conversions between Gmpq and the kernel's rational type (both GMP mpq)
R to_bound(const Q& q) { return R(q.mpq()); }
Q from_bound(const R& r) { return Q(r.get_mp()); }
Alg to_alg(const Q& q) { return Alg(to_bound(q)); }

constexpr double kInf = std::numeric_limits<double>::infinity();

// ------------------------------------------------------------ helpers ---

Q to_q(double v, const char* what) {
  if (!std::isfinite(v)) {
    throw std::invalid_argument(std::string("barcast::exact: non-finite ") + what);
  }
  return Q(v);  // mpq_set_d is exact
}

std::array<Q, 3> to_q3(const std::array<double, 3>& v, const char* what) {
  return {to_q(v[0], what), to_q(v[1], what), to_q(v[2], what)};
}

void trim(QPoly& p) {
  while (!p.empty() && CGAL::is_zero(p.back())) p.pop_back();
}

QPoly trimmed(QPoly p) {
  trim(p);
  return p;
}

Q eval(const QPoly& p, const Q& t) {
  Q r(0);
  for (auto it = p.rbegin(); it != p.rend(); ++it) r = r * t + *it;
  return r;
}

QPoly poly_mul(const QPoly& a, const QPoly& b) {
  if (a.empty() || b.empty()) return {};
  QPoly r(a.size() + b.size() - 1, Q(0));
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (CGAL::is_zero(a[i])) continue;
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  }
  return r;
}

void poly_add_scaled(QPoly& acc, const QPoly& p, const Q& s) {
  if (acc.size() < p.size()) acc.resize(p.size(), Q(0));
  for (std::size_t i = 0; i < p.size(); ++i) acc[i] += s * p[i];
}

QPoly derivative(const QPoly& p) {
  if (p.size() <= 1) return {};
  QPoly r(p.size() - 1);
  for (std::size_t i = 1; i < p.size(); ++i) r[i - 1] = p[i] * Q(static_cast<long>(i));
  return r;
}

// Positive multiple of p with integer coefficients (same roots, same signs).
// Precondition: p trimmed and non-empty.
IPoly to_int_poly(const QPoly& p) {
  Z l(1);
  for (const Q& c : p) {
    Z den = c.denominator();
    mpz_lcm(l.mpz(), l.mpz(), den.mpz());
  }
  std::vector<CORE::BigInt> zc;
  zc.reserve(p.size());
  for (const Q& c : p) {
    const Z n = c.numerator() * (l / c.denominator());
    zc.emplace_back(n.mpz());
  }
  return IPoly(zc.begin(), zc.end());
}

// Real roots with multiplicities, ascending. Precondition: p non-zero.
std::vector<std::pair<Alg, int>> real_roots(const QPoly& p) {
  std::vector<std::pair<Alg, int>> out;
  if (p.size() <= 1) return out;  // non-zero constant
  AK ak;
  ak.solve_1_object()(to_int_poly(p), std::back_inserter(out));
  return out;
}

int cmp(const Alg& a, const Alg& b) {
  AK ak;
  return static_cast<int>(ak.compare_1_object()(a, b));
}

int cmp(const Alg& a, const Q& b) {
  AK ak;
  return static_cast<int>(ak.compare_1_object()(a, to_bound(b)));
}

int sign_at(const QPoly& p, const Alg& a) {
  if (p.empty()) return 0;
  if (p.size() == 1) return CGAL::sign(p[0]);
  AK ak;
  return static_cast<int>(ak.sign_at_1_object()(to_int_poly(p), a));
}

// Sign of p on a one-sided punctured neighbourhood of a (right: (a, a+eps),
// left: (a-eps, a)); 0 only for the zero polynomial.
int local_sign(const QPoly& p_in, const Alg& a, bool right) {
  QPoly p = trimmed(p_in);
  int k = 0;
  while (!p.empty()) {
    int s = sign_at(p, a);
    if (s != 0) return (right || k % 2 == 0) ? s : -s;
    p = trimmed(derivative(p));
    ++k;
  }
  return 0;
}

// ----------------------------------------------------------- rounding ---

Q upper_mid(double d) {  // midpoint between finite d and its upper neighbour
  double nu = std::nextafter(d, kInf);
  if (std::isinf(nu)) {  // d == DBL_MAX: the ulp above equals the ulp below
    double nd = std::nextafter(d, -kInf);
    return Q(d) + (Q(d) - Q(nd)) / Q(2);
  }
  return (Q(d) + Q(nu)) / Q(2);
}

Q lower_mid(double d) { return -upper_mid(-d); }

bool even_significand(double d) { return (std::bit_cast<std::uint64_t>(d) & 1u) == 0; }

// Round the real number alpha to the nearest double (ties to even), given a
// guess within a few ulps and cmp_to(m) = sign(alpha - m) for rational m.
template <class CmpTo>
double round_exact(double guess, CmpTo cmp_to) {
  double d = guess;
  if (std::isnan(d)) d = 0.0;
  if (std::isinf(d)) d = d > 0 ? std::numeric_limits<double>::max()
                               : std::numeric_limits<double>::lowest();
  for (;;) {
    int chi = cmp_to(upper_mid(d));
    if (chi >= 0) {
      double nu = std::nextafter(d, kInf);
      if (std::isinf(nu)) return kInf;  // at/above the overflow threshold
      if (chi == 0) return even_significand(d) ? d : nu;
      d = nu;
      continue;
    }
    int clo = cmp_to(lower_mid(d));
    if (clo <= 0) {
      double nd = std::nextafter(d, -kInf);
      if (std::isinf(nd)) return -kInf;
      if (clo == 0) return even_significand(d) ? d : nd;
      d = nd;
      continue;
    }
    return d == 0.0 ? 0.0 : d;
  }
}

double round_alg(const Alg& a) {
  AK ak;
  auto iv = ak.approximate_relative_1_object()(a, 64);
  Q mid = (from_bound(iv.first) + from_bound(iv.second)) / Q(2);
  double guess = mpq_get_d(mid.mpq());
  return round_exact(guess, [&](const Q& m) { return cmp(a, m); });
}

FirstHit no_hit() { return {false, kInf, false}; }

}  // namespace

double to_nearest_double(const Q& v) {
  double guess = mpq_get_d(v.mpq());
  return round_exact(guess, [&](const Q& m) { return static_cast<int>(CGAL::compare(v, m)); });
}

Q eval_polynomial(const std::vector<Q>& coeffs, const Q& t) { return eval(coeffs, t); }

std::array<Q, 3> ray_point(const std::array<double, 3>& o, const std::array<double, 3>& d,
                           const Q& t) {
  auto oq = to_q3(o, "ray origin");
  auto dq = to_q3(d, "ray direction");
  return {oq[0] + t * dq[0], oq[1] + t * dq[1], oq[2] + t * dq[2]};
}

// --------------------------------------------------------------- quadric ---

namespace {

struct ExactQuadric {
  Q A[3][3];  // symmetric, q = x^T A x + g.x + c
  Q g[3];
  Q c;
};

ExactQuadric exact_quadric(const QuadricCoeffs& q) {
  ExactQuadric e;
  Q half(1, 2);
  e.A[0][0] = to_q(q.xx, "quadric coefficient");
  e.A[1][1] = to_q(q.yy, "quadric coefficient");
  e.A[2][2] = to_q(q.zz, "quadric coefficient");
  e.A[0][1] = e.A[1][0] = to_q(q.xy, "quadric coefficient") * half;
  e.A[0][2] = e.A[2][0] = to_q(q.xz, "quadric coefficient") * half;
  e.A[1][2] = e.A[2][1] = to_q(q.yz, "quadric coefficient") * half;
  e.g[0] = to_q(q.x, "quadric coefficient");
  e.g[1] = to_q(q.y, "quadric coefficient");
  e.g[2] = to_q(q.z, "quadric coefficient");
  e.c = to_q(q.c, "quadric coefficient");
  return e;
}

Q value(const ExactQuadric& e, const std::array<Q, 3>& p) {
  Q r = e.c;
  for (int i = 0; i < 3; ++i) {
    Q row = e.g[i];
    for (int j = 0; j < 3; ++j) row += e.A[i][j] * p[j];
    r += row * p[i];
  }
  return r;
}

// Solve M x = b (n <= 3) exactly; nullopt if M is singular.
std::optional<std::vector<Q>> solve_linear(std::vector<std::vector<Q>> M, std::vector<Q> b) {
  const std::size_t n = b.size();
  for (std::size_t col = 0; col < n; ++col) {
    std::size_t piv = col;
    while (piv < n && CGAL::is_zero(M[piv][col])) ++piv;
    if (piv == n) return std::nullopt;
    std::swap(M[piv], M[col]);
    std::swap(b[piv], b[col]);
    for (std::size_t r = 0; r < n; ++r) {
      if (r == col || CGAL::is_zero(M[r][col])) continue;
      Q f = M[r][col] / M[col][col];
      for (std::size_t k = col; k < n; ++k) M[r][k] -= f * M[col][k];
      b[r] -= f * b[col];
    }
  }
  std::vector<Q> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = b[i] / M[i][i];
  return x;
}

}  // namespace

Q quadric_value(const QuadricCoeffs& q, const std::array<Q, 3>& p) {
  return value(exact_quadric(q), p);
}

// Correctness of the face enumeration.  The maximum (likewise minimum) of a
// quadratic f over the compact box B is attained.  Among all maximisers pick
// one, x*, lying in the relative interior of a face G of smallest dimension
// (free coordinates F strictly inside (lo, hi), others at lo or hi; a
// coordinate with lo == hi is never free).  x* is a local maximum of f on the
// open set relint(G) of aff(G), so grad_F f(x*) = 0.  If the Hessian block
// H_FF were singular, take v != 0 (supported on F) with H_FF v = 0; then
// f(x* + s v) = f(x*) + s grad_F.v + s^2/2 v^T H v = f(x*) for all s, and
// following this line until it leaves relint(G) (G is bounded) gives a
// maximiser on a lower-dimensional face, contradicting minimality.  Hence
// H_FF is non-singular and x* is the unique solution of grad_F f = 0 on G,
// which we enumerate.  Faces with singular H_FF are skipped: they never hold
// an extreme value that is not also attained on a lower-dimensional face.
ExactRangeWitness quadric_range_witness(const QuadricCoeffs& q, const std::array<double, 3>& lo,
                                        const std::array<double, 3>& hi) {
  const ExactQuadric e = exact_quadric(q);
  const auto L = to_q3(lo, "box bound");
  const auto H = to_q3(hi, "box bound");
  for (int i = 0; i < 3; ++i) {
    if (L[i] > H[i]) throw std::invalid_argument("barcast::exact::quadric_range: lo > hi");
  }

  ExactRangeWitness w;
  bool have = false;
  // state per coordinate: 0 = fixed at lo, 1 = fixed at hi, 2 = free
  for (int s0 = 0; s0 < 3; ++s0)
    for (int s1 = 0; s1 < 3; ++s1)
      for (int s2 = 0; s2 < 3; ++s2) {
        const int st[3] = {s0, s1, s2};
        bool skip = false;
        std::array<Q, 3> p;
        std::vector<int> freev;
        for (int i = 0; i < 3; ++i) {
          const bool degenerate = (L[i] == H[i]);
          if (degenerate && st[i] != 0) skip = true;  // covered by the lo state
          if (st[i] == 0) p[i] = L[i];
          if (st[i] == 1) p[i] = H[i];
          if (st[i] == 2) freev.push_back(i);
        }
        if (skip) continue;

        if (!freev.empty()) {
          // grad_i = 2 sum_j A_ij x_j + g_i = 0 for free i
          const std::size_t n = freev.size();
          std::vector<std::vector<Q>> M(n, std::vector<Q>(n));
          std::vector<Q> b(n);
          for (std::size_t r = 0; r < n; ++r) {
            const int i = freev[r];
            Q rhs = -e.g[i];
            for (int j = 0; j < 3; ++j)
              if (st[j] != 2) rhs -= Q(2) * e.A[i][j] * p[j];
            b[r] = rhs;
            for (std::size_t cc = 0; cc < n; ++cc) M[r][cc] = Q(2) * e.A[i][freev[cc]];
          }
          auto x = solve_linear(std::move(M), std::move(b));
          if (!x) continue;  // singular: see the argument above
          bool inside = true;
          for (std::size_t r = 0; r < n; ++r) {
            const int i = freev[r];
            if ((*x)[r] < L[i] || (*x)[r] > H[i]) inside = false;
            p[i] = (*x)[r];
          }
          if (!inside) continue;
        }

        const Q v = value(e, p);
        if (!have || v < w.range.min) {
          w.range.min = v;
          w.argmin = p;
        }
        if (!have || v > w.range.max) {
          w.range.max = v;
          w.argmax = p;
        }
        have = true;
      }
  return w;  // the lo vertex is always visited, so have == true
}

ExactRange quadric_range(const QuadricCoeffs& q, const std::array<double, 3>& lo,
                         const std::array<double, 3>& hi) {
  return quadric_range_witness(q, lo, hi).range;
}

// ------------------------------------------------------- first_nonnegative ---

FirstHit first_nonnegative(const std::vector<Q>& coeffs_ascending, const Q& t0, const Q& t1) {
  if (t0 > t1) return no_hit();
  const QPoly p = trimmed(coeffs_ascending);
  if (p.empty()) return {true, to_nearest_double(t0), false};

  const Q v0 = eval(p, t0);
  if (v0 > 0) return {true, to_nearest_double(t0), false};
  if (CGAL::is_zero(v0)) {
    const Alg a0 = to_alg(t0);
    const bool tangent = local_sign(p, a0, false) < 0 && local_sign(p, a0, true) < 0;
    return {true, to_nearest_double(t0), tangent};
  }
  // p(t0) < 0: the first point with p >= 0 is the smallest root in (t0, t1].
  const Alg a1 = to_alg(t1);
  std::optional<std::pair<Alg, int>> best;
  for (const auto& rm : real_roots(p)) {
    if (cmp(rm.first, t0) <= 0 || cmp(rm.first, a1) > 0) continue;
    if (!best || cmp(rm.first, best->first) < 0) best = rm;
  }
  if (!best) return no_hit();
  // p < 0 on [t0, r); an even multiplicity keeps p < 0 on the right too.
  return {true, round_alg(best->first), best->second % 2 == 0};
}

// ------------------------------------------------------- ray compositions ---

std::vector<Q> quadric_along_ray(const QuadricCoeffs& q, const std::array<double, 3>& o,
                                 const std::array<double, 3>& d) {
  const ExactQuadric e = exact_quadric(q);
  const auto O = to_q3(o, "ray origin");
  const auto D = to_q3(d, "ray direction");
  Q a(0), b(0);
  for (int i = 0; i < 3; ++i) {
    Q Ad(0), Ao(0);
    for (int j = 0; j < 3; ++j) {
      Ad += e.A[i][j] * D[j];
      Ao += e.A[i][j] * O[j];
    }
    a += D[i] * Ad;
    b += Q(2) * D[i] * Ao + e.g[i] * D[i];
  }
  return {value(e, O), b, a};
}

std::vector<Q> polynomial_along_ray(const std::vector<Term>& terms, const std::array<double, 3>& o,
                                    const std::array<double, 3>& d) {
  const auto O = to_q3(o, "ray origin");
  const auto D = to_q3(d, "ray direction");
  int max_exp[3] = {0, 0, 0};
  int max_deg = 0;
  for (const Term& t : terms) {
    if (t.i < 0 || t.j < 0 || t.k < 0)
      throw std::invalid_argument("barcast::exact::polynomial_along_ray: negative exponent");
    to_q(t.coef, "term coefficient");
    max_exp[0] = std::max(max_exp[0], t.i);
    max_exp[1] = std::max(max_exp[1], t.j);
    max_exp[2] = std::max(max_exp[2], t.k);
    max_deg = std::max(max_deg, t.i + t.j + t.k);
  }
  // pw[axis][e] = (O + t D)^e, untrimmed (size e + 1)
  std::vector<QPoly> pw[3];
  for (int a = 0; a < 3; ++a) {
    pw[a].push_back(QPoly{Q(1)});
    const QPoly lin{O[a], D[a]};
    for (int e = 1; e <= max_exp[a]; ++e) pw[a].push_back(poly_mul(pw[a].back(), lin));
  }
  QPoly r(static_cast<std::size_t>(max_deg) + 1, Q(0));
  for (const Term& t : terms) {
    if (t.coef == 0.0) continue;
    QPoly m = poly_mul(poly_mul(pw[0][t.i], pw[1][t.j]), pw[2][t.k]);
    poly_add_scaled(r, m, Q(t.coef));
  }
  return r;
}

Q polynomial_value(const std::vector<Term>& terms, const std::array<Q, 3>& p) {
  Q r(0);
  for (const Term& t : terms) {
    if (t.i < 0 || t.j < 0 || t.k < 0)
      throw std::invalid_argument("barcast::exact::polynomial_value: negative exponent");
    Q m = to_q(t.coef, "term coefficient");
    for (int e = 0; e < t.i; ++e) m *= p[0];
    for (int e = 0; e < t.j; ++e) m *= p[1];
    for (int e = 0; e < t.k; ++e) m *= p[2];
    r += m;
  }
  return r;
}

Q freeform_value(const QuadricCoeffs& base, const std::vector<Perturbation>& perturbations,
                 const std::array<Q, 3>& p) {
  Q r = quadric_value(base, p);
  for (const Perturbation& pt : perturbations) {
    const Q w = to_q(pt.weight, "perturbation weight");
    const Q qi = quadric_value(pt.q, p);
    if (qi > 0) r += w * qi * qi * qi;
  }
  return r;
}

// ---------------------------------------------------------------- freeform ---

FirstHit freeform_first_hit(const QuadricCoeffs& base, const std::vector<Perturbation>& perturbations,
                            const std::array<double, 3>& o, const std::array<double, 3>& d,
                            double t0d, double t1d) {
  const Q t0 = to_q(t0d, "t0");
  const Q t1 = to_q(t1d, "t1");
  if (t0 > t1) return no_hit();

  const QPoly B = quadric_along_ray(base, o, d);
  std::vector<QPoly> Qs;     // Q_i(t)
  std::vector<QPoly> Cubes;  // w_i * Q_i(t)^3
  for (const Perturbation& pt : perturbations) {
    const Q w = to_q(pt.weight, "perturbation weight");
    QPoly qi = trimmed(quadric_along_ray(pt.q, o, d));
    if (CGAL::is_zero(w) || qi.empty()) continue;  // contributes nothing
    QPoly cube = poly_mul(poly_mul(qi, qi), qi);
    for (Q& c : cube) c *= w;
    Qs.push_back(std::move(qi));
    Cubes.push_back(std::move(cube));
  }
  const std::size_t n = Qs.size();

  auto piece_poly = [&](const std::vector<bool>& active) {
    QPoly P = B;
    for (std::size_t i = 0; i < n; ++i)
      if (active[i]) poly_add_scaled(P, Cubes[i], Q(1));
    return trimmed(P);
  };
  // sign of F on a one-sided punctured neighbourhood of a
  auto local_F_sign = [&](const Alg& a, bool right) {
    std::vector<bool> active(n);
    for (std::size_t i = 0; i < n; ++i) active[i] = local_sign(Qs[i], a, right) > 0;
    return local_sign(piece_poly(active), a, right);
  };
  auto tangent_at = [&](const Alg& a) {
    return local_F_sign(a, false) < 0 && local_F_sign(a, true) < 0;
  };

  // F(t0), exactly
  Q f0 = eval(B, t0);
  for (std::size_t i = 0; i < n; ++i) {
    const Q qv = eval(Qs[i], t0);
    if (qv > 0) f0 += eval(Cubes[i], t0);
  }
  const Alg a0 = to_alg(t0);
  if (f0 > 0) return {true, t0d, false};
  if (CGAL::is_zero(f0)) return {true, t0d, tangent_at(a0)};
  if (t0 == t1) return no_hit();

  // Breakpoints: roots of the Q_i strictly inside (t0, t1), sorted, unique.
  const Alg a1 = to_alg(t1);
  std::vector<Alg> cuts;
  for (const QPoly& qi : Qs)
    for (const auto& rm : real_roots(qi))
      if (cmp(rm.first, a0) > 0 && cmp(rm.first, a1) < 0) cuts.push_back(rm.first);
  std::sort(cuts.begin(), cuts.end(), [](const Alg& a, const Alg& b) { return cmp(a, b) < 0; });
  cuts.erase(std::unique(cuts.begin(), cuts.end(),
                         [](const Alg& a, const Alg& b) { return cmp(a, b) == 0; }),
             cuts.end());
  std::vector<Alg> bounds;
  bounds.reserve(cuts.size() + 2);
  bounds.push_back(a0);
  bounds.insert(bounds.end(), cuts.begin(), cuts.end());
  bounds.push_back(a1);

  AK ak;
  // Invariant: F < 0 on [t0, bounds[k]].  On [bounds[k], bounds[k+1]] F equals
  // the polynomial of the active set at any interior point (the Q_i keep their
  // sign inside, and F is continuous since the dropped terms vanish at the
  // cuts).
  for (std::size_t k = 0; k + 1 < bounds.size(); ++k) {
    const Alg& lo = bounds[k];
    const Alg& hi = bounds[k + 1];
    const Q m = from_bound(ak.bound_between_1_object()(lo, hi));
    std::vector<bool> active(n);
    for (std::size_t i = 0; i < n; ++i) active[i] = eval(Qs[i], m) > 0;
    const QPoly P = piece_poly(active);
    if (P.empty()) throw std::logic_error("barcast::exact: zero piece after F < 0");
    std::optional<Alg> best;
    for (const auto& rm : real_roots(P)) {
      if (cmp(rm.first, lo) <= 0 || cmp(rm.first, hi) > 0) continue;
      if (!best || cmp(rm.first, *best) < 0) best = rm.first;
    }
    if (best) return {true, round_alg(*best), tangent_at(*best)};
  }
  return no_hit();
}

}  // namespace barcast::exact
