#include "work_scene.h"

#include <cmath>
#include <optional>
#include <stdexcept>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include "expr_eval.h"
#include "expr_lanes.h"
#include "expr_lower.h"
#include "expr_tape.h"

namespace barcast {

namespace {
Interval power(Interval x, int k) {  // x > 0
  Interval r(1.0);
  for (int i = 0; i < k; ++i) r = r * x;
  return r;
}

/// The image (u.xyz / u.w, u = m * (x, y, z, 1)) of an M point under a projective map.
glm::dvec3 index_point(const glm::dmat4& m, double x, double y, double z) {
  const glm::dvec4 u = m * glm::dvec4(x, y, z, 1);
  return glm::dvec3(u) / u.w;
}

/// The hull of the images of an M box's corners under the projective map `m` (a projective image of
/// a box in front of the camera is the hull of the corners' images), widened by a bound of the
/// rounding of each image: its products and sums err by an ulp of the magnitudes summed (numerator
/// and W alike), which can far exceed the result's when the camera's offset cancels.
void corner_hull(const glm::dmat4& m, const Box3& b, glm::dvec3& lo, glm::dvec3& hi) {
  lo = glm::dvec3(std::numeric_limits<double>::infinity()), hi = glm::dvec3(-std::numeric_limits<double>::infinity());
  for (int k = 0; k < 8; ++k) {
    const glm::dvec4 c(k & 1 ? b.hi[0] : b.lo[0], k & 2 ? b.hi[1] : b.lo[1], k & 4 ? b.hi[2] : b.lo[2], 1);
    const glm::dvec4 u = m * c;
    const glm::dvec3 p = glm::dvec3(u) / u.w;
    const glm::dvec4 mag = glm::abs(m[0] * c.x) + glm::abs(m[1] * c.y) + glm::abs(m[2] * c.z) + glm::abs(m[3]);
    const glm::dvec3 e = (glm::dvec3(mag) + glm::abs(p) * mag.w) * (0x1p-48 / u.w) + 0x1p-1022;
    lo = glm::min(lo, p - e), hi = glm::max(hi, p + e);
  }
}

/// A range of a grid's F over the voxels its trilinear interpolant reads anywhere in the M box b,
/// given the index-space images p of its corners (corner k at bit 0: x, 1: y, 2: z of b's hi).
/// The hull of a long box (a bar's whole column, a galloping slab) in index space grows with the
/// cube of its length where the view is oblique to the grid's axes, so such a box is bounded in
/// pieces along depth, front first: the pieces' hulls grow with the length only, visiting far fewer
/// nodes and counting far fewer voxels beside the box. A split maps only the four corners of its
/// middle face; the others are its halves' shared with b. With `sign_only`, the pieces stop once
/// both signs are seen.
Interval grid_range(const GridObject& object, const glm::dmat4& m_to_index, const Box3& b, const glm::dvec3 p[8],
                    bool sign_only, GridBounds::Query& q, int pieces_left) {
  glm::dvec3 lo = p[0], hi = p[0], face_lo = p[4], face_hi = p[4];
  for (int k = 1; k < 8; ++k) lo = glm::min(lo, p[k]), hi = glm::max(hi, p[k]);
  for (int k = 5; k < 8; ++k) face_lo = glm::min(face_lo, p[k]), face_hi = glm::max(face_hi, p[k]);
  // Split while the box is much longer (between its faces' centres) than its far face is wide, and
  // longer than a leaf node: below that a piece reads no more than the few nodes around it.
  const glm::dvec3 near_c = 0.25 * (p[0] + p[1] + p[2] + p[3]), far_c = 0.25 * (p[4] + p[5] + p[6] + p[7]);
  const glm::dvec3 w = face_hi - face_lo;
  const double length = glm::length(far_c - near_c), width = std::max({w.x, w.y, w.z, 8.0});
  const double zm = 0.5 * (b.lo[2] + b.hi[2]);
  if (pieces_left >= 2 && length > 4 * width && zm > b.lo[2] && zm < b.hi[2]) {
    Box3 front = b, back = b;
    front.hi[2] = zm, back.lo[2] = zm;
    glm::dvec3 pf[8], pb[8];
    for (int k = 0; k < 4; ++k) {
      pf[k] = p[k], pb[4 + k] = p[4 + k];
      pf[4 + k] = pb[k] = index_point(m_to_index, k & 1 ? b.hi[0] : b.lo[0], k & 2 ? b.hi[1] : b.lo[1], zm);
    }
    const Interval a = grid_range(object, m_to_index, front, pf, sign_only, q, pieces_left / 2);
    if (sign_only && a.lo < 0 && a.hi >= 0) return a;
    return hull(a, grid_range(object, m_to_index, back, pb, sign_only, q, pieces_left / 2));
  }
  return object.bounds().range(voxels_read(lo, hi), sign_only, &q);
}

/// The same for a box whose corners are not mapped yet: in up to 64 pieces.
Interval grid_range(const GridObject& object, const glm::dmat4& m_to_index, const Box3& b, bool sign_only,
                    GridBounds::Query& q) {
  glm::dvec3 p[8];
  for (int k = 0; k < 8; ++k)
    p[k] = index_point(m_to_index, k & 1 ? b.hi[0] : b.lo[0], k & 2 ? b.hi[1] : b.lo[1], k & 4 ? b.hi[2] : b.lo[2]);
  return grid_range(object, m_to_index, b, p, sign_only, q, 64);
}

/// The local axes of an expression leaf (bit 0: x, 1: y, 2: z) that change along M's depth: all
/// three where W does (perspective), else those with a depth coefficient.
unsigned axes_varying_with_depth(const glm::dmat4& m_to_local) {
  const glm::dvec4& d = m_to_local[2];
  if (d.w != 0) return 7;
  return (d.x != 0 ? 1u : 0u) | (d.y != 0 ? 2u : 0u) | (d.z != 0 ? 4u : 0u);
}

/// A local coordinate over an M box: (row . m) / (w . m), with m = (x, y, z, 1) in the box.
/// Affine views (w = 1) give the exact range of the linear form; projective ones divide by W's range.
/// In centre-radius form with one a-posteriori rounding bound, not interval operations step by step:
/// the bar test asks this three times per expression leaf, and the step-by-step form is a long chain
/// of dependent roundings (it was an eighth of the gyroid's render time).
Interval local_axis(const glm::dvec4& row, const Box3& b, Interval inv_w, bool projective) {
  double mid = row[3], rad = 0, mag = std::fabs(row[3]);
  for (int k = 0; k < 3; ++k) {
    const double c = 0.5 * (b.lo[k] + b.hi[k]), h = 0.5 * (b.hi[k] - b.lo[k]);
    const double t = row[k] * c;
    mid += t, rad += std::fabs(row[k]) * h, mag += std::fabs(t) + std::fabs(row[k]) * h;
  }
  // Each of the 13 operations above errs by at most half an ulp of a partial sum bounded by `mag`
  // (the centre and half width of an interval of doubles, too, up to half an ulp of the bounds);
  // 16 ulps of mag cover them all.
  const double e = mag * 0x1p-48 + 0x1p-1022;
  const Interval r{round_down(mid - rad - e), round_up(mid + rad + e)};
  return projective ? r * inv_w : r;
}

/// An expression is NaN where its formula is undefined (sqrt of a negative, ...), which means "not
/// inside"; the scene sees it as -inf there, so CSG over it is consistent (its complement is inside)
/// and regions where it is NaN everywhere are culled like any outside.
double leaf_value(double v) { return v != v ? -INFINITY : v; }
Interval leaf_range(Interval r) {
  if (r.lo != r.lo) return {-INFINITY, r.hi != r.hi ? -INFINITY : r.hi};
  return r;
}

/// (a + b z) / (c + d z) over [za, zb] where the denominator keeps its sign: monotone in z (a Mobius
/// map), so its range is spanned by the ends; widened for the rounding of the two evaluations.
Interval ray_axis(double a, double b, double c, double d, double za, double zb) {
  const double u = (a + b * za) / (c + d * za), v = (a + b * zb) / (c + d * zb);
  const double e = (std::fabs(u) + std::fabs(v)) * 0x1p-50 + 0x1p-1022;
  return {std::min(u, v) - e, std::max(u, v) + e};
}
}  // namespace

WorkScene::WorkScene(const Node& root, const View& view, bool lower_expressions)
    : view_(view), lower_expressions_(lower_expressions), m_to_world_(view.m_to_world()) {
  for (int c = 0; c < 4; ++c) w_[c] = m_to_world_[c][3];
  projective_ = !(w_[0] == 0 && w_[1] == 0 && w_[2] == 0 && w_[3] == 1);
  compile(root, glm::dmat4(1.0), 0, 0, false);
}

uint32_t WorkScene::emit(Instr i) {
  tape_.code.push_back(i);
  return uint32_t(tape_.code.size() - 1);
}

uint32_t WorkScene::add_leaf(const Node& n, const glm::dmat4& to_world, int material, int id, bool value) {
  Leaf l;
  l.material = material;
  l.id = id;
  l.world_to_local = glm::inverse(to_world);
  l.world_to_object = glm::inverse(object_to_world_);
  l.gradient_to_world = glm::transpose(glm::dmat3(l.world_to_local));
  glm::dmat4 g = l.world_to_local * m_to_world_;
  Instr ins;
  ins.value = value;
  ins.leaf = uint32_t(leaves_.size());
  switch (n.kind) {
    case NodeKind::Quadric:
      l.kind = ins.op = Op::Quadric;
      l.index = int(quadric_m_.size());
      l.w_power = 2;
      quadric_local_.push_back(n.quadric);
      quadric_m_.push_back(n.quadric.mapped(g));
      quadric_world_.push_back(n.quadric.mapped(l.world_to_local));
      break;
    case NodeKind::Polynomial:
      l.kind = ins.op = Op::Polynomial;
      l.index = int(poly_m_.size());
      l.w_power = n.polynomial.degree();
      poly_local_.push_back(n.polynomial);
      poly_m_.push_back(n.polynomial.mapped(g));
      poly_.emplace_back();
      if (view_.perspective() && n.polynomial.separable()) {
        PolyLeaf& p = poly_.back();
        const glm::dmat4 cam_to_local = l.world_to_local * view_.camera_to_world();
        const glm::dmat3 a(cam_to_local);
        const double far = view_.camera().far;
        p.from_eye = true;
        p.rays = PolynomialRays(n.polynomial, glm::dvec3(cam_to_local[3]));
        p.direction[0] = far * (a * glm::dvec3(view_.camera_direction(1, 0) - view_.camera_direction(0, 0)));
        p.direction[1] = far * (a * glm::dvec3(view_.camera_direction(0, 1) - view_.camera_direction(0, 0)));
        p.direction[2] = far * (a * view_.camera_direction(0, 0));
      }
      break;
    case NodeKind::Freeform:
      l.kind = ins.op = Op::Freeform;
      l.index = int(freeform_m_.size());
      l.w_power = 2;
      freeform_local_.push_back(n.freeform);
      freeform_m_.push_back(n.freeform.mapped(g));
      ins.a = uint32_t(tape_.args.size());
      ins.b = uint32_t(n.freeform.perturbations.size());
      for (uint32_t k = 0; k < ins.b; ++k) tape_.args.push_back(k);
      break;
    case NodeKind::Grid: {
      // Grid values are true values of F in every evaluator (no W factor to undo).
      l.kind = ins.op = Op::Grid;
      l.index = int(grid_.size());
      l.w_power = 0;
      GridLeaf gl;
      gl.object = n.grid.get();
      gl.world_to_index = n.grid->local_to_index() * l.world_to_local;
      gl.m_to_index = gl.world_to_index * m_to_world_;
      gl.gradient_to_world = glm::transpose(glm::dmat3(gl.world_to_index));
      grid_.push_back(gl);
      break;
    }
    case NodeKind::HeightGrid:
      // Like grids, height grids give true values of F in their local frame (no W factor).
      l.kind = ins.op = Op::Height;
      l.index = int(height_.size());
      l.w_power = 0;
      height_.push_back(HeightLeaf{n.height_grid.get(), g});
      break;
    case NodeKind::Expression: {
      // Expressions are evaluated in their local frame, with true values (no W factor).
      l.kind = ins.op = Op::Expr;
      l.index = int(expr_.size());
      l.w_power = 0;
      expr_.push_back(ExprLeaf{g, axes_varying_with_depth(g)});
      ins.a = uint32_t(tape_.exprs.size());
      tape_.exprs.push_back(n.expression);
      break;
    }
    default:
      throw std::logic_error("add_leaf: not a leaf");
  }
  leaves_.push_back(l);
  return emit(ins);
}

uint32_t WorkScene::compile(const Node& n, const glm::dmat4& parent_to_world, int material, int id, bool value) {
  glm::dmat4 to_world = parent_to_world * n.to_parent;
  if (n.material >= 0) material = n.material;
  // Textures are mapped in the frame of the node that was given the material.
  struct Restore {
    glm::dmat4& frame;
    glm::dmat4 saved;
    ~Restore() { frame = saved; }
  } restore{object_to_world_, object_to_world_};
  if (n.material >= 0) object_to_world_ = to_world * n.texture_frame;
  if (n.id > 0) id = n.id;
  auto child = [&](size_t i, bool v) { return compile(n.children[i], to_world, material, id, v); };
  auto negate = [&](uint32_t s, bool v) {
    Instr i;
    i.op = Op::Neg;
    i.value = v;
    i.a = s;
    return emit(i);
  };
  auto nary = [&](Op op, bool negate_rest) {
    std::vector<uint32_t> slots;
    for (size_t i = 0; i < n.children.size(); ++i) {
      uint32_t s = child(i, value);
      slots.push_back(negate_rest && i > 0 ? negate(s, value) : s);
    }
    if (slots.size() == 1) return slots[0];
    Instr ins;
    ins.op = op;
    ins.value = value;
    ins.a = uint32_t(tape_.args.size());
    ins.b = uint32_t(slots.size());
    tape_.args.insert(tape_.args.end(), slots.begin(), slots.end());
    return emit(ins);
  };
  auto binary = [&](Op op, bool children_value, bool negate_rest) {
    uint32_t acc = child(0, children_value);
    for (size_t i = 1; i < n.children.size(); ++i) {
      uint32_t s = child(i, children_value);
      if (negate_rest) s = negate(s, children_value);
      Instr ins;
      ins.op = op;
      ins.value = value;
      ins.a = acc;
      ins.b = s;
      if (op == Op::Blend) {
        ins.p[0] = n.a0, ins.p[1] = n.a1, ins.p[2] = n.a2;
      } else {
        ins.p[0] = n.alpha;
      }
      acc = emit(ins);
      // A chain's inner links feed the next link, which needs their values when it is a blend.
      if (i + 1 < n.children.size()) tape_.code[acc].value = children_value || value;
    }
    return acc;
  };
  switch (n.kind) {
    case NodeKind::Expression:
      // Where only its sign matters, a formula of min/max over polynomial terms renders through the
      // quadric and polynomial solvers (expr_lower.h). The tree takes the node's place: its frame,
      // material and id; its leaves inherit them.
      if (!value && lower_expressions_ && n.expression) {
        std::optional<Node> made;  // a node made without expr::lower(): lowered for this frame
        const Node* tree = n.lowered.tree.get();
        if (!n.lowered.tried && (made = expr::lowered(*n.expression))) tree = &*made;
        if (tree) return compile(*tree, to_world, material, id, value);
      }
      return add_leaf(n, to_world, material, id, value);
    case NodeKind::Quadric:
    case NodeKind::Polynomial:
    case NodeKind::Freeform:
    case NodeKind::Grid:
    case NodeKind::HeightGrid:
      return add_leaf(n, to_world, material, id, value);
    case NodeKind::Union:
      return nary(Op::Max, false);
    case NodeKind::Intersection:
      return nary(Op::Min, false);
    case NodeKind::Difference:
      return nary(Op::Min, true);
    case NodeKind::Complement:
      return negate(child(0, value), value);
    case NodeKind::RUnion:
      return binary(Op::RUnion, value, false);
    case NodeKind::RIntersection:
      return binary(Op::RInter, value, false);
    case NodeKind::RDifference:
      return binary(Op::RInter, value, true);
    case NodeKind::BlendUnion:
      return binary(Op::Blend, true, false);
    case NodeKind::Displace: {
      // True values of both: the displaced surface is where f + a d = 0.
      Instr ins;
      ins.op = Op::Add;
      ins.value = value;
      ins.a = child(0, true);
      ins.b = child(1, true);
      ins.p[0] = n.a0;
      return emit(ins);
    }
  }
  throw std::logic_error("compile: unknown node kind");
}

void WorkScene::bound(const Tape& t, const Box3& box, TapeRanges& out, bool deeper) const {
  out.slot.resize(t.code.size());
  out.perturbation_active.resize(t.args.size());
  out.expr_choices.resize(t.exprs.size());
  out.expr_scratch.resize(t.exprs.size());
  out.expr_depth_dependent.resize(t.exprs.size());
  out.grid_depth = -1;
  out.height_finest = -1;
  Interval inv_w(1.0);
  if (projective_) {
    Interval w = Interval(w_[3]) + w_[0] * box.axis(0) + w_[1] * box.axis(1) + w_[2] * box.axis(2);
    inv_w = reciprocal(w);
  }
  for (size_t s = 0; s < t.code.size(); ++s) {
    const Instr& ins = t.code[s];
    Interval r;
    switch (ins.op) {
      case Op::Expr: {
        const ExprLeaf& leaf = expr_[size_t(leaves_[ins.leaf].index)];
        const glm::dmat4& g = leaf.m_to_local;
        const glm::dvec4 rx(g[0][0], g[1][0], g[2][0], g[3][0]), ry(g[0][1], g[1][1], g[2][1], g[3][1]),
            rz(g[0][2], g[1][2], g[2][2], g[3][2]);
        const expr::Tape& et = *t.exprs[ins.a];
        const Interval lx = local_axis(rx, box, inv_w, projective_), ly = local_axis(ry, box, inv_w, projective_),
                       lz = local_axis(rz, box, inv_w, projective_);
        // Local axes that M's depth does not reach (a zero depth coefficient, no projective w) come out
        // of local_axis bit for bit as they did for the previous slab, so only the rest is redone.
        // Sines and cosines recur bit for bit there too (expr::eval's memo).
        const unsigned depth_varying = projective_ ? 7u : leaf.depth_axes;
        const bool partial = depth_varying != 7;
        DependentList& dependent = out.expr_depth_dependent[ins.a];
        if (deeper && partial) {
          r = leaf_range(expr::eval_interval_only(et, dependent.list, lx, ly, lz, out.expr_scratch[ins.a], partial));
        } else {
          r = leaf_range(expr::eval_interval(et, lx, ly, lz, out.expr_scratch[ins.a], &out.expr_choices[ins.a], !ins.value, partial));
          if (partial) dependent.of(t.exprs[ins.a], depth_varying);
        }
        break;
      }
      case Op::Grid: {
        const GridLeaf& g = grid_[size_t(leaves_[ins.leaf].index)];
        GridBounds::Query q;
        r = grid_range(*g.object, g.m_to_index, box, !ins.value, q);
        out.grid_depth = std::max(out.grid_depth, q.deepest);
        break;
      }
      case Op::Height: {
        const HeightLeaf& h = height_[size_t(leaves_[ins.leaf].index)];
        glm::dvec3 lo, hi;
        corner_hull(h.m_to_local, box, lo, hi);
        HeightGrid::Query q;
        r = h.object->range(lo, hi, !ins.value, &q);
        out.height_finest = out.height_finest < 0 ? q.finest : std::min(out.height_finest, q.finest);
        break;
      }
      case Op::Quadric:
      case Op::Polynomial:
      case Op::Freeform: {
        const Leaf& l = leaves_[ins.leaf];
        if (ins.op == Op::Quadric) {
          r = quadric_m_[l.index].bound(box);
        } else if (ins.op == Op::Polynomial) {
          r = poly_m_[l.index].bound(box);
        } else {
          const Freeform& f = freeform_m_[l.index];
          r = f.base.bound(box);
          Interval sum(0.0);
          for (uint32_t k = 0; k < ins.b; ++k) {
            const Perturbation& p = f.perturbations[t.args[ins.a + k]];
            Interval q = p.support.bound(box);
            out.perturbation_active[ins.a + k] = q.hi > 0;
            if (q.hi > 0) sum = sum + p.weight * perturbation_range(q);
          }
          r = r + (projective_ ? sum * power(inv_w, 4) : sum);
        }
        if (ins.value && projective_) r = r * power(inv_w, l.w_power);
        break;
      }
      default:
        r = combine<Interval>(ins, t, [&](uint32_t k) { return out.slot[k]; });  // and Const
        break;
    }
    out.slot[s] = r;
  }
}

void WorkScene::restrict_to_ray(const Tape& t, double x, double y, PixelProgram& out) const {
  out.tape_ = &t;
  out.negated_ = false;
  out.lone_polynomial_ = t.code.size() == 1 && !t.code[0].value &&
                         (t.code[0].op == Op::Quadric || t.code[0].op == Op::Polynomial);
  out.leaves_ = &leaves_;
  out.projective_ = projective_;
  out.w0_ = w_[3] + w_[0] * x + w_[1] * y;
  out.w1_ = w_[2];
  // One slot per instruction in each (resized together, so one size says whether any must change:
  // neighbouring pixels usually run tapes of one length).
  const size_t n = t.code.size();
  if (out.v_.size() != n) {
    out.poly_.resize(n), out.grid_.resize(n), out.grid_index_.resize(n), out.terms_at_.resize(n);
    out.expr_ray_.resize(n), out.height_ray_.resize(n), out.iv_.resize(n), out.v_.resize(n);
  }
  if (out.accessors_.size() < grid_.size()) out.accessors_.resize(grid_.size()), out.blocks_.resize(grid_.size());
  out.terms_.clear();
  for (size_t s = 0; s < t.code.size(); ++s) {
    const Instr& ins = t.code[s];
    if (ins.op == Op::Grid) {
      const int gi = leaves_[ins.leaf].index;
      const GridLeaf& g = grid_[size_t(gi)];
      const glm::dvec4 m0(x, y, 0, 1);
      out.grid_[s].reset(*g.object, g.m_to_index * m0, g.m_to_index[2], m_to_world_ * m0, m_to_world_[2]);
      out.grid_index_[s] = gi;
      if (!out.grid_accessor(gi, *g.object)) out.accessors_[size_t(gi)] = std::make_unique<GridAccessor>(g.object->accessor());
      if (!out.blocks_[size_t(gi)] || &out.blocks_[size_t(gi)]->bounds() != &g.object->bounds())
        out.blocks_[size_t(gi)] = std::make_unique<BlockCache>(g.object->bounds());
    } else if (ins.op == Op::Height) {
      const HeightLeaf& h = height_[size_t(leaves_[ins.leaf].index)];
      out.height_ray_[s] = {h.object, h.m_to_local * glm::dvec4(x, y, 0, 1), h.m_to_local[2]};
    } else if (ins.op == Op::Expr) {
      const ExprLeaf& leaf = expr_[size_t(leaves_[ins.leaf].index)];
      PixelProgram::ExprRay& e = out.expr_ray_[s];
      e.base = leaf.m_to_local * glm::dvec4(x, y, 0, 1), e.dir = leaf.m_to_local[2];
      e.partial = leaf.depth_axes != 7;
      if (e.partial) e.varying.of(t.exprs[ins.a], leaf.depth_axes);  // kept across neighbouring rays
      e.iv_ready = e.v_ready = false;
    } else if (ins.op == Op::Quadric) {
      quadric_m_[leaves_[ins.leaf].index].along_z(x, y, out.poly_[s]);
    } else if (ins.op == Op::Polynomial) {
      poly_m_[leaves_[ins.leaf].index].along_z(x, y, out.poly_[s]);
    } else if (ins.op == Op::Freeform) {
      const Freeform& f = freeform_m_[leaves_[ins.leaf].index];
      f.base.along_z(x, y, out.poly_[s]);
      out.terms_at_[s] = uint32_t(out.terms_.size());
      for (uint32_t k = 0; k < ins.b; ++k) {
        const Perturbation& p = f.perturbations[t.args[ins.a + k]];
        out.terms_.emplace_back();
        out.terms_.back().weight = p.weight;
        p.support.along_z(x, y, out.terms_.back().support);
      }
    }
  }
}

namespace {
// The two ways a pixel program is evaluated: over a depth span (conservative) and at a depth.
double perturbation_value(double q) { return q > 0 ? q * q * q : 0.0; }
Interval perturbation_value(Interval q) { return perturbation_range(q); }
double power(double x, int k) { return std::pow(x, k); }
}  // namespace

template <class V, class Poly, class Grid, class Height, class Expr>
V PixelProgram::run(Poly poly, Grid grid, Height height, Expr expression, V inv_w, std::vector<V>& slots) const {
  const Tape& t = *tape_;
  for (size_t s = 0; s < t.code.size(); ++s) {
    const Instr& ins = t.code[s];
    V r;
    switch (ins.op) {
      case Op::Grid:
        r = grid(s, ins);
        break;
      case Op::Height:
        r = height(s, ins);
        break;
      case Op::Expr:
        r = expression(s, ins);
        break;
      case Op::Quadric:
      case Op::Polynomial:
      case Op::Freeform: {
        r = poly(poly_[s]);
        if (ins.op == Op::Freeform) {
          V sum(0.0);
          for (uint32_t k = 0; k < ins.b; ++k) {
            const Term& term = terms_[terms_at_[s] + k];
            sum = sum + term.weight * perturbation_value(poly(term.support));
          }
          r = r + (projective_ ? sum * power(inv_w, 4) : sum);
        }
        if (ins.value && projective_) r = r * power(inv_w, (*leaves_)[ins.leaf].w_power);
        break;
      }
      default:
        r = combine<V>(ins, t, [&](uint32_t k) { return slots[k]; });
        break;
    }
    slots[s] = r;
  }
  return negated_ ? -slots.back() : slots.back();
}

Interval PixelProgram::bound(double za, double zb) const {
  if (lone_polynomial_) {  // the common pixel tape: one sign-only leaf, no tape to walk
    Interval r = poly_[0].bound(za, zb);
    return negated_ ? -r : r;
  }
  Interval inv_w = projective_ ? reciprocal(Interval(w0_) + w1_ * Interval(za, zb)) : Interval(1.0);
  return run<Interval>([&](const Poly1& p) { return p.bound(za, zb); },
                       [&](size_t s, const Instr& ins) { return grid_[s].bound(za, zb, !ins.value, accessor(s)); },
                       [&](size_t s, const Instr& ins) {
                         // The local box of the ray's segment: each coordinate is monotone in z.
                         const HeightRay& h = height_ray_[s];
                         const Interval lx = ray_axis(h.base.x, h.dir.x, h.base.w, h.dir.w, za, zb),
                                        ly = ray_axis(h.base.y, h.dir.y, h.base.w, h.dir.w, za, zb),
                                        lz = ray_axis(h.base.z, h.dir.z, h.base.w, h.dir.w, za, zb);
                         return h.object->range({lx.lo, ly.lo, lz.lo}, {lx.hi, ly.hi, lz.hi}, !ins.value);
                       },
                       [&](size_t s, const Instr& ins) {
                         const ExprRay& e = expr_ray_[s];
                         const expr::Tape& et = *tape_->exprs[ins.a];
                         const Interval lx = ray_axis(e.base.x, e.dir.x, e.base.w, e.dir.w, za, zb),
                                        ly = ray_axis(e.base.y, e.dir.y, e.base.w, e.dir.w, za, zb),
                                        lz = ray_axis(e.base.z, e.dir.z, e.base.w, e.dir.w, za, zb);
                         if (e.partial && e.iv_ready) return leaf_range(expr::eval_interval_only(et, e.varying.list, lx, ly, lz, e.iv, true));
                         e.iv_ready = true;
                         return leaf_range(expr::eval_interval(et, lx, ly, lz, e.iv, nullptr, false, e.partial));
                       },
                       inv_w, iv_);
}

double PixelProgram::value(double z) const {
  if (lone_polynomial_) return negated_ ? -poly_[0].eval(z) : poly_[0].eval(z);
  double inv_w = projective_ ? 1.0 / (w0_ + w1_ * z) : 1.0;
  return run<double>([&](const Poly1& p) { return p.eval(z); },
                     [&](size_t s, const Instr&) { return grid_[s].value(z, accessor(s)); },
                     [&](size_t s, const Instr&) {
                       const HeightRay& h = height_ray_[s];
                       const glm::dvec4 u = h.base + z * h.dir;
                       return h.object->value(glm::dvec3(u) / u.w);
                     },
                     [&](size_t s, const Instr& ins) {
                       const ExprRay& e = expr_ray_[s];
                       const expr::Tape& et = *tape_->exprs[ins.a];
                       const glm::dvec4 h = e.base + z * e.dir;
                       if (e.partial && e.v_ready) return leaf_value(expr::eval_only(et, e.varying.list, h.x / h.w, h.y / h.w, h.z / h.w, e.v, true));
                       e.v_ready = true;
                       return leaf_value(expr::eval(et, h.x / h.w, h.y / h.w, h.z / h.w, e.v, e.partial));
                     },
                     inv_w, v_);
}

GridAccessor& PixelProgram::accessor(size_t s) const { return *accessors_[size_t(grid_index_[s])]; }

bool PixelProgram::lone_grid_entry(double z0, double z1, double tolerance, double& z) const {
  return grid_[0].first_entry(z0, z1, tolerance, accessor(0), z, blocks_[size_t(grid_index_[0])].get());
}

WorkScene::PointSample WorkScene::sample_leaf(const Tape& t, const Instr& ins, const glm::dvec3& p, const PixelProgram* program) const {
  const Leaf& l = leaves_[ins.leaf];
  PointSample r;
  r.leaf = int(ins.leaf);
  if (ins.op == Op::Grid) {
    const GridLeaf& gl = grid_[size_t(l.index)];
    const glm::dvec3 ijk = glm::dvec3(gl.world_to_index * glm::dvec4(p, 1));
    glm::dvec3 g;
    double v[8];
    const glm::dvec3 fl = glm::floor(ijk);
    const openvdb::Coord cell(int(fl.x), int(fl.y), int(fl.z));
    // The hit's own cell has the corners the ray just read. Elsewhere a fresh accessor descends from
    // the root for the first corner; the pixel's own, kept across pixels, usually holds the node.
    if (!program || !program->cached_corners(t, ins, cell, v)) {
      GridAccessor* kept = program ? program->grid_accessor(l.index, *gl.object) : nullptr;
      std::optional<GridAccessor> fresh;
      GridAccessor& a = kept ? *kept : fresh.emplace(gl.object->accessor());
      gl.object->corners(a, cell, v);
    }
    r.value = GridObject::interpolate(v, ijk - fl, &g);
    r.gradient = gl.gradient_to_world * g;
    return r;
  }
  glm::dvec3 x = glm::dvec3(l.world_to_local * glm::dvec4(p, 1));
  glm::dvec3 g;
  if (ins.op == Op::Height) {
    r.value = height_[size_t(l.index)].object->value(x, &g);
  } else if (ins.op == Op::Expr) {
    thread_local std::vector<expr::Gradient> scratch;
    const expr::Gradient e = expr::eval_gradient(*t.exprs[ins.a], x.x, x.y, x.z, scratch, expr_[size_t(l.index)].depth_axes != 7);
    r.value = leaf_value(e.value), g = glm::dvec3(e.dx, e.dy, e.dz);
  } else if (ins.op == Op::Quadric) {
    r.value = quadric_local_[l.index].eval(x), g = quadric_local_[l.index].gradient(x);
  } else if (ins.op == Op::Polynomial) {
    r.value = poly_local_[l.index].eval(x), g = poly_local_[l.index].gradient(x);
  } else {
    r.value = freeform_local_[l.index].eval(x), g = freeform_local_[l.index].gradient(x);
  }
  r.gradient = l.gradient_to_world * g;
  return r;
}

glm::dvec3 WorkScene::gradient_world_other(const Tape& t, const Instr& ins, const glm::dvec3& p, const PixelProgram* program) const {
  const Leaf& l = leaves_[ins.leaf];
  if (ins.op == Op::Grid || ins.op == Op::Height || ins.op == Op::Expr) return sample_leaf(t, ins, p, program).gradient;
  glm::dvec3 x = glm::dvec3(l.world_to_local * glm::dvec4(p, 1));
  glm::dvec3 g = ins.op == Op::Polynomial ? poly_local_[l.index].gradient(x) : freeform_local_[l.index].gradient(x);
  return l.gradient_to_world * g;
}

void WorkScene::gradients_world(const Tape& t, const Instr& leaf, const glm::dvec3* p, glm::dvec3* g, int n) const {
  if (leaf.op == Op::Quadric) {
    // A copy, so its coefficients stay in registers: the stores to g could alias the scene's.
    const Quadric q = quadric_world_[size_t(leaves_[leaf.leaf].index)];
    for (int k = 0; k < n; ++k) g[k] = q.gradient(p[k]);
    return;
  }
  if (leaf.op == Op::Polynomial) {
    // The polynomial blocks' hits: the leaf's frames and polynomial looked up once, and two points
    // at a time through them, lane by lane glm's operations in glm's order (bit for bit its
    // values): the frames' products are most of a hit's normal.
    const Leaf& l = leaves_[leaf.leaf];
    const Polynomial& poly = poly_local_[size_t(l.index)];
    const glm::dmat4& w = l.world_to_local;
    const glm::dmat3& to_world = l.gradient_to_world;
    for (int k = 0; k < n; k += 2) {
      const int k1 = std::min(k + 1, n - 1);
      const Lanes2 pw[3] = {{p[k].x, p[k1].x}, {p[k].y, p[k1].y}, {p[k].z, p[k1].z}};
      Lanes2 x[3], d[3];
      for (int a = 0; a < 3; ++a) x[a] = (w[0][a] * pw[0] + w[1][a] * pw[1]) + (w[2][a] * pw[2] + w[3][a]);
      poly.gradient2(x, d);
      for (int a = 0; a < 3; ++a) {
        const Lanes2 ga = (to_world[0][a] * d[0] + to_world[1][a] * d[1]) + to_world[2][a] * d[2];
        g[k][a] = ga[0];
        if (k + 1 < n) g[k + 1][a] = ga[1];
      }
    }
    return;
  }
  if (leaf.op == Op::Expr) {
    // An expression block's hits: the tape's gradients at all of them at once
    // (expr::eval_gradients, sample_leaf()'s values bit for bit), in batches of the lanes' width.
    const Leaf& l = leaves_[leaf.leaf];
    const bool memo = expr_[size_t(l.index)].depth_axes != 7;
    thread_local std::vector<double> scratch;
    constexpr int K = expr::LanePoints::kLanes;
    for (int k0 = 0; k0 < n; k0 += K) {
      const int m = std::min(K, n - k0);
      double x[3][K];
      expr::Gradient e[K];
      for (int k = 0; k < m; ++k) {
        const glm::dvec3 local = glm::dvec3(l.world_to_local * glm::dvec4(p[k0 + k], 1));
        x[0][k] = local.x, x[1][k] = local.y, x[2][k] = local.z;
      }
      expr::eval_gradients(*t.exprs[leaf.a], m, x[0], x[1], x[2], memo, e, scratch);
      for (int k = 0; k < m; ++k) g[k0 + k] = l.gradient_to_world * glm::dvec3(e[k].dx, e[k].dy, e[k].dz);
    }
    return;
  }
  for (int k = 0; k < n; ++k) g[k] = gradient_world(t, leaf, p[k]);
}

WorkScene::PointSample WorkScene::sample_world(const Tape& t, const glm::dvec3& p,
                                               std::vector<PointSample>& v) const {
  if (t.code.size() == 1 && t.code[0].op != Op::Const) return sample_leaf(t, t.code[0], p);
  v.resize(t.code.size());
  for (size_t s = 0; s < t.code.size(); ++s) {
    const Instr& ins = t.code[s];
    PointSample r{0, glm::dvec3(0), -1};
    switch (ins.op) {
      case Op::Const:
        r.value = ins.p[0];
        break;
      case Op::Quadric:
      case Op::Polynomial:
      case Op::Freeform:
      case Op::Grid:
      case Op::Height:
      case Op::Expr:
        r = sample_leaf(t, ins, p);
        break;
      case Op::Max:
      case Op::Min: {
        r = v[t.args[ins.a]];
        for (uint32_t k = 1; k < ins.b; ++k) {
          const PointSample& c = v[t.args[ins.a + k]];
          if (ins.op == Op::Max ? c.value > r.value : c.value < r.value) r = c;
        }
        break;
      }
      case Op::Neg:
        r = v[ins.a];
        r.value = -r.value, r.gradient = -r.gradient;
        break;
      case Op::Add:
        // The surface (material, id) is the displaced object's, never the displacement's.
        r = v[ins.a];
        r.value += ins.p[0] * v[ins.b].value;
        r.gradient += ins.p[0] * v[ins.b].gradient;
        break;
      case Op::RUnion:
      case Op::RInter:
      case Op::Blend: {
        const PointSample &f1 = v[ins.a], &f2 = v[ins.b];
        bool is_union = ins.op != Op::RInter;
        double a = ins.op == Op::Blend ? 0.0 : ins.p[0];
        double sg = is_union ? 1 : -1;
        double root = std::sqrt(std::max(0.0, f1.value * f1.value + f2.value * f2.value - 2 * a * f1.value * f2.value));
        double d1, d2;
        if (root > 0) {
          d1 = (1 + sg * (f1.value - a * f2.value) / root) / (1 + a);
          d2 = (1 + sg * (f2.value - a * f1.value) / root) / (1 + a);
        } else {
          d1 = d2 = 0.5;
        }
        r.value = (f1.value + f2.value + sg * root) / (1 + a);
        if (ins.op == Op::Blend) {
          double u = f1.value / ins.p[1], w = f2.value / ins.p[2], den = 1 + u * u + w * w;
          r.value += ins.p[0] / den;
          d1 -= ins.p[0] * 2 * u / ins.p[1] / (den * den);
          d2 -= ins.p[0] * 2 * w / ins.p[2] / (den * den);
        }
        r.gradient = d1 * f1.gradient + d2 * f2.gradient;
        r.leaf = (is_union ? f1.value >= f2.value : f1.value <= f2.value) ? f1.leaf : f2.leaf;
        break;
      }
    }
    v[s] = r;
  }
  return v.back();
}

}  // namespace barcast
