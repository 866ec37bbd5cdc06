#include "grid_bounds.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <oneapi/tbb/blocked_range.h>
#include <oneapi/tbb/parallel_for.h>

namespace barcast {

namespace {

using openvdb::Coord;
using openvdb::CoordBBox;
using RootT = openvdb::FloatTree::RootNodeType;
using TopT = RootT::ChildNodeType;
using MidT = TopT::ChildNodeType;

using Volume = unsigned __int128;
Volume volume(const CoordBBox& b) {
  return Volume(uint64_t(int64_t(b.max().x()) - b.min().x() + 1)) * uint64_t(int64_t(b.max().y()) - b.min().y() + 1) *
         uint64_t(int64_t(b.max().z()) - b.min().z() + 1);
}

CoordBBox intersection(CoordBBox a, const CoordBBox& b) {
  a.intersect(b);
  return a;
}

}  // namespace

struct GridBounds::Accumulator {
  bool sign_only;
  double lo = std::numeric_limits<double>::infinity(), hi = -std::numeric_limits<double>::infinity();
  int deepest = 0;
  void add(Interval r) { lo = std::min(lo, r.lo), hi = std::max(hi, r.hi); }
  bool done() const { return sign_only && lo < 0 && hi >= 0; }
};

template <int Level>
float GridBounds::tile_value(const Slots& s, size_t n) const {
  using NodeT = std::conditional_t<Level == 1, TopT, MidT>;
  return static_cast<const typename NodeT::UnionType*>(s.table)[n].getValue();
}

template <int Level>
void GridBounds::slot_range(const Slots& s, size_t n, float& lo, float& hi) const {
  const int32_t c = s.child[n];
  if (c < 0) {
    lo = hi = tile_value<Level>(s, n);
  } else if constexpr (Level == 1) {
    lo = mid_[size_t(c)].lo, hi = mid_[size_t(c)].hi;
  } else {
    lo = leaves_[size_t(c)].lo, hi = leaves_[size_t(c)].hi;
  }
}

template <int Level>
void GridBounds::node_range(Slots& s) const {
  s.lo = std::numeric_limits<float>::infinity(), s.hi = -s.lo;
  for (size_t n = 0; n < s.child.size(); ++n) {
    float lo, hi;
    slot_range<Level>(s, n, lo, hi);
    s.lo = std::min(s.lo, lo), s.hi = std::max(s.hi, hi);
  }
}

GridBounds::GridBounds(const openvdb::FloatGrid& grid, double scale, double offset) : scale_(scale), offset_(offset) {
  if (std::fabs(scale) != 1) throw std::invalid_argument("GridBounds: scale must be +1 or -1");
  const RootT& root = grid.tree().root();
  background_ = root.background();
  // Gather the nodes level by level (cheap: pointers), giving each its index in the level below.
  std::vector<const TopT*> tops;
  std::vector<const MidT*> mids;
  std::vector<const LeafT*> leaf_nodes;
  for (auto it = root.cbeginChildOn(); it; ++it) {
    RootEntry e;
    e.box = CoordBBox::createCube(it->origin(), TopT::DIM);
    e.child = int32_t(tops.size());
    root_.push_back(e);
    tops.push_back(&*it);
  }
  for (auto it = root.cbeginValueAll(); it; ++it) {
    RootEntry e;
    e.box = CoordBBox::createCube(it.getCoord(), TopT::DIM);
    e.lo = e.hi = *it;
    e.child = -1;
    root_.push_back(e);
  }
  top_.resize(tops.size());
  for (size_t t = 0; t < tops.size(); ++t) {
    Slots& s = top_[t];
    s.origin = tops[t]->origin();
    s.table = tops[t]->getTable();
    s.child.assign(TopT::NUM_VALUES, -1);
    for (auto it = tops[t]->cbeginChildOn(); it; ++it) {
      s.child[it.pos()] = int32_t(mids.size());
      mids.push_back(&*it);
    }
  }
  mid_.resize(mids.size());
  for (size_t m = 0; m < mids.size(); ++m) {
    Slots& s = mid_[m];
    s.origin = mids[m]->origin();
    s.table = mids[m]->getTable();
    s.child.assign(MidT::NUM_VALUES, -1);
    for (auto it = mids[m]->cbeginChildOn(); it; ++it) {
      s.child[it.pos()] = int32_t(leaf_nodes.size());
      leaf_nodes.push_back(&*it);
    }
  }
  // Bottom-up ranges, each level in parallel.
  leaves_.resize(leaf_nodes.size());
  tbb::parallel_for(tbb::blocked_range<size_t>(0, leaf_nodes.size()), [&](const tbb::blocked_range<size_t>& r) {
    openvdb::FloatGrid::ConstUnsafeAccessor acc(grid.tree());
    for (size_t i = r.begin(); i != r.end(); ++i) {
      const float* v = leaf_nodes[i]->buffer().data();
      auto [lo, hi] = std::minmax_element(v, v + LeafT::NUM_VALUES);
      LeafRange& l = leaves_[i];
      l.node = leaf_nodes[i], l.lo = *lo, l.hi = *hi;
      cell_masks(*leaf_nodes[i], acc, l);
    }
  });
  tbb::parallel_for(size_t(0), mids.size(), [&](size_t m) {
    node_range<2>(mid_[m]);
    closed_tiles(mid_[m]);
  });
  tbb::parallel_for(size_t(0), tops.size(), [&](size_t t) { node_range<1>(top_[t]); });
  for (RootEntry& e : root_) {
    if (e.child >= 0) e.lo = top_[size_t(e.child)].lo, e.hi = top_[size_t(e.child)].hi;
    extent_.expand(e.box);
  }
  // The box of every leaf and tile that reaches F >= 0 (walks through fog or towards a light stop at
  // its edge instead of crossing kilometres of empty root nodes).
  auto slots = [&](const Slots& n, int child_dim, int dim_log2, auto level) {
    for (size_t i = 0; i < n.child.size(); ++i) {
      if (n.child[i] >= 0 || f(tile_value<decltype(level)::value>(n, i)) < 0) continue;
      const Coord c(int(i >> (2 * dim_log2)), int((i >> dim_log2) & ((1u << dim_log2) - 1)), int(i & ((1u << dim_log2) - 1)));
      inside_extent_.expand(CoordBBox::createCube(n.origin.offsetBy(c.x() * child_dim, c.y() * child_dim, c.z() * child_dim), child_dim));
    }
  };
  for (const LeafRange& l : leaves_)
    if (f_range(l.lo, l.hi).hi >= 0) inside_extent_.expand(l.node->getNodeBoundingBox());
  for (const Slots& m : mid_) slots(m, LeafT::DIM, MidT::LOG2DIM, std::integral_constant<int, 2>{});
  for (const Slots& t : top_) slots(t, MidT::DIM, TopT::LOG2DIM, std::integral_constant<int, 1>{});
  for (const RootEntry& e : root_)
    if (e.child < 0 && f_range(e.lo, e.hi).hi >= 0) inside_extent_.expand(e.box);
}

void GridBounds::closed_tiles(Slots& s) const {
  constexpr int n = 1 << MidT::LOG2DIM;
  auto slot = [](int i, int j, int k) { return size_t(i) << (2 * MidT::LOG2DIM) | size_t(j) << MidT::LOG2DIM | size_t(k); };
  std::vector<bool> negative(s.child.size());
  for (size_t m = 0; m < s.child.size(); ++m) {
    float lo, hi;
    slot_range<2>(s, m, lo, hi);
    negative[m] = f_range(lo, hi).negative();
  }
  s.closed.assign((s.child.size() + 63) / 64, 0);
  for (int i = 0; i + 1 < n; ++i)
    for (int j = 0; j + 1 < n; ++j)
      for (int k = 0; k + 1 < n; ++k) {
        const size_t m = slot(i, j, k);
        if (s.child[m] >= 0) continue;
        bool all = true;
        for (int e = 0; e < 8 && all; ++e) all = negative[slot(i + (e >> 2), j + ((e >> 1) & 1), k + (e & 1))];
        if (all) s.closed[m >> 6] |= uint64_t(1) << (m & 63);
      }
}

void GridBounds::cell_masks(const LeafT& leaf, openvdb::FloatGrid::ConstUnsafeAccessor& acc, LeafRange& l) const {
  // Which of the 9^3 voxels the leaf's cells read (its own and one layer of neighbours) are inside,
  // as one 9-bit row along z per (x, y); a cell's corners are two neighbouring bits of four rows.
  // The leaf's own rows are its inside mask too, and its own negative values give `below`.
  constexpr int N = LeafT::DIM + 1;
  uint32_t in[N][N];
  const float* v = leaf.buffer().data();
  const Coord o = leaf.origin();
  l.below = -std::numeric_limits<double>::infinity();
  std::fill(l.inside, l.inside + LeafT::DIM, uint64_t(0));
  for (int x = 0; x < N; ++x)
    for (int y = 0; y < N; ++y) {
      uint32_t row = 0;
      const bool own = x < int(LeafT::DIM) && y < int(LeafT::DIM);
      for (int z = 0; z < N; ++z) {
        const bool own_voxel = own && z < int(LeafT::DIM);
        const double value = f(own_voxel ? v[(x << 6) | (y << 3) | z] : acc.getValue(o.offsetBy(x, y, z)));
        row |= uint32_t(value >= 0) << z;
        if (own_voxel && value < 0) l.below = std::max(l.below, value);
      }
      if (own) l.inside[x] |= uint64_t(row & 0xff) << (y << 3);
      in[x][y] = row | row >> 1;  // bit z: voxel z or z + 1 inside
    }
  l.any_cell = false;
  for (int x = 0; x < int(LeafT::DIM); ++x) {
    l.cells[x] = 0;
    for (int y = 0; y < int(LeafT::DIM); ++y) {
      const uint32_t any = (in[x][y] | in[x][y + 1] | in[x + 1][y] | in[x + 1][y + 1]) & 0xff;
      l.cells[x] |= uint64_t(any) << (y << 3);
    }
    l.any_cell |= l.cells[x] != 0;
  }
}

Interval GridBounds::f_range(float lo, float hi) const {
  double a = f(lo), b = f(hi);
  if (a > b) std::swap(a, b);
  return {round_down(a), round_up(b)};
}

bool GridBounds::straddles(float lo, float hi) const {
  Interval r = f_range(lo, hi);
  return r.lo < 0 && r.hi >= 0;
}

Interval GridBounds::range(const CoordBBox& box, bool sign_only, Query* q) const {
  Accumulator acc{sign_only};
  // Index boxes of far frustum pieces can exceed the coordinate range; beyond it is background.
  constexpr int kLimit = 1 << 30;
  CoordBBox b = intersection(box, CoordBBox(Coord(-kLimit), Coord(kLimit)));
  bool clipped = b != box;
  if (b.empty()) {
    acc.add(Interval(background()));
  } else {
    Volume covered = 0;
    for (const RootEntry& e : root_) {
      CoordBBox c = intersection(b, e.box);
      if (c.empty()) continue;
      covered += volume(c);
      if (e.child < 0 || !straddles(e.lo, e.hi) || c == e.box) {
        acc.add(f_range(e.lo, e.hi));
      } else {
        descend<1>(top_[size_t(e.child)], c, acc);
      }
      if (acc.done()) break;
    }
    if (!acc.done() && (clipped || covered < volume(b))) acc.add(Interval(background()));
  }
  if (q) q->deepest = std::max(q->deepest, acc.deepest);
  return {acc.lo, acc.hi};
}

template <int Level>
void GridBounds::descend(const Slots& node, const CoordBBox& box, Accumulator& acc) const {
  using NodeT = std::conditional_t<Level == 1, TopT, MidT>;
  constexpr int kChildLog2 = NodeT::ChildNodeType::TOTAL, kLog2 = NodeT::LOG2DIM;
  acc.deepest = std::max(acc.deepest, Level);
  const Coord a = (box.min() - node.origin) >> kChildLog2, b = (box.max() - node.origin) >> kChildLog2;
  for (int x = a.x(); x <= b.x(); ++x)
    for (int y = a.y(); y <= b.y(); ++y)
      for (int z = a.z(); z <= b.z(); ++z) {
        const size_t n = (size_t(x) << (2 * kLog2)) | (size_t(y) << kLog2) | size_t(z);
        float lo, hi;
        slot_range<Level>(node, n, lo, hi);
        const int32_t child = node.child[n];
        const CoordBBox slot = CoordBBox::createCube(node.origin + (Coord(x, y, z) << kChildLog2), 1 << kChildLog2);
        if (child < 0 || !straddles(lo, hi) || box.isInside(slot)) {
          acc.add(f_range(lo, hi));
        } else if constexpr (Level == 1) {
          descend<2>(mid_[size_t(child)], intersection(box, slot), acc);
        } else {
          leaf(leaves_[size_t(child)], intersection(box, slot), acc);
        }
        if (acc.done()) return;
      }
}

void GridBounds::leaf(const LeafRange& l, const CoordBBox& box, Accumulator& acc) const {
  acc.deepest = 3;
  if (acc.sign_only) {
    // Only the signs in the box: its voxels' bits in the inside mask, a 64-bit (y, z) pattern per x.
    // F's sign is exact (F = +-value + offset is one rounding), so all inside is [0, max], all
    // outside [min, the largest negative F], each of the exact range's class.
    const Coord a = box.min() & (LeafT::DIM - 1), b = box.max() & (LeafT::DIM - 1);
    const uint64_t zbits = ((uint64_t(2) << (b.z() - a.z())) - 1) << a.z();
    uint64_t yz = 0;
    for (int y = a.y(); y <= b.y(); ++y) yz |= zbits << (y << 3);
    bool in = false, out = false;
    for (int x = a.x(); x <= b.x(); ++x) {
      const uint64_t w = l.inside[x] & yz;
      in |= w != 0, out |= w != yz;
    }
    const Interval r = f_range(l.lo, l.hi);
    acc.add(in && out ? r : in ? Interval{0.0, r.hi} : Interval{r.lo, l.below});
    return;
  }
  const float* v = l.node->buffer().data();
  float lo = std::numeric_limits<float>::infinity(), hi = -lo;
  for (int x = box.min().x(); x <= box.max().x(); ++x)
    for (int y = box.min().y(); y <= box.max().y(); ++y) {
      const size_t row = (size_t(x & 7) << 6) | (size_t(y & 7) << 3);
      for (int z = box.min().z(); z <= box.max().z(); ++z) {
        const float s = v[row | size_t(z & 7)];
        lo = std::min(lo, s), hi = std::max(hi, s);
      }
    }
  acc.add(f_range(lo, hi));
}

GridBounds::Block GridBounds::block_at(const Coord& c, int32_t* mid_hint) const {
  if (mid_hint && *mid_hint >= 0) {
    const Slots& mid = mid_[size_t(*mid_hint)];
    constexpr int dim = MidT::DIM;
    if (mid.origin == Coord(c.x() & ~(dim - 1), c.y() & ~(dim - 1), c.z() & ~(dim - 1))) return mid_block(mid, c);
  }
  for (const RootEntry& e : root_) {
    if (!e.box.isInside(c)) continue;
    if (e.child < 0) return {e.box.min(), TopT::DIM, f_range(e.lo, e.hi), nullptr, f(e.lo), nullptr, false};
    const Slots& top = top_[size_t(e.child)];
    // A node whose values are all equal (a dense medium's inside, a level set's far field) is one
    // constant block however it is stored, so walks cross it in one step.
    if (top.lo == top.hi) return {top.origin, TopT::DIM, f_range(top.lo, top.hi), nullptr, f(top.lo), nullptr, false};
    const size_t n = TopT::coordToOffset(c);
    const int32_t mc = top.child[n];
    if (mc < 0) {
      constexpr int dim = MidT::DIM;
      const float v = tile_value<1>(top, n);
      return {Coord(c.x() & ~(dim - 1), c.y() & ~(dim - 1), c.z() & ~(dim - 1)), dim, f_range(v, v), nullptr, f(v), nullptr, false};
    }
    if (mid_hint) *mid_hint = mc;
    return mid_block(mid_[size_t(mc)], c);
  }
  constexpr int dim = TopT::DIM;
  return {Coord(c.x() & ~(dim - 1), c.y() & ~(dim - 1), c.z() & ~(dim - 1)), dim, Interval(background()), nullptr, background(), nullptr, false};
}

GridBounds::Block GridBounds::mid_block(const Slots& mid, const Coord& c) const {
  if (mid.lo == mid.hi) return {mid.origin, MidT::DIM, f_range(mid.lo, mid.hi), nullptr, f(mid.lo), nullptr, false};
  const size_t k = MidT::coordToOffset(c);
  const int32_t lc = mid.child[k];
  constexpr int dim = LeafT::DIM;
  const Coord origin(c.x() & ~(dim - 1), c.y() & ~(dim - 1), c.z() & ~(dim - 1));
  if (lc < 0) {
    const float v = tile_value<2>(mid, k);
    return {origin, dim, f_range(v, v), nullptr, f(v), nullptr, false, bool(mid.closed[k >> 6] >> (k & 63) & 1)};
  }
  const LeafRange& l = leaves_[size_t(lc)];
  if (l.lo == l.hi) return {origin, dim, f_range(l.lo, l.hi), nullptr, f(l.lo), nullptr, false};
  return {origin, dim, f_range(l.lo, l.hi), l.node, 0.0, l.cells, l.any_cell};
}

size_t GridBounds::memory_bytes() const {
  size_t bytes = sizeof(*this) + root_.capacity() * sizeof(RootEntry) + leaves_.capacity() * sizeof(LeafRange);
  for (const auto* level : {&top_, &mid_})
    for (const Slots& s : *level)
      bytes += sizeof(Slots) + s.child.capacity() * sizeof(int32_t) + s.closed.capacity() * sizeof(uint64_t);
  return bytes;
}

}  // namespace barcast
