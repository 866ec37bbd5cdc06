#pragma once
/// The density of a fog grid along a straight line in index space, and its integrals.
///
/// Inside one cell the trilinear interpolant restricted to a line is a cubic in the distance along
/// it, so the optical path through a cell, and the transmittance across any part of it, are exact
/// (no sampling, hence no banding). The cubic is formed in a parameter local to the cell's entry:
/// in the ray's own parameter, far from its origin, its coefficients would cancel to a few digits.
#include <glm/vec3.hpp>

#include "grid_ray.h"

namespace barcast {

/// Density along s in [0, len] of a cell, c[0] + c[1] s + c[2] s^2 + c[3] s^3, from the cell's corner
/// values v (order 4x + 2y + z, as GridRay::walk gives them), the entry point's position within the
/// cell p (each in [0, 1]) and the line's unit direction u.
struct CellCubic {
  double c[4];
  CellCubic(const double v[8], const glm::dvec3& p, const glm::dvec3& u);
  double operator()(double s) const { return ((c[3] * s + c[2]) * s + c[1]) * s + c[0]; }
  /// Integral over [0, s].
  double integral(double s) const { return (((c[3] / 4 * s + c[2] / 3) * s + c[1] / 2) * s + c[0]) * s; }
};

/// A line o + t u (u a unit vector; t in voxels) through a fog grid whose object is F = density -
/// cutoff, so the walk visits only the cells where the density reaches the cutoff at some corner:
/// cells below it everywhere are empty, as vdb_render skips samples below its cutoff.
class DensityLine {
 public:
  DensityLine(const GridObject& density, const glm::dvec3& origin, const glm::dvec3& unit_dir);
  /// Visits the non-empty cells along t in [t0, t1] front to back as visit(ta, tb, cubic) with the
  /// cell's density in s = t - ta; true stops the walk.
  /// `blocks`: see GridRay::walk.
  template <class Visit>
  void walk(double t0, double t1, Visit&& visit, BlockCache* blocks = nullptr) const;
  /// The optical path (integral of density over t) along [t0, t1]; stops adding once it exceeds `limit`.
  double path(double t0, double t1, double limit, BlockCache* blocks = nullptr) const;
  glm::dvec3 point(double t) const { return o_ + t * u_; }

 private:
  const GridObject* g_;
  glm::dvec3 o_, u_;
  double cutoff_;
  GridRay ray_;
};

template <class Visit>
void DensityLine::walk(double t0, double t1, Visit&& visit, BlockCache* blocks) const {
  ray_.walk(
      t0, t1,
      [&](double ta, double tb, const openvdb::Coord& cell, const double* f) {
        double v[8];
        for (int k = 0; k < 8; ++k) v[k] = f[k] + cutoff_;
        const glm::dvec3 p = o_ + ta * u_ - glm::dvec3(cell.x(), cell.y(), cell.z());
        return visit(ta, tb, CellCubic(v, p, u_));
      },
      blocks);
}

}  // namespace barcast
