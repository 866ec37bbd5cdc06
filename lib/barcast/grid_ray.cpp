#include "grid_ray.h"

#include <algorithm>
#include <cmath>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

namespace barcast {

namespace {

using openvdb::Coord;

constexpr double kCoordLimit = double(1 << 30);
int to_coord(double v) { return int(std::floor(std::clamp(v, -kCoordLimit, kCoordLimit))); }

/// The tree blocks (leaf nodes, tiles) a ray walks through, looked up once each: a ray crosses a
/// block's cells one after another, and the cells on a block's upper faces read its neighbours.
class BlockCache {
 public:
  explicit BlockCache(const GridBounds& gb) : gb_(gb) {}
  const GridBounds::Block& at(const Coord& c) {
    const Coord o(c.x() & ~7, c.y() & ~7, c.z() & ~7);
    if (valid_[last_] && origin_[last_] == o) return block_[last_];  // the usual case: the same block
    for (int k = 0; k < kSize; ++k)
      if (valid_[k] && origin_[k] == o) return block_[last_ = k];
    const int k = next_;
    next_ = (next_ + 1) % kSize;
    origin_[k] = o, block_[k] = gb_.block_at(c), valid_[k] = true;
    return block_[last_ = k];
  }
  /// F at voxel c.
  double value(const Coord& c, const GridObject& g) {
    const GridBounds::Block& b = at(c);
    if (!b.leaf) return b.tile;
    return g.f(b.leaf->buffer().data()[GridBounds::LeafT::coordToOffset(c)]);
  }

 private:
  static constexpr int kSize = 8;
  const GridBounds& gb_;
  Coord origin_[kSize];
  GridBounds::Block block_[kSize];
  bool valid_[kSize] = {};
  int next_ = 0, last_ = 0;
};

}  // namespace

GridRay::GridRay(const GridObject& g, const glm::dvec4& h0, const glm::dvec4& h1, const glm::dvec4& w0,
                 const glm::dvec4& w1)
    : g_(&g), h0_(h0), h1_(h1), w0_(w0), w1_(w1) {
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
  double v[8];
  if (corners) std::copy(corners, corners + 8, v);
  else g_->corners(a, c, v);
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
  for (double x : v) vmax = std::max(vmax, std::fabs(x));
  // Each coefficient is a sum of 8 products of four factors, each formed with a few roundings.
  p.coefficient_error = 8 * vmax * mag * 0x1p-47;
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

bool GridRay::first_entry(double z0, double z1, double tolerance, GridAccessor& a, double& z) const {
  const GridBounds& gb = g_->bounds();
  // Beyond the tree's extent (padded by the interpolant's reach) F is the background.
  if (gb.background() < 0) {
    const openvdb::CoordBBox& e = gb.extent();
    if (e.empty()) return false;
    for (int i = 0; i < 3; ++i) {
      // lo <= u_i / u_w <= hi, with u_w > 0: two linear inequalities in z.
      for (int side = 0; side < 2; ++side) {
        const double plane = side == 0 ? double(e.min()[i]) - 1 : double(e.max()[i]) + 2;
        const double sgn = side == 0 ? 1 : -1;
        const double c0 = sgn * (h0_[i] - plane * h0_.w), c1 = sgn * (h1_[i] - plane * h1_.w);
        if (c1 == 0) {
          if (c0 < 0) return false;
        } else if (c1 > 0) {
          z0 = std::max(z0, -c0 / c1);
        } else {
          z1 = std::min(z1, -c0 / c1);
        }
      }
    }
    if (!(z0 <= z1)) return false;
  }
  z = z0;
  BlockCache blocks(gb);
  Coord cell = cell_at(z);
  // Depth of the next crossing per axis (a DDA: one division per cell crossed).
  double next[3];
  auto aim = [&](int i) {
    next[i] = dir_[i] == 0 ? std::numeric_limits<double>::infinity()
                           : crossing(i, dir_[i] > 0 ? double(cell[i]) + 1 : double(cell[i]));
  };
  for (int i = 0; i < 3; ++i) aim(i);
  for (int guard = 0; guard < (1 << 24) && z < z1; ++guard) {
    // In a block of the tree (leaf node, tile, background) whose values are all outside, every cell
    // with all its corners in it is outside: cross them all at once.
    const GridBounds::Block& b = blocks.at(cell);
    // A leaf node's cells all outside (its masks see the neighbours' voxels too), or a tile's.
    const Coord t1 = b.origin.offsetBy(b.leaf ? b.dim - 1 : b.dim - 2);
    const bool interior = cell.x() <= t1.x() && cell.y() <= t1.y() && cell.z() <= t1.z();
    if (interior && (b.leaf ? !b.any_cell : b.range.negative())) {
      int axis;
      const double ze = exit(b.origin, t1, z, axis);
      if (axis < 0 || ze >= z1) return false;
      z = ze;
      cell = cell_at(z);
      cell[axis] = dir_[axis] > 0 ? t1[axis] + 1 : b.origin[axis] - 1;
      for (int i = 0; i < 3; ++i) aim(i);
      continue;
    }
    const int axis = next[0] <= next[1] ? (next[0] <= next[2] ? 0 : 2) : (next[1] <= next[2] ? 1 : 2);
    const double ze = std::max(next[axis], z);
    const size_t local = GridBounds::LeafT::coordToOffset(cell);
    const bool maybe = !b.leaf || (b.cells[local >> 6] >> (local & 63) & 1);
    double v[8];
    if (!maybe) {
      // No corner inside: the cell is outside throughout.
    } else if (b.leaf && (cell.x() & 7) < 7 && (cell.y() & 7) < 7 && (cell.z() & 7) < 7) {
      // All eight corners in this leaf node: read its buffer directly.
      const float* data = b.leaf->buffer().data();
      constexpr size_t dx = 64, dy = 8, dz = 1;
      const size_t offs[8] = {0, dz, dy, dy + dz, dx, dx + dz, dx + dy, dx + dy + dz};
      for (int k = 0; k < 8; ++k) v[k] = g_->f(data[local + offs[k]]);
    } else {
      for (int k = 0; k < 8; ++k) v[k] = blocks.value(cell.offsetBy(k >> 2, (k >> 1) & 1, k & 1), *g_);
    }
    if (maybe && *std::max_element(v, v + 8) >= 0 && cell_entry(cubic(cell, a, v), z, std::min(ze, z1), tolerance, z)) return true;
    if (std::isinf(ze)) return false;
    z = ze;
    cell[axis] += dir_[axis];
    aim(axis);
  }
  return false;
}

}  // namespace barcast
