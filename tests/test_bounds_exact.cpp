// Bar test soundness against exact arithmetic: the bounds the renderer computes over boxes must
// contain the exact range of the function over the box, so "outside" (hi < 0) and "inside" (lo >= 0)
// are never wrong. Exact ranges of quadrics come from CGAL by face enumeration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "barcast/depth_cells.h"
#include "barcast/freeform.h"
#include "barcast/polynomial.h"
#include "barcast/poly1_lanes.h"
#include "barcast/polynomial_rays.h"
#include "barcast/quadric.h"
#include "barcast/rising_root.h"
#include "exact_reference.h"
#include "quartic_from_roots.h"

namespace ex = barcast::exact;
using barcast::Box3;
using barcast::Interval;
using barcast::Quadric;
using CGAL::Gmpq;

namespace {

ex::QuadricCoeffs to_exact(const std::array<double, 10>& c) {
  return {c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]};
}

// Coefficients of r^2 - |P (x - c)|^2 style quadrics, built in double; the exact check uses these
// doubles as given, so construction rounding does not matter.
std::array<double, 10> from_matrix(const double A[3][3], const double b[3], double k) {
  return {A[0][0], A[1][1], A[2][2], 2 * A[0][1], 2 * A[0][2], 2 * A[1][2], 2 * b[0], 2 * b[1], 2 * b[2], k};
}

struct Generator {
  std::mt19937_64 rng{20261212};
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); }
  double log_uniform(double lo_exp, double hi_exp) { return std::pow(10.0, uniform(lo_exp, hi_exp)); }
  std::array<double, 3> unit() {
    std::array<double, 3> v;
    double n;
    do {
      v = {uniform(-1, 1), uniform(-1, 1), uniform(-1, 1)};
      n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    } while (n < 0.1 || n > 1);
    for (double& x : v) x /= n;
    return v;
  }

  // One of several families, each stressing a different part of the bound.
  std::array<double, 10> quadric(int family, const Box3& box) {
    std::array<double, 3> c;
    for (int i = 0; i < 3; ++i) c[i] = uniform(box.lo[i], box.hi[i]);  // features inside the box
    switch (family) {
      case 0: {  // general
        std::array<double, 10> q;
        for (double& v : q) v = uniform(-1, 1);
        return q;
      }
      case 1: {  // plane through the box
        auto n = unit();
        return {0, 0, 0, 0, 0, 0, n[0], n[1], n[2], -(n[0] * c[0] + n[1] * c[1] + n[2] * c[2])};
      }
      case 2:    // cylinder around a random axis through the box
      case 3: {  // cone with its apex in the box
        auto a = unit();
        double A[3][3], b[3], k;
        double r = family == 2 ? log_uniform(-3, 0) : 0;
        double t2 = family == 3 ? std::pow(std::tan(uniform(0.05, 1.4)), 2) : 0;
        // q = r^2 - |d|^2 + (1 + t2) (a.d)^2 with d = x - c: cylinder (t2 = 0) or cone (r = 0).
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) A[i][j] = (i == j ? -1.0 : 0.0) + (family == 2 ? 1.0 : 1 + t2) * a[i] * a[j];
        for (int i = 0; i < 3; ++i) b[i] = -(A[i][0] * c[0] + A[i][1] * c[1] + A[i][2] * c[2]);
        k = r * r + (c[0] * -b[0] + c[1] * -b[1] + c[2] * -b[2]);
        return from_matrix(A, b, k);
      }
      case 4: {  // near-degenerate: a sphere barely bigger than a point, or a nearly flat ellipsoid
        double r = log_uniform(-7, -3);
        double s[3] = {1, 1, log_uniform(-8, -5)};
        return {-s[0], -s[1], -s[2], 0, 0, 0, 2 * s[0] * c[0], 2 * s[1] * c[1], 2 * s[2] * c[2],
                r * r - s[0] * c[0] * c[0] - s[1] * c[1] * c[1] - s[2] * c[2] * c[2]};
      }
      default: {  // badly scaled: every coefficient on its own scale in 1e-6 .. 1e6
        std::array<double, 10> q;
        for (double& v : q) v = (uniform(0, 1) < 0.5 ? -1 : 1) * log_uniform(-6, 6);
        return q;
      }
    }
  }

  Box3 box() {
    Box3 b;
    for (int i = 0; i < 3; ++i) {
      double c = uniform(-1, 1), h = log_uniform(-5, 0);
      b.lo[i] = c - h, b.hi[i] = c + h;
    }
    // One-pixel bars and rays are degenerate boxes.
    double kind = uniform(0, 1);
    if (kind < 0.1) b.lo[0] = b.hi[0], b.lo[1] = b.hi[1];
    else if (kind < 0.15) b.lo[2] = b.hi[2];
    return b;
  }
};

