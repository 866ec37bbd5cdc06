#pragma once
/// An object-array backed by an OpenVDB float grid: a level set (F = iso - phi, phi negative inside)
/// or the iso-density surface of a fog volume (F = density - iso). Values between voxels are the
/// trilinear interpolant of the voxel values, exactly what tools::BoxSampler evaluates, so a hit and
/// its normal are those of the field OpenVDB's own tools see.
#include <memory>
#include <string>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <openvdb/openvdb.h>

#include "grid_bounds.h"

namespace barcast {

using GridAccessor = openvdb::FloatGrid::ConstUnsafeAccessor;

/// floor(v) as an int, for |v| <= 2^30 (callers clamp): inline, where std::floor is a call into libm
/// on the baseline x86-64 the library is built for, and walks take three per cell they enter.
inline int floor_to_int(double v) {
  const int i = int(v);  // truncation toward zero
  return i - int(double(i) > v);
}

/// The voxels the trilinear interpolant reads anywhere in the index-space box [lo, hi]: every cell
/// the box touches with its upper corners, widened for rounding, clamped to coordinates a tree holds.
openvdb::CoordBBox voxels_read(const glm::dvec3& lo, const glm::dvec3& hi);

/// The trilinear interpolant of 8 corner values (order 4x + 2y + z) at t in the unit cell, along z,
/// then y, then x: the order tools::BoxSampler uses, so values match it to the last bit.
inline double trilinear(const double v[8], const glm::dvec3& t) {
  double e[4];
  for (int k = 0; k < 4; ++k) e[k] = v[2 * k] + t.z * (v[2 * k + 1] - v[2 * k]);
  const double g0 = e[0] + t.y * (e[1] - e[0]), g1 = e[2] + t.y * (e[3] - e[2]);
  return g0 + t.x * (g1 - g0);
}

class GridObject {
 public:
  enum class Kind { LevelSet, Density };

  /// Builds the per-node bounds (in parallel). The grid's transform must be affine; `where` names
  /// the grid in messages ("bunny.vdb: grid 'ls'").
  GridObject(openvdb::FloatGrid::ConstPtr grid, Kind kind, double isovalue, std::string where);

  const openvdb::FloatGrid& grid() const { return *grid_; }
  const GridBounds& bounds() const { return bounds_; }
  Kind kind() const { return kind_; }
  const std::string& where() const { return where_; }
  /// The grid's frame (its world space, which is the object's local frame) to index space.
  const glm::dmat4& local_to_index() const { return local_to_index_; }
  GridAccessor accessor() const { return GridAccessor(grid_->tree()); }

  /// F at an integer voxel.
  double f(double v) const { return bounds_.scale() * v + bounds_.offset(); }
  double voxel(GridAccessor& a, const openvdb::Coord& c) const { return f(a.getValue(c)); }
  /// F at the 8 corners of the cell whose lowest corner is `c`, in the order (x, y, z) bits = 4x+2y+z.
  void corners(GridAccessor& a, const openvdb::Coord& c, double out[8]) const;
  /// The trilinear interpolant of F and its gradient (per index unit) at an index-space point; the
  /// gradient is optional, both come from one read of the cell's corners.
  double value(GridAccessor& a, const glm::dvec3& ijk, glm::dvec3* gradient = nullptr) const;
  /// The same from the cell's corner values v (order 4x + 2y + z), at t in the unit cell.
  static double interpolate(const double v[8], const glm::dvec3& t, glm::dvec3* gradient);

 private:
  openvdb::FloatGrid::ConstPtr grid_;
  Kind kind_;
  GridBounds bounds_;
  glm::dmat4 local_to_index_;
  std::string where_;
};

}  // namespace barcast
