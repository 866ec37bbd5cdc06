// The lockstep march's parts (issue 3): lanes evaluated together (expr_lanes.h) give eval()'s values
// bit for bit; slope and rounding bounds (expr_slope.h) hold between any two points of their box and
// against long double evaluation; a step StepProof proves outside is outside at every point of it.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "barcast/expr_eval.h"
#include "barcast/expr_lanes.h"
#include "barcast/expr_slope.h"
#include "barcast/expr_tape.h"
#include "barcast/lane_bits.h"
#include "random_expr.h"

namespace {

using barcast::Interval;
using namespace barcast::expr;

bool same(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0 || (std::isnan(a) && std::isnan(b)); }

double ev(const Tape& t, double x, double y, double z) {
  std::vector<double> s;
  return eval(t, x, y, z, s);
}

TEST(ExprLanes, ValuesAreEvalsBitForBit) {
  // Every split of the axes into lanes' and steps' (and neither), random tapes over every opcode,
  // any lane count: each lane's value at each step is eval() at that lane's point.
  Rng r(2026);
  const unsigned splits[][2] = {{3, 4}, {1, 6}, {4, 3}, {0, 7}, {7, 0}, {1, 4}, {0, 0}};
  int compared = 0;
  for (int trial = 0; trial < 600; ++trial) {
    Builder b;
    const Tape t = b.finish(random_expr(b, r, 1 + r.pick(6)));
    const unsigned lane_axes = splits[trial % 7][0], step_axes = splits[trial % 7][1];
    LanePoints lanes;
    ASSERT_TRUE(lanes.reset(t, lane_axes, step_axes));
    const int n = 1 + r.pick(LanePoints::kLanes);
    double in[3][LanePoints::kLanes];
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < n; ++l) in[k][l] = r.chance(0.1) ? 0.0 : r.uniform(-3, 3);
    lanes.set_lanes(n, in[0], in[1], in[2]);
    for (int step = 0; step < 3; ++step) {
      const double s[3] = {r.uniform(-3, 3), r.uniform(-3, 3), r.uniform(-3, 3)};
      lanes.step(s[0], s[1], s[2]);
      const double* f = lanes.values(uint32_t(t.size() - 1));
      for (int l = 0; l < n; ++l) {
        double p[3];
        for (int k = 0; k < 3; ++k) p[k] = (step_axes >> k & 1) ? s[k] : (lane_axes >> k & 1) ? in[k][l] : in[k][0];
        ASSERT_TRUE(same(f[l], ev(t, p[0], p[1], p[2]))) << trial << " lane " << l << ": " << f[l];
        ++compared;
      }
    }
  }
  EXPECT_GT(compared, 50000);
  // Axes shared by lanes and steps cannot be split.
  Builder b;
  const Tape t = b.finish(b.add(b.x(), b.z()));
  LanePoints lanes;
  EXPECT_FALSE(lanes.reset(t, 5, 4));
}

TEST(ExprLanes, GradientsAreEvalGradientsBitForBit) {
  // eval_gradients at up to 64 points: each is eval_gradient's value and derivatives, bit for bit,
  // over every opcode (NaN and infinite derivatives included), with and without the memo.
  Rng r(404);
  int compared = 0;
  std::vector<double> scratch;
  std::vector<Gradient> one;
  for (int trial = 0; trial < 600; ++trial) {
    Builder b;
    const Tape t = b.finish(random_expr(b, r, 1 + r.pick(6)));
    const int n = 1 + r.pick(LanePoints::kLanes);
    const bool memo = trial % 2;
    double in[3][LanePoints::kLanes];
    for (int k = 0; k < 3; ++k)
      for (int l = 0; l < n; ++l) in[k][l] = r.chance(0.1) ? 0.0 : r.uniform(-3, 3);
    Gradient out[LanePoints::kLanes];
    eval_gradients(t, n, in[0], in[1], in[2], memo, out, scratch);
    for (int l = 0; l < n; ++l) {
      const Gradient e = eval_gradient(t, in[0][l], in[1][l], in[2][l], one, memo);
      ASSERT_TRUE(same(out[l].value, e.value) && same(out[l].dx, e.dx) && same(out[l].dy, e.dy) && same(out[l].dz, e.dz))
          << trial << " lane " << l << ": " << out[l].value << " " << out[l].dx << " " << out[l].dy << " " << out[l].dz
          << " against " << e.value << " " << e.dx << " " << e.dy << " " << e.dz;
      ++compared;
    }
  }
  EXPECT_GT(compared, 15000);
}

