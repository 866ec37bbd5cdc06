#pragma once
/// A scene flattened for evaluation: a postfix list of instructions over leaves (quadrics,
/// polynomials, freeforms, grids, height grids, expressions) and combinators (min/max, negation, R-functions, blend).
///
/// Like fidget's tapes, a tape is simplified per bar: a child decided over the bar's whole remaining
/// column is dropped (or its node replaced by a constant), and the simplified tape is what every
/// sub-bar evaluates. Each instruction says whether its consumer needs its value or only its sign;
/// sign-only subtrees can be pruned much harder (a union with an inside child is inside).
#include <cstdint>
#include <memory>
#include <vector>

#include "interval.h"

namespace barcast {

namespace expr {
struct Tape;
}

enum class Op : uint8_t { Const, Quadric, Polynomial, Freeform, Grid, Height, Expr, Max, Min, Neg, RUnion, RInter, Blend, Add };

struct Instr {
  Op op = Op::Const;
  bool value = false;  ///< the consumer needs the true value, not only the sign
  uint32_t leaf = 0;   ///< leaves: index into the scene's leaf table
  uint32_t a = 0;      ///< Max/Min/Freeform: first entry in args; Neg/binary: first child slot; Expr: index in exprs
  uint32_t b = 0;      ///< Max/Min/Freeform: entry count; binary: second child slot
  double p[3] = {0, 0, 0};  ///< Const: value; RUnion/RInter: alpha; Blend: a0, a1, a2; Add: amplitude
};

struct Tape {
  std::vector<Instr> code;      ///< postfix: children before parents, root last
  std::vector<uint32_t> args;   ///< Max/Min child slots; Freeform active perturbation indices
  /// Expression leaves' own tapes, pruned with the scene tape (shared while unchanged).
  std::vector<std::shared_ptr<const expr::Tape>> exprs;
  bool empty() const { return code.empty(); }
  const Instr& root() const { return code.back(); }
  void clear() { code.clear(), args.clear(), exprs.clear(); }
  /// Instructions to evaluate: the scene's plus its expressions' (what tape pruning shortens).
  size_t length() const;
};

/// expr::dependent_on()'s list of a tape's instructions that depend on some of its axes, remade only
/// when the tape or the axes change (the tape is held, so that no other takes its address meanwhile).
struct DependentList {
  std::vector<uint32_t> list;
  std::shared_ptr<const expr::Tape> tape;
  unsigned axes = 0;
  const std::vector<uint32_t>& of(const std::shared_ptr<const expr::Tape>& t, unsigned a);
};

/// Results of evaluating a tape over one region: one interval per instruction, plus for each
/// freeform perturbation (by args entry) whether it can be non-zero there.
struct TapeRanges {
  std::vector<Interval> slot;
  std::vector<uint8_t> perturbation_active;
  int grid_depth = -1;  ///< deepest VDB tree level a grid leaf's bound read (3: leaf nodes); -1 no grid
  int height_finest = -1;  ///< finest pyramid level a height grid's bound read (0: cells); -1 no height grid
  /// Per expression (by Tape::exprs index): which operand each min/max took over the whole region
  /// (expr::eval_interval's choices), so simplify can prune the expression's own tape.
  std::vector<std::vector<uint8_t>> expr_choices;
  /// Per expression: its evaluator's slots over the last box (what a depth-only re-evaluation
  /// starts from, see WorkScene::bound), and the instructions that depend on M's depth there.
  std::vector<std::vector<Interval>> expr_scratch;
  std::vector<DependentList> expr_depth_dependent;
};

/// Builds `out` from `in` keeping only what can matter within the region `r` was computed over.
/// Returns false when nothing changed, so callers can keep using `in` (then `out` is scratch).
bool simplify(const Tape& in, const TapeRanges& r, Tape& out);

/// Combinators on scalars and intervals: one definition shared by every evaluator.
double r_union(double f1, double f2, double alpha);
double r_intersection(double f1, double f2, double alpha);
double blend_bump(double f1, double f2, const double p[3]);
/// Both R-functions are non-decreasing in each argument (|alpha| <= 1), so bounds map directly.
Interval r_union(Interval f1, Interval f2, double alpha);
Interval r_intersection(Interval f1, Interval f2, double alpha);
Interval blend_bump(Interval f1, Interval f2, const double p[3]);
inline double max(double a, double b) { return a > b ? a : b; }
inline double min(double a, double b) { return a < b ? a : b; }

/// The value of a combinator instruction from its children's values (`slot(s)`: the value of slot s),
/// for scalars and intervals alike; every evaluator shares it so their semantics cannot drift.
template <class V, class Slot>
V combine(const Instr& ins, const Tape& t, Slot slot) {
  switch (ins.op) {
    case Op::Max:
    case Op::Min: {
      V r = slot(t.args[ins.a]);
      for (uint32_t k = 1; k < ins.b; ++k) {
        V c = slot(t.args[ins.a + k]);
        r = ins.op == Op::Max ? max(r, c) : min(r, c);
      }
      return r;
    }
    case Op::Neg:
      return -slot(ins.a);
    case Op::RUnion:
      return r_union(slot(ins.a), slot(ins.b), ins.p[0]);
    case Op::RInter:
      return r_intersection(slot(ins.a), slot(ins.b), ins.p[0]);
    case Op::Blend:
      return r_union(slot(ins.a), slot(ins.b), 0.0) + blend_bump(slot(ins.a), slot(ins.b), ins.p);
    case Op::Add:  // displacement: f + amplitude * d
      return slot(ins.a) + ins.p[0] * slot(ins.b);
    default:
      return V(ins.p[0]);  // Const
  }
}

}  // namespace barcast
