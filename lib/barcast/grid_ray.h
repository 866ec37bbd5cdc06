#pragma once
/// A grid object along one pixel's ray in work space M.
///
/// The ray's index-space position is the projective line u(z) = h0 + z h1 (homogeneous, u.w = W(z) > 0),
/// so the depth where it crosses a cell boundary is one division, and within one cell the trilinear
/// interpolant times W^3 is a cubic in z. Bounds over depth spans are bounds of those cubics (the
/// hierarchy's voxel ranges when a span crosses many cells), and the first entry is found cell by
/// cell, each cell's cubic split where it turns so no feature between samples can be stepped over.
/// Tiles and empty space are crossed a whole node at a time.
#include <glm/vec4.hpp>

#include "grid_object.h"
#include "interval.h"
#include "poly1.h"

namespace barcast {

class GridRay {
 public:
  GridRay() = default;
  /// `h0`, `h1`: the index-space line; `w0`, `w1`: the same ray in world space, for tolerances.
  GridRay(const GridObject& g, const glm::dvec4& h0, const glm::dvec4& h1, const glm::dvec4& w0, const glm::dvec4& w1);

  /// A range of F over depths [za, zb]; with `sign_only` only its sign class is exact.
  Interval bound(double za, double zb, bool sign_only, GridAccessor& a) const;
  /// F at depth z.
  double value(double z, GridAccessor& a) const;
  /// The first depth in [z0, z1] where F >= 0, to within `tolerance` world units along the ray
  /// (refined far below it where that is cheap). False when there is none.
  bool first_entry(double z0, double z1, double tolerance, GridAccessor& a, double& z) const;

  glm::dvec3 point(double z) const {
    const glm::dvec4 u = h0_ + z * h1_;
    return glm::dvec3(u) / u.w;
  }

 private:
  openvdb::Coord cell_at(double z) const;
  /// Depth where the index coordinate `axis` equals `plane`.
  double crossing(int axis, double plane) const { return (plane * h0_.w - h0_[axis]) / (h1_[axis] - plane * h1_.w); }
  /// The depth beyond z where the ray leaves the cells [lo, hi] (lowest corners), and along which axis.
  double exit(const openvdb::Coord& lo, const openvdb::Coord& hi, double z, int& axis) const;
  /// W(z)^3 * F along the ray inside cell c (the cached one when it is the same cell), from the
  /// cell's corner values when the caller has them.
  const Poly1& cubic(const openvdb::Coord& c, GridAccessor& a, const double* corners = nullptr) const;
  Interval cubic_bound(const openvdb::Coord& c, double za, double zb, GridAccessor& a) const;
  /// First root of the cubic of cell c in [za, zb] where it becomes >= 0.
  bool cell_entry(const Poly1& p, double za, double zb, double tolerance, double& z) const;
  double z_tolerance(double z, double tolerance) const;

  const GridObject* g_ = nullptr;
  glm::dvec4 h0_{0}, h1_{0}, w0_{0}, w1_{0};
  int dir_[3] = {0, 0, 0};  ///< how each index coordinate moves as z grows
  mutable openvdb::Coord cached_cell_;
  mutable Poly1 cached_;
  mutable bool has_cached_ = false;
};

}  // namespace barcast