/// f at (x, y, z) in long double (glibc's sinl and the rest), as a reference for the rounding bound.
long double eval_long(const Tape& t, long double x, long double y, long double z) {
  std::vector<long double> s(t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    const long double a = s[ins.a], b = s[ins.b];
    long double v = 0;
    switch (ins.op) {
      case Opcode::X: v = x; break;
      case Opcode::Y: v = y; break;
      case Opcode::Z: v = z; break;
      case Opcode::Const: v = ins.value; break;
      case Opcode::Add: v = a + b; break;
      case Opcode::Sub: v = a - b; break;
      case Opcode::Mul: v = a * b; break;
      case Opcode::Div: v = a / b; break;
      case Opcode::Neg: v = -a; break;
      case Opcode::Abs: v = fabsl(a); break;
      case Opcode::Min: v = a < b ? a : b; break;
      case Opcode::Max: v = a > b ? a : b; break;
      case Opcode::Sqrt: v = sqrtl(a); break;
      case Opcode::Square: v = a * a; break;
      case Opcode::Exp: v = expl(a); break;
      case Opcode::Log: v = logl(a); break;
      case Opcode::Sin: v = sinl(a); break;
      case Opcode::Cos: v = cosl(a); break;
      case Opcode::Floor: v = floorl(a); break;
      default: v = NAN; break;
    }
    s[i] = v;
  }
  return s.back();
}

const std::vector<Opcode> kLipschitzOps = {Opcode::Add, Opcode::Sub, Opcode::Mul, Opcode::Div,  Opcode::Neg,
                                           Opcode::Abs, Opcode::Min, Opcode::Max, Opcode::Sqrt, Opcode::Square,
                                           Opcode::Exp, Opcode::Log, Opcode::Sin, Opcode::Cos,  Opcode::Floor};

/// A random Lipschitz tape, a box (half-widths 10^min_exponent to 1 about centres in [-2, 2]) and a
/// direction along one axis at a time (as a view down a local axis moves its rays), at any speed:
/// then points on a line differ in that coordinate only.
struct RandomBox {
  Tape t;
  Interval box[3];
  int axis;
  glm::dvec3 dir{0.0};
  RandomBox(Rng& r, double min_exponent) {
    Builder b;
    t = b.finish(random_expr(b, r, 1 + r.pick(5), kLipschitzOps));
    for (auto& v : box) {
      const double c = r.uniform(-2, 2), h = std::pow(10.0, r.uniform(min_exponent, 0));
      v = {c - h, c + h};
    }
    axis = r.pick(3);
    dir[axis] = r.uniform(0.1, 3) * (r.chance(0.5) ? 1 : -1);
  }
};

/// `check(trial, box, bound, cells)` for each of `trials` random boxes whose slope bound is valid.
template <class Check>
void for_valid_boxes(Rng& r, int trials, double min_exponent, Check check) {
  std::vector<Interval> values;
  std::vector<SlopeCell> cells;
  for (int trial = 0; trial < trials; ++trial) {
    const RandomBox rb(r, min_exponent);
    const SlopeBound sb = slope_bound(rb.t, rb.box[0], rb.box[1], rb.box[2], rb.dir, glm::dvec3(0), values, cells);
    if (sb.valid) check(trial, rb, sb, cells);
  }
}

