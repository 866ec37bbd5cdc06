// Slope and rounding bounds of expression tapes over boxes (the argument is in expr_slope.h).
#include "expr_slope.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "expr_eval.h"
#include "lane_bits.h"

namespace barcast::expr {

namespace {

bool finite(Interval a) { return std::isfinite(a.lo) && std::isfinite(a.hi); }

}  // namespace

SlopeBound slope_bound(const Tape& t, Interval x, Interval y, Interval z, const glm::dvec3& dir,
                       const glm::dvec3& input_error, std::vector<Interval>& values, std::vector<SlopeCell>& cells) {
  SlopeBound out;
  if (t.empty()) return out;
  // A root that may be NaN somewhere in the box has lo = -inf (expr_eval.h): then nothing holds.
  if (!finite(eval_interval(t, x, y, z, values))) return out;
  const size_t n = t.size();
  cells.resize(n);
  // An ulp where IEEE rounds by half of one; the error bounds' own roundings (relative 1e-16 of
  // each) are far inside that slack. `tiny` covers underflow.
  constexpr double u = 0x1p-52, tiny = 0x1p-1022;
  constexpr double libm = kLibmUlps * u;
  for (size_t i = 0; i < n; ++i) {
    const Instr& ins = t.code[i];
    const Interval v = values[i];
    if (!finite(v)) return out;
    const double m = v.magnitude();
    const SlopeCell& a = cells[ins.a];
    const SlopeCell& b = cells[ins.b];
    const Interval va = values[ins.a], vb = values[ins.b];
    SlopeCell r;
    Interval& d = r.d;
    Interval& dd = r.dd;
    double& e = r.e;
    // The jumps of an operand's slope scaled by a factor over `s`: kept, swapped or both.
    auto jumps = [&r](const SlopeCell& x, Interval s) {
      const bool any = x.kinks_up || x.kinks_down;
      r.kinks_up |= s.lo >= 0 ? x.kinks_up : s.hi <= 0 ? x.kinks_down : any;
      r.kinks_down |= s.lo >= 0 ? x.kinks_down : s.hi <= 0 ? x.kinks_up : any;
    };
    auto same = [&r](const SlopeCell& x, bool swapped) {
      r.kinks_up = swapped ? x.kinks_down : x.kinks_up, r.kinks_down = swapped ? x.kinks_up : x.kinks_down;
    };
    switch (ins.op) {
      case Opcode::X: d = dir.x, e = input_error.x; break;
      case Opcode::Y: d = dir.y, e = input_error.y; break;
      case Opcode::Z: d = dir.z, e = input_error.z; break;
      case Opcode::Const: d = 0.0, e = 0; break;
      case Opcode::Add:
        d = a.d + b.d, dd = a.dd + b.dd, e = a.e + b.e + u * m + tiny;
        r.kinks_up = a.kinks_up || b.kinks_up, r.kinks_down = a.kinks_down || b.kinks_down;
        break;
      case Opcode::Sub:
        d = a.d - b.d, dd = a.dd - b.dd, e = a.e + b.e + u * m + tiny;
        r.kinks_up = a.kinks_up || b.kinks_down, r.kinks_down = a.kinks_down || b.kinks_up;
        break;
      case Opcode::Mul:
        d = a.d * vb + va * b.d, e = a.e * vb.magnitude() + b.e * va.magnitude() + a.e * b.e + u * m + tiny;
        dd = a.dd * vb + 2.0 * (a.d * b.d) + va * b.dd;
        jumps(a, vb), jumps(b, va);
        break;
      case Opcode::Div: {
        if (vb.lo <= 0 && vb.hi >= 0) return out;
        const double mb = std::min(std::fabs(vb.lo), std::fabs(vb.hi));
        if (!(b.e < 0.5 * mb)) return out;
        const Interval inv = reciprocal(vb);
        d = (a.d - v * b.d) * inv, e = (a.e + m * b.e) / (mb - b.e) + u * m + tiny;
        // (a / b)'' = (a'' - 2 r' b' - r b'') / b.
        dd = (a.dd - 2.0 * (d * b.d) - v * b.dd) * inv;
        jumps(a, inv), jumps(b, -(v * inv));
        break;
      }
      case Opcode::Neg: d = -a.d, dd = -a.dd, e = a.e, same(a, true); break;
      case Opcode::Abs:
        e = a.e;
        if (va.lo >= 0) d = a.d, dd = a.dd, same(a, false);
        else if (va.hi <= 0) d = -a.d, dd = -a.dd, same(a, true);
        else d = hull(a.d, -a.d), dd = hull(a.dd, -a.dd), r.kinks_up = true, r.kinks_down = a.kinks_up || a.kinks_down;
        break;
      case Opcode::Min:
      case Opcode::Max: {
        e = std::max(a.e, b.e);
        const bool first = ins.op == Opcode::Min ? va.hi < vb.lo : va.lo > vb.hi;
        const bool second = ins.op == Opcode::Min ? vb.hi < va.lo : vb.lo > va.hi;
        if (first) d = a.d, dd = a.dd, same(a, false);
        else if (second) d = b.d, dd = b.dd, same(b, false);
        else {
          // Where the two cross, max's slope jumps up and min's down.
          d = hull(a.d, b.d), dd = hull(a.dd, b.dd);
          r.kinks_up = a.kinks_up || b.kinks_up || ins.op == Opcode::Max;
          r.kinks_down = a.kinks_down || b.kinks_down || ins.op == Opcode::Min;
        }
        break;
      }
      case Opcode::Sqrt:
        // |sqrt(p) - sqrt(q)| <= |p - q| / sqrt(min) and <= sqrt(|p - q|) (at 0 too).
        if (va.lo > 0) {
          const Interval inv2r = reciprocal(2.0 * sqrt_nonneg(va));
          d = a.d * inv2r;
          e = std::min(a.e / std::sqrt(va.lo), std::sqrt(a.e)) * (1 + 0x1p-40) + u * m + tiny;
          dd = (a.dd - 2.0 * square(d)) * inv2r;  // r'' = (a'' - 2 r'^2) / (2 r)
          same(a, false);
        } else if (a.d.lo == 0 && a.d.hi == 0) {
          d = 0.0, e = std::sqrt(a.e) * (1 + 0x1p-40) + u * m + tiny;
          r.kinks_up = r.kinks_down = true;  // (a'' unknown here)
        } else {
          return out;  // an infinite slope at 0
        }
        break;
      case Opcode::Square:
        d = 2.0 * (va * a.d), e = 2 * va.magnitude() * a.e + a.e * a.e + u * m + tiny;
        dd = 2.0 * (square(a.d) + va * a.dd);
        jumps(a, va);
        break;
      case Opcode::Exp:
        d = v * a.d, e = (m * std::expm1(a.e) + libm * m) * (1 + 0x1p-40) + tiny;
        dd = v * (a.dd + square(a.d));
        same(a, false);
        break;
      case Opcode::Log: {
        if (!(va.lo > 0) || !(a.e < 0.5 * va.lo)) return out;
        const Interval inv = reciprocal(va);
        d = a.d * inv, e = a.e / (va.lo - a.e) * (1 + 0x1p-40) + libm * m + tiny;
        dd = a.dd * inv - square(d);
        same(a, false);
        break;
      }
      case Opcode::Sin: {
        const Interval c = sin_cos_interval(va, true);  // (v is sin over the box)
        d = c * a.d, e = a.e + libm * m + tiny;
        dd = c * a.dd - v * square(a.d);
        jumps(a, c);
        break;
      }
      case Opcode::Cos: {
        const Interval minus_sin = -sin_cos_interval(va, false);  // (v is cos over the box)
        d = minus_sin * a.d, e = a.e + libm * m + tiny;
        dd = minus_sin * a.dd - v * square(a.d);
        jumps(a, minus_sin);
        break;
      }
      case Opcode::Floor:
        // Constant over the box only if no integer lies within the operand's values and errors.
        if (std::floor(va.lo - a.e) != std::floor(va.hi + a.e)) return out;
        d = 0.0, e = 0;
        break;
      default:
        return out;  // tan, atan2, noise: not bounded here
    }
    if (!finite(d) || !std::isfinite(e)) return out;
    // A second derivative that overflowed bounds nothing (the slope still does).
    if (!finite(dd)) dd = 0.0, r.kinks_up = r.kinks_down = true;
    cells[i] = r;
  }
  out.valid = true;
  out.slope = cells[n - 1].d;
  out.rounding = cells[n - 1].e;
  return out;
}

void StepProof::build(const Tape& t) {
  nodes_.clear(), slot_.clear(), offset_.clear(), offset_error_.clear();
  if (!t.empty()) add(t, uint32_t(t.size() - 1), false, 0, 0, kMaxTerms);
}

int StepProof::add(const Tape& t, uint32_t slot, bool positive, double offset, double error, int budget) {
  // This node's condition: the slot's exact value + offset < 0 (> 0 where positive); `offset` is
  // the formula's constants summed in doubles, within `error` of their exact sum.
  const Instr& ins = t.code[slot];
  // (A constant is folded only while the offset stays far from overflow: the tests form 2 o and
  // o + margin, and an infinite one would prove anything.)
  auto constant = [&](uint32_t s, double& c) {
    return t.code[s].op == Opcode::Const && (c = t.code[s].value, std::fabs(offset + c) <= 0x1p1000);
  };
  auto shifted = [&](double o) { return error + std::fabs(o) * 0x1p-52 + 0x1p-1022; };
  double c = 0;
  switch (ins.op) {
    case Opcode::Neg: return add(t, ins.a, !positive, -offset, error, budget);  // -a + o < 0 where a - o > 0
    case Opcode::Add:
      if (constant(ins.b, c)) return add(t, ins.a, positive, offset + c, shifted(offset + c), budget);
      if (constant(ins.a, c)) return add(t, ins.b, positive, offset + c, shifted(offset + c), budget);
      break;
    case Opcode::Sub:
      if (constant(ins.b, c)) return add(t, ins.a, positive, offset - c, shifted(offset - c), budget);
      // c - a + o < 0 where a - (c + o) > 0
      if (constant(ins.a, c)) return add(t, ins.b, !positive, -(offset + c), shifted(offset + c), budget);
      break;
    default: break;
  }
  const bool abs = ins.op == Opcode::Abs, min_max = ins.op == Opcode::Min || ins.op == Opcode::Max;
  if (!((abs || min_max) && budget >= 2)) {
    slot_.push_back(slot), offset_.push_back(offset), offset_error_.push_back(error);
    nodes_.push_back({Node::kTerm, positive, int(slot_.size() - 1), 0, 0});
    return int(nodes_.size() - 1);
  }
  // Operand a leaves operand b a term at least.
  const size_t before = slot_.size();
  int a, b;
  bool any;
  if (abs) {
    // |a| + o < 0 where a + o < 0 and a - o > 0; |a| + o > 0 where a + o > 0 or a - o < 0. Each side
    // is smooth where |a| has its kink: the chord test holds on both.
    a = add(t, ins.a, positive, offset, error, budget - 1);
    b = add(t, ins.a, !positive, -offset, error, budget - int(slot_.size() - before));
    any = positive;
  } else {
    a = add(t, ins.a, positive, offset, error, budget - 1);
    b = add(t, ins.b, positive, offset, error, budget - int(slot_.size() - before));
    // min < 0 where either is; max < 0 where both are; > 0 the other way round.
    any = (ins.op == Opcode::Min) != positive;
  }
  nodes_.push_back({any ? Node::kAny : Node::kAll, positive, 0, a, b});
  return int(nodes_.size() - 1);
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

/// K of the chord test for a term proved < 0 (`above` false) or > 0, from its cell.
double bend(const SlopeCell& c, bool above) {
  if (above ? c.kinks_up : c.kinks_down) return kInf;
  return std::max(0.0, above ? c.dd.hi : -c.dd.lo);
}

/// The margins of the cone test (L h + 2 E) and the chord test (K h^2 / 8 + E), rounded up.
double cone_margin(double slope, double rounding2, double h) { return (slope * h + rounding2) * (1 + 0x1p-40) + 0x1p-1022; }
double chord_margin(double k, double rounding2, double h) {
  return (k * (0.125 * h * h) + 0.5 * rounding2) * (1 + 0x1p-40) + 0x1p-1022;
}

/// A term's rounding bound, doubled (two values), with its offset's: the offset's own error, and
/// the roundings of adding it to the values (twice each) and of summing them, a few ulps of it.
double term_rounding2(const SlopeCell& c, double offset, double offset_error) {
  return 2 * c.e + 2 * offset_error + std::fabs(offset) * 0x1p-48;
}

/// A term's proof bits: the cone test (fa + fb + cone vs 0), or with `chord` it or the chord test
/// (fa + chord_at and fb + chord_at vs 0), `Above` for a term proved > 0; through AVX2 with Avx2.
template <int W, bool Avx2, bool Above>
uint64_t term_bits(const double* fa, const double* fb, double cone, bool chord, double chord_at) {
#if BARCAST_AVX2_LANE_BITS
  if constexpr (Avx2)
    return chord ? sum_or_both_sign_bits_avx2<Above>(fa, fb, cone, chord_at, W) : sum_sign_bits_avx2<Above>(fa, fb, cone, W);
#endif
  return chord ? sum_or_both_sign_bits<Above>(fa, fb, cone, chord_at, W) : sum_sign_bits<Above>(fa, fb, cone, W);
}

}  // namespace

void StepProof::set_bounds(const std::vector<SlopeCell>& cells) {
  const size_t n = slot_.size();
  slope_.resize(n), rounding_.resize(n), bend_below_.resize(n), bend_above_.resize(n);
  for (size_t k = 0; k < n; ++k) {
    const SlopeCell& c = cells[slot_[k]];
    slope_[k] = c.d.magnitude(), rounding_[k] = term_rounding2(c, offset_[k], offset_error_[k]);
    bend_below_[k] = bend(c, false), bend_above_[k] = bend(c, true);
  }
}

void StepProof::keep(const double* const* values, int width) {
  for (size_t k = 0; k < slot_.size(); ++k) std::copy_n(values[k], width, before_[k]);
}

template <int W, bool Avx2>
uint64_t StepProof::prove_node(int i, const double* const* values, double h, uint64_t need) const {
  const Node& node = nodes_[size_t(i)];
  if (node.kind == Node::kTerm) {
    const double* fa = before_[node.term];
    const double* fb = values[node.term];
    // (A NaN value proves nothing: every comparison is false.)
    const size_t k = size_t(node.term);
    const double o = offset_[k], m = cone_margin(slope_[k], rounding_[k], h);
    const double bend = node.positive ? bend_above_[k] : bend_below_[k];
    const bool chord = bend < kInf;
    const double mc = chord ? chord_margin(bend, rounding_[k], h) : 0;
    return node.positive ? term_bits<W, Avx2, true>(fa, fb, 2 * o - m, chord, o - mc)
                         : term_bits<W, Avx2, false>(fa, fb, 2 * o + m, chord, o + mc);
  }
  // The second operand only for the lanes the first leaves open: either proves an `any`, both an
  // `all`. (Every bit returned is a proof; lanes outside `need` may miss theirs.)
  const uint64_t a = prove_node<W, Avx2>(node.a, values, h, need);
  if (node.kind == Node::kAny) {
    const uint64_t open = need & ~a;
    return open ? a | prove_node<W, Avx2>(node.b, values, h, open) : a;
  }
  const uint64_t open = need & a;
  return open ? a & prove_node<W, Avx2>(node.b, values, h, open) : 0;
}

uint64_t StepProof::prove(const double* const* values, int width, double h, uint64_t need) const {
  if (nodes_.empty()) return 0;
  const int root = int(nodes_.size() - 1);
#if BARCAST_AVX2_LANE_BITS
  if (cpu_has_avx2()) return prove_width<true>(root, values, width, h, need);
#endif
  return prove_width<false>(root, values, width, h, need);
}

template <bool Avx2>
uint64_t StepProof::prove_width(int root, const double* const* values, int width, double h, uint64_t need) const {
  switch (width) {
    case 4: return prove_node<4, Avx2>(root, values, h, need);
    case 8: return prove_node<8, Avx2>(root, values, h, need);
    case 16: return prove_node<16, Avx2>(root, values, h, need);
    case 32: return prove_node<32, Avx2>(root, values, h, need);
    default: return prove_node<kLanes, Avx2>(root, values, h, need);
  }
}

}  // namespace barcast::expr
