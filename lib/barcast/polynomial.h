#pragma once
/// Algebraic surfaces: polynomials in x, y, z of any degree (the tanglecube is one), inside where p >= 0.
///
/// Stored densely by exponent so that a projective substitution (work space M) and the Taylor shift
/// of the centred bar test are plain array loops; the sparsity pattern is analysed once (`prepare`)
/// so the shift touches only lines that hold a non-constant term (a separable quartic shifts three
/// short lines, not 125 coefficients).
#include <cstdint>
#include <vector>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "box.h"
#include "interval.h"
#include "lanes2.h"
#include "poly1.h"

namespace barcast {

struct Monomial {
  double coef;
  int i, j, k;  ///< coef * x^i y^j z^k
};

class Polynomial {
 public:
  static constexpr int kMaxDegree = Poly1::kMaxDegree;

  Polynomial() = default;
  explicit Polynomial(int degree);
  static Polynomial from_terms(const std::vector<Monomial>& terms);

  int degree() const { return degree_; }
  /// No term mixes z with x or y: p = a(x, y) + g(z), so the restrictions to lines (x, y) = const
  /// differ in their constant coefficient only (along_z() gives them the same others, bit for bit).
  bool depth_separate() const { return depth_separate_; }
  /// A sum of univariate polynomials, one per axis (no term mixes two variables).
  bool separable() const { return separable_; }
  double coefficient(int i, int j, int k) const { return c_[index(i, j, k)]; }
  std::vector<Monomial> terms() const;

  double eval(const glm::dvec3& x) const;
  glm::dvec3 gradient(const glm::dvec3& x) const;
  /// gradient() at two points at once (lane l of x[0..2] is a point, of g[0..2] its gradient), lane
  /// by lane the same values: a separable polynomial's axis derivatives in pairs.
  void gradient2(const Lanes2 x[3], Lanes2 g[3]) const;

  /// The same zero set seen through the homogeneous map m -> G m: W(m)^d p(N(m)/W(m)), where
  /// N is the first three rows of G and W the last. Sign is kept where W > 0.
  Polynomial mapped(const glm::dmat4& g) const;
  Polynomial negated() const;
  Polynomial scaled(double s) const;

  /// Conservative range over a box by the centred (Taylor) form; see Quadric::bound.
  Interval bound(const Box3& box) const;
  /// The restriction to the line (x, y) = const.
  void along_z(double x, double y, Poly1& out) const;
  /// along_z() for the w x h rays (xs[i], ys[j]) into out[j * w + i] (w, h <= 8), the same values;
  /// a separable polynomial evaluates its x part once per column and its y part once per row.
  void along_z_grid(const double* xs, int w, const double* ys, int h, Poly1* out) const;
  /// Of a separable polynomial, only what along_z_grid() gives each ray of its own: the constant
  /// coefficient into c0[j * w + i] and coefficient_error into err[j * w + i] (the other
  /// coefficients are the same for every ray), the same values.
  void along_z_grid_constants(const double* xs, int w, const double* ys, int h, double* c0, double* err) const;

 private:
  int index(int i, int j, int k) const { return i + n_ * (j + n_ * k); }
  void prepare();
  /// along_z() of a separable polynomial, given its x and y parts at (x, y), vx and vy, and the
  /// magnitudes their rounding is proportional to, mx and my (sum |a_e| |x|^e, for each part;
  /// each a column's or a row's, in along_z_grid()).
  void along_z_separable(double vx, double mx, double vy, double my, Poly1& out) const;
  /// A separable restriction's coefficient error per unit of rounding magnitude: its Horner chains'
  /// and sums' roundings, (2 degree + 4) ulps (times 2^-52, a power of 2: exact, short of underflow,
  /// in whichever order it is applied).
  double separable_error_scale() const { return (2.0 * degree_ + 4) * 0x1p-52; }
  /// The x parts of the columns xs (w of them) and the y parts of the rows ys (h), with their
  /// rounding magnitudes, for along_z_separable().
  void axis_parts(const double* xs, int w, const double* ys, int h, double* vx, double* mx, double* vy, double* my) const;
  static Polynomial product(const Polynomial& a, const Polynomial& b);
  void add_scaled(const Polynomial& other, double s);

  struct Line {
    int base, stride, length;  ///< coefficients base + s*stride, s < length, shifted together
  };
  struct Term {
    int index;
    uint8_t i, j, k;
    bool even = false;  ///< every exponent even (shifted_ only: the term's sign over a centred box is its coefficient's)
  };
  int degree_ = 0, n_ = 1;
  std::vector<double> c_{0.0};
  // Analysis of the sparsity pattern (prepare()).
  std::vector<Term> nonzero_;       ///< terms of p itself
  /// nonzero_ grouped by the exponent of z: [by_z_[k], by_z_[k + 1]) (along_z() sums each group in a register).
  std::vector<uint32_t> by_z_;
  std::vector<double> abs_by_degree_;  ///< sums of |coefficient| by total degree (bound()'s rounding)
  std::vector<int> fill_;           ///< indices the Taylor shift fills in that p has as zeros
  std::vector<Line> shift_[3];      ///< lines shifted per variable
  std::vector<Term> shifted_;       ///< non-constant terms of the shifted form, except pure d and d^2
  int linear_[3] = {-1, -1, -1}, square_[3] = {-1, -1, -1};
  /// A sum of univariate polynomials (no mixed terms: the tanglecube in an orthographic view) is
  /// bounded axis by axis, exactly as tight and far cheaper than the 3-D Taylor form.
  bool separable_ = false;
  bool depth_separate_ = false;
  uint64_t serial_ = 0;
  Poly1 axis_[3];
  Poly1 axis_slope_[3];  ///< their derivatives (the gradient of a separable polynomial: every shaded hit)
};

}  // namespace barcast
