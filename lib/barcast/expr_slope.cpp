// Slope and rounding bounds of expression tapes over boxes (the argument is in expr_slope.h).
#include "expr_slope.h"

#include <algorithm>
#include <cmath>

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
    Interval d;
    double e;
    switch (ins.op) {
      case Opcode::X: d = dir.x, e = input_error.x; break;
      case Opcode::Y: d = dir.y, e = input_error.y; break;
      case Opcode::Z: d = dir.z, e = input_error.z; break;
      case Opcode::Const: d = 0.0, e = 0; break;
      case Opcode::Add: d = a.d + b.d, e = a.e + b.e + u * m + tiny; break;
      case Opcode::Sub: d = a.d - b.d, e = a.e + b.e + u * m + tiny; break;
      case Opcode::Mul:
        d = a.d * vb + va * b.d, e = a.e * vb.magnitude() + b.e * va.magnitude() + a.e * b.e + u * m + tiny;
        break;
      case Opcode::Div: {
        if (vb.lo <= 0 && vb.hi >= 0) return out;
        const double mb = std::min(std::fabs(vb.lo), std::fabs(vb.hi));
        if (!(b.e < 0.5 * mb)) return out;
        d = (a.d - v * b.d) * reciprocal(vb), e = (a.e + m * b.e) / (mb - b.e) + u * m + tiny;
        break;
      }
      case Opcode::Neg: d = -a.d, e = a.e; break;
      case Opcode::Abs: d = va.lo >= 0 ? a.d : va.hi <= 0 ? -a.d : hull(a.d, -a.d), e = a.e; break;
      case Opcode::Min: d = va.hi < vb.lo ? a.d : vb.hi < va.lo ? b.d : hull(a.d, b.d), e = std::max(a.e, b.e); break;
      case Opcode::Max: d = va.lo > vb.hi ? a.d : vb.lo > va.hi ? b.d : hull(a.d, b.d), e = std::max(a.e, b.e); break;
      case Opcode::Sqrt:
        // |sqrt(p) - sqrt(q)| <= |p - q| / sqrt(min) and <= sqrt(|p - q|) (at 0 too).
        if (va.lo > 0) {
          d = a.d * reciprocal(2.0 * sqrt_nonneg(va));
          e = std::min(a.e / std::sqrt(va.lo), std::sqrt(a.e)) * (1 + 0x1p-40) + u * m + tiny;
        } else if (a.d.lo == 0 && a.d.hi == 0) {
          d = 0.0, e = std::sqrt(a.e) * (1 + 0x1p-40) + u * m + tiny;
        } else {
          return out;  // an infinite slope at 0
        }
        break;
      case Opcode::Square: d = 2.0 * (va * a.d), e = 2 * va.magnitude() * a.e + a.e * a.e + u * m + tiny; break;
      case Opcode::Exp: d = v * a.d, e = (m * std::expm1(a.e) + libm * m) * (1 + 0x1p-40) + tiny; break;
      case Opcode::Log:
        if (!(va.lo > 0) || !(a.e < 0.5 * va.lo)) return out;
        d = a.d * reciprocal(va), e = a.e / (va.lo - a.e) * (1 + 0x1p-40) + libm * m + tiny;
        break;
      case Opcode::Sin: d = sin_cos_interval(va, true) * a.d, e = a.e + libm * m + tiny; break;
      case Opcode::Cos: d = -(sin_cos_interval(va, false) * a.d), e = a.e + libm * m + tiny; break;
      case Opcode::Floor:
        // Constant over the box only if no integer lies within the operand's values and errors.
        if (std::floor(va.lo - a.e) != std::floor(va.hi + a.e)) return out;
        d = 0.0, e = 0;
        break;
      default:
        return out;  // tan, atan2, noise: not bounded here
    }
    if (!finite(d) || !std::isfinite(e)) return out;
    cells[i] = {d, e};
  }
  out.valid = true;
  out.slope = cells[n - 1].d;
  out.rounding = cells[n - 1].e;
  return out;
}

void StepProof::build(const Tape& t) {
  nodes_.clear(), slot_.clear();
  if (!t.empty()) add(t, uint32_t(t.size() - 1), false, kMaxTerms);
}

int StepProof::add(const Tape& t, uint32_t slot, bool positive, int budget) {
  const Instr& ins = t.code[slot];
  if (ins.op == Opcode::Neg) return add(t, ins.a, !positive, budget);
  if (!((ins.op == Opcode::Min || ins.op == Opcode::Max) && budget >= 2)) {
    slot_.push_back(slot);
    nodes_.push_back({Node::kTerm, positive, int(slot_.size() - 1), 0, 0});
    return int(nodes_.size() - 1);
  }
  // Operand a leaves operand b a term at least.
  const size_t before = slot_.size();
  const int a = add(t, ins.a, positive, budget - 1);
  const int b = add(t, ins.b, positive, budget - int(slot_.size() - before));
  // min < 0 where either is; max < 0 where both are; > 0 the other way round.
  const bool any = (ins.op == Opcode::Min) != positive;
  nodes_.push_back({any ? Node::kAny : Node::kAll, positive, 0, a, b});
  return int(nodes_.size() - 1);
}

void StepProof::set_bounds(const std::vector<SlopeCell>& cells) {
  slope_.resize(slot_.size()), rounding_.resize(slot_.size());
  for (size_t k = 0; k < slot_.size(); ++k) slope_[k] = cells[slot_[k]].d.magnitude(), rounding_[k] = 2 * cells[slot_[k]].e;
}

void StepProof::keep(const double* const* values, int width) {
  for (size_t k = 0; k < slot_.size(); ++k) std::copy_n(values[k], width, before_[k]);
}

template <int W>
uint64_t StepProof::prove_lanes(const double* const* values, double h) const {
  uint64_t ok[kMaxNodes];
  for (size_t i = 0; i < nodes_.size(); ++i) {
    const Node& node = nodes_[i];
    if (node.kind == Node::kTerm) {
      const double* fa = before_[node.term];
      const double* fb = values[node.term];
      // (A NaN value proves nothing: both comparisons are false.)
      // The margin L h + 2E, rounded up.
      const size_t k = size_t(node.term);
      const double m = (slope_[k] * h + rounding_[k]) * (1 + 0x1p-40) + 0x1p-1022;
      const uint64_t bits = node.positive ? sum_sign_bits<true>(fa, fb, -m, W) : sum_sign_bits<false>(fa, fb, m, W);
      ok[i] = bits;
    } else {
      ok[i] = node.kind == Node::kAny ? ok[node.a] | ok[node.b] : ok[node.a] & ok[node.b];
    }
  }
  return ok[nodes_.size() - 1];
}

uint64_t StepProof::prove(const double* const* values, int width, double h) const {
  switch (width) {
    case 4: return prove_lanes<4>(values, h);
    case 8: return prove_lanes<8>(values, h);
    case 16: return prove_lanes<16>(values, h);
    case 32: return prove_lanes<32>(values, h);
    default: return prove_lanes<kLanes>(values, h);
  }
}

}  // namespace barcast::expr
