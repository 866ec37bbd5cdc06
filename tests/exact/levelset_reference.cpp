// Reference first hits on the trilinear interpolant of an OpenVDB float grid; see the header.
#include "levelset_reference.h"

#include <openvdb/tree/ValueAccessor.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace barcast::reference {

namespace {

using openvdb::Coord;
using openvdb::Vec3d;

constexpr double kInf = std::numeric_limits<double>::infinity();

/// The 8 corner values of a cell, v[dx][dy][dz], as doubles (exact conversions of the floats).
template <class Accessor>
void corner_values(Accessor& acc, const Coord& c, double (&v)[2][2][2]) {
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz)
        v[dx][dy][dz] = acc.getValue(Coord(c.x() + dx, c.y() + dy, c.z() + dz));
}

/// Monomial coefficients of the trilinear function of a cell in local coordinates:
/// f = k[0] + k[1] x + k[2] y + k[3] z + k[4] xy + k[5] xz + k[6] yz + k[7] xyz.
struct Trilinear {
  double k[8];
  explicit Trilinear(const double (&v)[2][2][2]) {
    const double v000 = v[0][0][0], v100 = v[1][0][0], v010 = v[0][1][0], v001 = v[0][0][1];
    const double v110 = v[1][1][0], v101 = v[1][0][1], v011 = v[0][1][1], v111 = v[1][1][1];
    k[0] = v000;
    k[1] = v100 - v000;
    k[2] = v010 - v000;
    k[3] = v001 - v000;
    k[4] = (v110 - v100) - (v010 - v000);
    k[5] = (v101 - v100) - (v001 - v000);
    k[6] = (v011 - v010) - (v001 - v000);
    k[7] = ((v111 - v110) - (v101 - v100)) - ((v011 - v010) - (v001 - v000));
  }
};

/// Trilinear interpolation as BoxSampler orders it (z, then y, then x), in double.
double lerp_cell(const double (&v)[2][2][2], const Vec3d& uvw) {
  auto lerp = [](double a, double b, double w) { return a + (b - a) * w; };
  return lerp(lerp(lerp(v[0][0][0], v[0][0][1], uvw[2]), lerp(v[0][1][0], v[0][1][1], uvw[2]), uvw[1]),
              lerp(lerp(v[1][0][0], v[1][0][1], uvw[2]), lerp(v[1][1][0], v[1][1][1], uvw[2]), uvw[1]),
              uvw[0]);
}

Coord floor_coord(const Vec3d& p) {
  return Coord(static_cast<int32_t>(std::floor(p[0])), static_cast<int32_t>(std::floor(p[1])),
               static_cast<int32_t>(std::floor(p[2])));
}

/// World-space gradient of the trilinear interpolant of cell floor(p) at the index point p.
template <class Accessor>
glm::dvec3 world_gradient(const openvdb::math::MapBase& map, Accessor& acc, const glm::dvec3& world) {
  const Vec3d p = map.applyInverseMap(Vec3d(world.x, world.y, world.z));
  const Coord c = floor_coord(p);
  double v[2][2][2];
  corner_values(acc, c, v);
  const Trilinear f(v);
  const double x = p[0] - c.x(), y = p[1] - c.y(), z = p[2] - c.z();
  const Vec3d gi(f.k[1] + f.k[4] * y + f.k[5] * z + f.k[7] * y * z,
                 f.k[2] + f.k[4] * x + f.k[6] * z + f.k[7] * x * z,
                 f.k[3] + f.k[5] * x + f.k[6] * y + f.k[7] * x * y);
  const Vec3d gw = map.applyIJT(gi);  // index-space gradient to world space: J^-T
  return {gw[0], gw[1], gw[2]};
}

/// Grid traversal of the ray o + t d over cells of edge `size` (index space), clamped to the cell
/// range [lo, hi]. Steps one axis at a time, so no cell the ray passes through is skipped.
struct Dda {
  int idx[3], step[3], lo[3], hi[3];
  double next[3];
  double o[3], inv_d[3], size;

