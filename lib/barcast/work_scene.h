#pragma once
/// The scene mapped into work space M once per frame, with its evaluators.
///
/// Every leaf is stored twice: in its own local frame (for world-space values and normals at hits,
/// where precision matters most) and mapped into M by G = world_to_local * (M -> world), so bar
/// tests are axis-aligned boxes and pixel rays are lines (x, y) = const.
///
/// In M a leaf's raw function is its local function times W(m)^k (k = 2 for quadrics and freeforms,
/// the degree for polynomials): same sign, different size. Sign-only instructions use the raw value;
/// where a consumer needs the true value (blends) the evaluators multiply by W^-k.
#include <memory>
#include <vector>

#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>

#include "box.h"
#include "camera.h"
#include "freeform.h"
#include "grid_ray.h"
#include "height_grid.h"
#include "node.h"
#include "poly1.h"
#include "polynomial.h"
#include "polynomial_rays.h"
#include "quadric.h"
#include "tape.h"

namespace barcast {

struct Leaf {
  Op kind;                    ///< Quadric, Polynomial, Freeform, Grid, Height or Expr
  int index;                  ///< into the WorkScene array of that kind
  int w_power;                ///< k: raw value in M = true value * W^k
  int material;
  int id;
  glm::dmat4 world_to_local;  ///< affine
  glm::dmat3 gradient_to_world;  ///< transpose of the linear part of world_to_local
  glm::dmat4 world_to_object;    ///< into the frame of the node given the material (where textures map)
};

/// One pixel's ray restricted from a tape: every leaf as a polynomial in z (freeforms as a base and
/// perturbations), evaluated over depth spans and at depths.
class PixelProgram {
 public:
  Interval bound(double za, double zb) const;
  double value(double z) const;
  /// Evaluate -F instead of F (searching for where the ray leaves the scene).
  void set_negated(bool n) { negated_ = n; }
  /// For a tape that is one grid leaf: its first entry in [z0, z1] (see GridRay::first_entry).
  bool lone_grid_entry(double z0, double z1, double tolerance, double& z) const;
  /// This thread's accessor of WorkScene grid `grid` (whose object is `g`), kept across pixels; null
  /// before the first ray that reads the grid, or when the accessor kept is another tree's (a
  /// program reused for another scene): points near the last rays' cells find their nodes in its cache.
  GridAccessor* grid_accessor(int grid, const GridObject& g) const {
    GridAccessor* a = size_t(grid) < accessors_.size() ? accessors_[size_t(grid)].get() : nullptr;
    return a && &a->tree() == &g.grid().tree() ? a : nullptr;
  }
  /// The corners of cell c of grid leaf `leaf` of tape t when this program's ray of that leaf formed
  /// the cell's cubic last (a hit's cell, so its normal reads no voxel again).
  bool cached_corners(const Tape& t, const Instr& leaf, const openvdb::Coord& c, double v[8]) const {
    const size_t s = size_t(&leaf - t.code.data());
    return tape_ == &t && leaf.op == Op::Grid && s < grid_.size() && grid_[s].cached_corners(c, v);
  }

 private:
  friend class WorkScene;
  struct Term {
    double weight;
    Poly1 support;
  };
  /// One pass over the tape, in intervals or in doubles: `poly` evaluates a leaf's restriction,
  /// `grid`, `height` and `expression` a grid, height grid or expression leaf over the span or at the depth.
  template <class V, class Poly, class Grid, class Height, class Expr>
  V run(Poly poly, Grid grid, Height height, Expr expression, V inv_w, std::vector<V>& slots) const;
  GridAccessor& accessor(size_t s) const;