/// Asserts that the exact value f(x) at every point of an (m+1)^3 grid over the box lies in `b`.
template <class F>
void expect_encloses_grid(Interval b, const Box3& box, int m, F f, int case_number) {
  for (int a = 0; a <= m; ++a)
    for (int bb = 0; bb <= m; ++bb)
      for (int cc = 0; cc <= m; ++cc) {
        std::array<Gmpq, 3> x;
        int idx[3] = {a, bb, cc};
        for (int i = 0; i < 3; ++i) x[i] = Gmpq(box.lo[i]) + (Gmpq(box.hi[i]) - Gmpq(box.lo[i])) * Gmpq(idx[i], m);
        Gmpq v = f(x);
        ASSERT_LE(Gmpq(b.lo), v) << "case " << case_number;
        ASSERT_GE(Gmpq(b.hi), v) << "case " << case_number;
      }
}

std::array<double, 3> lo_of(const Box3& b) { return {b.lo[0], b.lo[1], b.lo[2]}; }
std::array<double, 3> hi_of(const Box3& b) { return {b.hi[0], b.hi[1], b.hi[2]}; }

}  // namespace

TEST(BarTestExact, QuadricBoundsEncloseExactRange) {
  Generator g;
  const int kCases = 24000;
  int decided_outside = 0, decided_inside = 0;
  std::vector<double> tightness[6];
  for (int n = 0; n < kCases; ++n) {
    Box3 box = g.box();
    int family = n % 6;
    auto c = g.quadric(family, box);
    Quadric q = Quadric::from_coefficients(c);
    Interval b = q.bound(box);
    ex::ExactRange r = ex::quadric_range(to_exact(c), lo_of(box), hi_of(box));
    // Soundness of the three answers, and the enclosure they follow from.
    if (r.max >= 0) ASSERT_FALSE(b.negative()) << "case " << n << " family " << family << ": culled a box holding F >= 0";
    if (r.min < 0) ASSERT_FALSE(b.nonnegative()) << "case " << n << " family " << family << ": called inside a box with F < 0";
    ASSERT_LE(Gmpq(b.lo), r.min) << "case " << n << " family " << family;
    ASSERT_GE(Gmpq(b.hi), r.max) << "case " << n << " family " << family;
    decided_outside += b.negative();
    decided_inside += b.nonnegative();
    double exact_width = CGAL::to_double(r.max - r.min);
    if (exact_width > 0) tightness[family].push_back((b.hi - b.lo) / exact_width);
  }
  const char* names[6] = {"general", "plane", "cylinder", "cone at apex", "near-degenerate", "badly scaled"};
  for (int f = 0; f < 6; ++f) {
    auto& t = tightness[f];
    std::sort(t.begin(), t.end());
    double mean = 0;
    for (double v : t) mean += v;
    mean /= double(t.size());
    std::printf("bound width / exact range, %-16s median %.4f  mean %.4f  p95 %.4f  (n=%zu)\n", names[f],
                t[t.size() / 2], mean, t[t.size() * 95 / 100], t.size());
    EXPECT_GE(t.front(), 1.0 - 1e-9);  // a bound narrower than the exact range would be unsound
    // Tightness is what makes culling pay: the typical bound is within 5% of the exact range, and
    // exact for planes (linear terms are bounded exactly).
    EXPECT_LT(t[t.size() / 2], f == 1 ? 1.0 + 1e-9 : 1.05) << names[f];
  }
  std::printf("decided outside %d, inside %d of %d\n", decided_outside, decided_inside, kCases);
  // Not vacuous: the cases must exercise both decisions, not only "boundary".
  EXPECT_GT(decided_outside, kCases / 20);
  EXPECT_GT(decided_inside, kCases / 50);
}

