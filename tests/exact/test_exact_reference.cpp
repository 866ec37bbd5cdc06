// Self-tests of the exact reference library against hand-checkable cases.
#include "exact_reference.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace bx = barcast::exact;
using CGAL::Gmpq;

namespace {

using V3 = std::array<double, 3>;
using Poly = std::vector<Gmpq>;

Gmpq q(long n, long d = 1) { return Gmpq(n) / Gmpq(d); }

// Polynomial helpers for building test polynomials exactly.
Poly mul(const Poly& a, const Poly& b) {
  Poly r(a.size() + b.size() - 1, Gmpq(0));
  for (std::size_t i = 0; i < a.size(); ++i)
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}
Poly scale(Poly p, const Gmpq& s) {
  for (auto& c : p) c *= s;
  return p;
}
Poly pw(const Poly& p, int e) {
  Poly r{Gmpq(1)};
  for (int i = 0; i < e; ++i) r = mul(r, p);
  return r;
}
Poly add(Poly a, const Poly& b) {
  if (a.size() < b.size()) a.resize(b.size(), Gmpq(0));
  for (std::size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  return a;
}
Poly lin(const Gmpq& root) { return {-root, Gmpq(1)}; }  // t - root

bx::QuadricCoeffs sphere(double cx, double cy, double cz, double r) {
  // r^2 - |X - c|^2  (inside >= 0)
  return {-1, -1, -1, 0, 0, 0, 2 * cx, 2 * cy, 2 * cz, r * r - cx * cx - cy * cy - cz * cz};
}

void expect_witness_consistent(const bx::QuadricCoeffs& c, const V3& lo, const V3& hi) {
  const auto w = bx::quadric_range_witness(c, lo, hi);
  for (int i = 0; i < 3; ++i) {
    EXPECT_GE(w.argmin[i], Gmpq(lo[i]));
    EXPECT_LE(w.argmin[i], Gmpq(hi[i]));
    EXPECT_GE(w.argmax[i], Gmpq(lo[i]));
    EXPECT_LE(w.argmax[i], Gmpq(hi[i]));
  }
  EXPECT_EQ(bx::quadric_value(c, w.argmin), w.range.min);
  EXPECT_EQ(bx::quadric_value(c, w.argmax), w.range.max);
}

}  // namespace

// ------------------------------------------------------------- utilities ---

TEST(ExactRounding, NearestTiesToEven) {
  EXPECT_EQ(bx::to_nearest_double(q(1, 3)), 1.0 / 3.0);
  EXPECT_EQ(bx::to_nearest_double(q(2, 3)), 2.0 / 3.0);
  EXPECT_EQ(bx::to_nearest_double(q(-2, 3)), -2.0 / 3.0);
  EXPECT_EQ(bx::to_nearest_double(q(1, 10)), 0.1);
  EXPECT_EQ(bx::to_nearest_double(Gmpq(0)), 0.0);
  const Gmpq ulp = Gmpq(std::ldexp(1.0, -52));
  const Gmpq half = ulp / Gmpq(2);
  // exactly halfway between 1 and 1+ulp -> 1 (even)
  EXPECT_EQ(bx::to_nearest_double(Gmpq(1) + half), 1.0);
  // halfway between 1+ulp and 1+2ulp -> 1+2ulp (even)
  EXPECT_EQ(bx::to_nearest_double(Gmpq(1) + ulp + half), 1.0 + 2 * std::ldexp(1.0, -52));
  // just above the midpoint rounds up (truncation would give 1)
  EXPECT_EQ(bx::to_nearest_double(Gmpq(1) + half + half / Gmpq(1024)),
            1.0 + std::ldexp(1.0, -52));
  EXPECT_EQ(bx::to_nearest_double(-(Gmpq(1) + half + half / Gmpq(1024))),
            -(1.0 + std::ldexp(1.0, -52)));
  // denormal range
  EXPECT_EQ(bx::to_nearest_double(Gmpq(std::numeric_limits<double>::denorm_min()) * q(3, 2)),
            2 * std::numeric_limits<double>::denorm_min());
  // overflow
  const Gmpq big = Gmpq(std::numeric_limits<double>::max()) * Gmpq(2);
  EXPECT_EQ(bx::to_nearest_double(big), std::numeric_limits<double>::infinity());
  EXPECT_EQ(bx::to_nearest_double(Gmpq(std::numeric_limits<double>::max())),
            std::numeric_limits<double>::max());
}

// ---------------------------------------------------------------- ranges ---

TEST(ExactRange, SphereBoxContainingCentre) {
  const auto s = sphere(0, 0, 0, 1);
  const auto r = bx::quadric_range(s, {-0.5, -0.5, -0.5}, {2, 2, 2});
  EXPECT_EQ(r.max, Gmpq(1));
  EXPECT_EQ(r.min, Gmpq(-11));  // corner (2,2,2)
  expect_witness_consistent(s, {-0.5, -0.5, -0.5}, {2, 2, 2});

  // off-origin centre (0.25, 0, 0): interior critical point with linear terms
  const auto s2 = sphere(0.25, 0, 0, 1);
  const auto r2 = bx::quadric_range(s2, {0, 0, 0}, {1, 1, 1});
  EXPECT_EQ(r2.max, Gmpq(1));
  EXPECT_EQ(r2.min, Gmpq(1) - (q(9, 16) + 2));
}

TEST(ExactRange, SphereBoxNotContainingCentre) {
  const auto s = sphere(0, 0, 0, 1);
  const auto r = bx::quadric_range(s, {1, 0.5, -3}, {2, 1, -2});
  EXPECT_EQ(r.max, Gmpq(1) - Gmpq(1) - q(1, 4) - Gmpq(4));  // nearest point (1, .5, -2)
  EXPECT_EQ(r.min, Gmpq(1) - 4 - 1 - 9);                     // farthest (2, 1, -3)

  // maximum on the interior of a face: centre projects inside the x = 0.5 face
  const auto s2 = sphere(0.25, 0, 0, 1);
  const auto r2 = bx::quadric_range(s2, {0.5, -1, -1}, {1, 1, 1});
  EXPECT_EQ(r2.max, Gmpq(1) - q(1, 16));
  // maximum on the interior of an edge: centre projects onto the edge x=.5,y=.5
  const auto r3 = bx::quadric_range(s2, {0.5, 0.5, -1}, {1, 1, 1});
  EXPECT_EQ(r3.max, Gmpq(1) - q(1, 16) - q(1, 4));
  expect_witness_consistent(s2, {0.5, 0.5, -1}, {1, 1, 1});
}

TEST(ExactRange, Saddle) {
  const bx::QuadricCoeffs xy{0, 0, 0, 1, 0, 0, 0, 0, 0, 0};
  const auto r = bx::quadric_range(xy, {-1, -3, 0}, {2, 1, 0});  // degenerate in z
  EXPECT_EQ(r.max, Gmpq(3));
  EXPECT_EQ(r.min, Gmpq(-6));
  const auto r2 = bx::quadric_range(xy, {-1, -1, -1}, {1, 1, 1});
  EXPECT_EQ(r2.max, Gmpq(1));
  EXPECT_EQ(r2.min, Gmpq(-1));
  // box in one quadrant around the saddle's level set
  const auto r3 = bx::quadric_range(xy, {0.5, 0.25, 7}, {4, 2, 8});
  EXPECT_EQ(r3.min, q(1, 8));
  EXPECT_EQ(r3.max, Gmpq(8));
}

TEST(ExactRange, Plane) {
  const bx::QuadricCoeffs p{0, 0, 0, 0, 0, 0, 1, 2, -3, 1};
  const auto r = bx::quadric_range(p, {0, 0, 0}, {1, 1, 1});
  EXPECT_EQ(r.max, Gmpq(4));
  EXPECT_EQ(r.min, Gmpq(-2));
  expect_witness_consistent(p, {0, 0, 0}, {1, 1, 1});
}

TEST(ExactRange, SingularHessianValley) {
  // -(x + y - 1)^2: maximum 0 along a line through the box interior.
  const bx::QuadricCoeffs v{-1, -1, 0, -2, 0, 0, 2, 2, 0, -1};
  const auto r = bx::quadric_range(v, {0, 0, 0}, {1, 1, 1});
  EXPECT_EQ(r.max, Gmpq(0));
  EXPECT_EQ(r.min, Gmpq(-1));
  expect_witness_consistent(v, {0, 0, 0}, {1, 1, 1});
  // x^2 - z (constant along y, Hessian singular everywhere)
  const bx::QuadricCoeffs w{1, 0, 0, 0, 0, 0, 0, 0, -1, 0};
  const auto r2 = bx::quadric_range(w, {-0.5, -5, -1}, {0.25, 5, 2});
  EXPECT_EQ(r2.min, Gmpq(-2));
  EXPECT_EQ(r2.max, q(1, 4) + 1);
}

TEST(ExactRange, DegenerateBoxes) {
  const auto s = sphere(0.5, -0.25, 2, 3);
  const V3 p{0.1, 0.7, -0.3};
  const auto r = bx::quadric_range(s, p, p);
  const Gmpq v = bx::quadric_value(s, {Gmpq(p[0]), Gmpq(p[1]), Gmpq(p[2])});
  EXPECT_EQ(r.min, v);
  EXPECT_EQ(r.max, v);
  // a segment along x through the centre's projection
  const auto r2 = bx::quadric_range(s, {-1, 0, 0}, {1, 0, 0});
  EXPECT_EQ(r2.max, Gmpq(9) - q(1, 16) - Gmpq(4));  // at x = 0.5
  EXPECT_EQ(r2.min, Gmpq(9) - q(9, 4) - q(1, 16) - Gmpq(4));  // at x = -1
  EXPECT_THROW(bx::quadric_range(s, {1, 0, 0}, {0, 0, 0}), std::invalid_argument);
}

// Randomized cross-check against dense sampling.  Inclusion is checked
// exactly; "approach" uses a rigorous Lipschitz margin for the grid, and for
// strictly concave cases projected gradient ascent must reach the max tightly.
TEST(ExactRange, RandomVersusSampling) {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<int> small(-16, 16);
  std::uniform_real_distribution<double> unif(-2.0, 2.0);
  std::uniform_int_distribution<int> coin(0, 5);
  constexpr int N = 9;  // grid points per axis (incl. ends)
  int concave_checked = 0;
  for (int iter = 0; iter < 120; ++iter) {
    V3 lo, hi;
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::round(unif(rng) * 64) / 64;
      const int e = coin(rng);
      hi[i] = lo[i] + (e == 0 ? 0.0 : std::round(std::abs(unif(rng)) * 64) / 64);
    }
    double c[10];
    const int mode = iter % 4;
    for (double& v : c) {
      if (mode == 3) v = unif(rng);
      else v = coin(rng) == 0 ? 0.0 : small(rng) / 8.0;
    }
    if (mode == 1) {  // rank-1 quadratic part: s*(a x + b y + e z)^2 (singular Hessian)
      const double a = small(rng) / 8.0, b = small(rng) / 8.0, e = small(rng) / 8.0;
      const double s = coin(rng) < 3 ? -1.0 : 1.0;
      c[0] = s * a * a; c[1] = s * b * b; c[2] = s * e * e;
      c[3] = s * 2 * a * b; c[4] = s * 2 * a * e; c[5] = s * 2 * b * e;
    }
    bool concave = false;
    if (mode == 2) {  // strictly concave: -(M^T M) - I/4, M small integer/4 entries
      double M[3][3];
      for (auto& row : M)
        for (double& v : row) v = (small(rng) % 5) / 4.0;
      double A[3][3];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          A[i][j] = 0;
          for (int k = 0; k < 3; ++k) A[i][j] -= M[k][i] * M[k][j];
        }
      for (int i = 0; i < 3; ++i) A[i][i] -= 0.25;
      c[0] = A[0][0]; c[1] = A[1][1]; c[2] = A[2][2];
      c[3] = 2 * A[0][1]; c[4] = 2 * A[0][2]; c[5] = 2 * A[1][2];
      concave = true;
      if (iter % 8 == 2) {  // put the unconstrained maximiser inside the box
        double ctr[3];
        for (int i = 0; i < 3; ++i) ctr[i] = lo[i] + (hi[i] - lo[i]) * (1 + coin(rng)) / 8.0;
        for (int i = 0; i < 3; ++i) {
          c[6 + i] = 0;
          for (int j = 0; j < 3; ++j) c[6 + i] -= 2 * A[i][j] * ctr[j];  // g = -2 A ctr (exact)
        }
      }
    }
    const bx::QuadricCoeffs qc{c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9]};
    const auto w = bx::quadric_range_witness(qc, lo, hi);
    const auto& r = w.range;
    ASSERT_LE(r.min, r.max);
    EXPECT_EQ(bx::quadric_value(qc, w.argmin), r.min);
    EXPECT_EQ(bx::quadric_value(qc, w.argmax), r.max);

    // double-precision evaluation for the approach checks
    auto f = [&](const std::array<double, 3>& p) {
      const double x = p[0], y = p[1], z = p[2];
      return qc.xx * x * x + qc.yy * y * y + qc.zz * z * z + qc.xy * x * y + qc.xz * x * z +
             qc.yz * y * z + qc.x * x + qc.y * y + qc.z * z + qc.c;
    };
    double gmin = std::numeric_limits<double>::infinity(), gmax = -gmin;
    std::array<double, 3> best_max{};
    double h2 = 0;
    for (int i = 0; i < 3; ++i) h2 += std::pow((hi[i] - lo[i]) / (N - 1), 2);
    for (int a = 0; a < N; ++a)
      for (int b = 0; b < N; ++b)
        for (int k = 0; k < N; ++k) {
          const std::array<double, 3> p{lo[0] + (hi[0] - lo[0]) * a / (N - 1),
                                        lo[1] + (hi[1] - lo[1]) * b / (N - 1),
                                        lo[2] + (hi[2] - lo[2]) * k / (N - 1)};
          const Gmpq v = bx::quadric_value(qc, {Gmpq(p[0]), Gmpq(p[1]), Gmpq(p[2])});
          ASSERT_GE(v, r.min) << "iter " << iter;
          ASSERT_LE(v, r.max) << "iter " << iter;
          const double fv = f(p);
          gmin = std::min(gmin, fv);
          if (fv > gmax) {
            gmax = fv;
            best_max = p;
          }
        }
    // Lipschitz bound of q over the box: |grad| <= ||2A||_F * Rmax + |g|
    const double A2 = 2 * std::sqrt(qc.xx * qc.xx + qc.yy * qc.yy + qc.zz * qc.zz +
                                    0.5 * (qc.xy * qc.xy + qc.xz * qc.xz + qc.yz * qc.yz));
    double R2 = 0;
    for (int i = 0; i < 3; ++i) R2 += std::max(lo[i] * lo[i], hi[i] * hi[i]);
    const double L = A2 * std::sqrt(R2) + std::sqrt(qc.x * qc.x + qc.y * qc.y + qc.z * qc.z);
    const double margin = 1.0001 * L * 0.5 * std::sqrt(h2) + 1e-12;
    EXPECT_LE(CGAL::to_double(r.max) - gmax, margin) << "iter " << iter;
    EXPECT_LE(gmin - CGAL::to_double(r.min), margin) << "iter " << iter;

    if (concave) {  // projected gradient ascent converges to the unique max
      std::array<double, 3> p = best_max;
      const double step = 1.0 / (A2 + 1e-9);
      for (int it = 0; it < 20000; ++it) {
        const double x = p[0], y = p[1], z = p[2];
        const double g[3] = {2 * qc.xx * x + qc.xy * y + qc.xz * z + qc.x,
                             2 * qc.yy * y + qc.xy * x + qc.yz * z + qc.y,
                             2 * qc.zz * z + qc.xz * x + qc.yz * y + qc.z};
        for (int i = 0; i < 3; ++i) p[i] = std::clamp(p[i] + step * g[i], lo[i], hi[i]);
      }
      const double exact_max = CGAL::to_double(r.max);
      EXPECT_NEAR(f(p), exact_max, 1e-9 * (1 + std::abs(exact_max))) << "iter " << iter;
      ++concave_checked;
    }
  }
  EXPECT_EQ(concave_checked, 30);
}