  const Tape* tape_ = nullptr;
  std::vector<Poly1> poly_;        ///< per instruction (leaves only)
  std::vector<GridRay> grid_;      ///< per instruction (grid leaves only)
  std::vector<int> grid_index_;    ///< per instruction: the WorkScene grid of a grid leaf
  /// Per WorkScene grid, this thread's accessor (made on first use, kept across pixels).
  mutable std::vector<std::unique_ptr<GridAccessor>> accessors_;
  /// Per WorkScene grid, this thread's cache of tree blocks (neighbouring pixels cross the same).
  mutable std::vector<std::unique_ptr<BlockCache>> blocks_;
  /// Expression leaves: local coordinates along the ray, homogeneous, base + z * dir. In axis-aligned
  /// views some coordinates are constant along the ray, and so is every instruction that depends on
  /// them alone: those are evaluated at the ray's first evaluation, then only `varying` ones.
  struct ExprRay {
    glm::dvec4 base, dir;
    bool partial = false;            ///< some coordinate is constant along the ray
    DependentList varying;           ///< the instructions that depend on the others
    mutable bool iv_ready = false, v_ready = false;  ///< the constant slots are filled
    mutable std::vector<Interval> iv;
    mutable std::vector<double> v;
  };
  std::vector<ExprRay> expr_ray_;  ///< per instruction (expression leaves only)
  /// Height grid leaves: the grid and its local coordinates along the ray, homogeneous, base + z * dir.
  struct HeightRay {
    const HeightGrid* object;
    glm::dvec4 base, dir;
  };
  std::vector<HeightRay> height_ray_;  ///< per instruction (height grid leaves only)
  std::vector<uint32_t> terms_at_; ///< per instruction: first freeform term
  std::vector<Term> terms_;
  bool projective_ = false, negated_ = false;
  bool lone_polynomial_ = false;   ///< the tape is one sign-only quadric or polynomial leaf
  double w0_ = 1, w1_ = 0;         ///< W(z) = w0 + w1 z along the ray
  const std::vector<Leaf>* leaves_ = nullptr;
  mutable std::vector<Interval> iv_;
  mutable std::vector<double> v_;
};

class WorkScene {
 public:
  /// With `lower_expressions`, expression leaves whose sign alone matters and that expr::lowered()
  /// turns into quadric and polynomial CSG are compiled as that tree (see expr_lower.h).
  WorkScene(const Node& root, const View& view, bool lower_expressions = true);

  const Tape& tape() const { return tape_; }
  const Leaf& leaf(int i) const { return leaves_[i]; }
  /// A quadric leaf as mapped into M (raw: the local quadric times W^2).
  const Quadric& quadric_in_m(const Instr& leaf) const { return quadric_m_[leaves_[leaf.leaf].index]; }
  /// A polynomial leaf as mapped into M.
  const Polynomial& polynomial_in_m(const Instr& leaf) const { return poly_m_[leaves_[leaf.leaf].index]; }
  /// In perspective, a polynomial leaf that is separable in its own frame along the rays from the
  /// eye: the local point of M's (x, y, z) is eye + t D with t = distance_on(1, z) / far and
  /// D = polynomial_ray_direction(leaf, x, y). Null otherwise.
  const PolynomialRays* polynomial_rays(const Instr& leaf) const {
    const PolyLeaf& p = poly_[size_t(leaves_[leaf.leaf].index)];
    return p.from_eye ? &p.rays : nullptr;
  }
  glm::dvec3 polynomial_ray_direction(const Instr& leaf, double x, double y) const {
    const glm::dmat3& d = poly_[size_t(leaves_[leaf.leaf].index)].direction;
    return x * d[0] + y * d[1] + d[2];
  }
  /// An expression leaf's map from M to its local frame: local = (m_to_local * m).xyz / w.
  const glm::dmat4& expression_m_to_local(const Instr& leaf) const {
    return expr_[size_t(leaves_[leaf.leaf].index)].m_to_local;
  }
  size_t leaf_count() const { return leaves_.size(); }
  size_t grid_count() const { return grid_.size(); }

  /// Conservative ranges of every instruction of `t` over `box`. With `deeper`, `out` holds the
  /// ranges of the same tape over a box that differs from `box` in depth only (a bar's next slab):
  /// then expression leaves whose local x, y, z do not all vary with M's depth (orthographic views)
  /// re-evaluate only the instructions that do, and record no min/max choices (the choices in
  /// `out` stay those of the last full bound, so a caller that prunes must not pass `deeper`).
  void bound(const Tape& t, const Box3& box, TapeRanges& out, bool deeper = false) const;
  /// Restricts `t` to the pixel ray (x, y) = const.
  void restrict_to_ray(const Tape& t, double x, double y, PixelProgram& out) const;