TEST(ExprSlope, BoundsHoldBetweenPointsAndAgainstLongDouble) {
  // For random tapes, boxes and directions: where the bound is valid, any two points p and
  // p + t dir of the box differ in value by at most |slope| t + 2 rounding, and each value is
  // within `rounding` of the long double one (whose own error is 2^-11 of double's).
  Rng r(77);
  int valid = 0, pairs = 0;
  for_valid_boxes(r, 3000, -4, [&](int trial, const RandomBox& rb, const SlopeBound& sb, const std::vector<SlopeCell>&) {
    const Tape& t = rb.t;
    const Interval* box = rb.box;
    const int axis = rb.axis;
    const glm::dvec3 dir = rb.dir;
    ++valid;
    const double L = sb.slope.magnitude(), E = sb.rounding;
    ASSERT_TRUE(std::isfinite(L) && std::isfinite(E) && E >= 0);
    for (int k = 0; k < 40; ++k) {
      double p[3], q[3];
      for (int a = 0; a < 3; ++a) p[a] = q[a] = r.uniform(box[a].lo, box[a].hi);
      q[axis] = r.uniform(box[axis].lo, box[axis].hi);
      const double fp = ev(t, p[0], p[1], p[2]), fq = ev(t, q[0], q[1], q[2]);
      ASSERT_FALSE(std::isnan(fp)) << trial;
      // t = |q - p| / |dir| along the axis, rounded up.
      const double tq = std::fabs(q[axis] - p[axis]) / std::fabs(dir[axis]) * (1 + 0x1p-50);
      EXPECT_LE(std::fabs(fq - fp), L * tq * (1 + 0x1p-50) + 2 * E + 1e-300) << trial << " " << k;
      const long double exact = eval_long(t, p[0], p[1], p[2]);
      EXPECT_LE(std::fabs(double(fp - exact)), E * 1.001 + 1e-300) << trial << " " << k << " " << fp;
      ++pairs;
    }
  });
  EXPECT_GT(valid, 800);
  EXPECT_GT(pairs, 30000);
}

TEST(ExprSlope, InvalidWhereTheFormulaIsNotLipschitz) {
  std::vector<Interval> values;
  std::vector<SlopeCell> cells;
  auto bound = [&](uint32_t (*make)(Builder&), Interval x, Interval y, glm::dvec3 dir) {
    Builder b;
    const Tape t = b.finish(make(b));
    return slope_bound(t, x, y, Interval(0.0), dir, glm::dvec3(0), values, cells);
  };
  const glm::dvec3 along_x(1, 0, 0), along_y(0, 1, 0);
  // sqrt at 0: an infinite slope along x, none along y.
  auto sqrt_x = [](Builder& b) { return b.op(Opcode::Sqrt, b.x()); };
  EXPECT_FALSE(bound(sqrt_x, {0.0, 1.0}, {0.0, 1.0}, along_x).valid);
  SlopeBound s = bound(sqrt_x, {0.0, 1.0}, {0.0, 1.0}, along_y);
  ASSERT_TRUE(s.valid);
  EXPECT_EQ(s.slope.lo, 0);
  EXPECT_EQ(s.slope.hi, 0);
  s = bound(sqrt_x, {0.25, 1.0}, {0.0, 1.0}, along_x);
  ASSERT_TRUE(s.valid);
  EXPECT_GE(s.slope.hi, 1.0);  // 1 / (2 sqrt(0.25))
  EXPECT_LE(s.slope.hi, 1.0 + 1e-12);
  // floor across an integer jumps; within one it is constant.
  auto floor_x = [](Builder& b) { return b.op(Opcode::Floor, b.x()); };
  EXPECT_FALSE(bound(floor_x, {0.5, 1.5}, {0.0, 0.0}, along_x).valid);
  s = bound(floor_x, {0.25, 0.75}, {0.0, 0.0}, along_x);
  ASSERT_TRUE(s.valid);
  EXPECT_EQ(s.slope.magnitude(), 0);
  // Division by an interval holding 0; by one that does not.
  auto inv_y = [](Builder& b) { return b.div(b.x(), b.y()); };
  EXPECT_FALSE(bound(inv_y, {1.0, 2.0}, {-1.0, 1.0}, along_y).valid);
  s = bound(inv_y, {1.0, 2.0}, {1.0, 2.0}, along_y);
  ASSERT_TRUE(s.valid);
  EXPECT_GE(s.slope.magnitude(), 2.0);  // |d(x/y)/dy| = x / y^2 <= 2
  // A formula that may be NaN in the box (log of a negative), or is not bounded here (noise, tan).
  auto log_x = [](Builder& b) { return b.op(Opcode::Log, b.x()); };
  EXPECT_FALSE(bound(log_x, {-1.0, 1.0}, {0.0, 0.0}, along_x).valid);
  auto noise = [](Builder& b) { return b.op(Opcode::Noise, b.x(), b.y(), b.x()); };
  EXPECT_FALSE(bound(noise, {0.0, 1.0}, {0.0, 1.0}, along_x).valid);
  // min and max keep a slope: that of the branch chosen, or the hull of both.
  auto min_xy = [](Builder& b) { return b.op(Opcode::Min, b.mul(b.constant(3), b.x()), b.y()); };
  s = bound(min_xy, {0.0, 1.0}, {5.0, 6.0}, along_x);  // 3x < y throughout: slope 3
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(s.slope.lo, 3, 1e-12);
  EXPECT_NEAR(s.slope.hi, 3, 1e-12);
  s = bound(min_xy, {0.0, 1.0}, {0.0, 1.0}, along_x);  // undecided: [0, 3]
  ASSERT_TRUE(s.valid);
  EXPECT_EQ(s.slope.lo, 0);
  EXPECT_NEAR(s.slope.hi, 3, 1e-12);
}