TEST(BarTestExact, RayRestrictionEnclosesExactRange) {
  // The one-pixel test: the quadric restricted to the line (x, y) = const, bounded over [z0, z1],
  // against the exact range over the degenerate box.
  Generator g;
  for (int n = 0; n < 6000; ++n) {
    Box3 box = g.box();
    box.lo[0] = box.hi[0], box.lo[1] = box.hi[1];
    auto c = g.quadric(n % 6, box);
    barcast::Poly1 p;
    Quadric::from_coefficients(c).along_z(box.lo[0], box.lo[1], p);
    Interval b = p.bound(box.lo[2], box.hi[2]);
    ex::ExactRange r = ex::quadric_range(to_exact(c), lo_of(box), hi_of(box));
    ASSERT_LE(Gmpq(b.lo), r.min) << "case " << n;
    ASSERT_GE(Gmpq(b.hi), r.max) << "case " << n;
  }
}

TEST(BarTestExact, PolynomialBoundsEncloseExactSamples) {
  // Tanglecube (the benchmark's algebraic surface) and random quartics: no exact value at any of a
  // dense grid of points in the box may fall outside the bound.
  Generator g;
  std::vector<barcast::Monomial> tangle = {{410.0625, 4, 0, 0}, {-101.25, 2, 0, 0}, {410.0625, 0, 4, 0},
                                           {-101.25, 0, 2, 0},  {410.0625, 0, 0, 4}, {-101.25, 0, 0, 2},
                                           {10, 0, 0, 0}};
  for (int n = 0; n < 600; ++n) {
    std::vector<barcast::Monomial> terms = tangle;
    if (n % 2) {
      terms.clear();
      for (int i = 0; i <= 4; ++i)
        for (int j = 0; i + j <= 4; ++j)
          for (int k = 0; i + j + k <= 4; ++k)
            if (g.uniform(0, 1) < 0.5) terms.push_back({g.uniform(-1, 1) * g.log_uniform(-3, 3), i, j, k});
      if (terms.empty()) terms.push_back({1, 1, 1, 1});
    }
    barcast::Polynomial p = barcast::Polynomial::from_terms(terms);
    Box3 box = g.box();
    Interval b = p.bound(box);
    std::vector<ex::Term> et;
    for (auto& t : terms) et.push_back({t.coef, t.i, t.j, t.k});
    expect_encloses_grid(b, box, 6, [&](const std::array<Gmpq, 3>& x) { return ex::polynomial_value(et, x); }, n);
  }
}

/// sum_m |r_m - exact_m| over r's coefficients, exactly: what r.coefficient_error must bound.
Gmpq coefficient_distance(const barcast::Poly1& r, const std::vector<Gmpq>& exact) {
  Gmpq total(0);
  for (int m = 0; m <= r.degree; ++m) {
    const Gmpq d = Gmpq(r.c[size_t(m)]) - exact[size_t(m)];
    total += d < 0 ? -d : d;
  }
  return total;
}

/// A random polynomial that is a sum of univariate ones of the given degree (each axis's top term
/// present, the others with probability 0.7), coefficients of sizes 1e-3 to 1e3.
std::vector<barcast::Monomial> random_separable_terms(Generator& g, int degree) {
  std::vector<barcast::Monomial> terms = {{g.uniform(-1, 1) * g.log_uniform(-3, 3), 0, 0, 0}};
  for (int v = 0; v < 3; ++v)
    for (int e = 1; e <= degree; ++e)
      if (e == degree || g.uniform(0, 1) < 0.7)
        terms.push_back({g.uniform(-1, 1) * g.log_uniform(-3, 3), v == 0 ? e : 0, v == 1 ? e : 0, v == 2 ? e : 0});
  return terms;
}

