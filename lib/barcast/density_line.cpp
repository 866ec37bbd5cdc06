#include "density_line.h"

#include <glm/vec4.hpp>

namespace barcast {

CellCubic::CellCubic(const double v[8], const glm::dvec3& p, const glm::dvec3& u) {
  // Interpolate along z (4 linears in s), then y (2 quadratics), then x (the cubic): BoxSampler's order.
  double e[4][2];
  for (int k = 0; k < 4; ++k) {
    const double d = v[2 * k + 1] - v[2 * k];
    e[k][0] = v[2 * k] + p.z * d, e[k][1] = u.z * d;
  }
  double q[2][3];
  for (int x = 0; x < 2; ++x) {
    const double* a = e[2 * x];
    const double* b = e[2 * x + 1];
    const double d0 = b[0] - a[0], d1 = b[1] - a[1];  // g = a + y (b - a), y = p.y + s u.y
    q[x][0] = a[0] + p.y * d0;
    q[x][1] = a[1] + p.y * d1 + u.y * d0;
    q[x][2] = u.y * d1;
  }
  const double d0 = q[1][0] - q[0][0], d1 = q[1][1] - q[0][1], d2 = q[1][2] - q[0][2];
  c[0] = q[0][0] + p.x * d0;
  c[1] = q[0][1] + p.x * d1 + u.x * d0;
  c[2] = q[0][2] + p.x * d2 + u.x * d1;
  c[3] = u.x * d2;
}

DensityLine::DensityLine(const GridObject& density, const glm::dvec3& origin, const glm::dvec3& unit_dir)
    : g_(&density),
      o_(origin),
      u_(unit_dir),
      cutoff_(-density.bounds().offset()),
      ray_(density, glm::dvec4(origin, 1), glm::dvec4(unit_dir, 0), glm::dvec4(origin, 1), glm::dvec4(unit_dir, 0)) {}

double DensityLine::path(double t0, double t1, double limit, BlockCache* blocks) const {
  double sum = 0;
  walk(
      t0, t1,
      [&](double ta, double tb, const CellCubic& c) {
        sum += c.integral(tb - ta);
        return sum > limit;
      },
      blocks);
  return sum;
}

}  // namespace barcast