  void init(const Vec3d& origin, const Vec3d& dir, double t, double cell_size, const Coord& lo_c,
            const Coord& hi_c) {
    size = cell_size;
    for (int a = 0; a < 3; ++a) {
      o[a] = origin[a];
      inv_d[a] = dir[a] != 0 ? 1 / dir[a] : 0;
      lo[a] = lo_c[a];
      hi[a] = hi_c[a];
      const double p = o[a] + t * dir[a];
      const double f = std::floor(p / size);
      idx[a] = f < lo[a] ? lo[a] : (f > hi[a] ? hi[a] : static_cast<int>(f));
      step[a] = dir[a] > 0 ? 1 : (dir[a] < 0 ? -1 : 0);
      update(a);
    }
  }
  void update(int a) {
    if (step[a] > 0)
      next[a] = ((idx[a] + 1) * size - o[a]) * inv_d[a];
    else if (step[a] < 0)
      next[a] = (idx[a] * size - o[a]) * inv_d[a];
    else
      next[a] = kInf;
  }
  double exit() const { return std::min(next[0], std::min(next[1], next[2])); }
  /// Steps to the next cell; false once it leaves [lo, hi] (or the ray never leaves the cell).
  bool advance() {
    int a = 0;
    if (next[1] < next[a]) a = 1;
    if (next[2] < next[a]) a = 2;
    if (step[a] == 0) return false;
    idx[a] += step[a];
    if (idx[a] < lo[a] || idx[a] > hi[a]) return false;
    update(a);
    return true;
  }
};

}  // namespace

// ------------------------------------------------------------------ preparation ---