TEST(BarTestExact, SeparableRestrictionsAlongZHaveTheExactCoefficientsWithinTheirError) {
  // A separable polynomial's restriction to the line (x, y) = const (what orthographic views
  // solve, Polynomial::along_z): its coefficients' distance from the exact ones (CGAL) is within the
  // coefficient_error it reports, whose rounding magnitude is each axis's own, sum |a_e| |x|^e; and
  // along_z_grid() gives every pixel of a block the same restriction bit for bit (and
  // along_z_grid_constants() the same constants and errors).
  Generator g;
  int checked = 0;
  for (int n = 0; n < 2000; ++n) {
    const int degree = 2 + n % 5;
    const std::vector<barcast::Monomial> terms = random_separable_terms(g, degree);
    const barcast::Polynomial p = barcast::Polynomial::from_terms(terms);
    ASSERT_TRUE(p.separable());
    // A 4x3 block of lines, at unit scale or far out (|x| up to 1e3), x and y of different sizes.
    const double sx = g.log_uniform(-1, 3), sy = g.log_uniform(-1, 3);
    double xs[4], ys[3];
    for (double& x : xs) x = g.uniform(-1, 1) * sx;
    for (double& y : ys) y = g.uniform(-1, 1) * sy;
    barcast::Poly1 grid[12];
    p.along_z_grid(xs, 4, ys, 3, grid);
    double c0[12], err[12];  // along_z_grid_constants(): the constants and errors alone, the same
    p.along_z_grid_constants(xs, 4, ys, 3, c0, err);
    for (int k = 0; k < 12; ++k, ++checked) {
      ASSERT_EQ(c0[k], grid[k].c[0]) << "case " << n << "." << k;
      ASSERT_EQ(err[k], grid[k].coefficient_error) << "case " << n << "." << k;
      const double x = xs[k % 4], y = ys[k / 4];
      barcast::Poly1 r;
      p.along_z(x, y, r);
      ASSERT_EQ(r.degree, degree);
      ASSERT_EQ(grid[k].degree, degree);
      for (int e = 0; e <= degree; ++e) ASSERT_EQ(grid[k].c[size_t(e)], r.c[size_t(e)]) << "case " << n << "." << k;
      ASSERT_EQ(grid[k].coefficient_error, r.coefficient_error) << "case " << n << "." << k;
      std::vector<Gmpq> exact(size_t(degree) + 1, Gmpq(0));
      for (const auto& t : terms) {
        Gmpq term(t.coef);
        for (int a = 0; a < t.i; ++a) term *= Gmpq(x);
        for (int a = 0; a < t.j; ++a) term *= Gmpq(y);
        exact[size_t(t.k)] += term;
      }
      ASSERT_LE(coefficient_distance(r, exact), Gmpq(r.coefficient_error)) << "case " << n << "." << k;
    }
  }
  EXPECT_EQ(checked, 2000 * 12);
}

TEST(BarTestExact, GradientsInPairsAreTheGradientsBitForBit) {
  // Polynomial::gradient2 (the hits' normals, two at a time) must give each lane what gradient()
  // gives its point: separable polynomials by their own path, others through gradient().
  Generator g;
  int separable = 0;
  for (int n = 0; n < 400; ++n) {
    std::vector<barcast::Monomial> terms = random_separable_terms(g, 1 + n % 6);
    if (n % 3 == 0) terms.push_back({g.uniform(-1, 1), 1, 1, n % 2});  // a mixed term
    const barcast::Polynomial p = barcast::Polynomial::from_terms(terms);
    separable += p.separable();
    const glm::dvec3 a(g.uniform(-2, 2), g.uniform(-2, 2), g.uniform(-2, 2));
    const glm::dvec3 b(g.uniform(-2, 2), g.uniform(-2, 2), g.uniform(-2, 2));
    const barcast::Lanes2 x[3] = {{a.x, b.x}, {a.y, b.y}, {a.z, b.z}};
    barcast::Lanes2 d[3];
    p.gradient2(x, d);
    const glm::dvec3 ga = p.gradient(a), gb = p.gradient(b);
    for (int v = 0; v < 3; ++v) {
      ASSERT_EQ(d[v][0], ga[v]) << n << " axis " << v;
      ASSERT_EQ(d[v][1], gb[v]) << n << " axis " << v;
    }
  }
  EXPECT_GT(separable, 200);
  EXPECT_LT(separable, 400);
}