// ----------------------------------------------------------- root finding ---

TEST(FirstNonnegative, SimpleQuadratics) {
  const Poly p12 = mul(lin(1), lin(2));  // (t-1)(t-2): positive at 0
  auto h = bx::first_nonnegative(p12, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 0.0);
  EXPECT_FALSE(h.tangent);
  h = bx::first_nonnegative(p12, q(3, 2), Gmpq(10));  // inside the negative gap
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 2.0);
  EXPECT_FALSE(h.tangent);

  const Poly m12 = scale(p12, Gmpq(-1));  // -(t-1)(t-2): negative at 0
  h = bx::first_nonnegative(m12, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_FALSE(h.tangent);
  // closed interval end
  h = bx::first_nonnegative(m12, Gmpq(0), Gmpq(1));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  h = bx::first_nonnegative(m12, Gmpq(0), q(1, 2));
  EXPECT_FALSE(h.hit);
  EXPECT_EQ(h.t, std::numeric_limits<double>::infinity());

  // -(t-1)^2: grazing touch at 1
  const Poly g = scale(pw(lin(1), 2), Gmpq(-1));
  h = bx::first_nonnegative(g, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_TRUE(h.tangent);
  h = bx::first_nonnegative(g, Gmpq(1), Gmpq(10));  // starting on the touch
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_TRUE(h.tangent);
  h = bx::first_nonnegative(g, q(3, 2), Gmpq(10));
  EXPECT_FALSE(h.hit);

  // 1 - t^2 from 0: inside at the start
  h = bx::first_nonnegative({Gmpq(1), Gmpq(0), Gmpq(-1)}, Gmpq(0), Gmpq(5));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 0.0);
  EXPECT_FALSE(h.tangent);
  // t^2 - 1 from 0: negative until the simple root 1
  h = bx::first_nonnegative({Gmpq(-1), Gmpq(0), Gmpq(1)}, Gmpq(0), Gmpq(5));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_FALSE(h.tangent);
  // starting exactly on a simple root (exiting): a hit at t0, not tangent
  h = bx::first_nonnegative({Gmpq(1), Gmpq(0), Gmpq(-1)}, Gmpq(1), Gmpq(5));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_FALSE(h.tangent);
}

