#include "grid_object.h"

#include <algorithm>
#include <cmath>

#include <glm/matrix.hpp>

#include "error.h"

namespace barcast {

namespace {

/// OpenVDB's affine index-to-world map as a glm matrix. OpenVDB multiplies row vectors (the
/// translation is in row 3), glm column vectors, so element (i, j) of one is column i, row j of the
/// other: the same numbers in the same places.
glm::dmat4 index_to_world(const openvdb::math::Transform& t, const std::string& where) {
  if (!t.isLinear())
    throw Error(where + ": transform '" + t.mapType() + "' is not supported (only affine index-to-world maps are)");
  openvdb::Mat4d m = t.baseMap()->getAffineMap()->getMat4();
  glm::dmat4 g;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) g[i][j] = m(i, j);
  return g;
}

}  // namespace

openvdb::CoordBBox voxels_read(const glm::dvec3& lo, const glm::dvec3& hi) {
  constexpr double kLimit = double(1 << 30);
  auto c = [&](double v, double pad) { return floor_to_int(std::clamp(v + pad, -kLimit, kLimit)); };
  openvdb::Coord a, z;
  for (int i = 0; i < 3; ++i) {
    const double pad = 1e-9 * (1 + std::max(std::fabs(lo[i]), std::fabs(hi[i])));
    a[i] = c(lo[i], -pad), z[i] = c(hi[i], pad) + 1;
  }
  return {a, z};
}

GridObject::GridObject(openvdb::FloatGrid::ConstPtr grid, Kind kind, double isovalue, std::string where)
    : grid_(std::move(grid)),
      kind_(kind),
      bounds_(*grid_, kind == Kind::LevelSet ? -1.0 : 1.0, kind == Kind::LevelSet ? isovalue : -isovalue),
      local_to_index_(glm::inverse(index_to_world(grid_->transform(), where))),
      where_(std::move(where)) {}

void GridObject::corners(GridAccessor& a, const openvdb::Coord& c, double out[8]) const {
  int k = 0;
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz) out[k++] = voxel(a, c.offsetBy(dx, dy, dz));
}

double GridObject::value(GridAccessor& a, const glm::dvec3& p, glm::dvec3* gradient) const {
  const glm::dvec3 fl = glm::floor(p);
  double v[8];
  corners(a, openvdb::Coord(int(fl.x), int(fl.y), int(fl.z)), v);
  return interpolate(v, p - fl, gradient);
}

double GridObject::interpolate(const double v[8], const glm::dvec3& t, glm::dvec3* gradient) {
  if (gradient) {
    const glm::dvec3 s = 1.0 - t;
    auto at = [&](int x, int y, int z) { return v[4 * x + 2 * y + z]; };
    glm::dvec3& g = *gradient;
    g = glm::dvec3(0);
    for (int y = 0; y < 2; ++y)
      for (int z = 0; z < 2; ++z) g.x += (at(1, y, z) - at(0, y, z)) * (y ? t.y : s.y) * (z ? t.z : s.z);
    for (int x = 0; x < 2; ++x)
      for (int z = 0; z < 2; ++z) g.y += (at(x, 1, z) - at(x, 0, z)) * (x ? t.x : s.x) * (z ? t.z : s.z);
    for (int x = 0; x < 2; ++x)
      for (int y = 0; y < 2; ++y) g.z += (at(x, y, 1) - at(x, y, 0)) * (x ? t.x : s.x) * (y ? t.y : s.y);
  }
  return trilinear(v, t);
}

}  // namespace barcast
