#include "grid_ray.h"

#include <algorithm>
#include <cmath>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

namespace barcast {

namespace {

using openvdb::Coord;

constexpr double kCoordLimit = double(1 << 30);
int to_coord(double v) { return floor_to_int(std::clamp(v, -kCoordLimit, kCoordLimit)); }

}  // namespace

GridRay::GridRay(const GridObject& g, const glm::dvec4& h0, const glm::dvec4& h1, const glm::dvec4& w0,
                 const glm::dvec4& w1) {
  reset(g, h0, h1, w0, w1);
}

void GridRay::reset(const GridObject& g, const glm::dvec4& h0, const glm::dvec4& h1, const glm::dvec4& w0,
                    const glm::dvec4& w1) {
  g_ = &g, h0_ = h0, h1_ = h1, w0_ = w0, w1_ = w1;
  has_cached_ = false;
  for (int i = 0; i < 3; ++i) {
    const double d = h1_[i] * h0_.w - h0_[i] * h1_.w;  // sign of d/dz (u_i / u_w)
    dir_[i] = d > 0 ? 1 : d < 0 ? -1 : 0;
  }
}

Coord GridRay::cell_at(double z) const {
  const glm::dvec3 p = point(z);
  return Coord(to_coord(p.x), to_coord(p.y), to_coord(p.z));
}

double GridRay::exit(const Coord& lo, const Coord& hi, double z, int& axis) const {
  double best = std::numeric_limits<double>::infinity();
  axis = -1;
  for (int i = 0; i < 3; ++i) {
    if (dir_[i] == 0) continue;
    const double zi = crossing(i, dir_[i] > 0 ? double(hi[i]) + 1 : double(lo[i]));
    if (zi < best) best = zi, axis = i;
  }
  // Never stand still: rounding can put the crossing at or before z.
  return std::max(best, z + std::max(std::fabs(z), 0x1p-30) * 0x1p-50);
}

const Poly1& GridRay::cubic(const Coord& c, GridAccessor& a, const double* corners) const {
  if (has_cached_ && c == cached_cell_) return cached_;
  if (corners) return cell_cubic(c, corners);
  double v[8];
  g_->corners(a, c, v);
  return cell_cubic(c, v);
}

const Poly1& GridRay::cell_cubic(const Coord& c, const double v[8]) const {
  // Per axis, W times the local coordinate within the cell (l) and W times one minus it (m), linear in z.
  double l[3][2], m[3][2], mag = 1;
  for (int i = 0; i < 3; ++i) {
    l[i][0] = h0_[i] - c[i] * h0_.w, l[i][1] = h1_[i] - c[i] * h1_.w;
    m[i][0] = h0_.w - l[i][0], m[i][1] = h1_.w - l[i][1];
    mag *= std::max(std::fabs(l[i][0]) + std::fabs(l[i][1]), std::fabs(m[i][0]) + std::fabs(m[i][1]));
  }
  // Interpolate along x (4 linears), then y (2 quadratics), then z (the cubic).
  double e[4][2];
  for (int k = 0; k < 4; ++k)
    for (int d = 0; d < 2; ++d) e[k][d] = v[k] * m[0][d] + v[4 + k] * l[0][d];
  double q[2][3];
  for (int z = 0; z < 2; ++z) {
    const double* e0 = e[z];
    const double* e1 = e[2 + z];
    q[z][0] = e0[0] * m[1][0] + e1[0] * l[1][0];
    q[z][1] = e0[0] * m[1][1] + e0[1] * m[1][0] + e1[0] * l[1][1] + e1[1] * l[1][0];
    q[z][2] = e0[1] * m[1][1] + e1[1] * l[1][1];
  }
  Poly1& p = cached_;
  p.degree = 3;
  p.c[0] = q[0][0] * m[2][0] + q[1][0] * l[2][0];
  p.c[1] = q[0][0] * m[2][1] + q[0][1] * m[2][0] + q[1][0] * l[2][1] + q[1][1] * l[2][0];
  p.c[2] = q[0][1] * m[2][1] + q[0][2] * m[2][0] + q[1][1] * l[2][1] + q[1][2] * l[2][0];
  p.c[3] = q[0][2] * m[2][1] + q[1][2] * l[2][1];
  double vmax = 0;
  for (int k = 0; k < 8; ++k) vmax = std::max(vmax, std::fabs(v[k]));
  // Each coefficient is a sum of 8 products of four factors, each formed with a few roundings.
  p.coefficient_error = 8 * vmax * mag * 0x1p-47;
  std::copy(v, v + 8, cached_v_);
  cached_cell_ = c;
  has_cached_ = true;
  return p;
}

Interval GridRay::cubic_bound(const Coord& c, double za, double zb, GridAccessor& a) const {
  Interval r = cubic(c, a).bound(za, zb);
  if (h1_.w == 0 && h0_.w == 1) return r;
  Interval w(h0_.w + h1_.w * za, h0_.w + h1_.w * zb);
  if (w.lo > w.hi) std::swap(w.lo, w.hi);
  return r * reciprocal(cube(widen(w, std::fabs(w.hi) * 0x1p-51)));
}

Interval GridRay::bound(double za, double zb, bool sign_only, GridAccessor& a) const {
  const Coord ca = cell_at(za), cb = cell_at(zb);
  if (ca == cb) return cubic_bound(ca, za, zb, a);
  // A few cells: split the span where it crosses cell boundaries and bound each piece's cubic.
  constexpr int kMaxPieces = 6;
  double zs[16];
  int n = 0;
  zs[n++] = za;
  bool few = true;
  for (int i = 0; i < 3 && few; ++i) {
    for (int k = std::min(ca[i], cb[i]) + 1; k <= std::max(ca[i], cb[i]); ++k) {
      if (n == kMaxPieces) {
        few = false;
        break;
      }
      zs[n++] = std::clamp(crossing(i, k), za, zb);
    }
  }
  if (few) {
    zs[n++] = zb;
    std::sort(zs, zs + n);
    Interval r(std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity());
    for (int k = 0; k + 1 < n; ++k) {
      if (!(zs[k + 1] > zs[k])) continue;
      r = hull(r, cubic_bound(cell_at(0.5 * (zs[k] + zs[k + 1])), zs[k], zs[k + 1], a));
    }
    return r;
  }
  // Many cells: the hierarchy's range over every voxel the span's interpolant reads.
  const glm::dvec3 pa = point(za), pb = point(zb);
  return g_->bounds().range(voxels_read(glm::min(pa, pb), glm::max(pa, pb)), sign_only);
}

double GridRay::value(double z, GridAccessor& a) const { return g_->value(a, point(z)); }

double GridRay::z_tolerance(double z, double tolerance) const {
  // World position (a + z b) / (c + z d): its speed along z is |b c - a d| / (c + z d)^2.
  const glm::dvec3 a(w0_), b(w1_);
  const double c = w0_.w, d = w1_.w, w = c + z * d;
  const double speed = glm::length(b * c - a * d) / (w * w);
  return speed > 0 ? tolerance / speed : 1.0;
}

bool GridRay::cell_entry(const Poly1& p, double za, double zb, double tolerance, double& z) const {
  if (p.eval(za) >= 0) {
    z = za;
    return true;
  }
  // Most cells a ray visits near a surface it misses stay outside: the Bernstein coefficients of
  // the cubic over [za, zb] bound it, and all of them clearly negative means no entry here. The
  // margin covers the shift's rounding and the coefficients' own error.
  {
    const double h = zb - za;
    // p(za + h t) = e0 + e1 t + e2 t^2 + e3 t^3 (Taylor shift to za, then scale by h).
    const double e3 = p.c[3] * h * h * h, e2 = (p.c[2] + 3 * p.c[3] * za) * h * h;
    const double e1 = (p.c[1] + za * (2 * p.c[2] + 3 * p.c[3] * za)) * h, e0 = p.eval(za);
    const double b1 = e0 + e1 / 3, b2 = e0 + (2 * e1 + e2) / 3, b3 = e0 + e1 + e2 + e3;
    const double scale = std::fabs(p.c[0]) + std::fabs(p.c[1]) + std::fabs(p.c[2]) + std::fabs(p.c[3]);
    const double r = 1 + std::max(std::fabs(za), std::fabs(zb));
    const double margin = p.coefficient_error + 0x1p-40 * scale * r * r * r;
    if (b1 < -margin && b2 < -margin && b3 < -margin) return false;  // e0 < 0 already
  }
  // Split where the cubic turns, so that each piece is monotone: a sign change is then seen at ends.
  double cuts[4] = {za, zb, zb, zb};
  int n = 1;
  const double a = 3 * p.c[3], b = 2 * p.c[2], c = p.c[1];
  if (a != 0) {
    const double disc = b * b - 4 * a * c;
    if (disc >= 0) {
      double r1, r2;
      quadratic_roots(a, b, c, disc, r1, r2);
      if (r1 > za && r1 < zb) cuts[n++] = r1;
      if (r2 > za && r2 < zb && r2 != r1) cuts[n++] = r2;
    }
  } else if (b != 0) {
    const double r = -c / b;
    if (r > za && r < zb) cuts[n++] = r;
  }
  cuts[n++] = zb;
  double lo = za, flo = p.eval(za);
  for (int k = 1; k < n; ++k) {
    double hi = cuts[k], fhi = p.eval(hi);
    if (fhi < 0) {
      lo = hi, flo = fhi;
      continue;
    }
    // Bracketed: flo < 0 <= fhi. Illinois false position down to far below the tolerance.
    const double want = 1e-3 * z_tolerance(hi, tolerance);
    int side = 0;
    for (int it = 0; it < 64 && hi - lo > want; ++it) {
      double zm = lo - flo * (hi - lo) / (fhi - flo);
      if (!(zm > lo && zm < hi)) zm = 0.5 * (lo + hi);
      const double fm = p.eval(zm);
      if (fm >= 0) {
        hi = zm, fhi = fm;
        if (side == 1) flo *= 0.5;
        side = 1;
      } else {
        lo = zm, flo = fm;
        if (side == -1) fhi *= 0.5;
        side = -1;
      }
    }
    z = hi;
    return true;
  }
  return false;
}

bool GridRay::first_entry(double z0, double z1, double tolerance, GridAccessor& a, double& z, BlockCache* blocks) const {
  bool found = false;
  walk(
      z0, z1,
      [&](double za, double zb, const openvdb::Coord& cell, const double* v) {
        found = cell_entry(cubic(cell, a, v), za, zb, tolerance, z);
        return found;
      },
      blocks);
  return found;
}

}  // namespace barcast