TEST(FirstNonnegative, DegenerateInputs) {
  auto h = bx::first_nonnegative({}, q(1, 3), Gmpq(2));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0 / 3.0);
  h = bx::first_nonnegative({Gmpq(0), Gmpq(0)}, Gmpq(-2), Gmpq(2));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, -2.0);
  h = bx::first_nonnegative({Gmpq(-1)}, Gmpq(0), Gmpq(2));
  EXPECT_FALSE(h.hit);
  h = bx::first_nonnegative({Gmpq(1)}, Gmpq(3), Gmpq(2));  // empty interval
  EXPECT_FALSE(h.hit);
  h = bx::first_nonnegative({Gmpq(-1), Gmpq(0), Gmpq(-1)}, Gmpq(0), Gmpq(100));  // -(1+t^2)
  EXPECT_FALSE(h.hit);
}

TEST(FirstNonnegative, RoundingOfIrrationalAndRationalRoots) {
  // t^2 - 2 from 0 -> sqrt(2), correctly rounded (std::sqrt is correctly rounded)
  auto h = bx::first_nonnegative({Gmpq(-2), Gmpq(0), Gmpq(1)}, Gmpq(0), Gmpq(2));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, std::sqrt(2.0));
  // 10 t - 1 -> 0.1
  h = bx::first_nonnegative({Gmpq(-1), Gmpq(10)}, Gmpq(0), Gmpq(2));
  EXPECT_EQ(h.t, 0.1);
  // root exactly halfway between two doubles: ties to even
  const Gmpq tie = Gmpq(1) + Gmpq(std::ldexp(1.0, -53));
  h = bx::first_nonnegative({-tie, Gmpq(1)}, Gmpq(0), Gmpq(2));
  EXPECT_EQ(h.t, 1.0);
  // (t - tie)^2 * -1: tangent exactly at a rounding midpoint
  h = bx::first_nonnegative(scale(pw(lin(tie), 2), Gmpq(-1)), Gmpq(0), Gmpq(2));
  EXPECT_TRUE(h.tangent);
  EXPECT_EQ(h.t, 1.0);
  // t^2 - 3e-20 -> sqrt(3e-20) (tiny root, relative accuracy)
  const Gmpq eps = Gmpq(3e-20);
  h = bx::first_nonnegative({-eps, Gmpq(0), Gmpq(1)}, Gmpq(0), Gmpq(1));
  EXPECT_EQ(h.t, std::sqrt(3e-20));
}