TEST(BarTestExact, SpanCertificatesInPairsAreTheScalarBoundsBitForBit) {
  // negative_on2 (the eye blocks' certificates, two at a time) and negative_on (the scalar one, with
  // its inlined quartic) must answer what bound(a, b).negative() answers, and the lanes' upper ends
  // must be bound(a, b).hi bit for bit: random polynomials of degrees 0 to 10 (pairs of one degree
  // mostly, so that the lanes run; of two degrees, which go one at a time), coefficients over
  // twelve orders of magnitude, spans of every length in [-1, 1], zero-width ones included.
  Generator g;
  auto random_poly = [&](int degree) {
    barcast::Poly1 p;
    p.degree = degree;
    for (int e = 0; e <= degree; ++e) p.c[size_t(e)] = (g.uniform(0, 1) < 0.5 ? -1 : 1) * g.log_uniform(-6, 6);
    p.c[0] = -std::fabs(p.c[0]) * g.uniform(0.5, 4);  // mostly outside somewhere, so both answers occur
    p.coefficient_error = g.uniform(0, 1) < 0.5 ? 0 : std::fabs(p.c[0]) * g.log_uniform(-16, -8);
    return p;
  };
  auto random_span = [&](double& a, double& b) {
    a = g.uniform(-1, 1);
    b = g.uniform(0, 1) < 0.1 ? a : std::min(1.0, a + g.log_uniform(-9, 0));
  };
  int negative = 0, lanes = 0;
  const int cases = 20000;
  for (int n = 0; n < cases; ++n) {
    const int dp = n % 11, dq = n % 5 == 0 ? (n / 5) % 11 : dp;
    const barcast::Poly1 p = random_poly(dp), q = random_poly(dq);
    double pa, pb, qa, qb;
    random_span(pa, pb), random_span(qa, qb);
    const Interval bp = p.bound(pa, pb), bq = q.bound(qa, qb);
    bool out[2];
    barcast::negative_on2(p, pa, pb, q, qa, qb, out);
    ASSERT_EQ(out[0], bp.negative()) << "case " << n << ", degree " << dp;
    ASSERT_EQ(out[1], bq.negative()) << "case " << n << ", degree " << dq;
    ASSERT_EQ(p.negative_on(pa, pb), bp.negative()) << "case " << n << ", degree " << dp;
    negative += bp.negative();
    if (dp == dq && dp == 4) {
      const barcast::Lanes2 hi = barcast::detail::taylor_upper2<4>(p.c.data(), q.c.data(), barcast::Lanes2{pa, qa},
                                                                    barcast::Lanes2{pb, qb},
                                                                    barcast::Lanes2{p.coefficient_error, q.coefficient_error});
      ASSERT_EQ(hi[0], bp.hi) << "case " << n;
      ASSERT_EQ(hi[1], bq.hi) << "case " << n;
      ++lanes;
    }
  }
  EXPECT_GT(negative, cases / 10);
  EXPECT_LT(negative, cases * 9 / 10);
  EXPECT_GT(lanes, cases / 20);
}