TEST(ExprSlope, SecondDerivativeBoundsTheChord) {
  // For random tapes, boxes and lines along an axis: where no kink may make the slope jump down,
  // f lies below its chord between any two points plus K/2 (t - a)(b - t), K = -dd.lo (and above it
  // minus the mirror term where no kink jumps up), up to the three values' rounding.
  Rng r(78);
  int below = 0, above = 0;
  for_valid_boxes(r, 3000, -3, [&](int trial, const RandomBox& rb, const SlopeBound& sb, const std::vector<SlopeCell>& cells) {
    const Tape& t = rb.t;
    const Interval* box = rb.box;
    const int axis = rb.axis;
    const glm::dvec3 dir = rb.dir;
    const SlopeCell& root = cells[t.size() - 1];
    ASSERT_TRUE(std::isfinite(root.dd.lo) && std::isfinite(root.dd.hi)) << trial;
    if (root.kinks_up && root.kinks_down) return;
    const double E = sb.rounding;
    for (int k = 0; k < 40; ++k) {
      double p[3];
      for (int a = 0; a < 3; ++a) p[a] = r.uniform(box[a].lo, box[a].hi);
      double u[3];  // the three points' coordinates along the axis, sorted
      for (double& v : u) v = r.uniform(box[axis].lo, box[axis].hi);
      std::sort(u, u + 3);
      if (!(u[0] < u[2])) continue;
      double f[3];
      for (int i = 0; i < 3; ++i) {
        double q[3] = {p[0], p[1], p[2]};
        q[axis] = u[i];
        f[i] = ev(t, q[0], q[1], q[2]);
      }
      const double s = std::fabs(dir[axis]);  // t = coordinate / |dir| along the line
      const double w = (u[1] - u[0]) / (u[2] - u[0]);
      const double chord = (1 - w) * f[0] + w * f[2];
      const double bulge = 0.5 * ((u[1] - u[0]) / s) * ((u[2] - u[1]) / s) * (1 + 1e-12);
      const double slack = 3 * E + 1e-12 * (std::fabs(f[0]) + std::fabs(f[2])) + 1e-300;
      if (!root.kinks_down) {
        EXPECT_LE(f[1], chord + std::max(0.0, -root.dd.lo) * bulge + slack) << trial << " " << k;
        ++below;
      }
      if (!root.kinks_up) {
        EXPECT_GE(f[1], chord - std::max(0.0, root.dd.hi) * bulge - slack) << trial << " " << k;
        ++above;
      }
    }
  });
  EXPECT_GT(below, 20000);
  EXPECT_GT(above, 20000);
}

