#pragma once
/// Quadrics: the primitives of the freeform model.
///
/// q(X) = X^T A X + 2 b.X + k with A symmetric, i.e. the homogeneous form (X,1)^T Q (X,1) with the
/// 4x4 symmetric Q = [[A, b], [b^T, k]]. Inside is q >= 0. A projective map X ~ G m takes Q to
/// G^T Q G, so a quadric stays a quadric in work space M and every bar test runs on an axis-aligned box.
#include <array>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

#include "box.h"
#include "interval.h"
#include "poly1.h"

namespace barcast {

struct Quadric {
  // A00 A11 A22 A01 A02 A12 b0 b1 b2 k
  double a00 = 0, a11 = 0, a22 = 0, a01 = 0, a02 = 0, a12 = 0, b0 = 0, b1 = 0, b2 = 0, k = 0;

  /// From the ten coefficients of xx*x^2 + yy*y^2 + zz*z^2 + xy*xy + xz*xz + yz*yz + x*x + y*y + z*z + c.
  static Quadric from_coefficients(const std::array<double, 10>& c);
  std::array<double, 10> coefficients() const;

  static Quadric from_matrix(const glm::dmat4& q);
  glm::dmat4 matrix() const;

  /// The quadric q'(m) = (G m)^T Q (G m), m homogeneous: the same set seen through the map m -> G m.
  Quadric mapped(const glm::dmat4& g) const;
  Quadric negated() const;

  double eval(const glm::dvec3& x) const {
    return x.x * (a00 * x.x + 2 * (a01 * x.y + a02 * x.z + b0)) + x.y * (a11 * x.y + 2 * (a12 * x.z + b1)) +
           x.z * (a22 * x.z + 2 * b2) + k;
  }
  glm::dvec3 gradient(const glm::dvec3& x) const {
    return {2 * (a00 * x.x + a01 * x.y + a02 * x.z + b0), 2 * (a01 * x.x + a11 * x.y + a12 * x.z + b1),
            2 * (a02 * x.x + a12 * x.y + a22 * x.z + b2)};
  }

  /// Conservative range over a box: value at the centre, each coordinate's linear and square terms
  /// bounded together exactly, cross terms by |A_ij| h_i h_j, widened by an a-posteriori bound of the
  /// rounding error. Exact for axis-aligned quadrics (spheres, aligned ellipsoids and cylinders).
  Interval bound(const Box3& box) const;

  /// The restriction to the line (x, y) = const, a quadratic in z.
  void along_z(double x, double y, Poly1& out) const;
};

}  // namespace barcast