LevelSetReference::LevelSetReference(const openvdb::FloatGrid& grid)
    : grid_(grid), map_(grid.transform().baseMap()), background_(grid.background()) {
  if (!map_ || !map_->isLinear())
    throw std::invalid_argument("barcast::reference: only grids with an affine transform are supported");
  using TreeT = openvdb::FloatTree;
  const TreeT& tree = grid.tree();
  const float bg = grid.background();

  // Index box of every node that can hold a non-background value: all leaves, and tiles whose value
  // differs from the background.
  openvdb::CoordBBox nodes;  // starts empty
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) nodes.expand(leaf->getNodeBoundingBox());
  std::vector<std::pair<openvdb::CoordBBox, float>> tiles;
  {
    auto it = tree.cbeginValueAll();
    it.setMaxDepth(TreeT::DEPTH - 2);  // tiles only, no leaf voxels
    for (; it; ++it) {
      if (it.isVoxelValue()) continue;
      const float v = *it;
      if (v == bg) continue;
      openvdb::CoordBBox b;
      it.getBoundingBox(b);
      nodes.expand(b);
      tiles.emplace_back(b, v);
    }
  }
  empty_ = nodes.empty();
  block_ = 8;
  block_shift_ = 3;
  if (empty_) {
    bounds_ = openvdb::BBoxd(Vec3d(0), Vec3d(0));
    cell_min_ = cell_max_ = block_min_ = Coord(0);
    block_dims_ = Coord(0);
    return;
  }
  // Outside the nodes' box [min, max] every voxel is the background; the cells with a corner in it
  // have lower corners in [min - 1, max]. Padding by 2 voxels (cells [min - 2, max + 1], the
  // continuous box [min - 2, max + 2]) adds a layer of all-background cells on every side.
  cell_min_ = nodes.min().offsetBy(-2);
  cell_max_ = nodes.max().offsetBy(1);
  bounds_ = openvdb::BBoxd(Vec3d(cell_min_.x(), cell_min_.y(), cell_min_.z()),
                           Vec3d(cell_max_.x() + 1.0, cell_max_.y() + 1.0, cell_max_.z() + 1.0));

  auto dims_for = [&](int shift) {
    const Coord lo(cell_min_.x() >> shift, cell_min_.y() >> shift, cell_min_.z() >> shift);
    const Coord hi(cell_max_.x() >> shift, cell_max_.y() >> shift, cell_max_.z() >> shift);
    return std::pair{lo, hi - lo + Coord(1)};
  };
  constexpr uint64_t kMaxBlocks = uint64_t(1) << 21;  // 8 MB of bounds, 64 MB while preparing
  for (;;) {
    const auto [lo, dims] = dims_for(block_shift_);
    if (uint64_t(dims.x()) * uint64_t(dims.y()) * uint64_t(dims.z()) <= kMaxBlocks || block_shift_ >= 30) {
      block_min_ = lo;
      block_dims_ = dims;
      break;
    }
    ++block_shift_;
  }
  block_ = 1 << block_shift_;

  // The bound of block B is the min over the voxels its cells' corners reach: [S B, S B + S]^3, the
  // block itself and the first voxel layer of its +x/+y/+z neighbours. So for every block keep 8
  // partial mins, part[m] over its voxels whose block-local coordinate is 0 on the axes in the bit
  // mask m (m = 0: the whole block, m = 7: its first voxel), and combine
  // bound(B) = min over m of part[m](B + m). Voxels in no leaf or tile are the background, which
  // starts every part (conservative where a block is fully covered).
  const size_t nx = size_t(block_dims_.x()), ny = size_t(block_dims_.y()), nz = size_t(block_dims_.z());
  auto index = [&](size_t i, size_t j, size_t k) { return (i * ny + j) * nz + k; };
  using Parts = std::array<float, 8>;
  Parts all_bg;
  all_bg.fill(bg);
  std::vector<Parts> part(nx * ny * nz, all_bg);
  auto block_of = [&](const Coord& xyz) {
    return Coord(xyz.x() >> block_shift_, xyz.y() >> block_shift_, xyz.z() >> block_shift_);
  };
  auto slot = [&](const Coord& b) -> Parts& {
    const Coord r = b - block_min_;
    return part[index(size_t(r.x()), size_t(r.y()), size_t(r.z()))];
  };

  // Leaves: their own 8 partial mins in parallel, merged in leaf order.
  std::vector<const TreeT::LeafNodeType*> leaves;
  leaves.reserve(tree.leafCount());
  for (auto leaf = tree.cbeginLeaf(); leaf; ++leaf) leaves.push_back(leaf.getLeaf());
  std::vector<Parts> leaf_parts(leaves.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, leaves.size()), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t n = r.begin(); n != r.end(); ++n) {
      Parts p;
      p.fill(std::numeric_limits<float>::infinity());
      const float* data = leaves[n]->buffer().data();
      for (int x = 0; x < 8; ++x)
        for (int y = 0; y < 8; ++y)
          for (int z = 0; z < 8; ++z) {
            const float v = data[(x << 6) | (y << 3) | z];
            const int zero = (x == 0 ? 1 : 0) | (y == 0 ? 2 : 0) | (z == 0 ? 4 : 0);
            for (int m = 0; m < 8; ++m)
              if ((m & zero) == m) p[size_t(m)] = std::min(p[size_t(m)], v);
          }
      leaf_parts[n] = p;
    }
  });
  for (size_t n = 0; n < leaves.size(); ++n) {
    const Coord o = leaves[n]->origin();
    const Coord b = block_of(o);
    const Coord bo(b.x() << block_shift_, b.y() << block_shift_, b.z() << block_shift_);
    const int at_low = (o.x() == bo.x() ? 1 : 0) | (o.y() == bo.y() ? 2 : 0) | (o.z() == bo.z() ? 4 : 0);
    Parts& dst = slot(b);
    for (int m = 0; m < 8; ++m)
      if ((m & at_low) == m) dst[size_t(m)] = std::min(dst[size_t(m)], leaf_parts[n][size_t(m)]);
  }
  // Tiles: every block they overlap, on the parts whose layers they contain.
  const Coord block_max = block_min_ + block_dims_ - Coord(1);
  for (const auto& [box, v] : tiles) {
    Coord lo = block_of(box.min()), hi = block_of(box.max());
    lo.maxComponent(block_min_);
    hi.minComponent(block_max);
    for (int i = lo.x(); i <= hi.x(); ++i)
      for (int j = lo.y(); j <= hi.y(); ++j)
        for (int k = lo.z(); k <= hi.z(); ++k) {
          const Coord b(i, j, k);
          const Coord bo(i << block_shift_, j << block_shift_, k << block_shift_);
          const int at_low = (box.min().x() <= bo.x() ? 1 : 0) | (box.min().y() <= bo.y() ? 2 : 0) |
                             (box.min().z() <= bo.z() ? 4 : 0);
          Parts& dst = slot(b);
          for (int m = 0; m < 8; ++m)
            if ((m & at_low) == m) dst[size_t(m)] = std::min(dst[size_t(m)], v);
        }
  }
  block_bound_.assign(part.size(), bg);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, nx), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i)
      for (size_t j = 0; j < ny; ++j)
        for (size_t k = 0; k < nz; ++k) {
          float m = bg;
          for (size_t mask = 0; mask < 8; ++mask) {
            const size_t di = mask & 1, dj = (mask >> 1) & 1, dk = (mask >> 2) & 1;
            if (i + di < nx && j + dj < ny && k + dk < nz) m = std::min(m, part[index(i + di, j + dj, k + dk)][mask]);
          }
          block_bound_[index(i, j, k)] = m;
        }
  });
}

