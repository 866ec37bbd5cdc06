#pragma once
// Random expression tapes for the property tests of the expression evaluators (test_expr.cpp,
// test_expr_lanes.cpp): every opcode, constants that hit domain edges (0, +-1, pi).
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "barcast/expr_tape.h"

namespace barcast::expr {

struct Rng {
  std::mt19937_64 g;
  explicit Rng(uint64_t seed) : g(seed) {}
  double uniform(double a, double b) { return std::uniform_real_distribution<double>(a, b)(g); }
  int pick(int n) { return int(std::uniform_int_distribution<int>(0, n - 1)(g)); }
  bool chance(double p) { return uniform(0, 1) < p; }
};

/// Every opcode but the leaves.
inline const std::vector<Opcode>& all_operations() {
  static const std::vector<Opcode> ops = {Opcode::Add,  Opcode::Sub,    Opcode::Mul, Opcode::Div, Opcode::Neg, Opcode::Abs,
                                          Opcode::Min,  Opcode::Max,    Opcode::Sqrt, Opcode::Square, Opcode::Exp,
                                          Opcode::Log,  Opcode::Sin,    Opcode::Cos, Opcode::Tan, Opcode::Atan2,
                                          Opcode::Floor, Opcode::Noise};
  return ops;
}

/// A random expression over the operations `ops` (depth <= `depth`) in a builder.
inline uint32_t random_expr(Builder& b, Rng& r, int depth, const std::vector<Opcode>& ops = all_operations()) {
  if (depth == 0 || r.chance(0.15)) {
    switch (r.pick(5)) {
      case 0: return b.x();
      case 1: return b.y();
      case 2: return b.z();
      case 3: return b.constant(std::vector<double>{0, 1, -1, 0.5, 2, -3, 3.141592653589793}[r.pick(7)]);
      default: return b.constant(std::round(r.uniform(-4, 4) * 8) / 8);
    }
  }
  const Opcode op = ops[size_t(r.pick(int(ops.size())))];
  const uint32_t a = random_expr(b, r, depth - 1, ops);
  const uint32_t c = arity(op) > 1 ? random_expr(b, r, depth - 1, ops) : 0;
  const uint32_t d = arity(op) > 2 ? random_expr(b, r, depth - 1, ops) : 0;
  return b.op(op, a, c, d);
}

}  // namespace barcast::expr
