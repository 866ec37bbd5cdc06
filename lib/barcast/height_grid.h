#pragma once
/// An object-array of heights: a terrain read from an image (the seed's "grid of heights"), as a
/// closed solid, with a min/max pyramid that bounds it over boxes the way GridBounds bounds a VDB tree.
///
/// Local frame (y up, as in Houdini): sample (i, j) of a W x H image, j the image row (row 0 at the
/// top), lies at
///   x = (i / (W - 1) - 0.5) * size_x,   z = (j / (H - 1) - 0.5) * size_z,
/// at height h = base + scale * value; seen from above with -z up the screen, the terrain is the
/// image as a viewer shows it. Between samples h is the bilinear interpolant of the cell's four
/// corners. The solid is the column under the terrain over the footprint, down to `floor`:
///   F = min(h(x, z) - y, y - floor, x + size_x/2, size_x/2 - x, z + size_z/2, size_z/2 - z),
/// positive inside; its surface is the terrain, four cut walls and a flat bottom (a diorama block).
/// Outside the footprint a wall term is negative, so F is too (nothing there); h is clamped to the
/// footprint's edge there, which keeps F continuous.
///
/// Bounds: level 0 of the pyramid holds each cell's min and max corner, level k the min and max of
/// 2^k x 2^k cells. A query descends from the single top block into the blocks its rectangle
/// touches; a block the rectangle covers contributes its range, and so does a constant one (flat
/// ground); one it cuts partly is descended unless its range already decides the sign against the
/// box's heights (then its own range, wider than the part's, has the same sign class), and a cell cut
/// partly is bounded exactly: a bilinear patch is linear along each axis, so its extremes over a
/// rectangle are at the rectangle's corners. Sign-only queries stop once the range holds both signs.
/// Empty sky, solid ground and flat land are decided in the top few levels.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

#include "interval.h"

namespace barcast {

class HeightGrid {
 public:
  /// Where the samples go in the local frame (see the file comment).
  struct Placement {
    double size_x = 1, size_z = 1;  ///< the footprint, centred on the local origin
    double base = 0, scale = 1;     ///< height = base + scale * value
    /// The solid's bottom; by default 5% of the relief (|scale| if flat) below the lowest sample.
    std::optional<double> floor;
  };

  /// `values`: W x H samples, row by row (row j at z index j). `where` names the source in messages.
  HeightGrid(const std::vector<float>& values, int width, int rows, const Placement& p, std::string where);
  /// The first channel of an image (its luminance when it has 3 or more colour channels); 8- and
  /// 16-bit images are normalized to [0, 1], float images keep their values.
  static std::shared_ptr<const HeightGrid> read(const std::string& path, const Placement& p);

  int width() const { return nx_; }
  int rows() const { return nz_; }
  int levels() const { return int(pyramid_.size()); }
  double floor() const { return floor_; }
  const Placement& placement() const { return placement_; }
  const std::string& where() const { return where_; }
  /// The height of sample (i, j), as stored (heights are 32-bit floats).
  double sample(int i, int j) const { return h_[size_t(j) * size_t(nx_) + size_t(i)]; }

  /// The interpolated height at (x, z), clamped to the footprint, with optional derivatives.
  double height(double x, double z, double* dhdx = nullptr, double* dhdz = nullptr) const;
  /// F at a local point and, optionally, its gradient (the active term's).
  double value(const glm::dvec3& p, glm::dvec3* gradient = nullptr) const;

  /// How deep a query went: the finest pyramid level it read (0: cells; levels() means none, the
  /// box decided without reading heights).
  struct Query {
    int finest = 0;
  };
  /// A range of F containing its value at every point of the local box [lo, hi]. With `sign_only`
  /// the answer may stop widening once it holds both signs: its sign class is still the exact one's.
  Interval range(const glm::dvec3& lo, const glm::dvec3& hi, bool sign_only, Query* q = nullptr) const;
  /// A range of h over the rectangle [x0, x1] x [z0, z1] (clamped to the footprint). With `decide`,
  /// blocks whose range lies wholly below decide->lo or at or above decide->hi are not descended.
  Interval heights(double x0, double x1, double z0, double z1, const Interval* decide = nullptr,
                   Query* q = nullptr) const;

 private:
  struct MinMax {
    float lo, hi;
  };
  /// Cell coordinates (u in [0, W - 1]) of local x, and of local z.
  double u_of(double x) const { return (x + 0.5 * placement_.size_x) * u_per_x_; }
  double v_of(double z) const { return (z + 0.5 * placement_.size_z) * v_per_z_; }
  /// The bilinear height at cell coordinates (u, v), in [0, W - 1] x [0, H - 1].
  double at(double u, double v, double* dhdu = nullptr, double* dhdv = nullptr) const;
  /// A bound of the rounding of one bilinear evaluation: each of its 7 operations errs by half an
  /// ulp of at most twice the largest height.
  double rounding() const { return double(max_abs_) * 0x1p-48 + 0x1p-1022; }
  struct Accumulator;
  /// Adds block (level, bi, bj)'s range when it bounds the rectangle's part of the block as well as
  /// its children would (covered, constant, or deciding the sign by itself); false: descend.
  bool settle(int level, int bi, int bj, Accumulator& acc) const;
  /// Adds the exact range over the rectangle's part of cell (i, j).
  void cut_cell(int i, int j, Accumulator& acc) const;
  /// The children of a block that did not settle.
  void descend(int level, int bi, int bj, Accumulator& acc) const;

  Placement placement_;
  int nx_, nz_;
  std::vector<float> h_;
  double floor_;
  double u_per_x_, v_per_z_;
  /// pyramid_[k]: blocks of 2^k x 2^k cells, row by row; dims_[k] its blocks per row and column.
  std::vector<std::vector<MinMax>> pyramid_;
  std::vector<std::pair<int, int>> dims_;
  float max_abs_;  ///< the largest |height|: the scale of the interpolant's rounding
  std::string where_;
};

}  // namespace barcast