TEST(BarTestExact, PolynomialRaysFromAnEyeHaveTheExactRestrictionWithinTheirError) {
  // The perspective polynomial blocks' restriction t -> p(e + t D): every coefficient, composed in
  // exact rationals from the same doubles, within the error the restriction reports, and the bound
  // it gives over spans of t (the certificates) enclosing exact values there.
  Generator g;
  int checked = 0;
  for (int n = 0; n < 2000; ++n) {
    const int degree = 2 + n % 5;
    const std::vector<barcast::Monomial> terms = random_separable_terms(g, degree);
    const barcast::Polynomial p = barcast::Polynomial::from_terms(terms);
    ASSERT_TRUE(p.separable());
    // Eyes near and far from the surface's frame (a camera at distance 4 to 1e3), directions that
    // reach a few units within t <= 1 (far planes 1 to 10 away).
    const double reach = g.log_uniform(0, 1), far_eye = g.log_uniform(0.5, 3);
    const glm::dvec3 eye(g.uniform(-1, 1) * far_eye, g.uniform(-1, 1) * far_eye, g.uniform(-1, 1) * far_eye);
    const glm::dvec3 dir(g.uniform(-1, 1) * reach, g.uniform(-1, 1) * reach, g.uniform(-1, 1) * reach);
    const barcast::PolynomialRays rays(p, eye);
    barcast::Poly1 r;
    rays.along(dir, r);
    ASSERT_EQ(r.degree, degree);
    {  // along2 (the blocks' rays two at a time) gives each ray along()'s restriction bit for bit
      const glm::dvec3 other(dir.y, -dir.z, 0.5 * dir.x);
      barcast::Poly1 r0, r1, r_other;
      rays.along2(dir, other, r0, r1);
      rays.along(other, r_other);
      ASSERT_EQ(r0.degree, degree);
      ASSERT_EQ(r1.degree, degree);
      for (int m = 0; m <= degree; ++m) {
        ASSERT_EQ(r0.c[size_t(m)], r.c[size_t(m)]) << n;
        ASSERT_EQ(r1.c[size_t(m)], r_other.c[size_t(m)]) << n;
      }
      ASSERT_EQ(r0.coefficient_error, r.coefficient_error) << n;
      ASSERT_EQ(r1.coefficient_error, r_other.coefficient_error) << n;
    }
    // Exact: sum over terms of coef (e_v + t D_v)^e, expanded by the binomial theorem.
    std::vector<Gmpq> exact(size_t(degree) + 1, Gmpq(0));
    for (const auto& t : terms) {
      const int v = t.i ? 0 : t.j ? 1 : t.k ? 2 : -1, e = t.i + t.j + t.k;
      if (v < 0) {
        exact[0] += Gmpq(t.coef);
        continue;
      }
      Gmpq binom(1);
      for (int m = 0; m <= e; ++m) {
        Gmpq term = Gmpq(t.coef) * binom;
        for (int a = 0; a < e - m; ++a) term *= Gmpq(eye[v]);
        for (int a = 0; a < m; ++a) term *= Gmpq(dir[v]);
        exact[size_t(m)] += term;
        binom = binom * Gmpq(e - m) / Gmpq(m + 1);
      }
    }
    ASSERT_LE(coefficient_distance(r, exact), Gmpq(r.coefficient_error)) << "case " << n;
    // Bounds over a span of t in (0, 1] enclose exact values of p along the ray there.
    const double ta = g.uniform(0, 1), tb = std::min(1.0, ta + g.log_uniform(-4, 0));
    const Interval b = r.bound(ta, tb);
    for (int s = 0; s <= 8; ++s) {
      const Gmpq t = Gmpq(ta) + (Gmpq(tb) - Gmpq(ta)) * Gmpq(s) / Gmpq(8);
      std::array<Gmpq, 3> x = {Gmpq(eye[0]) + t * Gmpq(dir[0]), Gmpq(eye[1]) + t * Gmpq(dir[1]), Gmpq(eye[2]) + t * Gmpq(dir[2])};
      std::vector<ex::Term> et;
      for (auto& tm : terms) et.push_back({tm.coef, tm.i, tm.j, tm.k});
      const Gmpq value = ex::polynomial_value(et, x);
      ASSERT_LE(Gmpq(b.lo), value) << "case " << n << " sample " << s;
      ASSERT_GE(Gmpq(b.hi), value) << "case " << n << " sample " << s;
      ++checked;
    }
  }
  EXPECT_EQ(checked, 2000 * 9);
}