  /// True value, world gradient and the leaf whose surface it is, at a world point.
  struct PointSample {
    double value;
    glm::dvec3 gradient;
    int leaf;
  };
  PointSample sample_world(const Tape& t, const glm::dvec3& p, std::vector<PointSample>& scratch) const;
  /// The same for one leaf instruction of tape `t`, when the caller knows whose surface it is (an
  /// expression leaf evaluates t's pruned copy of its formula).
  /// With `program`, a grid leaf takes the hit cell's corners from the program's ray when it has
  /// them, else reads its voxels through the program's accessor.
  PointSample sample_leaf(const Tape& t, const Instr& leaf, const glm::dvec3& p, const PixelProgram* program = nullptr) const;
  /// Only the world gradient of one leaf of `t`: for quadrics straight from the world-space quadric
  /// (its value would be imprecise far from the origin, its gradient is not).
  glm::dvec3 gradient_world(const Tape& t, const Instr& leaf, const glm::dvec3& p, const PixelProgram* program = nullptr) const {
    // Inline for quadrics: every hit on one shades through here.
    if (leaf.op == Op::Quadric) return quadric_world_[leaves_[leaf.leaf].index].gradient(p);
    return gradient_world_other(t, leaf, p, program);
  }
  /// gradient_world() at n points, into g: for callers that go on to normalise many at once (a
  /// gradient returned through the stack and read back at once waits on the store of its parts).
  void gradients_world(const Tape& t, const Instr& leaf, const glm::dvec3* p, glm::dvec3* g, int n) const;

 private:
  glm::dvec3 gradient_world_other(const Tape& t, const Instr& leaf, const glm::dvec3& p, const PixelProgram* program) const;
  uint32_t compile(const Node& n, const glm::dmat4& to_world, int material, int id, bool value);
  uint32_t emit(Instr i);
  uint32_t add_leaf(const Node& n, const glm::dmat4& to_world, int material, int id, bool value);

  View view_;
  bool lower_expressions_ = true;
  Tape tape_;
  std::vector<Leaf> leaves_;
  std::vector<Quadric> quadric_m_, quadric_local_, quadric_world_;
  std::vector<Polynomial> poly_m_, poly_local_;
  struct PolyLeaf {
    bool from_eye = false;  ///< perspective, and separable in its frame: `rays` and `direction` are set
    PolynomialRays rays;
    glm::dmat3 direction{1.0};  ///< D = direction * (x, y, 1)
  };
  std::vector<PolyLeaf> poly_;
  std::vector<Freeform> freeform_m_, freeform_local_;
  struct GridLeaf {
    const GridObject* object;
    glm::dmat4 m_to_index, world_to_index;
    glm::dmat3 gradient_to_world;  ///< index-space gradients to world space
  };
  std::vector<GridLeaf> grid_;
  struct HeightLeaf {
    const HeightGrid* object;
    glm::dmat4 m_to_local;  ///< projective: local = (m_to_local * m).xyz / w
  };
  std::vector<HeightLeaf> height_;
  struct ExprLeaf {
    glm::dmat4 m_to_local;  ///< projective: local = (m_to_local * m).xyz / w
    /// The local axes that move with M's depth (bit 0: x, 1: y, 2: z). Fewer than all three: a view
    /// down a local axis, where rays repeat work and sines and cosines recur (expr::eval's memo).
    unsigned depth_axes;
  };
  std::vector<ExprLeaf> expr_;
  glm::dmat4 m_to_world_;
  glm::dmat4 object_to_world_{1.0};  ///< while compiling: the frame of the nearest node with a material
  double w_[4];  ///< W(m) = w_[0] x + w_[1] y + w_[2] z + w_[3]
  bool projective_;
};

}  // namespace barcast
