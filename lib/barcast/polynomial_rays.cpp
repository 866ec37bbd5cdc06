#include "polynomial_rays.h"

#include <cmath>
#include <stdexcept>

namespace barcast {

PolynomialRays::PolynomialRays(const Polynomial& p, const glm::dvec3& eye) : degree_(p.degree()) {
  if (!p.separable()) throw std::invalid_argument("PolynomialRays: the polynomial has mixed terms");
  const int d = degree_;
  for (int v = 0; v < 3; ++v) {
    double a[Poly1::kMaxDegree + 1] = {}, m[Poly1::kMaxDegree + 1] = {};
    for (int e = 0; e <= d; ++e) {
      const int i = v == 0 ? e : 0, j = v == 1 ? e : 0, k = v == 2 ? e : 0;
      // The constant goes to x's line only.
      a[e] = e == 0 && v > 0 ? 0 : p.coefficient(i, j, k);
      m[e] = std::fabs(a[e]);
    }
    // Synthetic division by (s - e_v), and the same on |q_v| at |e_v|: every intermediate is a sum
    // of terms bounded by that magnitude, and each of the d passes rounds once or twice.
    const double s = eye[v], as = std::fabs(s);
    for (int i = 0; i < d; ++i)
      for (int j = d - 1; j >= i; --j) a[j] += s * a[j + 1], m[j] += as * m[j + 1];
    // A ray's rounding bound, per coefficient at |D_v|^e: the shift's, and (d + 4) roundings of the
    // power, the product and the sum over axes, each relative to |Q_v| |D_v|^e.
    for (int e = 0; e <= d; ++e) q_[v][e] = a[e], g_[v][e] = m[e] * (4.0 * d + 4) * 0x1p-52 + std::fabs(a[e]) * (d + 4) * 0x1p-52;
  }
}

namespace {

/// PolynomialRays::along() for degree D (or n <= D, unrolled to D): the coefficients from the
/// powers of D's components, and their rounding as one polynomial per axis at |D_v|, whose
/// coefficients (`g`) hold the shift's error and the (n + 4) roundings of each product and sum.
template <int D>
void along_fixed(const double (*q)[Poly1::kMaxDegree + 1], const double (*g)[Poly1::kMaxDegree + 1], int n,
                 const glm::dvec3& dir, Poly1& out) {
  double c[D + 1] = {}, err = 0;
  for (int v = 0; v < 3; ++v) {
    const double dv = dir[v], adv = std::fabs(dv);
    double pw = 1;
    for (int e = 0; e <= D; ++e) c[e] += q[v][e] * pw, pw *= dv;
    double r = g[v][D];
    for (int e = D - 1; e >= 0; --e) r = r * adv + g[v][e];
    err += r;
  }
  out.degree = n;
  for (int e = 0; e <= n; ++e) out.c[e] = c[e];
  out.coefficient_error = err * (1 + 0x1p-40);
}

/// along_fixed() of two rays, each lane one of them.
template <int D>
void along_fixed2(const double (*q)[Poly1::kMaxDegree + 1], const double (*g)[Poly1::kMaxDegree + 1], int n,
                  const glm::dvec3& dir0, const glm::dvec3& dir1, Poly1& out0, Poly1& out1) {
  Lanes2 c[D + 1] = {}, err = {};
  for (int v = 0; v < 3; ++v) {
    const Lanes2 dv = {dir0[v], dir1[v]}, adv = abs2(dv);
    Lanes2 pw = splat2(1.0);
    for (int e = 0; e <= D; ++e) c[e] += q[v][e] * pw, pw *= dv;
    Lanes2 r = splat2(g[v][D]);
    for (int e = D - 1; e >= 0; --e) r = r * adv + g[v][e];
    err += r;
  }
  out0.degree = out1.degree = n;
  for (int e = 0; e <= n; ++e) out0.c[e] = c[e][0], out1.c[e] = c[e][1];
  const Lanes2 bound = err * (1 + 0x1p-40);
  out0.coefficient_error = bound[0], out1.coefficient_error = bound[1];
}

}  // namespace

void PolynomialRays::along2(const glm::dvec3& D0, const glm::dvec3& D1, Poly1& out0, Poly1& out1) const {
  switch (degree_) {
    case 2: return along_fixed2<2>(q_, g_, degree_, D0, D1, out0, out1);
    case 3: return along_fixed2<3>(q_, g_, degree_, D0, D1, out0, out1);
    case 4: return along_fixed2<4>(q_, g_, degree_, D0, D1, out0, out1);
    case 5: return along_fixed2<5>(q_, g_, degree_, D0, D1, out0, out1);
    case 6: return along_fixed2<6>(q_, g_, degree_, D0, D1, out0, out1);
    default: return along_fixed2<Poly1::kMaxDegree>(q_, g_, degree_, D0, D1, out0, out1);
  }
}

void PolynomialRays::along(const glm::dvec3& D, Poly1& out) const {
  switch (degree_) {
    case 2: return along_fixed<2>(q_, g_, degree_, D, out);
    case 3: return along_fixed<3>(q_, g_, degree_, D, out);
    case 4: return along_fixed<4>(q_, g_, degree_, D, out);
    case 5: return along_fixed<5>(q_, g_, degree_, D, out);
    case 6: return along_fixed<6>(q_, g_, degree_, D, out);
    default: return along_fixed<Poly1::kMaxDegree>(q_, g_, degree_, D, out);  // zero above degree_
  }
}

}  // namespace barcast