TEST(ExprSlope, KinksSayWhichWayTheSlopeJumps) {
  std::vector<Interval> values;
  std::vector<SlopeCell> cells;
  auto root = [&](uint32_t (*make)(Builder&), Interval x) {
    Builder b;
    const Tape t = b.finish(make(b));
    EXPECT_TRUE(slope_bound(t, x, Interval(0.0), Interval(0.0), glm::dvec3(1, 0, 0), glm::dvec3(0), values, cells).valid);
    return cells[t.size() - 1];
  };
  // |x| and max(x, -x) across 0: the slope jumps up; min(x, -x) and -|x|: down.
  auto abs_x = [](Builder& b) { return b.op(Opcode::Abs, b.x()); };
  auto max_x = [](Builder& b) { return b.op(Opcode::Max, b.x(), b.neg(b.x())); };
  auto min_x = [](Builder& b) { return b.op(Opcode::Min, b.x(), b.neg(b.x())); };
  auto neg_abs_x = [](Builder& b) { return b.neg(b.op(Opcode::Abs, b.x())); };
  SlopeCell c = root(abs_x, {-1.0, 1.0});
  EXPECT_TRUE(c.kinks_up && !c.kinks_down);
  c = root(max_x, {-1.0, 1.0});
  EXPECT_TRUE(c.kinks_up && !c.kinks_down);
  c = root(min_x, {-1.0, 1.0});
  EXPECT_TRUE(!c.kinks_up && c.kinks_down);
  c = root(neg_abs_x, {-1.0, 1.0});
  EXPECT_TRUE(!c.kinks_up && c.kinks_down);
  // Away from the kink: none, and a straight line bends by nothing.
  c = root(abs_x, {0.5, 1.0});
  EXPECT_TRUE(!c.kinks_up && !c.kinks_down);
  EXPECT_EQ(c.dd.lo, 0);
  EXPECT_EQ(c.dd.hi, 0);
  // x^2 bends by 2; sin x by -sin x; a kink scaled by a negative factor jumps the other way.
  auto square_x = [](Builder& b) { return b.op(Opcode::Square, b.x()); };
  c = root(square_x, {-1.0, 1.0});
  EXPECT_NEAR(c.dd.lo, 2, 1e-12);
  EXPECT_NEAR(c.dd.hi, 2, 1e-12);
  auto sin_x = [](Builder& b) { return b.op(Opcode::Sin, b.x()); };
  c = root(sin_x, {0.5, 1.0});
  EXPECT_LE(c.dd.lo, -std::sin(1.0));
  EXPECT_GE(c.dd.hi, -std::sin(0.5));
  EXPECT_GT(c.dd.lo, -1.01);
  auto scaled_abs = [](Builder& b) { return b.mul(b.constant(-2), b.op(Opcode::Abs, b.x())); };
  c = root(scaled_abs, {-1.0, 1.0});
  EXPECT_TRUE(!c.kinks_up && c.kinks_down);
}

/// The bits StepProof proves for one step from z = za to zb along the ray x = y = 0 (four lanes,
/// all on it), with the bounds over z in `column`; 0 with a failure where the tape is refused.
uint64_t prove_along_z(const Tape& t, Interval column, double za, double zb) {
  LanePoints lanes;
  StepProof proof;
  std::vector<Interval> values;
  std::vector<SlopeCell> cells;
  EXPECT_TRUE(lanes.reset(t, 3, 4));
  EXPECT_TRUE(slope_bound(t, Interval(0.0), Interval(0.0), column, glm::dvec3(0, 0, 1), glm::dvec3(0), values, cells).valid);
  if (::testing::Test::HasFailure()) return 0;
  proof.build(t);
  for (uint32_t s : proof.term_slots()) lanes.want(s);
  double in[3][LanePoints::kLanes] = {};
  lanes.set_lanes(4, in[0], in[1], in[2]);
  proof.set_bounds(cells);
  const double* term_values[StepProof::kMaxTerms];
  for (size_t k = 0; k < proof.term_slots().size(); ++k) term_values[k] = lanes.values(proof.term_slots()[k]);
  lanes.step(0, 0, za);
  proof.keep(term_values, lanes.width());
  lanes.step(0, 0, zb);
  return proof.prove(term_values, lanes.width(), zb - za) & 15;
}