float LevelSetReference::block_lower_bound(const Coord& b) const {
  const Coord r = b - block_min_;
  if (r.x() < 0 || r.y() < 0 || r.z() < 0 || r.x() >= block_dims_.x() || r.y() >= block_dims_.y() ||
      r.z() >= block_dims_.z())
    return float(background_);
  return block_bound_[(size_t(r.x()) * size_t(block_dims_.y()) + size_t(r.y())) * size_t(block_dims_.z()) +
                      size_t(r.z())];
}

// ---------------------------------------------------------------------- queries ---

double LevelSetReference::value_at(const glm::dvec3& world) const {
  const Vec3d p = map_->applyInverseMap(Vec3d(world.x, world.y, world.z));
  const Coord c = floor_coord(p);
  auto acc = grid_.getConstUnsafeAccessor();
  double v[2][2][2];
  corner_values(acc, c, v);
  return lerp_cell(v, p - Vec3d(c.x(), c.y(), c.z()));
}

glm::dvec3 LevelSetReference::gradient_at(const glm::dvec3& world) const {
  auto acc = grid_.getConstUnsafeAccessor();
  return world_gradient(*map_, acc, world);
}

/// One query: the index-space ray and the accessor.
struct LevelSetReference::Walk {
  const LevelSetReference& ref;
  openvdb::FloatGrid::ConstUnsafeAccessor acc;
  Vec3d o, d;
  double iso;

  // The corner values of the last cell visited: a step to a face neighbour re-reads only 4.
  double v[2][2][2] = {};
  Coord last{0};
  bool have_last = false;