TEST(FirstNonnegative, Degree8KnownRoots) {
  // -(t-1)(t-2)...(t-8)
  Poly p{Gmpq(-1)};
  for (int k = 1; k <= 8; ++k) p = mul(p, lin(k));
  auto h = bx::first_nonnegative(p, Gmpq(0), Gmpq(100));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0);
  EXPECT_FALSE(h.tangent);
  h = bx::first_nonnegative(p, q(5, 2), Gmpq(100));  // negative on (2,3)
  EXPECT_EQ(h.t, 3.0);
  h = bx::first_nonnegative(p, q(3, 2), Gmpq(100));  // positive on (1,2)
  EXPECT_EQ(h.t, 1.5);
  h = bx::first_nonnegative(p, q(17, 2), Gmpq(100));  // beyond 8: p < 0 forever
  EXPECT_FALSE(h.hit);

  // -(t^2-2)(t^2-3)(t^2-5)(t^2-7): roots +-sqrt(2,3,5,7)
  Poly s{Gmpq(-1)};
  for (int k : {2, 3, 5, 7}) s = mul(s, Poly{Gmpq(-k), Gmpq(0), Gmpq(1)});
  h = bx::first_nonnegative(s, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, std::sqrt(2.0));
  h = bx::first_nonnegative(s, q(9, 5), Gmpq(10));  // 1.8: between sqrt3 and sqrt5
  EXPECT_EQ(h.t, std::sqrt(5.0));
  h = bx::first_nonnegative(s, Gmpq(-10), Gmpq(10));
  EXPECT_EQ(h.t, -std::sqrt(7.0));
}