TEST(StepProof, ChordProvesStepsThatGrazeASurface) {
  // f = -z^2 - 1e-3 peaks just below zero at z = 0: along z its slope over [-1, 1] is up to 2, so
  // the cone test cannot prove a step of 0.01 across the peak (fa + fb + 2 h = 0.018 > 0), but
  // f'' = -2 bounds the bulge above the chord by 2 h^2 / 8 = 2.5e-5, well under 1e-3. Raised to
  // +1e-6 at the peak (inside for |z| < 1e-3) the same step must stay unproved.
  for (double top : {-1e-3, 1e-6}) {
    Builder b;
    const Tape t = b.finish(b.sub(b.neg(b.op(Opcode::Square, b.z())), b.constant(-top)));
    EXPECT_EQ(prove_along_z(t, {-1.0, 1.0}, -0.005, 0.005), top < 0 ? 15u : 0u) << top;
  }
}

TEST(StepProof, HugeConstantsProveNothingFalse) {
  // f = 0.5e308 (1 + sin(pi z)) - 0.9e308 is -4e307 at z = 0 and 1 but +1e307 at 0.5: a term whose
  // offset were folded as -0.9e308 would form 2 o = -inf and prove the step [0, 1].
  Builder b;
  const uint32_t wave = b.mul(b.constant(0.5e308), b.add(b.constant(1.0), b.op(Opcode::Sin, b.mul(b.constant(3.141592653589793), b.z()))));
  const Tape t = b.finish(b.sub(wave, b.constant(0.9e308)));
  EXPECT_GT(ev(t, 0, 0, 0.5), 0);
  EXPECT_EQ(prove_along_z(t, {0.0, 1.0}, 0.0, 1.0), 0u);
}

