#include "tape.h"

#include <cmath>

#include "expr_eval.h"
#include "expr_tape.h"

namespace barcast {

double r_union(double f1, double f2, double a) {
  return (f1 + f2 + std::sqrt(std::max(0.0, f1 * f1 + f2 * f2 - 2 * a * f1 * f2))) / (1 + a);
}
double r_intersection(double f1, double f2, double a) {
  return (f1 + f2 - std::sqrt(std::max(0.0, f1 * f1 + f2 * f2 - 2 * a * f1 * f2))) / (1 + a);
}
double blend_bump(double f1, double f2, const double p[3]) {
  double u = f1 / p[1], v = f2 / p[2];
  return p[0] / (1 + u * u + v * v);
}

namespace {
// The scalar formulas are evaluated in a handful of operations; a relative margin of 2^-48 of the
// magnitudes involved encloses their rounding.
Interval enclose(double v, double mag) { return widen(Interval(v), (std::fabs(v) + mag) * 0x1p-48); }
}  // namespace

Interval r_union(Interval f1, Interval f2, double a) {
  if (a == 1) return max(f1, f2);
  return hull(enclose(r_union(f1.lo, f2.lo, a), std::fabs(f1.lo) + std::fabs(f2.lo)),
              enclose(r_union(f1.hi, f2.hi, a), std::fabs(f1.hi) + std::fabs(f2.hi)));
}
Interval r_intersection(Interval f1, Interval f2, double a) {
  if (a == 1) return min(f1, f2);
  return hull(enclose(r_intersection(f1.lo, f2.lo, a), std::fabs(f1.lo) + std::fabs(f2.lo)),
              enclose(r_intersection(f1.hi, f2.hi, a), std::fabs(f1.hi) + std::fabs(f2.hi)));
}
Interval blend_bump(Interval f1, Interval f2, const double p[3]) {
  Interval u = square((1.0 / p[1]) * f1), v = square((1.0 / p[2]) * f2);
  Interval den = Interval(1.0) + u + v;  // >= 1
  Interval r = p[0] * reciprocal(den);
  return r;
}

size_t Tape::length() const {
  size_t n = code.size();
  for (const auto& e : exprs) n += e->size();
  return n;
}

namespace {

struct Simplifier {
  const Tape& in;
  const TapeRanges& r;
  Tape& out;
  bool changed = false;

  uint32_t constant(double v) {
    Instr c;
    c.op = Op::Const;
    c.p[0] = v;
    out.code.push_back(c);
    return uint32_t(out.code.size() - 1);
  }
  uint32_t emit(Instr i) {
    out.code.push_back(i);
    return uint32_t(out.code.size() - 1);
  }
  bool is_const(uint32_t s) const { return out.code[s].op == Op::Const; }
  double const_value(uint32_t s) const { return out.code[s].p[0]; }