TEST(BarTestExact, DepthCellsNeverSkipTheExactFirstRoot) {
  // DepthCells certify that a ray g + c is outside up to the depth they return: the exact first
  // point inside (CGAL) is never before it, and "none" only where there is none. Random quartics
  // with their roots in view and constants that move them in and out, including the tanglecube's g.
  Generator g;
  int skipped = 0, none = 0, queries = 0;
  for (int n = 0; n < 120; ++n) {
    barcast::Poly1 p;
    p.degree = 4;
    if (n == 0) {
      p.c = {};
      p.c[4] = -410.0625, p.c[2] = 101.25;  // -(X^4 - 5 X^2) with X = 4.5 z
    } else {
      // K (z - r1)(z - r2)(z - r3)(z - r4), expanded in double; the exact check uses these doubles.
      double r[4], K = (g.uniform(0, 1) < 0.5 ? -1 : 1) * g.log_uniform(-2, 3);
      for (double& x : r) x = g.uniform(-1.2, 1.2);
      const std::array<double, 5> c = barcast::testing::quartic_from_roots(r);
      for (int e = 0; e <= 4; ++e) p.c[e] = K * c[size_t(e)];
    }
    const barcast::DepthCells cells(p, -1, 1, 4096);
    double scale = 0;
    for (int e = 0; e <= 4; ++e) scale = std::max(scale, std::fabs(p.c[e]));
    for (int q = 0; q < 40; ++q, ++queries) {
      const double z = g.uniform(-1, 1), c0 = g.uniform(-1, 1) * scale * (q % 2 ? 1e-3 : 1);
      if (!(p.eval(z) + c0 < 0)) continue;  // the cells are asked from outside points only
      const double zs = cells.first_maybe(z, c0, 0);
      // The same answer as asking every cell from z's on (first_maybe skips groups of cells).
      double scan = INFINITY;
      const double width = 2.0 / 4096;
      for (int i = std::clamp(int((z + 1) / width), 0, 4095); i < 4096; ++i) {
        const double a = -1 + i * width, b = i == 4095 ? 1 : -1 + (i + 1) * width;
        if (b <= z && i < 4095) continue;
        if (!(barcast::round_up(p.bound(a, b).hi + c0) < 0)) {
          scan = std::max(a, z);
          break;
        }
      }
      ASSERT_EQ(zs, scan) << "case " << n << "." << q;
      std::vector<Gmpq> exact;
      for (int e = 0; e <= 4; ++e) exact.push_back(Gmpq(p.c[e]) + (e == 0 ? Gmpq(c0) : Gmpq(0)));
      const ex::FirstHit h = ex::first_nonnegative(exact, Gmpq(z), Gmpq(1));
      ASSERT_GE(zs, z) << "case " << n << "." << q;
      if (std::isinf(zs)) {
        ASSERT_FALSE(h.hit) << "case " << n << "." << q << ": a root at " << h.t << " after z " << z;
        ++none;
      } else {
        if (h.hit) ASSERT_LE(zs, h.t) << "case " << n << "." << q << ": cells skip to " << zs << " past the root";
        skipped += zs > z;
      }
    }
  }
  std::printf("depth cells: %d queries, %d skipped ahead, %d certified without a root\n", queries, skipped, none);
  EXPECT_GT(skipped, queries / 10);  // they do skip (else the test proves nothing)
  EXPECT_GT(none, queries / 20);
}