TEST(FirstNonnegative, Degree12) {
  const Poly t2p1{Gmpq(1), Gmpq(0), Gmpq(1)};
  // -(3t-1)^2 (t^2+1)^5: tangent at 1/3
  const Poly a = scale(mul(pw(Poly{Gmpq(-1), Gmpq(3)}, 2), pw(t2p1, 5)), Gmpq(-1));
  ASSERT_EQ(a.size(), 13u);
  auto h = bx::first_nonnegative(a, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0 / 3.0);
  EXPECT_TRUE(h.tangent);
  // (3t-1)(t^2+1)^5(t+7): simple root at 1/3
  const Poly b = mul(mul(Poly{Gmpq(-1), Gmpq(3)}, pw(t2p1, 5)), Poly{Gmpq(7), Gmpq(1)});
  ASSERT_EQ(b.size(), 13u);
  h = bx::first_nonnegative(b, Gmpq(0), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 1.0 / 3.0);
  EXPECT_FALSE(h.tangent);
  // -(t - 1/4)^3 (t-3)^4 (t^2 - 2)^2 (t+1)  (degree 12; mixed multiplicities)
  Poly c = scale(pw(lin(q(1, 4)), 3), Gmpq(-1));
  c = mul(c, pw(lin(3), 4));
  c = mul(c, pw(Poly{Gmpq(-2), Gmpq(0), Gmpq(1)}, 2));
  c = mul(c, lin(-1));
  ASSERT_EQ(c.size(), 13u);
  // at 0: -(-1/64) * 81 * 4 * 1 > 0, so inside at the start
  h = bx::first_nonnegative(c, Gmpq(0), Gmpq(10));
  EXPECT_EQ(h.t, 0.0);
  // just after 1/4 the triple root makes it negative; next touches: sqrt2 (double,
  // tangent) and 3 (quadruple, tangent)
  h = bx::first_nonnegative(c, q(1, 2), Gmpq(10));
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, std::sqrt(2.0));
  EXPECT_TRUE(h.tangent);
  h = bx::first_nonnegative(c, q(3, 2), Gmpq(10));
  EXPECT_EQ(h.t, 3.0);
  EXPECT_TRUE(h.tangent);
  h = bx::first_nonnegative(c, q(7, 2), Gmpq(10));
  EXPECT_FALSE(h.hit);
}

