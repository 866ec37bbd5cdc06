#pragma once
/// A grid object along one pixel's ray in work space M.
///
/// The ray's index-space position is the projective line u(z) = h0 + z h1 (homogeneous, u.w = W(z) > 0),
/// so the depth where it crosses a cell boundary is one division, and within one cell the trilinear
/// interpolant times W^3 is a cubic in z. Bounds over depth spans are bounds of those cubics (the
/// hierarchy's voxel ranges when a span crosses many cells), and the first entry is found cell by
/// cell, each cell's cubic split where it turns so no feature between samples can be stepped over.
/// Tiles and empty space are crossed a whole node at a time.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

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
  /// The same in place (a pixel program's rays are set once a pixel; a copy moves the whole cache).
  void reset(const GridObject& g, const glm::dvec4& h0, const glm::dvec4& h1, const glm::dvec4& w0, const glm::dvec4& w1);

  /// A range of F over depths [za, zb]; with `sign_only` only its sign class is exact.
  Interval bound(double za, double zb, bool sign_only, GridAccessor& a) const;
  /// F at depth z.
  double value(double z, GridAccessor& a) const;
  /// The first depth in [z0, z1] where F >= 0, to within `tolerance` world units along the ray
  /// (refined far below it where that is cheap). False when there is none.
  bool first_entry(double z0, double z1, double tolerance, GridAccessor& a, double& z, BlockCache* blocks = nullptr) const;

  /// Visits, front to back, the cells along depths [z0, z1] where F may reach 0 (a corner does), as
  /// visit(za, zb, cell, v) -> bool with the cell's span of depths and its 8 corner values v (order
  /// 4x + 2y + z); true stops the walk. Cells, leaf nodes and tiles outside throughout, and space
  /// beyond the tree, are crossed without a call; a tile that may be inside is one call for the
  /// whole span across its interior cells (all corners its value). Fog integrates along this walk, level sets stop at
  /// the first entry.
  /// `blocks`: a cache of tree blocks to share between walks (neighbouring rays cross the same
  /// blocks); by default the walk has its own.
  template <class Visit>
  void walk(double z0, double z1, Visit&& visit, BlockCache* blocks = nullptr) const;

  /// The corner values (order 4x + 2y + z) of cell c when it is the last cell whose cubic this ray
  /// formed (the hit's cell, after first_entry); false otherwise.
  bool cached_corners(const openvdb::Coord& c, double v[8]) const {
    if (!has_cached_ || !(c == cached_cell_)) return false;
    std::copy(cached_v_, cached_v_ + 8, v);
    return true;
  }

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
  const Poly1& cell_cubic(const openvdb::Coord& c, const double v[8]) const;
  Interval cubic_bound(const openvdb::Coord& c, double za, double zb, GridAccessor& a) const;
  /// First root of the cubic of cell c in [za, zb] where it becomes >= 0.
  bool cell_entry(const Poly1& p, double za, double zb, double tolerance, double& z) const;
  double z_tolerance(double z, double tolerance) const;

  const GridObject* g_ = nullptr;
  glm::dvec4 h0_{0}, h1_{0}, w0_{0}, w1_{0};
  int dir_[3] = {0, 0, 0};  ///< how each index coordinate moves as z grows
  mutable openvdb::Coord cached_cell_;
  mutable Poly1 cached_;
  mutable double cached_v_[8];
  mutable bool has_cached_ = false;
};