TEST(BarTestExact, RisingRootIsTheExactFirstRootOfItsSpan) {
  // rising_root() settles a span [t, tb] by point values only where a bound proves p' > 0 there:
  // the exact first root of p in the span (CGAL) is then in its final bracket [a, b], never before
  // a (the span to a is outside) nor past b. Random quartics K (t - r1)...(t - r4) with roots in
  // [0, 1], half with three roots close together (enter, leave, enter again within a span, where
  // halving by point values alone could take a later root), spans of all sizes from outside points.
  Generator g;
  int found = 0, asked = 0;
  for (int n = 0; n < 3000; ++n) {
    barcast::Poly1 p;
    p.degree = 4;
    double r[4], K = (g.uniform(0, 1) < 0.5 ? -1 : 1) * g.log_uniform(-2, 3);
    for (double& x : r) x = g.uniform(0, 1);
    if (n % 2) r[1] = r[0] + g.log_uniform(-3, -1), r[2] = r[1] + g.log_uniform(-3, -1);
    const std::array<double, 5> c = barcast::testing::quartic_from_roots(r);
    for (int e = 0; e <= 4; ++e) p.c[size_t(e)] = K * c[size_t(e)];
    const double tol = g.log_uniform(-9, -3);
    // Spans around one of the roots (most of them), or anywhere.
    const double around = r[size_t(n / 2 % 4)];
    const double t = n % 3 ? std::max(0.0, around - g.log_uniform(-5, -1)) : g.uniform(0, 1);
    const double tb = std::min(1.0, n % 3 ? around + g.log_uniform(-5, -1) : t + g.log_uniform(-4, 0));
    if (!(p.eval(t) < 0) || !(tb > t)) continue;
    ++asked;
    const barcast::RisingRoot rr = barcast::rising_root(p, t, tb, [&](double a, double b) { return b - a > tol; });
    if (!rr.found) continue;
    ++found;
    std::vector<Gmpq> exact;
    for (int e = 0; e <= 4; ++e) exact.push_back(Gmpq(p.c[size_t(e)]));
    const ex::FirstHit h = ex::first_nonnegative(exact, Gmpq(t), Gmpq(tb));
    ASSERT_TRUE(h.hit) << "case " << n << ": a root in [" << rr.a << ", " << rr.b << "] but none exactly";
    ASSERT_GE(h.t, rr.a) << "case " << n << ": the exact first root is before the bracket";
    ASSERT_LE(h.t, rr.b) << "case " << n << ": the exact first root is past the bracket";
    ASSERT_LE(rr.b - rr.a, tol);
    ASSERT_TRUE(rr.root >= rr.a && rr.root <= rr.b);
  }
  std::printf("rising_root: %d spans asked, %d settled\n", asked, found);
  EXPECT_GT(found, asked / 10);  // it does settle spans (else the test proves nothing)
}

TEST(BarTestExact, FreeformBoundsEncloseExactSamples) {
  Generator g;
  for (int n = 0; n < 300; ++n) {
    Box3 box = g.box();
    auto base = g.quadric(0, box);
    std::vector<ex::Perturbation> ep;
    barcast::Freeform f{Quadric::from_coefficients(base), {}};
    for (int k = 0; k < 3; ++k) {
      double r = g.log_uniform(-2, 0), w = g.uniform(-1, 1) / std::pow(r, 6);
      double cx = g.uniform(-1, 1), cy = g.uniform(-1, 1), cz = g.uniform(-1, 1);
      std::array<double, 10> s = {-1, -1, -1, 0, 0, 0, 2 * cx, 2 * cy, 2 * cz, r * r - cx * cx - cy * cy - cz * cz};
      f.perturbations.push_back({w, Quadric::from_coefficients(s)});
      ep.push_back({w, to_exact(s)});
    }
    // The renderer's freeform bound, as WorkScene computes it in orthographic views.
    Interval b = f.base.bound(box);
    for (auto& p : f.perturbations) {
      Interval q = p.support.bound(box);
      if (q.hi > 0) b = b + p.weight * barcast::perturbation_range(q);
    }
    expect_encloses_grid(b, box, 5, [&](const std::array<Gmpq, 3>& x) { return ex::freeform_value(to_exact(base), ep, x); }, n);
  }
}