  void fetch(const Coord& c) {
    int axis = -1, moved = 0;
    int64_t step = 0;
    if (have_last)
      for (int a = 0; a < 3; ++a)
        if (c[a] != last[a]) {
          axis = a;
          step = int64_t(c[a]) - int64_t(last[a]);
          ++moved;
        }
    have_last = true;
    last = c;
    // All 8 corners in one leaf: read its buffer directly (one tree lookup per cell).
    const float* data = nullptr;
    int base = 0;
    if ((c.x() & 7) != 7 && (c.y() & 7) != 7 && (c.z() & 7) != 7) {
      if (const auto* leaf = acc.probeConstLeaf(c)) {
        data = leaf->buffer().data();
        base = ((c.x() & 7) << 6) | ((c.y() & 7) << 3) | (c.z() & 7);
      }
    }
    auto read = [&](int dx, int dy, int dz) -> double {
      if (data) return data[base + (dx << 6) + (dy << 3) + dz];
      return acc.getValue(Coord(c.x() + dx, c.y() + dy, c.z() + dz));
    };
    if (data || moved != 1 || (step != 1 && step != -1)) {
      for (int dx = 0; dx < 2; ++dx)
        for (int dy = 0; dy < 2; ++dy)
          for (int dz = 0; dz < 2; ++dz) v[dx][dy][dz] = read(dx, dy, dz);
      return;
    }
    // A step to a face neighbour: keep the shared face, read the new one (along +axis the old far
    // face becomes the near face).
    const int keep_from = step > 0 ? 1 : 0, keep_to = 1 - keep_from;
    const int o1 = (axis + 1) % 3, o2 = (axis + 2) % 3;
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        int src[3], dst[3];
        src[axis] = keep_from;
        dst[axis] = keep_to;
        src[o1] = dst[o1] = i;
        src[o2] = dst[o2] = j;
        v[dst[0]][dst[1]][dst[2]] = v[src[0]][src[1]][src[2]];
        v[src[0]][src[1]][src[2]] = read(src[0], src[1], src[2]);
      }
  }

  /// The first crossing of the ray's segment [ta, tb] through cell c, if any.
  bool cell(const Coord& c, double ta, double tb, double& hit) {
    fetch(c);
    double lo = v[0][0][0];
    for (int n = 1; n < 8; ++n) lo = std::min(lo, (&v[0][0][0])[n]);
    if (lo > iso) return false;  // the interpolant is a convex combination of the corners

    // The ray in local coordinates, u(s) = u0 + s d with s = t - ta, and the cubic f(u(s)).
    const Trilinear f(v);
    const double x0 = (o[0] - c.x()) + ta * d[0], y0 = (o[1] - c.y()) + ta * d[1],
                 z0 = (o[2] - c.z()) + ta * d[2];
    const double dx = d[0], dy = d[1], dz = d[2];
    // Products of the linear factors: XY, XZ, YZ (quadratics) and XYZ (cubic), ascending powers.
    const double xy[3] = {x0 * y0, x0 * dy + dx * y0, dx * dy};
    const double xz[3] = {x0 * z0, x0 * dz + dx * z0, dx * dz};
    const double yz[3] = {y0 * z0, y0 * dz + dy * z0, dy * dz};
    const double xyz[4] = {xy[0] * z0, xy[0] * dz + xy[1] * z0, xy[1] * dz + xy[2] * z0, xy[2] * dz};
    const double* k = f.k;
    const double c0 = k[0] + k[1] * x0 + k[2] * y0 + k[3] * z0 + k[4] * xy[0] + k[5] * xz[0] + k[6] * yz[0] +
                      k[7] * xyz[0];
    const double c1 =
        k[1] * dx + k[2] * dy + k[3] * dz + k[4] * xy[1] + k[5] * xz[1] + k[6] * yz[1] + k[7] * xyz[1];
    const double c2 = k[4] * xy[2] + k[5] * xz[2] + k[6] * yz[2] + k[7] * xyz[2];
    const double c3 = k[7] * xyz[3];
    auto eval = [&](double s) { return ((c3 * s + c2) * s + c1) * s + c0; };

    if (c0 <= iso) {  // already inside at the start of the segment (the previous cell ended at iso)
      hit = ta;
      return true;
    }
    const double len = tb - ta;
    if (!(len > 0)) return false;

    // Split [0, len] at the roots of f' = 3 c3 s^2 + 2 c2 s + c1 so every piece is monotonic.
    double ends[3];
    int n = 0;
    {
      const double qa = 3 * c3, qb = 2 * c2, qc = c1;
      double r[2];
      int nr = 0;
      if (qa == 0) {
        if (qb != 0) r[nr++] = -qc / qb;
      } else {
        const double disc = qb * qb - 4 * qa * qc;
        if (disc >= 0) {
          const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));
          r[nr++] = q / qa;
          if (q != 0) r[nr++] = qc / q;
        }
      }
      if (nr == 2 && r[1] < r[0]) std::swap(r[0], r[1]);
      for (int m = 0; m < nr; ++m)
        if (r[m] > 0 && r[m] < len) ends[n++] = r[m];
      ends[n++] = len;
    }
    double a = 0;
    for (int m = 0; m < n; ++m) {
      const double b = ends[m];
      if (eval(b) <= iso) {
        // f(ta + a) > iso >= f(ta + b): bisect in t down to adjacent doubles.
        double tlo = ta + a, thi = ta + b;
        for (;;) {
          const double tm = tlo + 0.5 * (thi - tlo);
          if (!(tm > tlo && tm < thi)) break;
          if (eval(tm - ta) <= iso)
            thi = tm;
          else
            tlo = tm;
        }
        hit = thi;
        return true;
      }
      a = b;
    }
    return false;
  }

  double run(double t0, double t1) {
    const int shift = ref.block_shift_;
    const Coord blo(ref.cell_min_.x() >> shift, ref.cell_min_.y() >> shift, ref.cell_min_.z() >> shift);
    const Coord bhi(ref.cell_max_.x() >> shift, ref.cell_max_.y() >> shift, ref.cell_max_.z() >> shift);
    Dda blocks;
    blocks.init(o, d, t0, double(ref.block_), blo, bhi);
    double ta = t0;
    for (;;) {
      const double tb = std::max(ta, std::min(blocks.exit(), t1));
      const Coord b(blocks.idx[0], blocks.idx[1], blocks.idx[2]);
      if (double(ref.block_lower_bound(b)) <= iso) {
        const Coord first(b.x() << shift, b.y() << shift, b.z() << shift);
        Coord lo = first, hi = first + Coord(ref.block_ - 1);
        lo.maxComponent(ref.cell_min_);
        hi.minComponent(ref.cell_max_);
        Dda cells;
        cells.init(o, d, ta, 1.0, lo, hi);
        double ca = ta;
        for (;;) {
          const double cb = std::max(ca, std::min(cells.exit(), tb));
          double hit;
          if (cell(Coord(cells.idx[0], cells.idx[1], cells.idx[2]), ca, cb, hit)) return hit;
          if (cb >= tb || !cells.advance()) break;
          ca = cb;
        }
      }
      if (tb >= t1 || !blocks.advance()) break;
      ta = tb;
    }
    return kInf;
  }
};