template <class Visit>
void GridRay::walk(double z0, double z1, Visit&& visit, BlockCache* shared) const {
  using openvdb::Coord;
  const GridBounds& gb = g_->bounds();
  // Beyond the voxels that reach F >= 0 (padded by the interpolant's reach) every cell is outside.
  if (gb.background() < 0) {
    const openvdb::CoordBBox& e = gb.inside_extent();
    if (e.empty()) return;
    for (int i = 0; i < 3; ++i) {
      // lo <= u_i / u_w <= hi, with u_w > 0: two linear inequalities in z.
      for (int side = 0; side < 2; ++side) {
        const double plane = side == 0 ? double(e.min()[i]) - 1 : double(e.max()[i]) + 2;
        const double sgn = side == 0 ? 1 : -1;
        const double c0 = sgn * (h0_[i] - plane * h0_.w), c1 = sgn * (h1_[i] - plane * h1_.w);
        if (c1 == 0) {
          if (c0 < 0) return;
        } else if (c1 > 0) {
          z0 = std::max(z0, -c0 / c1);
        } else {
          z1 = std::min(z1, -c0 / c1);
        }
      }
    }
    if (!(z0 <= z1)) return;
  }
  double z = z0;
  std::optional<BlockCache> own;
  BlockCache& blocks = shared ? *shared : own.emplace(gb);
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
    // A leaf node's cells all outside (its masks see the neighbours' voxels too), or a tile's. A
    // tile's cells on its upper faces read its neighbours: when those are outside too (closed),
    // the tile is crossed with them; else its interior cells are, and the others one by one.
    const bool outside = b.leaf ? !b.any_cell : b.range.negative();
    const bool closed = b.leaf || b.closed;
    const Coord t1 = b.origin.offsetBy(closed ? b.dim - 1 : b.dim - 2);
    const bool interior = cell.x() <= t1.x() && cell.y() <= t1.y() && cell.z() <= t1.z();
    if (interior && (outside || !b.leaf)) {
      // Its interior cells all outside: crossed at once. A tile (or background) that may be inside:
      // F is its value over all its interior cells, one span.
      int axis;
      const Coord origin = b.origin;  // `b` may be evicted by what the visit does
      const double ze = exit(origin, t1, z, axis);
      if (!outside) {
        double v[8];
        std::fill(v, v + 8, b.tile);
        if (visit(z, std::min(ze, z1), cell, static_cast<const double*>(v))) return;
      }
      if (axis < 0 || ze >= z1) return;
      z = ze;
      cell = cell_at(z);
      cell[axis] = dir_[axis] > 0 ? t1[axis] + 1 : origin[axis] - 1;
      for (int i = 0; i < 3; ++i) aim(i);
      continue;
    }
    // The block's cells one at a time: every cell of a leaf node (its classification holds for each,
    // so the inner loop stays in the node without looking it up again), a tile's upper faces' cells.
    // A copy: what the visit does may evict the block from the cache.
    const GridBounds::Block blk = b;
    for (;;) {
      const int axis = next[0] <= next[1] ? (next[0] <= next[2] ? 0 : 2) : (next[1] <= next[2] ? 1 : 2);
      const double ze = std::max(next[axis], z);
      const size_t local = GridBounds::LeafT::coordToOffset(cell);
      const bool maybe = !blk.leaf || (blk.cells[local >> 6] >> (local & 63) & 1);
      double v[8];
      if (!maybe) {
        // No corner inside: the cell is outside throughout.
      } else if (blk.leaf && (cell.x() & 7) < 7 && (cell.y() & 7) < 7 && (cell.z() & 7) < 7) {
        // All eight corners in this leaf node: read its buffer directly.
        const float* data = blk.leaf->buffer().data();
        constexpr size_t dx = 64, dy = 8, dz = 1;
        const size_t offs[8] = {0, dz, dy, dy + dz, dx, dx + dz, dx + dy, dx + dy + dz};
        for (int k = 0; k < 8; ++k) v[k] = g_->f(data[local + offs[k]]);
      } else {
        // Across block faces: corner k lies in the block of the faces (k & cross) it steps across,
        // so each block the eight fall in (two or four, usually) is looked up once, first at
        // k == (k & cross) as k increases; a leaf's corner is read from its buffer at the corner's
        // offset in it, a tile's is its value. (A neighbour lies across an 8-voxel boundary, in
        // another slot of the cache than the block's own: the lookups keep it.)
        const Coord top = blk.origin.offsetBy(blk.dim - 1);
        const int cross = (cell.x() >= top.x()) << 2 | (cell.y() >= top.y()) << 1 | int(cell.z() >= top.z());
        const float* data[8];
        double tile[8];
        // Corner k's offset within its leaf node, by axis (LeafT::coordToOffset of the corner).
        const int ox[2] = {(cell.x() & 7) << 6, ((cell.x() + 1) & 7) << 6};
        const int oy[2] = {(cell.y() & 7) << 3, ((cell.y() + 1) & 7) << 3};
        const int oz[2] = {cell.z() & 7, (cell.z() + 1) & 7};
        for (int k = 0; k < 8; ++k) {
          const int in = k & cross;
          if (in == k) {
            const GridBounds::Block& n = k == 0 ? blk : blocks.at(cell.offsetBy(k >> 2, (k >> 1) & 1, k & 1));
            data[k] = n.leaf ? n.leaf->buffer().data() : nullptr, tile[k] = n.tile;
          }
          v[k] = data[in] ? g_->f(data[in][ox[k >> 2] | oy[(k >> 1) & 1] | oz[k & 1]]) : tile[in];
        }
      }
      if (maybe && *std::max_element(v, v + 8) >= 0 && visit(z, std::min(ze, z1), cell, static_cast<const double*>(v))) return;
      if (std::isinf(ze)) return;
      z = ze;
      cell[axis] += dir_[axis];
      aim(axis);
      if (!blk.leaf || (cell[axis] & ~int(GridBounds::LeafT::DIM - 1)) != blk.origin[axis] || !(z < z1)) break;
    }
  }
}

}  // namespace barcast