  // Rebuilds the subtree rooted at old slot `s`, returning its new slot.
  uint32_t visit(uint32_t s) {
    const Instr& ins = in.code[s];
    const Interval v = r.slot[s];
    if (!ins.value && ins.op != Op::Const) {
      // Only the sign matters here: a decided subtree is a constant.
      if (v.negative()) return changed = true, constant(-1);
      if (v.nonnegative()) return changed = true, constant(1);
    }
    switch (ins.op) {
      case Op::Const:
      case Op::Quadric:
      case Op::Polynomial:
      case Op::Grid:
      case Op::Height:
        return emit(ins);
      case Op::Expr: {
        // The min/max decided over the region leave the expression's tape for every sub-bar.
        Instr n = ins;
        n.a = uint32_t(out.exprs.size());
        const std::shared_ptr<const expr::Tape>& e = in.exprs[ins.a];
        const std::vector<uint8_t>& choices = r.expr_choices[ins.a];
        bool decided = false;
        for (uint8_t c : choices) decided |= c != 0;
        if (decided) {
          auto pruned = std::make_shared<const expr::Tape>(expr::prune(*e, choices));
          if (pruned->size() < e->size()) {
            changed = true;
            out.exprs.push_back(std::move(pruned));
            return emit(n);
          }
        }
        out.exprs.push_back(e);
        return emit(n);
      }
      case Op::Freeform: {
        Instr n = ins;
        n.a = uint32_t(out.args.size());
        for (uint32_t k = 0; k < ins.b; ++k)
          if (r.perturbation_active[ins.a + k]) out.args.push_back(in.args[ins.a + k]);
        n.b = uint32_t(out.args.size()) - n.a;
        if (n.b != ins.b) changed = true;
        return emit(n);
      }
      case Op::Max:
      case Op::Min: {
        bool is_max = ins.op == Op::Max;
        // Value mode: drop children that cannot be the extreme anywhere in the region.
        double bar = is_max ? -INFINITY : INFINITY;
        if (ins.value)
          for (uint32_t k = 0; k < ins.b; ++k) {
            Interval c = r.slot[in.args[ins.a + k]];
            bar = is_max ? std::max(bar, c.lo) : std::min(bar, c.hi);
          }
        std::vector<uint32_t> kept;
        for (uint32_t k = 0; k < ins.b; ++k) {
          uint32_t cs = in.args[ins.a + k];
          Interval c = r.slot[cs];
          bool drop = ins.value ? (is_max ? c.hi < bar : c.lo > bar)
                                : (is_max ? c.negative() : c.nonnegative());
          if (drop) {
            changed = true;
            continue;
          }
          uint32_t ns = visit(cs);
          if (!ins.value && is_const(ns)) {
            double cv = const_value(ns);
            if (is_max ? cv >= 0 : cv < 0) return constant(cv);
            changed = true;
            continue;
          }
          kept.push_back(ns);
        }
        if (kept.empty()) return changed = true, constant(is_max ? -1 : 1);
        if (kept.size() == 1) {
          if (ins.b != 1) changed = true;
          return kept[0];
        }
        Instr n = ins;
        n.a = uint32_t(out.args.size());
        n.b = uint32_t(kept.size());
        out.args.insert(out.args.end(), kept.begin(), kept.end());
        return emit(n);
      }
      case Op::Neg: {
        uint32_t c = visit(ins.a);
        if (is_const(c)) return constant(-const_value(c));
        Instr n = ins;
        n.a = c;
        return emit(n);
      }
      case Op::RUnion:
      case Op::RInter: {
        bool is_union = ins.op == Op::RUnion;
        if (!ins.value) {
          // The sign of an R-function is the sign of the Boolean operation on its arguments' signs.
          Interval c1 = r.slot[ins.a], c2 = r.slot[ins.b];
          bool dead1 = is_union ? c1.negative() : c1.nonnegative();
          bool dead2 = is_union ? c2.negative() : c2.nonnegative();
          if (dead1) return changed = true, visit(ins.b);
          if (dead2) return changed = true, visit(ins.a);
        }
        Instr n = ins;
        n.a = visit(ins.a);
        n.b = visit(ins.b);
        return emit(n);
      }
      case Op::Blend:
      case Op::Add: {
        Instr n = ins;
        n.a = visit(ins.a);
        n.b = visit(ins.b);
        return emit(n);
      }
    }
    return emit(ins);
  }
};

}  // namespace

bool simplify(const Tape& in, const TapeRanges& r, Tape& out) {
  out.clear();
  Simplifier s{in, r, out};
  s.visit(uint32_t(in.code.size() - 1));
  if (!s.changed && out.code.size() == in.code.size()) return false;
  return true;
}

const std::vector<uint32_t>& DependentList::of(const std::shared_ptr<const expr::Tape>& t, unsigned a) {
  if (tape != t || axes != a) expr::dependent_on(*t, a, list), tape = t, axes = a;
  return list;
}

}  // namespace barcast
