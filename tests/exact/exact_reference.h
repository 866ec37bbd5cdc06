// Exact reference computations for barcast accuracy tests.
//
// Everything here is computed exactly with CGAL (GMP rationals and the
// univariate algebraic kernel).  Every finite double converts exactly to
// CGAL::Gmpq, so results are exact for the given double inputs; the only
// rounding is the final conversion of a root to the nearest double (ties to
// even), which is done by exact comparison against the rounding midpoints.
//
// Conventions: an object is inside where F >= 0 (F > 0 inside, F = 0 surface,
// F < 0 outside).  Non-finite double inputs throw std::invalid_argument.
//
// Only <CGAL/Gmpq.h> is included here; the algebraic kernel stays in the .cpp
// to keep compile times of the test translation units low.
#pragma once

#include <CGAL/Gmpq.h>

#include <array>
#include <vector>

namespace barcast::exact {

// q(x,y,z) = xx*x^2 + yy*y^2 + zz*z^2 + xy*x*y + xz*x*z + yz*y*z
//          + x*x + y*y + z*z + c
struct QuadricCoeffs {
  double xx, yy, zz, xy, xz, yz, x, y, z, c;
};

// ---------------------------------------------------------------- ranges ---

struct ExactRange {
  CGAL::Gmpq min, max;
};

// Exact min and max of q over the closed box [lo, hi] (lo[i] == hi[i] is
// allowed).  Throws std::invalid_argument if lo[i] > hi[i] for some i.
ExactRange quadric_range(const QuadricCoeffs& q, const std::array<double, 3>& lo,
                         const std::array<double, 3>& hi);

// Same, plus a point of the box where each extreme is attained.
struct ExactRangeWitness {
  ExactRange range;
  std::array<CGAL::Gmpq, 3> argmin, argmax;
};
ExactRangeWitness quadric_range_witness(const QuadricCoeffs& q,
                                        const std::array<double, 3>& lo,
                                        const std::array<double, 3>& hi);

// ----------------------------------------------------------- root finding ---

// hit == false  ->  t = +infinity, tangent = false.
// tangent == true  ->  F(t*) == 0 exactly and F < 0 on both sides of t*
// (an isolated grazing touch; for t* == t0 the left side is also examined).
struct FirstHit {
  bool hit;
  double t;
  bool tangent;
};

// p(t) = sum_k coeffs_ascending[k] * t^k.  Smallest t in [t0, t1] with
// p(t) >= 0 (t0 itself when p(t0) >= 0; the zero polynomial hits at t0).
// t is the exact first point rounded to the nearest double (ties to even).
// t0 > t1 means an empty interval: no hit.  Any degree.
FirstHit first_nonnegative(const std::vector<CGAL::Gmpq>& coeffs_ascending,
                           const CGAL::Gmpq& t0, const CGAL::Gmpq& t1);

// ------------------------------------------------------ ray compositions ---
// Ray X(t) = o + t*d.  All returned polynomials have ascending coefficients.

// q(o + t d) = c[0] + c[1] t + c[2] t^2 (always exactly 3 coefficients).
std::vector<CGAL::Gmpq> quadric_along_ray(const QuadricCoeffs& q,
                                          const std::array<double, 3>& o,
                                          const std::array<double, 3>& d);

// coef * x^i * y^j * z^k   (i, j, k >= 0, else std::invalid_argument)
struct Term {
  double coef;
  int i, j, k;
};

// sum of terms along the ray.  Result size is 1 + max(i+j+k) over the terms
// (1 for an empty term list); trailing coefficients may be zero.
std::vector<CGAL::Gmpq> polynomial_along_ray(const std::vector<Term>& terms,
                                             const std::array<double, 3>& o,
                                             const std::array<double, 3>& d);

// F = base + sum_i weight_i * R_i,  R_i = Q_i^3 where Q_i >= 0, 0 elsewhere.
struct Perturbation {
  double weight;
  QuadricCoeffs q;
};

// First t in [t0, t1] (finite doubles) with F(o + t d) >= 0, exact.
FirstHit freeform_first_hit(const QuadricCoeffs& base,
                            const std::vector<Perturbation>& perturbations,
                            const std::array<double, 3>& o,
                            const std::array<double, 3>& d, double t0, double t1);

// ------------------------------------------------------------- utilities ---

// Correctly rounded (nearest, ties to even) conversion; overflows to +-inf.
double to_nearest_double(const CGAL::Gmpq& v);

// Exact evaluations.
CGAL::Gmpq eval_polynomial(const std::vector<CGAL::Gmpq>& coeffs_ascending,
                           const CGAL::Gmpq& t);
CGAL::Gmpq quadric_value(const QuadricCoeffs& q, const std::array<CGAL::Gmpq, 3>& p);
CGAL::Gmpq polynomial_value(const std::vector<Term>& terms,
                            const std::array<CGAL::Gmpq, 3>& p);
CGAL::Gmpq freeform_value(const QuadricCoeffs& base,
                          const std::vector<Perturbation>& perturbations,
                          const std::array<CGAL::Gmpq, 3>& p);

// Exact point o + t d.
std::array<CGAL::Gmpq, 3> ray_point(const std::array<double, 3>& o,
                                    const std::array<double, 3>& d,
                                    const CGAL::Gmpq& t);

}  // namespace barcast::exact
