#include "quadric.h"

#include <cmath>

namespace barcast {

Quadric Quadric::from_coefficients(const std::array<double, 10>& c) {
  Quadric q;
  q.a00 = c[0], q.a11 = c[1], q.a22 = c[2];
  q.a01 = 0.5 * c[3], q.a02 = 0.5 * c[4], q.a12 = 0.5 * c[5];
  q.b0 = 0.5 * c[6], q.b1 = 0.5 * c[7], q.b2 = 0.5 * c[8];
  q.k = c[9];
  return q;
}

std::array<double, 10> Quadric::coefficients() const {
  return {a00, a11, a22, 2 * a01, 2 * a02, 2 * a12, 2 * b0, 2 * b1, 2 * b2, k};
}

Quadric Quadric::from_matrix(const glm::dmat4& m) {
  // glm is column-major: m[col][row]. Symmetrise so rounding in a product cannot break symmetry.
  auto e = [&](int r, int c) { return 0.5 * (m[c][r] + m[r][c]); };
  Quadric q;
  q.a00 = e(0, 0), q.a11 = e(1, 1), q.a22 = e(2, 2);
  q.a01 = e(0, 1), q.a02 = e(0, 2), q.a12 = e(1, 2);
  q.b0 = e(0, 3), q.b1 = e(1, 3), q.b2 = e(2, 3);
  q.k = e(3, 3);
  return q;
}

glm::dmat4 Quadric::matrix() const {
  glm::dmat4 m;
  m[0] = {a00, a01, a02, b0};
  m[1] = {a01, a11, a12, b1};
  m[2] = {a02, a12, a22, b2};
  m[3] = {b0, b1, b2, k};
  return m;
}

Quadric Quadric::mapped(const glm::dmat4& g) const { return from_matrix(glm::transpose(g) * matrix() * g); }

Quadric Quadric::negated() const {
  Quadric q = *this;
  q.a00 = -a00, q.a11 = -a11, q.a22 = -a22, q.a01 = -a01, q.a02 = -a02, q.a12 = -a12;
  q.b0 = -b0, q.b1 = -b1, q.b2 = -b2, q.k = -k;
  return q;
}

Interval Quadric::bound(const Box3& box) const {
  CentredBox cb(box);
  const double c0 = cb.c[0], c1 = cb.c[1], c2 = cb.c[2], h0 = cb.h[0], h1 = cb.h[1], h2 = cb.h[2];
  // Half-gradient at the centre, per row of [A b].
  const double r0 = a00 * c0 + a01 * c1 + a02 * c2 + b0;
  const double r1 = a01 * c0 + a11 * c1 + a12 * c2 + b1;
  const double r2 = a02 * c0 + a12 * c1 + a22 * c2 + b2;
  const double qc = c0 * (r0 + b0) + c1 * (r1 + b1) + c2 * (r2 + b2) + k;
  double lo = qc, hi = qc, l, u;
  linear_quadratic_range(2 * r0, a00, h0, l, u), lo += l, hi += u;
  linear_quadratic_range(2 * r1, a11, h1, l, u), lo += l, hi += u;
  linear_quadratic_range(2 * r2, a22, h2, l, u), lo += l, hi += u;
  const double e01 = std::fabs(a01) * h0 * h1, e02 = std::fabs(a02) * h0 * h2, e12 = std::fabs(a12) * h1 * h2;
  const double cross = 2 * (e01 + e02 + e12);
  // Rounding: every quantity above is bounded by the terms of the quadric with absolute
  // coefficients at |c| + h; about twenty operations deep, so 2^-47 of that magnitude encloses the
  // accumulated error with a wide margin.
  const double t0 = std::fabs(c0) + h0, t1 = std::fabs(c1) + h1, t2 = std::fabs(c2) + h2;
  const double mag = t0 * (std::fabs(a00) * t0 + 2 * (std::fabs(a01) * t1 + std::fabs(a02) * t2 + std::fabs(b0))) +
                     t1 * (std::fabs(a11) * t1 + 2 * (std::fabs(a12) * t2 + std::fabs(b1))) +
                     t2 * (std::fabs(a22) * t2 + 2 * std::fabs(b2)) + std::fabs(k);
  return widen({lo - cross, hi + cross}, mag * 0x1p-47);
}

void Quadric::along_z(double x, double y, Poly1& p) const {
  p.degree = 2;
  p.c[2] = a22;
  p.c[1] = 2 * (a02 * x + a12 * y + b2);
  p.c[0] = x * (a00 * x + 2 * (a01 * y + b0)) + y * (a11 * y + 2 * b1) + k;
  double ax = std::fabs(x), ay = std::fabs(y);
  double m0 = ax * (std::fabs(a00) * ax + 2 * (std::fabs(a01) * ay + std::fabs(b0))) +
              ay * (std::fabs(a11) * ay + 2 * std::fabs(b1)) + std::fabs(k);
  double m1 = 2 * (std::fabs(a02) * ax + std::fabs(a12) * ay + std::fabs(b2));
  p.coefficient_error = (m0 + m1) * 0x1p-49;
}

}  // namespace barcast