// Random products of (t - n/7)^m (and positive irreducible quadratics), up to
// degree 12, against an oracle computed from the factorisation.  The expected
// double is n/7.0 (IEEE division is correctly rounded).
TEST(FirstNonnegative, RandomFactoredAgainstOracle) {
  std::mt19937 rng(777);
  std::uniform_int_distribution<int> num(-30, 30), mult(1, 3), nroots(1, 5), ext(0, 40);
  std::uniform_int_distribution<int> coin(0, 1);
  int hits = 0, tangents = 0, misses = 0, at_start = 0;
  for (int iter = 0; iter < 200; ++iter) {
    std::vector<std::pair<int, int>> roots;  // (numerator over 7, multiplicity)
    int degree = 0;
    const int k = nroots(rng);
    for (int i = 0; i < k; ++i) {
      const int n = num(rng), m = mult(rng);
      if (degree + m > 12) break;
      bool dup = false;
      for (auto& r : roots) dup |= (r.first == n);
      if (dup) continue;
      roots.push_back({n, m});
      degree += m;
    }
    const int lead = coin(rng) ? 1 : -1;
    Poly p{Gmpq(lead * (1 + ext(rng)))};
    for (auto& r : roots) p = mul(p, pw(lin(q(r.first, 7)), r.second));
    while (degree + 2 <= 12 && coin(rng)) {  // t^2 + t + 1 > 0, no real roots
      p = mul(p, Poly{Gmpq(1), Gmpq(1), Gmpq(1)});
      degree += 2;
    }
    std::sort(roots.begin(), roots.end());
    const int n0 = num(rng);
    const int n1 = n0 + ext(rng);
    const Gmpq t0 = q(n0, 7), t1 = q(n1, 7);

    // oracle
    auto sign_excluding = [&](const Gmpq& t, int skip) {
      int s = lead;
      for (auto& r : roots) {
        if (r.first == skip) continue;
        const int f = CGAL::sign(t - q(r.first, 7));
        if (r.second % 2 == 1) s *= f;
        if (f == 0) return 0;
      }
      return s;
    };
    const int s0 = sign_excluding(t0, 1 << 30);
    bool e_hit, e_tangent = false;
    double e_t = std::numeric_limits<double>::infinity();
    if (s0 > 0) {
      e_hit = true;
      e_t = n0 / 7.0;
    } else if (s0 == 0) {
      e_hit = true;
      e_t = n0 / 7.0;
      int m = 0;
      for (auto& r : roots) if (r.first == n0) m = r.second;
      e_tangent = (m % 2 == 0) && sign_excluding(t0, n0) < 0;
    } else {
      e_hit = false;
      for (auto& r : roots) {
        if (r.first > n0 && r.first <= n1) {
          e_hit = true;
          e_t = r.first / 7.0;
          e_tangent = r.second % 2 == 0;
          break;
        }
      }
    }
    const auto h = bx::first_nonnegative(p, t0, t1);
    ASSERT_EQ(h.hit, e_hit) << "iter " << iter;
    EXPECT_EQ(h.t, e_t) << "iter " << iter;
    EXPECT_EQ(h.tangent, e_tangent) << "iter " << iter;
    hits += e_hit && e_t != n0 / 7.0;
    at_start += e_hit && e_t == n0 / 7.0;
    tangents += e_tangent;
    misses += !e_hit;
  }
  // make sure every branch was exercised
  EXPECT_GT(hits, 20);
  EXPECT_GT(tangents, 5);
  EXPECT_GT(misses, 20);
  EXPECT_GT(at_start, 20);
}

// ------------------------------------------------------ ray compositions ---

TEST(RayComposition, QuadricAgainstDirectEvaluation) {
  const bx::QuadricCoeffs c{0.5, -1.25, 3, 0.1, -2, 0.75, 1.5, -0.3, 2, -7};
  const V3 o{0.1, -2.5, 3.25};
  const V3 d{-0.7, 0.2, 1.0 / 3.0};
  const auto poly = bx::quadric_along_ray(c, o, d);
  ASSERT_EQ(poly.size(), 3u);
  for (const Gmpq& t : {Gmpq(0), Gmpq(1), q(3, 7), q(-5, 2), q(11, 3), Gmpq(1e-3)}) {
    EXPECT_EQ(bx::eval_polynomial(poly, t), bx::quadric_value(c, bx::ray_point(o, d, t)));
  }
}

TEST(RayComposition, PolynomialAgainstDirectEvaluation) {
  const std::vector<bx::Term> terms{{1.5, 0, 0, 0}, {-2, 1, 0, 0},   {0.25, 0, 2, 1},
                                    {3, 2, 2, 2},   {-0.1, 4, 0, 1}, {7, 0, 0, 3},
                                    {0, 9, 9, 9},   {1, 1, 1, 1}};
  const V3 o{0.3, -1.5, 2};
  const V3 d{1, 0.6, -0.25};
  const auto poly = bx::polynomial_along_ray(terms, o, d);
  ASSERT_EQ(poly.size(), 28u);  // max total degree 27 (zero coefficient term included)
  for (const Gmpq& t : {Gmpq(0), Gmpq(1), q(3, 7), q(-5, 2), q(11, 3)}) {
    EXPECT_EQ(bx::eval_polynomial(poly, t), bx::polynomial_value(terms, bx::ray_point(o, d, t)));
  }
  EXPECT_EQ(bx::polynomial_along_ray({}, o, d).size(), 1u);
  EXPECT_THROW(bx::polynomial_along_ray({{1, -1, 0, 0}}, o, d), std::invalid_argument);
  // quadric as terms
  const bx::QuadricCoeffs c{0.5, -1.25, 3, 0.1, -2, 0.75, 1.5, -0.3, 2, -7};
  const std::vector<bx::Term> qt{{c.xx, 2, 0, 0}, {c.yy, 0, 2, 0}, {c.zz, 0, 0, 2},
                                 {c.xy, 1, 1, 0}, {c.xz, 1, 0, 1}, {c.yz, 0, 1, 1},
                                 {c.x, 1, 0, 0},  {c.y, 0, 1, 0},  {c.z, 0, 0, 1},
                                 {c.c, 0, 0, 0}};
  EXPECT_EQ(bx::polynomial_along_ray(qt, o, d), bx::quadric_along_ray(c, o, d));
}