double LevelSetReference::first_crossing(const Ray& ray, double isovalue, double t_min, double t_max) const {
  const glm::dvec3& wo = ray.origin;
  const glm::dvec3& wd = ray.direction;
  if (!std::isfinite(wo.x) || !std::isfinite(wo.y) || !std::isfinite(wo.z) || !std::isfinite(wd.x) ||
      !std::isfinite(wd.y) || !std::isfinite(wd.z) || !std::isfinite(t_min) || std::isnan(t_max) ||
      std::isnan(isovalue))
    throw std::invalid_argument("barcast::reference::first_crossing: non-finite ray, t_min or isovalue");
  if (t_min > t_max) return kInf;

  Walk w{*this, grid_.getConstUnsafeAccessor(), map_->applyInverseMap(Vec3d(wo.x, wo.y, wo.z)),
         map_->applyInverseJacobian(Vec3d(wd.x, wd.y, wd.z)), isovalue};

  // The start point: inside means a hit at t_min.
  {
    const Vec3d p = w.o + t_min * w.d;
    const Coord c = floor_coord(p);
    double v[2][2][2];
    corner_values(w.acc, c, v);
    if (lerp_cell(v, p - Vec3d(c.x(), c.y(), c.z())) <= isovalue) return t_min;
  }
  if (empty_) return kInf;  // background everywhere, and it is > iso at the start

  // Clip to the padded box; outside it the interpolant is the background, > iso (it was at the
  // start if the start is outside, and the box's border cells are all background otherwise, so a
  // background <= iso is found inside the box on the way out).
  double t0 = t_min, t1 = t_max;
  for (int a = 0; a < 3; ++a) {
    const double lo = bounds_.min()[a], hi = bounds_.max()[a];
    if (w.d[a] == 0) {
      if (w.o[a] < lo || w.o[a] > hi) return kInf;
      continue;
    }
    double ta = (lo - w.o[a]) / w.d[a], tb = (hi - w.o[a]) / w.d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t0 <= t1)) return kInf;
  return w.run(t0, t1);
}

// -------------------------------------------------------------- free functions ---

double first_crossing(const openvdb::FloatGrid& grid, const Ray& ray, double isovalue, double t_min,
                      double t_max) {
  return LevelSetReference(grid).first_crossing(ray, isovalue, t_min, t_max);
}

glm::dvec3 gradient_at(const openvdb::FloatGrid& grid, const glm::dvec3& world) {
  // A point query needs no preparation (LevelSetReference's constructor visits every leaf).
  if (!grid.transform().isLinear())
    throw std::invalid_argument("barcast::reference: only grids with an affine transform are supported");
  auto acc = grid.getConstUnsafeAccessor();
  return world_gradient(*grid.transform().baseMap(), acc, world);
}

std::vector<double> first_crossings(const openvdb::FloatGrid& grid, const std::vector<Ray>& rays,
                                    double isovalue) {
  const LevelSetReference ref(grid);
  std::vector<double> out(rays.size(), kInf);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), 256), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t i = r.begin(); i != r.end(); ++i) out[i] = ref.first_crossing(rays[i], isovalue);
  });
  return out;
}

DepthErrors depth_errors(const std::vector<double>& method, const std::vector<double>& reference, double unit) {
  if (method.size() != reference.size())
    throw std::invalid_argument("barcast::reference::depth_errors: vectors of different sizes");
  if (!(unit > 0)) throw std::invalid_argument("barcast::reference::depth_errors: unit must be positive");
  DepthErrors e;
  std::vector<double> err;
  err.reserve(method.size());
  for (size_t i = 0; i < method.size(); ++i) {
    const bool mh = std::isfinite(method[i]), rh = std::isfinite(reference[i]);
    if (mh && rh)
      err.push_back(std::abs(method[i] - reference[i]) / unit);
    else if (rh)
      ++e.missed;
    else if (mh)
      ++e.extra;
  }
  e.compared = err.size();
  if (err.empty()) return e;
  double sum = 0;
  for (double x : err) {
    sum += x;
    e.max = std::max(e.max, x);
  }
  e.mean = sum / double(err.size());
  // Nearest rank: the smallest error with at least 99% of the errors <= it.
  const size_t rank = (99 * err.size() + 99) / 100;  // ceil(0.99 n), >= 1
  const size_t k = std::min(err.size(), rank) - 1;
  std::nth_element(err.begin(), err.begin() + std::ptrdiff_t(k), err.end());
  e.p99 = err[k];
  return e;
}

}  // namespace barcast::reference
