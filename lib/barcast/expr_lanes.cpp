// Lockstep evaluation of an expression tape over lanes (expr_lanes.h).
#include "expr_lanes.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "expr_eval.h"
#include "expr_memo.h"
#include "lane_bits.h"
#include "noise.h"

namespace barcast::expr {

namespace {

// An operation of the lane arithmetic: what apply() computes, inlined.
template <Opcode Op>
[[gnu::always_inline]] inline double arith(double a, double b) {
  if constexpr (Op == Opcode::Add) return a + b;
  if constexpr (Op == Opcode::Sub) return a - b;
  if constexpr (Op == Opcode::Mul) return a * b;
  if constexpr (Op == Opcode::Div) return a / b;
  if constexpr (Op == Opcode::Neg) return -a;
  if constexpr (Op == Opcode::Abs) return std::fabs(a);
  if constexpr (Op == Opcode::Min) return min_op(a, b);
  if constexpr (Op == Opcode::Max) return max_op(a, b);
  if constexpr (Op == Opcode::Sqrt) return std::sqrt(a);
  if constexpr (Op == Opcode::Square) return a * a;
}

/// One arithmetic instruction over W lanes (a constant trip count: the loop vectorises whole); an
/// operand whose `Scalar` flag is set is the same in every lane and read once (a[0] or b[0]). The
/// lanes from lanes() to W hold whatever they held.
template <Opcode Op, int W, bool ScalarA, bool ScalarB>
BARCAST_AVX2_CLONES void arith_kernel(double* __restrict r, const double* __restrict a, const double* __restrict b) {
  const double a0 = a[0], b0 = b[0];
  for (int l = 0; l < W; ++l) r[l] = arith<Op>(ScalarA ? a0 : a[l], ScalarB ? b0 : b[l]);
}

template <Opcode Op, int W>
LanePoints::Kernel kernel_of(bool scalar_a, bool scalar_b) {
  if (scalar_a) return scalar_b ? nullptr : arith_kernel<Op, W, true, false>;
  return scalar_b ? arith_kernel<Op, W, false, true> : arith_kernel<Op, W, false, false>;
}

template <int W>
LanePoints::Kernel kernel_of(Opcode op, bool scalar_a, bool scalar_b) {
  switch (op) {
    case Opcode::Add: return kernel_of<Opcode::Add, W>(scalar_a, scalar_b);
    case Opcode::Sub: return kernel_of<Opcode::Sub, W>(scalar_a, scalar_b);
    case Opcode::Mul: return kernel_of<Opcode::Mul, W>(scalar_a, scalar_b);
    case Opcode::Div: return kernel_of<Opcode::Div, W>(scalar_a, scalar_b);
    case Opcode::Min: return kernel_of<Opcode::Min, W>(scalar_a, scalar_b);
    case Opcode::Max: return kernel_of<Opcode::Max, W>(scalar_a, scalar_b);
    // Unary: the operand is the lanes (a mixed or fixed instruction's only operand varies).
    case Opcode::Neg: return scalar_a ? nullptr : arith_kernel<Opcode::Neg, W, false, true>;
    case Opcode::Abs: return scalar_a ? nullptr : arith_kernel<Opcode::Abs, W, false, true>;
    case Opcode::Sqrt: return scalar_a ? nullptr : arith_kernel<Opcode::Sqrt, W, false, true>;
    case Opcode::Square: return scalar_a ? nullptr : arith_kernel<Opcode::Square, W, false, true>;
    default: return nullptr;  // libm, floor and noise: lane by lane (run())
  }
}

LanePoints::Kernel kernel_for(int width, Opcode op, bool scalar_a, bool scalar_b) {
  switch (width) {
    case 4: return kernel_of<4>(op, scalar_a, scalar_b);
    case 8: return kernel_of<8>(op, scalar_a, scalar_b);
    case 16: return kernel_of<16>(op, scalar_a, scalar_b);
    case 32: return kernel_of<32>(op, scalar_a, scalar_b);
    default: return kernel_of<LanePoints::kLanes>(op, scalar_a, scalar_b);
  }
}

}  // namespace

bool LanePoints::reset(const Tape& t, unsigned lane_axes, unsigned step_axes) {
  tape_ = nullptr;
  if ((lane_axes & step_axes) || t.inputs.size() != t.size() || t.empty()) return false;
  tape_ = &t;
  lane_axes_ = lane_axes, step_axes_ = step_axes;
  const size_t n = t.size();
  class_.resize(n);
  fixed_.clear(), shared_.clear(), mixed_.clear(), constant_.clear(), wanted_.clear();
  for (uint32_t i = 0; i < n; ++i) {
    const bool lane = t.inputs[i] & lane_axes, step = t.inputs[i] & step_axes;
    const Class c = lane ? (step ? kMixed : kFixed) : (step ? kShared : kConstant);
    class_[i] = c;
    (c == kConstant ? constant_ : c == kFixed ? fixed_ : c == kShared ? shared_ : mixed_).push_back(i);
  }
  slots_.assign(n * kLanes, 0.0);
  width_ = 0;
  want(uint32_t(n - 1));
  return true;
}

void LanePoints::want(uint32_t i) {
  if (class_[i] == kShared) wanted_.push_back(i);
}

void LanePoints::compile() {
  // Shared operands stay in lane 0 of their slots (step() fills no other); constants are broadcast
  // by set_lanes() but read as scalars too, which spares a load a lane.
  auto scalar = [&](uint32_t s) { return class_[s] == kShared || class_[s] == kConstant; };
  program_.clear();
  for (uint32_t i : mixed_) {
    const Instr& ins = tape_->code[i];
    const bool sa = scalar(ins.a), sb = arity(ins.op) < 2 || scalar(ins.b);
    program_.push_back({kernel_for(width_, ins.op, sa, sb), slot(i), slot(ins.a), slot(ins.b), i});
  }
}

void LanePoints::run(uint32_t i, int n) {
  const Instr& ins = tape_->code[i];
  double* r = slot(i);
  // Lane by lane, an operand that is the same in every lane read from lane 0 (step() fills no
  // other lane of a shared slot).
  auto stride = [&](uint32_t s) { return class_[s] == kShared ? 0 : 1; };
  const double *a = slot(ins.a), *b = slot(ins.b), *c = slot(ins.c);
  const int ka = stride(ins.a), kb = stride(ins.b), kc = stride(ins.c);
  switch (ins.op) {
    case Opcode::Sin: for (int l = 0; l < n; ++l) r[l] = sin_cos_memo(a[ka * l], false); return;
    case Opcode::Cos: for (int l = 0; l < n; ++l) r[l] = sin_cos_memo(a[ka * l], true); return;
    default: for (int l = 0; l < n; ++l) r[l] = apply(ins.op, a[ka * l], b[kb * l], c[kc * l]); return;
  }
}

void LanePoints::lanes_of(uint32_t i, int n) {
  const Instr& ins = tape_->code[i];
  const Kernel k = kernel_for(width_, ins.op, false, arity(ins.op) < 2);
  if (k) k(slot(i), slot(ins.a), slot(ins.b));
  else run(i, n);
}

void LanePoints::set_lanes(int n, const double* x, const double* y, const double* z) {
  int width = 4;
  while (width < n) width *= 2;
  n_ = n;
  if (width != width_) width_ = width, compile();
  // (Every loop over the lanes runs over width_ of them: no lane past it is read.)
  const double* in[3] = {x, y, z};
  for (int k = 0; k < 3; ++k)
    for (int l = 0; l < width_; ++l) in_[k][l] = (lane_axes_ >> k & 1) ? in[k][l < n ? l : 0] : in[k][0];
  auto input = [&](uint32_t i, int k) { std::copy_n(in_[k], width_, slot(i)); };
  // Constants and inputs that no lane or step moves: the same everywhere, broadcast.
  for (uint32_t i : constant_) {
    const Instr& ins = tape_->code[i];
    switch (ins.op) {
      case Opcode::Const: std::fill_n(slot(i), width_, ins.value); break;
      case Opcode::X: input(i, 0); break;
      case Opcode::Y: input(i, 1); break;
      case Opcode::Z: input(i, 2); break;
      default: lanes_of(i, width_); break;
    }
  }
  // (A fixed instruction's operands are constants, broadcast, or fixed: lanes all.)
  for (uint32_t i : fixed_) {
    const Opcode op = tape_->code[i].op;
    if (op == Opcode::X || op == Opcode::Y || op == Opcode::Z) input(i, int(op) - int(Opcode::X));
    else lanes_of(i, n);
  }
}

void LanePoints::step(double sx, double sy, double sz) {
  const double s[3] = {sx, sy, sz};
  for (uint32_t i : shared_) {
    const Instr& ins = tape_->code[i];
    double v;
    switch (ins.op) {
      case Opcode::X: case Opcode::Y: case Opcode::Z: v = s[int(ins.op) - int(Opcode::X)]; break;
      case Opcode::Sin: case Opcode::Cos: v = sin_cos_memo(slot(ins.a)[0], ins.op == Opcode::Cos); break;
      default: v = apply(ins.op, slot(ins.a)[0], slot(ins.b)[0], slot(ins.c)[0]); break;
    }
    slot(i)[0] = v;
  }
  for (const Step& p : program_) {
    if (p.kernel) p.kernel(p.r, p.a, p.b);
    else run(p.slot, n_);
  }
  for (uint32_t i : wanted_) std::fill_n(slot(i) + 1, width_ - 1, slot(i)[0]);
}

BARCAST_AVX2_CLONES void eval_gradients(const Tape& t, int n, const double* x, const double* y, const double* z, bool memo,
                    Gradient* out, std::vector<double>& scratch) {
  constexpr int K = LanePoints::kLanes;
  if (t.empty() || n <= 0) return;
  // Per instruction four blocks of K lanes: value, d/dx, d/dy, d/dz. The arithmetic runs over the
  // used lanes rounded up to even (the extra lane's inputs are lane 0's).
  const int m = (n + 1) & ~1;
  scratch.resize(t.size() * 4 * K);
  auto cell = [&](uint32_t i) { return scratch.data() + size_t(i) * 4 * K; };
  auto sin_of = [&](double v) { return memo ? sin_cos_memo(v, false) : std::sin(v); };
  auto cos_of = [&](double v) { return memo ? sin_cos_memo(v, true) : std::cos(v); };
  // As gradient_pass(): terms with a zero factor are skipped, so an infinite derivative elsewhere
  // cannot make 0 * inf.
  auto term = [](double k, double d) { return k == 0 ? 0.0 : k * d; };
  const double* in[3] = {x, y, z};
  double ka[K], kb[K];
  const bool masked = t.inputs.size() == t.size();
  for (uint32_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    // The axes the value depends on: the others' derivatives are 0 (gradient_pass() sets them so).
    const unsigned mask = masked ? t.inputs[i] : 7u;
    double* __restrict v = cell(i);
    double* __restrict d = v + K;  // d[a * K + l]: the derivative along axis a
    const double* __restrict av = cell(ins.a);
    const double* __restrict bv = cell(ins.b);
    const double* __restrict ad = av + K;
    const double* __restrict bd = bv + K;
    // f(a) for the axes in the mask, zeros for the others.
    auto along = [&](auto f) {
      for (int a = 0; a < 3; ++a) {
        if (mask >> a & 1) f(a);
        else std::fill_n(d + a * K, m, 0.0);
      }
    };
    auto constant = [&](double c) {
      for (int l = 0; l < m; ++l) v[l] = c;
      for (int a = 0; a < 3; ++a) std::fill_n(d + a * K, m, 0.0);
    };
    switch (ins.op) {
      case Opcode::X: case Opcode::Y: case Opcode::Z: {
        const int axis = int(ins.op) - int(Opcode::X);
        for (int l = 0; l < m; ++l) v[l] = in[axis][l < n ? l : 0];
        for (int a = 0; a < 3; ++a) std::fill_n(d + a * K, m, a == axis ? 1.0 : 0.0);
        continue;
      }
      case Opcode::Const: constant(ins.value); continue;
      case Opcode::Add:
        for (int l = 0; l < m; ++l) v[l] = av[l] + bv[l];
        along([&](int a) {
          for (int l = 0; l < m; ++l) d[a * K + l] = ad[a * K + l] + bd[a * K + l];
        });
        continue;
      case Opcode::Sub:
        for (int l = 0; l < m; ++l) v[l] = av[l] - bv[l];
        along([&](int a) {
          for (int l = 0; l < m; ++l) d[a * K + l] = ad[a * K + l] - bd[a * K + l];
        });
        continue;
      case Opcode::Noise: {
        const double* cv = cell(ins.c);
        const double* cd = cv + K;
        for (int l = 0; l < m; ++l) {
          const NoiseGradient g = noise_gradient(av[l], bv[l], cv[l]);
          v[l] = g.value;
          for (int a = 0; a < 3; ++a)
            d[a * K + l] = mask >> a & 1 ? g.dx * ad[a * K + l] + g.dy * bd[a * K + l] + g.dz * cd[a * K + l] : 0.0;
        }
        continue;
      }
      default: break;
    }
    // The value and the chain rule's factors (r' = ka a' + kb b'), as gradient_pass() forms them.
    switch (ins.op) {
      case Opcode::Neg: for (int l = 0; l < m; ++l) v[l] = -av[l], ka[l] = -1, kb[l] = 0; break;
      case Opcode::Mul: for (int l = 0; l < m; ++l) v[l] = av[l] * bv[l], ka[l] = bv[l], kb[l] = av[l]; break;
      case Opcode::Div:
        for (int l = 0; l < m; ++l) v[l] = av[l] / bv[l], ka[l] = 1 / bv[l], kb[l] = -av[l] / (bv[l] * bv[l]);
        break;
      case Opcode::Abs: for (int l = 0; l < m; ++l) v[l] = std::fabs(av[l]), ka[l] = av[l] < 0 ? -1 : 1, kb[l] = 0; break;
      case Opcode::Min:
        for (int l = 0; l < m; ++l) {
          const bool first = av[l] < bv[l];
          v[l] = min_op(av[l], bv[l]), ka[l] = first ? 1 : 0, kb[l] = first ? 0 : 1;
        }
        break;
      case Opcode::Max:
        for (int l = 0; l < m; ++l) {
          const bool first = av[l] > bv[l];
          v[l] = max_op(av[l], bv[l]), ka[l] = first ? 1 : 0, kb[l] = first ? 0 : 1;
        }
        break;
      case Opcode::Sqrt:
        for (int l = 0; l < m; ++l) v[l] = std::sqrt(av[l]), ka[l] = v[l] == 0 ? 0 : 0.5 / v[l], kb[l] = 0;
        break;
      case Opcode::Square: for (int l = 0; l < m; ++l) v[l] = av[l] * av[l], ka[l] = 2 * av[l], kb[l] = 0; break;
      case Opcode::Exp: for (int l = 0; l < m; ++l) v[l] = std::exp(av[l]), ka[l] = v[l], kb[l] = 0; break;
      case Opcode::Log: for (int l = 0; l < m; ++l) v[l] = std::log(av[l]), ka[l] = 1 / av[l], kb[l] = 0; break;
      case Opcode::Sin: for (int l = 0; l < m; ++l) v[l] = sin_of(av[l]), ka[l] = cos_of(av[l]), kb[l] = 0; break;
      case Opcode::Cos: for (int l = 0; l < m; ++l) v[l] = cos_of(av[l]), ka[l] = -sin_of(av[l]), kb[l] = 0; break;
      case Opcode::Tan: for (int l = 0; l < m; ++l) v[l] = std::tan(av[l]), ka[l] = 1 + v[l] * v[l], kb[l] = 0; break;
      case Opcode::Atan2:
        for (int l = 0; l < m; ++l) {
          v[l] = std::atan2(av[l], bv[l]), ka[l] = 0, kb[l] = 0;
          const double q = av[l] * av[l] + bv[l] * bv[l];
          if (q != 0 && std::isfinite(q)) ka[l] = bv[l] / q, kb[l] = -av[l] / q;
        }
        break;
      case Opcode::Floor: for (int l = 0; l < m; ++l) v[l] = std::floor(av[l]), ka[l] = 0, kb[l] = 0; break;
      default: for (int l = 0; l < m; ++l) v[l] = std::numeric_limits<double>::quiet_NaN(), ka[l] = 0, kb[l] = 0; break;
    }
    along([&](int a) {
      for (int l = 0; l < m; ++l) d[a * K + l] = term(ka[l], ad[a * K + l]) + term(kb[l], bd[a * K + l]);
    });
  }
  const double* r = cell(uint32_t(t.size() - 1));
  for (int l = 0; l < n; ++l) out[l] = {r[l], r[K + l], r[2 * K + l], r[3 * K + l]};
}

}  // namespace barcast::expr