// ---------------------------------------------------------------- freeform ---

namespace {
// F along the ray at rational t, directly from the definition
Gmpq freeform_at(const bx::QuadricCoeffs& base, const std::vector<bx::Perturbation>& p,
                 const V3& o, const V3& d, const Gmpq& t) {
  return bx::freeform_value(base, p, bx::ray_point(o, d, t));
}
}  // namespace

TEST(Freeform, BumpHitBeforeBaseSphere) {
  const auto base = sphere(0, 0, 0, 1);
  const V3 o{0, 0, 5}, d{0, 0, -1};
  // without perturbations: base sphere entry at t = 4
  auto h = bx::freeform_first_hit(base, {}, o, d, 0, 10);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 4.0);
  EXPECT_FALSE(h.tangent);

  // bump: small sphere of radius 0.5 at z = 2, weight 1000 (F(3) = -3 + 1000/64 > 0)
  const std::vector<bx::Perturbation> bump{{1000, sphere(0, 0, 2, 0.5)}};
  h = bx::freeform_first_hit(base, bump, o, d, 0, 10);
  ASSERT_TRUE(h.hit);
  EXPECT_FALSE(h.tangent);
  EXPECT_GT(h.t, 2.5);
  EXPECT_LT(h.t, 3.0);
  // Along the ray: base = 1 - (5-t)^2, Q = 1/4 - (3-t)^2 on [2.5, 3.5].
  const Poly B{Gmpq(-24), Gmpq(10), Gmpq(-1)};
  const Poly Qp{Gmpq(-35, 4), Gmpq(6), Gmpq(-1)};
  const Poly piece = add(B, scale(pw(Qp, 3), Gmpq(1000)));
  const auto ref = bx::first_nonnegative(piece, q(5, 2), q(7, 2));
  EXPECT_EQ(h.t, ref.t);
  // sign change around the hit, evaluated directly from the definition
  EXPECT_LT(freeform_at(base, bump, o, d, Gmpq(std::nextafter(h.t, 0.0)) - q(1, 1000000)),
            Gmpq(0));
  EXPECT_GE(freeform_at(base, bump, o, d, Gmpq(h.t) + q(1, 1000000)), Gmpq(0));

  // starting inside the bump: hit at t0
  h = bx::freeform_first_hit(base, bump, o, d, 2.9, 10);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 2.9);
  // ray passing beside the bump (x = 0.6 > 0.5) and the sphere: miss
  h = bx::freeform_first_hit(base, bump, {0.6, 1.0, 5}, d, 0, 10);
  EXPECT_FALSE(h.hit);
  // interval ending before the bump
  h = bx::freeform_first_hit(base, bump, o, d, 0, 2.5);
  EXPECT_FALSE(h.hit);
}

TEST(Freeform, DentDelaysHit) {
  const auto base = sphere(0, 0, 0, 1);
  const V3 o{0, 0, 5}, d{0, 0, -1};
  // dent: radius 0.5 at z = 1 (active for t in [3.5, 4.5]), weight -1000
  const std::vector<bx::Perturbation> dent{{-1000, sphere(0, 0, 1, 0.5)}};
  const auto h = bx::freeform_first_hit(base, dent, o, d, 0, 10);
  ASSERT_TRUE(h.hit);
  EXPECT_GT(h.t, 4.0);
  EXPECT_LT(h.t, 4.5);
  const Poly B{Gmpq(-24), Gmpq(10), Gmpq(-1)};
  const Poly Qp{Gmpq(-63, 4), Gmpq(8), Gmpq(-1)};  // 1/4 - (4-t)^2
  const auto ref = bx::first_nonnegative(add(B, scale(pw(Qp, 3), Gmpq(-1000))), Gmpq(4), q(9, 2));
  EXPECT_EQ(h.t, ref.t);
  EXPECT_LT(freeform_at(base, dent, o, d, Gmpq(h.t) - q(1, 1000000)), Gmpq(0));
  EXPECT_GT(freeform_at(base, dent, o, d, Gmpq(h.t) + q(1, 1000000)), Gmpq(0));
}

