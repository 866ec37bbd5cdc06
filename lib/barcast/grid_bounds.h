#pragma once
/// Value bounds of a float grid per node of its VDB tree, for the bar test of object-arrays.
///
/// OpenVDB nodes store no value ranges, so they are computed once per grid, bottom-up and in
/// parallel: every leaf's 512 values (active or not: the trilinear interpolant reads them all), then
/// every internal node's children and tiles, then the root's, with the background standing for
/// everything no root entry covers. A query over a box of voxels descends only into the nodes the box
/// cuts partly and whose range does not already decide the sign, so a bar over empty or constant
/// space is answered at the highest node that covers it.
///
/// Ranges are of the object's function F = scale * value + offset (a level set is F = iso - phi).
#include <cstdint>
#include <vector>

#include <openvdb/openvdb.h>

#include "interval.h"

namespace barcast {

class GridBounds {
 public:
  using TreeT = openvdb::FloatTree;
  using LeafT = TreeT::LeafNodeType;

  GridBounds() = default;
  /// F = scale * value + offset, with scale +1 or -1: F is then one rounding from its exact value,
  /// so its computed sign is the exact one (the sign-only queries rely on it).
  GridBounds(const openvdb::FloatGrid& grid, double scale, double offset);
  GridBounds(const GridBounds&) = delete;
  GridBounds& operator=(const GridBounds&) = delete;
  GridBounds(GridBounds&&) = default;
  GridBounds& operator=(GridBounds&&) = default;

  /// How deep a query went: 0 root (or background), 1 and 2 internal nodes, 3 leaf nodes.
  struct Query {
    int deepest = 0;
  };
  /// A range of F containing its value at every voxel of `box` (inclusive voxel coordinates). With
  /// `sign_only`, the answer may stop widening once it holds both signs: its sign class (negative,
  /// non-negative, both) is still the exact range's.
  Interval range(const openvdb::CoordBBox& box, bool sign_only, Query* q = nullptr) const;
  /// The block of the tree holding voxel c: a leaf node (8^3), or a tile, or a root-sized block of
  /// background, or a whole node (leaf or internal) whose values are all equal, which is then a
  /// constant block like a tile; with the range of F over it.
  struct Block {
    openvdb::Coord origin;
    int dim;
    Interval range;
    const LeafT* leaf;  ///< the leaf node, when the block is one
    double tile;        ///< otherwise F of the tile (or the background)
    /// Leaf nodes: per cell whose lowest corner is in the leaf (bit 64x + 8y + z, as OpenVDB orders
    /// voxels), whether any of its 8 corners has F >= 0; a cell without it is outside throughout.
    const uint64_t* cells;
    bool any_cell;
    /// Every cell whose lowest corner is in the block is outside throughout: F < 0 at all the
    /// voxels those cells read, the block's own and the layer beyond its upper faces. Set for tiles
    /// of the lowest internal level whose slot and the 7 slots beyond its upper faces in the same
    /// node are all negative (a tile on the node's upper faces is not marked); false for every
    /// other block, leaf nodes included (they say it by !any_cell), whose interior cells are still
    /// crossed at once.
    bool closed = false;
  };
  /// `mid_hint`, when given, is kept by the caller between lookups: the node of the lowest internal
  /// level (128^3 voxels) the last lookup ended in. Lookups that fall in it again, as a walk's do
  /// for many blocks in a row, skip the root's entries and the upper internal level.
  Block block_at(const openvdb::Coord& c, int32_t* mid_hint = nullptr) const;
  /// F of the background: the value everywhere no node of the tree covers.
  double background() const { return f(background_); }
  /// Voxels covered by some root entry (child or tile); beyond them F is the background.
  const openvdb::CoordBBox& extent() const { return extent_; }
  /// Voxels of every leaf and tile whose range reaches F >= 0: outside it every voxel has F < 0
  /// when the background does. Empty when no voxel is inside.
  const openvdb::CoordBBox& inside_extent() const { return inside_extent_; }
  double scale() const { return scale_; }
  double offset() const { return offset_; }
  size_t memory_bytes() const;