TEST(StepProof, ProvedStepsAreOutsideEverywhere) {
  // Random min / max / negation trees over random formulas (smooth, and with kinks: abs, min and
  // max inside a term), each term shifted by a constant (some under abs, as a shell |g| - c), lanes
  // in x and y stepping in z: every step proved outside has f < 0 at 200 points along it, in every
  // lane whose bit is set.
  Rng r(5);
  const std::vector<Opcode> smooth = {Opcode::Add, Opcode::Sub, Opcode::Mul, Opcode::Square, Opcode::Sin, Opcode::Cos};
  const std::vector<Opcode> kinked = {Opcode::Add, Opcode::Sub, Opcode::Mul, Opcode::Sin, Opcode::Abs, Opcode::Min, Opcode::Max};
  int proved = 0, steps = 0;
  std::vector<Interval> values;
  std::vector<SlopeCell> cells;
  for (int trial = 0; trial < 400; ++trial) {
    Builder b;
    std::vector<uint32_t> terms;
    for (int k = 0; k < 1 + r.pick(5); ++k) {
      const uint32_t g = random_expr(b, r, 1 + r.pick(4), r.chance(0.3) ? kinked : smooth);
      const uint32_t c = b.constant(r.uniform(-1, 1));
      switch (r.pick(4)) {
        case 0: terms.push_back(b.sub(g, c)); break;
        case 1: terms.push_back(b.add(c, g)); break;
        case 2: terms.push_back(b.sub(c, g)); break;
        default: terms.push_back(b.sub(b.op(Opcode::Abs, g), c)); break;
      }
    }
    while (terms.size() > 1) {
      const uint32_t a = terms.back();
      terms.pop_back();
      uint32_t c = terms.back();
      if (r.chance(0.3)) c = b.neg(c);
      terms.back() = b.op(r.chance(0.5) ? Opcode::Min : Opcode::Max, a, c);
    }
    const Tape t = b.finish(r.chance(0.3) ? b.neg(terms[0]) : terms[0]);
    LanePoints lanes;
    ASSERT_TRUE(lanes.reset(t, 3, 4));
    StepProof proof;
    proof.build(t);
    for (uint32_t s : proof.term_slots()) lanes.want(s);
    const int n = 16;
    const double x0 = r.uniform(-1, 1), y0 = r.uniform(-1, 1), w = 0.05, z0 = r.uniform(-1, 1), depth = 0.5;
    double in[3][LanePoints::kLanes];
    for (int l = 0; l < n; ++l) in[0][l] = x0 + w * (l % 4) / 3, in[1][l] = y0 + w * (l / 4) / 3, in[2][l] = 0;
    lanes.set_lanes(n, in[0], in[1], in[2]);
    const SlopeBound sb = slope_bound(t, {x0, x0 + w}, {y0, y0 + w}, {z0, z0 + depth}, glm::dvec3(0, 0, 1), glm::dvec3(0), values, cells);
    ASSERT_TRUE(sb.valid);
    const double* term_values[StepProof::kMaxTerms];
    for (size_t k = 0; k < proof.term_slots().size(); ++k) term_values[k] = lanes.values(proof.term_slots()[k]);
    const double h = depth / 64 * (1 + r.pick(8));
    proof.set_bounds(cells);
    lanes.step(0, 0, z0);
    proof.keep(term_values, lanes.width());
    for (double z = z0; z + h <= z0 + depth; z += h) {
      lanes.step(0, 0, z + h);
      const uint64_t bits = proof.prove(term_values, lanes.width(), h);
      proof.keep(term_values, lanes.width());
      for (int l = 0; l < n; ++l) {
        ++steps;
        if (!(bits >> l & 1)) continue;
        ++proved;
        for (int k = 0; k <= 200; ++k) {
          const double zk = z + h * k / 200;
          ASSERT_LT(ev(t, in[0][l], in[1][l], zk), 0) << trial << " lane " << l << " at " << zk;
        }
      }
    }
  }
  EXPECT_GT(proved, steps / 10);
}

TEST(LaneBits, Avx2VariantsGiveTheBaselineBits) {
  // Random lanes, zeros, NaN and sums that land exactly on zero: the same bits both ways.
#if BARCAST_AVX2_LANE_BITS
  if (!barcast::cpu_has_avx2()) GTEST_SKIP() << "no AVX2 on this CPU";
  Rng r(9);
  double a[64], b[64];
  int set = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    for (int l = 0; l < 64; ++l) {
      const int kind = r.pick(8);
      a[l] = kind == 0 ? 0.0 : kind == 1 ? NAN : r.uniform(-1, 1);
      b[l] = kind == 2 ? -a[l] : r.uniform(-1, 1);
    }
    const double m = r.chance(0.2) ? 0.0 : r.uniform(-1, 1), k = r.uniform(-1, 1);
    for (int w : {4, 8, 16, 32, 64}) {
      const uint64_t below = barcast::sum_sign_bits<false>(a, b, m, w), above = barcast::sum_sign_bits<true>(a, b, m, w);
      ASSERT_EQ(below, barcast::sum_sign_bits_avx2<false>(a, b, m, w)) << trial;
      ASSERT_EQ(above, barcast::sum_sign_bits_avx2<true>(a, b, m, w)) << trial;
      ASSERT_EQ(barcast::sum_or_both_sign_bits<false>(a, b, m, k, w), barcast::sum_or_both_sign_bits_avx2<false>(a, b, m, k, w));
      ASSERT_EQ(barcast::sum_or_both_sign_bits<true>(a, b, m, k, w), barcast::sum_or_both_sign_bits_avx2<true>(a, b, m, k, w));
      set += std::popcount(below) + std::popcount(above);
    }
  }
  EXPECT_GT(set, 100000);
#else
  GTEST_SKIP() << "no AVX2 variants on this platform";
#endif
}

}  // namespace