TEST(Freeform, HitExactlyAtBreakpoint) {
  // base: 1 - z (inside below z = 1); along the ray t - 4.  Dent active for
  // z in [1, 2] (t in [3, 4]) keeps F < 0 there; the hit is the cut t = 4.
  const bx::QuadricCoeffs base{0, 0, 0, 0, 0, 0, 0, 0, -1, 1};
  const V3 o{0, 0, 5}, d{0, 0, -1};
  const std::vector<bx::Perturbation> dent{{-1, sphere(0, 0, 1.5, 0.5)}};
  const auto h = bx::freeform_first_hit(base, dent, o, d, 0, 10);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 4.0);
  EXPECT_FALSE(h.tangent);
}

TEST(Freeform, TangentTouch) {
  // F = -1 + Q^3 with Q = 1 - |X|^2: F <= 0 everywhere, zero only at the origin
  const bx::QuadricCoeffs base{0, 0, 0, 0, 0, 0, 0, 0, 0, -1};
  const std::vector<bx::Perturbation> p{{1, sphere(0, 0, 0, 1)}};
  auto h = bx::freeform_first_hit(base, p, {-5, 0, 0}, {1, 0, 0}, 0, 10);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 5.0);
  EXPECT_TRUE(h.tangent);
  h = bx::freeform_first_hit(base, p, {-5, 0.1, 0}, {1, 0, 0}, 0, 10);
  EXPECT_FALSE(h.hit);
  // starting exactly at the touch point
  h = bx::freeform_first_hit(base, p, {-5, 0, 0}, {1, 0, 0}, 5, 10);
  EXPECT_TRUE(h.hit);
  EXPECT_EQ(h.t, 5.0);
  EXPECT_TRUE(h.tangent);
}

TEST(Freeform, SeveralOverlappingPerturbations) {
  // Cross-check against a direct scan with exact evaluation: F must be < 0 at
  // every sample before the hit and >= 0 just after it.
  const auto base = sphere(0, 0, 0, 1);
  const std::vector<bx::Perturbation> p{{40, sphere(0.2, 0.1, 1.3, 0.6)},
                                        {-25, sphere(0, 0.2, 1.0, 0.4)},
                                        {60, sphere(-0.1, 0, 1.7, 0.35)},
                                        {0, sphere(0, 0, 3, 1)}};
  const V3 o{0.05, 0.02, 4}, d{0, 0.01, -1};
  const auto h = bx::freeform_first_hit(base, p, o, d, 0, 8);
  ASSERT_TRUE(h.hit);
  for (int i = 0; i <= 400; ++i) {
    const Gmpq t = Gmpq(h.t) * q(i, 400);
    if (Gmpq(h.t) - t < q(1, 1000000)) break;
    ASSERT_LT(freeform_at(base, p, o, d, t), Gmpq(0)) << i;
  }
  EXPECT_GE(freeform_at(base, p, o, d, Gmpq(h.t) + q(1, 1000000)), Gmpq(0));
  EXPECT_LT(freeform_at(base, p, o, d, Gmpq(h.t) - q(1, 1000000)), Gmpq(0));
}

// Random freeforms: the reported t must be the first sign change.  Exact
// evaluation of F from its definition must be < 0 on a dense scan of
// [t0, t) and at the double just below t, and (for non-tangent hits after
// t0) >= 0 at the double just above t.
TEST(Freeform, RandomAgainstScan) {
  std::mt19937 rng(4242);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> npert(0, 4);
  auto dy = [&](double scale) { return std::round(u(rng) * scale * 256) / 256; };
  int hits = 0, misses = 0;
  for (int iter = 0; iter < 40; ++iter) {
    const auto base = sphere(dy(0.3), dy(0.3), dy(0.3), 0.6 + std::abs(dy(0.4)));
    std::vector<bx::Perturbation> ps;
    const int np = npert(rng);
    for (int i = 0; i < np; ++i) {
      ps.push_back({dy(200), sphere(dy(1.2), dy(1.2), dy(1.2), 0.2 + std::abs(dy(0.5)))});
    }
    const V3 o{dy(0.5), dy(0.5), 4};
    const V3 d{dy(0.3), dy(0.3), -1};
    const double t0 = std::abs(dy(1)), t1 = 8;
    const auto h = bx::freeform_first_hit(base, ps, o, d, t0, t1);
    const double end = h.hit ? h.t : t1;
    for (int i = 0; i <= 300; ++i) {
      const Gmpq t = Gmpq(t0) + (Gmpq(end) - Gmpq(t0)) * q(i, 300);
      if (h.hit && t >= Gmpq(end)) break;
      ASSERT_LT(freeform_at(base, ps, o, d, t), Gmpq(0)) << "iter " << iter << " i " << i;
    }
    if (h.hit) {
      ++hits;
      if (h.t > t0) {
        EXPECT_LT(freeform_at(base, ps, o, d, Gmpq(std::nextafter(h.t, 0.0))), Gmpq(0));
        if (!h.tangent) {
          EXPECT_GE(freeform_at(base, ps, o, d, Gmpq(std::nextafter(h.t, 100.0))), Gmpq(0));
        }
      } else {
        EXPECT_GE(freeform_at(base, ps, o, d, Gmpq(t0)), Gmpq(0));
      }
    } else {
      ++misses;
    }
  }
  EXPECT_GT(hits, 10);
  EXPECT_GT(misses, 3);
}