 private:
  /// An internal node: its range, and per slot the index of its child in the next level (-1 for a
  /// tile, whose value is read from the node's own table: no copy of 32768 top-level slots).
  struct Slots {
    openvdb::Coord origin;
    float lo, hi;
    std::vector<int32_t> child;
    const void* table = nullptr;  ///< the OpenVDB node's NodeUnion table (TopT or MidT by level)
    std::vector<uint64_t> closed;  ///< lowest internal level: per slot, Block::closed of its tile
  };
  struct LeafRange {
    const LeafT* node;
    float lo, hi;
    uint64_t cells[8];  ///< see Block::cells
    bool any_cell;
    uint64_t inside[8];  ///< per voxel (bit 64x + 8y + z), whether F >= 0 there
    double below;        ///< the largest negative F of the leaf's voxels (-inf if none)
  };
  struct RootEntry {
    openvdb::CoordBBox box;
    float lo, hi;
    int32_t child;  ///< index into top_, -1 for a tile
  };
  double f(double v) const { return scale_ * v + offset_; }
  /// Slots::closed of a node of the lowest internal level, from its slots' ranges.
  void closed_tiles(Slots& s) const;
  void cell_masks(const LeafT& leaf, openvdb::FloatGrid::ConstUnsafeAccessor& acc, LeafRange& l) const;
  Interval f_range(float lo, float hi) const;
  /// True when the F range of raw values [lo, hi] has both signs.
  bool straddles(float lo, float hi) const;

  template <int Level>
  float tile_value(const Slots& s, size_t n) const;
  template <int Level>
  void slot_range(const Slots& s, size_t n, float& lo, float& hi) const;
  template <int Level>
  void node_range(Slots& s) const;

  /// block_at below a node of the lowest internal level.
  Block mid_block(const Slots& mid, const openvdb::Coord& c) const;

  struct Accumulator;
  template <int Level>
  void descend(const Slots& node, const openvdb::CoordBBox& box, Accumulator& acc) const;
  void leaf(const LeafRange& l, const openvdb::CoordBBox& box, Accumulator& acc) const;

  double scale_ = -1, offset_ = 0;
  float background_ = 0;
  openvdb::CoordBBox extent_, inside_extent_;
  std::vector<RootEntry> root_;
  std::vector<Slots> top_, mid_;  ///< the two internal levels (4096^3 and 128^3 voxels)
  std::vector<LeafRange> leaves_;
};

/// The tree blocks (leaf nodes, tiles) a ray walks through, looked up once each: a ray crosses a
/// block's cells one after another, and the cells on a block's upper faces read its neighbours.
class BlockCache {
 public:
  explicit BlockCache(const GridBounds& gb) : gb_(gb) {}
  const GridBounds& bounds() const { return gb_; }
  const GridBounds::Block& at(const openvdb::Coord& c) {
    const openvdb::Coord o(c.x() & ~7, c.y() & ~7, c.z() & ~7);
    // Direct-mapped by the parity of the 8^3 block in each axis: the up to 8 blocks a cell's
    // corners fall in (a 2x2x2 group) never evict each other, and a lookup is one comparison.
    const int k = ((o.x() >> 3) & 1) | ((o.y() >> 3) & 1) << 1 | ((o.z() >> 3) & 1) << 2;
    if (!valid_[k] || !(origin_[k] == o)) origin_[k] = o, block_[k] = gb_.block_at(c, &mid_), valid_[k] = true;
    return block_[k];
  }

 private:
  static constexpr int kSize = 8;
  const GridBounds& gb_;
  int32_t mid_ = -1;  ///< GridBounds::block_at's hint
  openvdb::Coord origin_[kSize];
  GridBounds::Block block_[kSize];
  bool valid_[kSize] = {};
};


}  // namespace barcast
