// Expression objects (issue 3): the infix parser, fidget .vm import, the tape builder and pruning,
// the point / batch / interval / gradient evaluators and Perlin noise with its bounds.
//
// Intervals are checked two ways: against dense point samples of the same tape (every op, with the
// NaN rule of expr_eval.h), and for polynomials against the exact rational value at the sample
// points (CGAL::Gmpq), which the outward rounding must also contain.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "barcast/error.h"
#include "barcast/expr_eval.h"
#include "barcast/expr_parse.h"
#include "barcast/expr_tape.h"
#include "barcast/expr_vm.h"
#include "barcast/noise.h"
#include "exact_reference.h"
#include "random_expr.h"

namespace {

using barcast::Interval;
using namespace barcast::expr;
using CGAL::Gmpq;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.141592653589793;

const char* kGyroid =
    "max(sqrt(x^2+y^2+z^2) - 0.9, abs(sin(10*x)*cos(10*y) + sin(10*y)*cos(10*z) + sin(10*z)*cos(10*x)) - 0.2)";

double ev(const Tape& t, double x, double y = 0, double z = 0) {
  std::vector<double> s;
  return eval(t, x, y, z, s);
}
double ev(const std::string& f, double x, double y = 0, double z = 0) { return ev(parse(f, {}, "t"), x, y, z); }

Interval iv(const Tape& t, Interval x, Interval y = Interval{0.0}, Interval z = Interval{0.0}) {
  std::vector<Interval> s;
  return eval_interval(t, x, y, z, s);
}
Interval iv(const std::string& f, Interval x, Interval y = Interval{0.0}, Interval z = Interval{0.0}) {
  return iv(parse(f, {}, "t"), x, y, z);
}

size_t count_op(const Tape& t, Opcode op) {
  return size_t(std::count_if(t.code.begin(), t.code.end(), [&](const Instr& i) { return i.op == op; }));
}

std::string error_of(const std::string& formula, const std::vector<std::pair<std::string, std::string>>& defines = {}) {
  try {
    parse(formula, defines, "t");
  } catch (const barcast::Error& e) {
    return e.what();
  }
  return "(no error)";
}

std::string vm_error_of(const std::string& text) {
  try {
    parse_vm(text, "model.vm");
  } catch (const barcast::Error& e) {
    return e.what();
  }
  return "(no error)";
}

bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

// ------------------------------------------------------------------ parser ---

TEST(ExprParse, PrecedenceAndAssociativity) {
  EXPECT_EQ(ev("1+2*3", 0), 7);
  EXPECT_EQ(ev("(1+2)*3", 0), 9);
  EXPECT_EQ(ev("10-4-3", 0), 3);     // left
  EXPECT_EQ(ev("8/4/2", 0), 1);      // left
  EXPECT_EQ(ev("2*3^2", 0), 18);     // ^ over *
  EXPECT_EQ(ev("2^3^2", 0), 512);    // right: 2^(3^2)
  EXPECT_EQ(ev("-2^2", 0), -4);      // -(2^2)
  EXPECT_EQ(ev("-x^2", 3), -9);
  EXPECT_EQ(ev("2^-1", 0), 0.5);
  EXPECT_EQ(ev("x - -x", 2), 4);
  EXPECT_EQ(ev("+x*-y", 2, 3), -6);
  EXPECT_EQ(ev("1 - 2 * 3 + 4 / 2 ^ 2", 0), -4);
  EXPECT_EQ(ev(".5 + 1e-3 + 1.5E2 + 2.", 0), 0.5 + 1e-3 + 150 + 2);
  EXPECT_EQ(ev("x*y - z", 2, 3, 4), 2);
  EXPECT_EQ(ev("pi", 0), kPi);
  EXPECT_EQ(ev("e", 0), std::exp(1.0));
}

TEST(ExprParse, EveryFunction) {
  const double x = 0.7, y = -1.3, z = 2.1;
  auto f = [&](const char* s) { return ev(s, x, y, z); };
  EXPECT_EQ(f("abs(y)"), 1.3);
  EXPECT_EQ(f("sqrt(z)"), std::sqrt(z));
  EXPECT_EQ(f("square(y)"), y * y);
  EXPECT_EQ(f("exp(x)"), std::exp(x));
  EXPECT_EQ(f("log(z)"), std::log(z));
  EXPECT_EQ(f("sin(x)"), std::sin(x));
  EXPECT_EQ(f("cos(x)"), std::cos(x));
  EXPECT_EQ(f("tan(x)"), std::tan(x));
  EXPECT_EQ(f("atan2(y, x)"), std::atan2(y, x));
  EXPECT_EQ(f("floor(y)"), -2);
  EXPECT_EQ(f("min(x, y)"), y);
  EXPECT_EQ(f("min(x, z, y, 5)"), y);
  EXPECT_EQ(f("max(x, z, y)"), z);
  EXPECT_EQ(f("clamp(z, 0, 1)"), 1);
  EXPECT_EQ(f("clamp(y, 0, 1)"), 0);
  EXPECT_EQ(f("clamp(x, 0, 1)"), x);
  EXPECT_EQ(f("noise(x, y, z)"), noise(x, y, z));
  EXPECT_EQ(f("fbm(x, y, z, 3)"), noise(x, y, z) + 0.5 * noise(2 * x, 2 * y, 2 * z) + 0.25 * noise(4 * x, 4 * y, 4 * z));
  EXPECT_EQ(f("x^0"), 1);
  EXPECT_EQ(f("y^3"), y * (y * y));
  EXPECT_EQ(f("y^-2"), 1 / (y * y));
  EXPECT_EQ(f("z^0.5"), std::exp(0.5 * std::log(z)));
  EXPECT_TRUE(std::isnan(f("y^0.5")));  // as pow: negative base, non-integer exponent
  EXPECT_EQ(f("sqrt(-1)") != f("sqrt(-1)"), true);
  EXPECT_EQ(f("1/0"), kInf);
  EXPECT_EQ(f("log(0)"), -kInf);
}

TEST(ExprParse, Defines) {
  Tape t = parse("s * 2 + r", {{"r", "sqrt(x^2+y^2+z^2)"}, {"s", "r - 1"}, {"_unused", "sin(x)"}}, "t");
  std::vector<double> sc;
  double r = std::sqrt(0.25 + 1 + 4);
  EXPECT_EQ(eval(t, 0.5, 1, 2, sc), (r - 1) * 2 + r);
  EXPECT_EQ(count_op(t, Opcode::Sqrt), 1u);  // r is computed once
  EXPECT_EQ(count_op(t, Opcode::Sin), 0u);   // unused defines leave nothing behind
}

TEST(ExprParse, HashConsingAndFolding) {
  Tape t = parse("x*y + x*y", {}, "t");
  EXPECT_EQ(count_op(t, Opcode::Mul), 1u);
  EXPECT_EQ(t.size(), 4u);  // x y mul add
  EXPECT_EQ(count_op(parse("x*y + y*x", {}, "t"), Opcode::Mul), 1u);  // commutative operands sorted
  EXPECT_EQ(count_op(parse("sin(x) * cos(x) + sin(x)", {}, "t"), Opcode::Sin), 1u);

  Tape c = parse("2*3 + x", {}, "t");
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(count_op(c, Opcode::Const), 1u);
  EXPECT_EQ(c.code[0].op == Opcode::Const ? c.code[0].value : c.code[1].value, 6);
  Tape k = parse("sqrt(4) * pi - 2^10", {}, "t");
  ASSERT_EQ(k.size(), 1u);
  EXPECT_EQ(k.root().value, 2 * kPi - 1024);

  Tape sq = parse("x*x", {}, "t");
  EXPECT_EQ(sq.root().op, Opcode::Square);
  EXPECT_EQ(parse("x*1", {}, "t").size(), 1u);
  EXPECT_EQ(parse("--x", {}, "t").size(), 1u);
  EXPECT_EQ(parse("x^8", {}, "t").size(), 4u);  // square(square(square(x)))
  EXPECT_EQ(count_op(parse("fbm(x, y, z, 5)", {}, "t"), Opcode::Noise), 5u);  // expanded at parse time
  EXPECT_EQ(count_op(parse("x^7", {}, "t"), Opcode::Mul) + count_op(parse("x^7", {}, "t"), Opcode::Square), 4u);
}

TEST(ExprParse, ErrorsWithColumns) {
  EXPECT_EQ(error_of("sinn(x)"), "t: column 1: unknown function 'sinn'");
  EXPECT_EQ(error_of("abs(x) + 2*sinn(y)"), "t: column 12: unknown function 'sinn'");
  EXPECT_EQ(error_of("(x+1"), "t: column 5: expected ')'");
  EXPECT_EQ(error_of("2*(x+1 y"), "t: column 8: expected ')'");
  EXPECT_EQ(error_of("x^y"), "t: column 2: the exponent is not a constant: use exp(y*log(x))");
  EXPECT_EQ(error_of("x^100"), "t: column 2: integer exponents must be in -64..64");
  EXPECT_EQ(error_of("foo + 1"), "t: column 1: unknown name 'foo'");
  EXPECT_EQ(error_of("x + r(2)", {{"r", "1"}}), "t: column 5: 'r' is not a function");
  EXPECT_EQ(error_of("sin x"), "t: column 1: 'sin' is a function: expected '('");
  EXPECT_EQ(error_of("atan2(x)"), "t: column 1: 'atan2' takes 2 arguments, got 1");
  EXPECT_EQ(error_of("1 + sqrt(x, y)"), "t: column 5: 'sqrt' takes 1 argument, got 2");
  EXPECT_EQ(error_of("max(x)"), "t: column 1: 'max' takes 2 or more arguments, got 1");
  EXPECT_EQ(error_of("min(x, y"), "t: column 9: expected ',' or ')'");
  EXPECT_EQ(error_of("fbm(x, y, z, 13)"), "t: column 14: fbm octaves must be an integer constant 1..12");
  EXPECT_EQ(error_of("fbm(x, y, z, x)"), "t: column 14: fbm octaves must be an integer constant 1..12");
  EXPECT_EQ(error_of("x $ y"), "t: column 3: unexpected character '$'");
  EXPECT_EQ(error_of("x y"), "t: column 3: unexpected 'y'");
  EXPECT_EQ(error_of("x +"), "t: column 4: expected an expression, found end of formula");
  EXPECT_EQ(error_of(""), "t: column 1: expected an expression, found end of formula");
  EXPECT_EQ(error_of("x * )"), "t: column 5: expected an expression, found ')'");
  EXPECT_EQ(error_of("1e+ 2"), "t: column 1: malformed number '1e+'");
  EXPECT_EQ(error_of("1e999"), "t: column 1: number out of range '1e999'");
  EXPECT_EQ(error_of(std::string(600, '(') + "x" + std::string(600, ')')), "t: column 501: formula nested too deeply");
  // Errors in defines name the define; columns are within its own formula.
  EXPECT_EQ(error_of("r", {{"r", "x +* 2"}}), "t: define 'r': column 4: expected an expression, found '*'");
  EXPECT_EQ(error_of("r", {{"r", "2*(x"}}), "t: define 'r': column 5: expected ')'");
  EXPECT_EQ(error_of("r", {{"r", "sqrt(x"}}), "t: define 'r': column 7: expected ',' or ')'");
  EXPECT_EQ(error_of("a", {{"a", "b + 1"}, {"b", "x"}}), "t: define 'a': column 1: unknown name 'b'");
  EXPECT_EQ(error_of("1", {{"x", "1"}}), "t: define 'x': the name is reserved");
  EXPECT_EQ(error_of("1", {{"sin", "1"}}), "t: define 'sin': the name is reserved");
  EXPECT_EQ(error_of("1", {{"r", "1"}, {"r", "2"}}), "t: define 'r': defined twice");
  EXPECT_EQ(error_of("1", {{"2r", "1"}}), "t: define '2r': not a valid name");
}

TEST(ExprParse, GyroidInSphere) {
  Tape t = parse(kGyroid, {}, "gyroid");
  auto direct = [](double x, double y, double z) {
    double g = std::sin(10 * x) * std::cos(10 * y) + std::sin(10 * y) * std::cos(10 * z) +
               std::sin(10 * z) * std::cos(10 * x);
    return std::max(std::sqrt(x * x + y * y + z * z) - 0.9, std::fabs(g) - 0.2);
  };
  EXPECT_EQ(ev(t, 0, 0, 0), -0.2);
  EXPECT_NEAR(ev(t, 1, 0, 0), 0.3440211108893698, 1e-15);  // |sin 10| - 0.2
  EXPECT_NEAR(ev(t, 0, 0, 2), 1.1, 1e-15);                   // outside the sphere
  for (auto [x, y, z] : {std::array<double, 3>{0.1, 0.2, 0.3}, {-0.5, 0.25, 0.125}, {0.3, -0.7, 0.05}})
    EXPECT_EQ(ev(t, x, y, z), direct(x, y, z)) << x << " " << y << " " << z;
  EXPECT_EQ(count_op(t, Opcode::Sin), 3u);  // sin(10x) etc. shared between terms
  EXPECT_EQ(count_op(t, Opcode::Cos), 3u);
}

// ---------------------------------------------------------- random tapes ---

struct Box {
  Interval v[3];
};

/// Small and large boxes, some touching 0 or a domain edge exactly.
Box random_box(Rng& r) {
  Box box;
  for (auto& v : box.v) {
    double c = r.chance(0.2) ? std::vector<double>{0, 1, -1, kPi / 2, kPi}[r.pick(5)] : r.uniform(-4, 4);
    double h = std::pow(10.0, r.uniform(-7, 0.7));
    switch (r.pick(4)) {
      case 0: v = {c - h, c}; break;
      case 1: v = {c, c + h}; break;
      case 2: v = {0.0, h}; break;
      default: v = {c - h, c + h}; break;
    }
  }
  return box;
}

/// 4^3 lattice points (corners included) and random interior points of the box.
std::vector<std::array<double, 3>> samples(const Box& box, Rng& r, int random_count) {
  std::vector<std::array<double, 3>> p;
  auto at = [&](int axis, double t) {
    const Interval& v = box.v[axis];
    return t <= 0 ? v.lo : t >= 1 ? v.hi : std::clamp(v.lo + (v.hi - v.lo) * t, v.lo, v.hi);
  };
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) p.push_back({at(0, i / 3.0), at(1, j / 3.0), at(2, k / 3.0)});
  for (int n = 0; n < random_count; ++n) p.push_back({at(0, r.uniform(0, 1)), at(1, r.uniform(0, 1)), at(2, r.uniform(0, 1))});
  return p;
}

/// The NaN rule: non-NaN values inside [lo, hi]; a NaN point forces lo = -inf (or the all-NaN
/// {NaN, NaN}); {NaN, NaN} only when every point is NaN.
::testing::AssertionResult encloses(Interval r, double v) {
  if (std::isnan(r.lo)) {
    if (std::isnan(v) && std::isnan(r.hi)) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "all-NaN result but a point value is " << v;
  }
  if (std::isnan(v)) {
    if (r.lo == -kInf) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << "NaN point but lo = " << r.lo;
  }
  if (r.lo <= v && v <= r.hi) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << std::hexfloat << v << " not in [" << r.lo << ", " << r.hi << "]";
}

TEST(ExprInterval, RandomTapesContainPointSamples) {
  Rng r(31337);
  std::vector<double> ps;
  std::vector<Interval> is;
  std::vector<uint8_t> choices;
  int nan_points = 0, decided = 0, all_nan = 0, checked = 0;
  for (int n = 0; n < 3000; ++n) {
    Builder b;
    Tape t = b.finish(random_expr(b, r, 1 + r.pick(6)));
    Box box = random_box(r);
    Interval res = eval_interval(t, box.v[0], box.v[1], box.v[2], is, &choices);
    Tape pruned = prune(t, choices);
    decided += int(std::count_if(choices.begin(), choices.end(), [](uint8_t c) { return c != 0; }));
    all_nan += std::isnan(res.lo);
    for (auto& p : samples(box, r, 16)) {
      double v = eval(t, p[0], p[1], p[2], ps);
      ++checked;
      nan_points += std::isnan(v);
      ASSERT_TRUE(encloses(res, v)) << "case " << n << " at " << p[0] << " " << p[1] << " " << p[2]
                                    << " box [" << box.v[0].lo << "," << box.v[0].hi << "] [" << box.v[1].lo << ","
                                    << box.v[1].hi << "] [" << box.v[2].lo << "," << box.v[2].hi << "]";
      ASSERT_TRUE(same(eval(pruned, p[0], p[1], p[2], ps), v)) << "case " << n;
    }
  }
  std::printf("%d points in 3000 boxes: %d NaN points, %d all-NaN boxes, %d min/max decisions\n", checked, nan_points,
              all_nan, decided);
  // The generator exercises what it should: NaN points, all-NaN boxes and decided min/max.
  EXPECT_GT(nan_points, checked / 50);
  EXPECT_GT(all_nan, 10);
  EXPECT_GT(decided, 300);
}

TEST(ExprInterval, NaNAndDomainRule) {
  // sqrt over a partly negative box: the non-NaN part bounds hi, lo says "maybe NaN".
  Interval s = iv("sqrt(x)", {-1.0, 4.0});
  EXPECT_EQ(s.lo, -kInf);
  EXPECT_GE(s.hi, 2.0);
  EXPECT_LT(s.hi, 2.0 + 1e-15);
  EXPECT_TRUE(iv("sqrt(x) - 10", {-1.0, 4.0}).negative());   // certainly outside is still right
  EXPECT_FALSE(iv("sqrt(x) + 10", {-1.0, 4.0}).nonnegative());  // certainly inside would be wrong
  Interval none = iv("sqrt(x)", {-2.0, -1.0});                // NaN everywhere
  EXPECT_TRUE(std::isnan(none.lo) && std::isnan(none.hi));
  EXPECT_FALSE(none.negative() || none.nonnegative());
  EXPECT_TRUE(std::isnan(iv("max(sqrt(x), 5)", {-2.0, -1.0}).lo));  // min/max propagate NaN
  EXPECT_EQ(iv("max(sqrt(x), 5)", {-2.0, 1.0}).lo, -kInf);
  // log: log(0) = -inf is a value, not NaN; a negative part is.
  Interval l = iv("log(x)", {0.0, 1.0});
  EXPECT_EQ(l.lo, -kInf);
  EXPECT_GE(l.hi, 0.0);
  EXPECT_EQ(iv("log(x)", {-1.0, 1.0}).lo, -kInf);
  EXPECT_TRUE(std::isnan(iv("log(x)", {-3.0, -1.0}).lo));
  // Division by an interval containing 0 is the whole line (signed zeros), 0/0 possible flags NaN.
  Interval d = iv("1/x", {-1.0, 1.0});
  EXPECT_EQ(d.lo, -kInf);
  EXPECT_EQ(d.hi, kInf);
  EXPECT_EQ(iv("1/x", {0.0, 1.0}).lo, -kInf);  // 1/-0 = -inf: no half line
  EXPECT_EQ(ev("1/(-x)", 0), -kInf);
  EXPECT_EQ(iv("x/y", {-1.0, 1.0}, {-1.0, 1.0}).lo, -kInf);
  // Sums of squares stay >= 0 through outward rounding, so sqrt raises no domain flag.
  Interval r = iv("sqrt(x^2 + y^2 + z^2)", {-1.0, 1.0}, {-0.5, 0.5}, {0.0, 0.0});
  EXPECT_EQ(r.lo, 0.0);
  EXPECT_GE(r.hi, std::sqrt(1.25));
  EXPECT_TRUE(iv("sqrt(x^2 + y^2) + 0.5", {-1.0, 1.0}, {-1.0, 1.0}).nonnegative());
  // inf - inf and 0 * inf.
  EXPECT_EQ(iv("exp(x) - exp(x + 1)", {0.0, 1000.0}).lo, -kInf);
  EXPECT_TRUE(std::isnan(ev("exp(x) - exp(x + 1)", 1000)));
  EXPECT_EQ(iv("x * exp(y)", {-1.0, 1.0}, {0.0, 1000.0}).lo, -kInf);
}

TEST(ExprInterval, TightForms) {
  Interval sq = iv("x*x", {-1.0, 2.0});
  EXPECT_EQ(sq.lo, 0.0);
  EXPECT_LT(sq.hi, 4 + 1e-14);
  Interval sq2 = iv("x^2", {-3.0, -2.0});
  EXPECT_GT(sq2.lo, 4 - 1e-14);
  Interval a = iv("abs(x)", {-3.0, 2.0});
  EXPECT_EQ(a.lo, 0.0);
  EXPECT_EQ(a.hi, 3.0);
  Interval m = iv("min(x, 1 - x)", {0.0, 0.25});
  EXPECT_EQ(m.lo, 0.0);
  EXPECT_EQ(m.hi, 0.25);
  // sin / cos: exact extrema where a peak is inside, end values (widened by ulps) elsewhere.
  Interval s = iv("sin(x)", {0.0, kPi});
  EXPECT_EQ(s.hi, 1.0);
  EXPECT_LE(s.lo, 0.0);
  EXPECT_GT(s.lo, -1e-15);
  Interval s2 = iv("sin(x)", {1.6, 1.7});  // past the peak at pi/2: decreasing
  EXPECT_GE(s2.hi, std::sin(1.6));
  EXPECT_LT(s2.hi, std::sin(1.6) + 1e-15);
  EXPECT_LE(s2.lo, std::sin(1.7));
  EXPECT_GT(s2.lo, std::sin(1.7) - 1e-15);
  EXPECT_EQ(iv("sin(x)", {-2.0, -1.0}).lo, -1.0);  // contains -pi/2
  EXPECT_EQ(iv("cos(x)", {-0.1, 0.1}).hi, 1.0);
  EXPECT_EQ(iv("cos(x)", {3.0, 3.2}).lo, -1.0);
  Interval c = iv("cos(x)", {100.0, 100.5});
  EXPECT_LT(c.width(), std::fabs(std::cos(100.5) - std::cos(100.0)) + 1e-14);
  // tan: a pole inside gives the whole line, else increasing.
  EXPECT_EQ(iv("tan(x)", {1.5, 1.6}).hi, kInf);
  Interval t = iv("tan(x)", {-1.0, 1.0});
  EXPECT_LT(t.hi, std::tan(1.0) + 1e-14);
  // atan2: corners away from the cut, [-pi, pi] on it.
  Interval at = iv("atan2(y, x)", {1.0, 2.0}, {1.0, 2.0});
  EXPECT_LT(at.hi, std::atan2(2.0, 1.0) + 1e-14);
  EXPECT_GT(at.lo, std::atan2(1.0, 2.0) - 1e-14);
  Interval cut = iv("atan2(y, x)", {-2.0, -1.0}, {-0.1, 0.1});
  EXPECT_LE(cut.lo, -kPi);
  EXPECT_GE(cut.hi, kPi);
  EXPECT_EQ(ev("atan2(-y, x)", -1.0, 0.0), -kPi);  // the sign of a zero y picks the side
  // -x over x in [-1, 0] reaches -0, and atan2(+0, -0) = pi: the cut includes x = 0.
  EXPECT_EQ(ev("atan2(y, -x)", 0.0, 0.0), kPi);
  EXPECT_GE(iv("atan2(y, -x)", {-1.0, 0.0}, {0.0, 1.0}).hi, kPi);
  // exp / log widened by a few ulps only.
  Interval e = iv("exp(x)", {0.0, 1.0});
  EXPECT_LT(e.hi, std::exp(1.0) * (1 + 1e-15));
  EXPECT_GT(e.lo, 1 - 1e-15);
}

TEST(ExprInterval, SinCosBoundsContainLibmAndLongDoubleAndStayTight) {
  // Interval sin/cos use their own reduction and kernels (expr_eval.cpp) with a stated error bound;
  // degenerate and tiny intervals must contain both libm's value and the long-double value, and be
  // no wider than the bound demands. Wide intervals must contain dense samples.
  const Tape s = parse("sin(x)", {}, "t"), c = parse("cos(x)", {}, "t");
  std::vector<Interval> scratch;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> wide(-1e5, 1e5), narrow(-10, 10), log_scale(-12, 5);
  double widest = 0;
  for (int i = 0; i < 400000; ++i) {
    const double x = i % 3 == 0 ? wide(rng) : i % 3 == 1 ? narrow(rng) : std::copysign(std::pow(10.0, log_scale(rng)), narrow(rng));
    for (const Tape* t : {&s, &c}) {
      const Interval r = eval_interval(*t, Interval(x), Interval(0.0), Interval(0.0), scratch);
      const double libm = t == &s ? std::sin(x) : std::cos(x);
      const long double exact = t == &s ? sinl((long double)x) : cosl((long double)x);
      ASSERT_LE(r.lo, libm) << x;
      ASSERT_GE(r.hi, libm) << x;
      ASSERT_LE((long double)r.lo, exact) << x;
      ASSERT_GE((long double)r.hi, exact) << x;
      widest = std::max(widest, r.hi - r.lo);
    }
  }
  EXPECT_LT(widest, 5e-15);
  for (int i = 0; i < 20000; ++i) {
    const double lo = wide(rng) * (i % 2 ? 1 : 1e-4), w = std::pow(10.0, log_scale(rng) / 2);
    for (const Tape* t : {&s, &c}) {
      const Interval r = eval_interval(*t, Interval(lo, lo + w), Interval(0.0), Interval(0.0), scratch);
      for (int k = 0; k <= 16; ++k) {
        const double x = lo + w * k / 16;
        const double v = t == &s ? std::sin(x) : std::cos(x);
        ASSERT_LE(r.lo, v) << lo << " + " << w;
        ASSERT_GE(r.hi, v) << lo << " + " << w;
      }
    }
  }
}

TEST(ExprInterval, ChoicesAndNaN) {
  std::vector<Interval> s;
  std::vector<uint8_t> ch;
  Tape t = parse("min(x, y + 10)", {}, "t");
  eval_interval(t, {0.0, 1.0}, {0.0, 1.0}, {0.0, 0.0}, s, &ch);
  Tape p = prune(t, ch);
  EXPECT_EQ(p.size(), 1u);
  EXPECT_EQ(p.root().op, Opcode::X);
  Tape mx = parse("max(x, y + 10)", {}, "t");
  eval_interval(mx, {0.0, 1.0}, {0.0, 1.0}, {0.0, 0.0}, s, &ch);
  EXPECT_EQ(prune(mx, ch).size(), 3u);  // y, 10, y + 10: x and the max are gone
  EXPECT_EQ(count_op(prune(mx, ch), Opcode::X), 0u);
  // The dropped operand may be NaN: no decision (min(x, NaN) is NaN, not x).
  Tape n = parse("min(x, sqrt(y) + 10)", {}, "t");
  eval_interval(n, {0.0, 1.0}, {-1.0, 1.0}, {0.0, 0.0}, s, &ch);
  EXPECT_EQ(prune(n, ch).size(), n.size());
  // ... but the operand that may be NaN can be the chosen one.
  Tape n2 = parse("min(sqrt(y) - 10, x)", {}, "t");
  eval_interval(n2, {0.0, 1.0}, {-1.0, 1.0}, {0.0, 0.0}, s, &ch);
  EXPECT_EQ(count_op(prune(n2, ch), Opcode::Min), 0u);
  EXPECT_TRUE(std::isnan(ev(prune(n2, ch), 0.5, -0.5)));
}

TEST(ExprTape, SignOnlyFlagsAndInputMasksTravelWithTheTape) {
  // Every tape made by the builder, prune and negated carries its sign-only flags (what the bar
  // tests' sign-only choices read) and input masks (what dependent_on reads), equal to working
  // them out afresh.
  const Tape t = parse("max(-min(x, y), sqrt(z) - 1)", {}, "t");
  std::vector<uint8_t> fresh;
  sign_only_slots(t, fresh);
  ASSERT_EQ(t.sign_only, fresh);
  for (size_t i = 0; i < t.size(); ++i) {
    const Opcode op = t.code[i].op;
    // Only the sign of x, y, min, neg, the subtraction and the root reaches the root; sqrt reads z's
    // value and the subtraction reads sqrt's and the constant's.
    const bool sign = op == Opcode::X || op == Opcode::Y || op == Opcode::Min || op == Opcode::Neg ||
                      op == Opcode::Sub || op == Opcode::Max;
    EXPECT_EQ(t.sign_only[i], sign ? 1 : 0) << name(op);
    const int mask = op == Opcode::X ? 1 : op == Opcode::Y ? 2 : op == Opcode::Min ? 3 : op == Opcode::Neg ? 3
                   : op == Opcode::Z || op == Opcode::Sqrt || op == Opcode::Sub ? 4 : op == Opcode::Max ? 7 : 0;
    EXPECT_EQ(t.inputs[i], mask) << name(op);
  }
  const Tape g = parse(kGyroid, {}, "g");
  std::vector<Interval> scratch;
  std::vector<uint8_t> choices;
  eval_interval(g, {0.5, 0.6}, {0.1, 0.2}, {-0.1, 0.0}, scratch, &choices, true);
  for (const Tape& u : {g, negated(g), negated(negated(g)), prune(g, choices), negated(t), prune(t, {})}) {
    sign_only_slots(u, fresh);
    EXPECT_EQ(u.sign_only, fresh);
    EXPECT_EQ(u.sign_only.size(), u.size());
    input_masks(u, fresh);
    EXPECT_EQ(u.inputs, fresh);
  }
}

TEST(ExprTape, Negated) {
  Tape t = parse("sqrt(x^2+y^2) - 1", {}, "t");
  Tape n = negated(t);
  EXPECT_EQ(n.size(), t.size() + 1);
  EXPECT_EQ(ev(n, 0.3, 0.4), -ev(t, 0.3, 0.4));
  EXPECT_EQ(negated(n).size(), t.size());  // -(-f) is f again
  EXPECT_EQ(negated(parse("2", {}, "t")).root().value, -2);
  EXPECT_EQ(live_count(t), t.size());
}

// ---------------------------------------------------- exact polynomial check ---

/// A random polynomial formula over + - * unary - and integer powers, and min/max of them.
std::string random_poly(Rng& r, int depth) {
  if (depth == 0 || r.chance(0.2)) {
    switch (r.pick(4)) {
      case 0: return "x";
      case 1: return "y";
      case 2: return "z";
      default: {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%.17g", r.uniform(-3, 3));
        return std::string("(") + buf + ")";
      }
    }
  }
  std::string a = random_poly(r, depth - 1);
  switch (r.pick(7)) {
    case 6: return std::string(r.chance(0.5) ? "min(" : "max(") + a + ", " + random_poly(r, depth - 1) + ")";
    case 0: return "(" + a + " + " + random_poly(r, depth - 1) + ")";
    case 1: return "(" + a + " - " + random_poly(r, depth - 1) + ")";
    case 2: return "(" + a + " * " + random_poly(r, depth - 1) + ")";
    case 3: return "square(" + a + ")";
    case 4: return "(" + a + ")^" + std::to_string(2 + r.pick(4));
    default: return "(-" + a + ")";
  }
}

/// The exact rational value of a polynomial tape at a point (every op exact).
Gmpq exact_value(const Tape& t, const std::array<double, 3>& p) {
  std::vector<Gmpq> s(t.size());
  for (size_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    switch (ins.op) {
      case Opcode::X: s[i] = Gmpq(p[0]); break;
      case Opcode::Y: s[i] = Gmpq(p[1]); break;
      case Opcode::Z: s[i] = Gmpq(p[2]); break;
      case Opcode::Const: s[i] = Gmpq(ins.value); break;
      case Opcode::Add: s[i] = s[ins.a] + s[ins.b]; break;
      case Opcode::Sub: s[i] = s[ins.a] - s[ins.b]; break;
      case Opcode::Mul: s[i] = s[ins.a] * s[ins.b]; break;
      case Opcode::Square: s[i] = s[ins.a] * s[ins.a]; break;
      case Opcode::Neg: s[i] = -s[ins.a]; break;
      case Opcode::Min: s[i] = std::min(s[ins.a], s[ins.b]); break;
      case Opcode::Max: s[i] = std::max(s[ins.a], s[ins.b]); break;
      default: throw std::logic_error("not a polynomial op");
    }
  }
  return s.back();
}

TEST(ExprInterval, PolynomialsContainExactValues) {
  Rng r(2718);
  std::vector<Interval> is;
  std::vector<double> ps;
  std::vector<uint8_t> choices;
  int checked = 0, shrunk = 0;
  for (int n = 0; n < 400; ++n) {
    std::string f = random_poly(r, 1 + r.pick(5));
    Tape t = parse(f, {}, "poly");
    Box box;
    for (auto& v : box.v) {
      double c = r.uniform(-2, 2), h = std::pow(10.0, r.uniform(-9, 0.3));
      v = r.chance(0.2) ? Interval{0.0, h} : Interval{c - h, c + h};
    }
    Interval res = eval_interval(t, box.v[0], box.v[1], box.v[2], is, &choices);
    if (!std::isfinite(res.lo) || !std::isfinite(res.hi)) continue;  // overflowed (rare): nothing to compare
    Tape pruned = prune(t, choices);
    shrunk += pruned.size() < t.size();
    for (auto& p : samples(box, r, 8)) {
      Gmpq v = exact_value(t, p);
      ASSERT_LE(Gmpq(res.lo), v) << f << " case " << n;
      ASSERT_GE(Gmpq(res.hi), v) << f << " case " << n;
      double fp = eval(t, p[0], p[1], p[2], ps);
      ASSERT_TRUE(res.lo <= fp && fp <= res.hi) << f;
      ASSERT_EQ(eval(pruned, p[0], p[1], p[2], ps), fp) << f;
      ++checked;
    }
  }
  EXPECT_GT(checked, 20000);
  EXPECT_GT(shrunk, 50);
}

// ------------------------------------------------------------ batch, gradient ---

TEST(ExprEval, BatchEqualsPointByPoint) {
  Rng r(99);
  std::vector<double> ps, bs;
  for (int n = 0; n < 300; ++n) {
    Builder b;
    Tape t = n == 0 ? parse(kGyroid, {}, "g") : b.finish(random_expr(b, r, 1 + r.pick(6)));
    const size_t count = 1 + size_t(r.pick(200));  // partial blocks too
    std::vector<double> x(count), y(count), z(count), out(count);
    for (size_t i = 0; i < count; ++i) x[i] = r.uniform(-3, 3), y[i] = r.uniform(-3, 3), z[i] = r.uniform(-3, 3);
    eval_batch(t, x.data(), y.data(), z.data(), count, out.data(), bs);
    for (size_t i = 0; i < count; ++i) ASSERT_TRUE(same(out[i], eval(t, x[i], y[i], z[i], ps))) << "case " << n << " point " << i;
  }
}

bool same_bits(double a, double b) { return std::bit_cast<uint64_t>(a) == std::bit_cast<uint64_t>(b); }

TEST(ExprEval, MemoisedSinCosGiveTheValuesOfFreshCalls) {
  // With `memo`, point, gradient and interval sin/cos look up a small per-thread table of recent
  // arguments (expr_eval.cpp, "trig memo"). Whatever the order, however often arguments recur or
  // collide in the table, every value must be bit for bit what the evaluation without it gives:
  // every slot, not just the root. Run on a fresh thread, so the table starts as a render's does.
  std::thread([] {
    const Tape s = parse("sin(x)", {}, "t"), c = parse("cos(x)", {}, "t"), g = parse(kGyroid, {}, "g");
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-20, 20);
    // Signed zeros first (the point table starts holding +0), special values, and neighbours a few
    // ulps apart: a table that compared part of the key, or values instead of bits, would confuse them.
    std::vector<double> args = {0.0, -0.0, std::numeric_limits<double>::denorm_min(), -kInf, kInf,
                                std::numeric_limits<double>::quiet_NaN(), 1e300};
    for (int i = 0; i < 1000; ++i) {
      const double a = u(rng);
      args.push_back(a), args.push_back(std::nextafter(a, 100.0)), args.push_back(a + 64 * std::fabs(a) * 0x1p-52);
    }
    std::vector<double> pm, pf;
    std::vector<Gradient> gm, gf;
    std::uniform_int_distribution<size_t> pick(0, args.size() - 1);
    for (int i = 0; i < 200000; ++i) {
      // In order at first, then recurring arguments (a quarter of the draws) among fresh ones that evict them.
      const double x = i < int(args.size()) ? args[size_t(i)] : i % 4 == 0 ? args[pick(rng) % 16] : args[pick(rng)];
      for (const Tape* t : {&s, &c, &s}) {  // sin, then cos of the same argument, then sin again
        ASSERT_TRUE(same_bits(eval(*t, x, 0, 0, pm, true), eval(*t, x, 0, 0, pf, false))) << x;
        const Gradient a = eval_gradient(*t, x, 0, 0, gm, true), b = eval_gradient(*t, x, 0, 0, gf, false);
        ASSERT_TRUE(same_bits(a.value, b.value) && same_bits(a.dx, b.dx)) << x;
      }
    }
    // Intervals: boxes over the gyroid (three sin/cos pairs) and over sin(x) and cos(x) alone, many
    // sharing one end of their depth range (as a bar's depth slabs do), in a shuffled order with repeats.
    struct Box {
      Interval x, y, z;
    };
    std::vector<Box> boxes;
    for (int i = 0; i < 100; ++i) {
      const double x = u(rng) / 20, y = u(rng) / 20, z = u(rng) / 20, w = std::pow(10.0, -1 - 4 * (u(rng) + 20) / 40);
      boxes.push_back({{x, x + (i % 3 ? w : 0)}, {y, y + w}, {z, z + w}});
      const Box base = boxes.back();
      for (int k = 1; k <= 12; ++k) {
        Box b = base;
        b.z.lo = base.z.lo - k * 64 * std::fabs(base.z.lo) * 0x1p-52;
        boxes.push_back(b);
        b = base;
        b.z.hi = base.z.hi + k * 64 * std::fabs(base.z.hi) * 0x1p-52;
        boxes.push_back(b);
      }
    }
    // Arguments of every magnitude the sine kernel reduces and beyond it (1e6, where libm takes
    // over), degenerate to wider than a period: the memo fills sin and cos of a box together.
    std::uniform_real_distribution<double> e(-3, 7.5), wd(-17, 1);
    for (int i = 0; i < 300; ++i) {
      const double c = (i % 2 ? -1 : 1) * std::pow(10.0, e(rng));
      const double w = i % 5 == 0 ? 0 : std::pow(10.0, wd(rng)) * std::max(1.0, std::fabs(c) * 1e-16);
      boxes.push_back({{c, c + w}, {0, 0}, {c - w, c}});
    }
    std::vector<Interval> sm, sf;
    for (int k = 0; k < 30000; ++k) {
      const size_t i = k % 3 == 0 ? pick(rng) % 25 : pick(rng) % boxes.size();
      const Box& b = boxes[i];
      for (const Tape* t : {&g, &c, &s}) {
        const Interval rm = eval_interval(*t, b.z, b.y, b.x, sm, nullptr, false, true),
                       rf = eval_interval(*t, b.z, b.y, b.x, sf, nullptr, false, false);
        ASSERT_TRUE(same_bits(rm.lo, rf.lo) && same_bits(rm.hi, rf.hi)) << "box " << i;
        for (size_t slot = 0; slot < t->size(); ++slot)
          ASSERT_TRUE(same_bits(sm[slot].lo, sf[slot].lo) && same_bits(sm[slot].hi, sf[slot].hi)) << "box " << i << " slot " << slot;
      }
    }
  }).join();
}

std::string dump(const Tape& t) {
  std::ostringstream o;
  for (size_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    o << "_" << i << " " << name(ins.op);
    if (ins.op == Opcode::Const) o << " " << ins.value;
    for (int k = 0; k < arity(ins.op); ++k) o << " _" << (k == 0 ? ins.a : k == 1 ? ins.b : ins.c);
    o << "\n";
  }
  return o.str();
}

TEST(ExprEval, PassesOverAListEqualWholePasses) {
  // eval_only and eval_interval_only redo only the instructions that depend on the inputs that
  // changed since a whole evaluation (a pixel ray's depth steps after its first). Their results
  // must be bit for bit the whole evaluation's at the new point or box, "may be NaN" included (it
  // makes lo -inf), also when nothing depends on the inputs that changed: an empty list, as for a
  // formula of x and y seen down z (case 0: sqrt(x) over x in [-1, 1], whose lo is -inf).
  Rng r(606);
  std::vector<double> pw, pf;
  std::vector<Interval> iw, ifull;
  std::vector<uint32_t> list;
  int empty = 0, maybe_nan = 0;
  auto mid = [](Interval v) { return 0.5 * (v.lo + v.hi); };
  for (int n = 0; n < 3000; ++n) {
    Builder b;
    const Tape t = n == 0 ? parse("sqrt(x)", {}, "t") : b.finish(random_expr(b, r, 1 + r.pick(5)));
    const unsigned varying = n == 0 ? 4u : 1u + unsigned(r.pick(7));
    dependent_on(t, varying, list);
    empty += list.empty();
    Box box = random_box(r), moved = random_box(r);
    if (n == 0) box.v[0] = Interval{-1.0, 1.0};
    for (int k = 0; k < 3; ++k)
      if (!(varying >> k & 1)) moved.v[k] = box.v[k];
    eval_interval(t, box.v[0], box.v[1], box.v[2], iw);
    const Interval only = eval_interval_only(t, list, moved.v[0], moved.v[1], moved.v[2], iw);
    const Interval whole = eval_interval(t, moved.v[0], moved.v[1], moved.v[2], ifull);
    maybe_nan += whole.lo == -kInf;
    ASSERT_TRUE(same_bits(only.lo, whole.lo) && same_bits(only.hi, whole.hi))
        << "case " << n << ": [" << only.lo << ", " << only.hi << "] against [" << whole.lo << ", " << whole.hi << "]\n"
        << dump(t);
    eval(t, mid(box.v[0]), mid(box.v[1]), mid(box.v[2]), pw);
    const double po = eval_only(t, list, mid(moved.v[0]), mid(moved.v[1]), mid(moved.v[2]), pw);
    ASSERT_TRUE(same(po, eval(t, mid(moved.v[0]), mid(moved.v[1]), mid(moved.v[2]), pf))) << "case " << n;
  }
  EXPECT_GT(empty, 100);
  EXPECT_GT(maybe_nan, 100);
}

/// Central difference of the tape along one axis.
double central(const Tape& t, std::array<double, 3> p, int axis, double h) {
  std::vector<double> s;
  std::array<double, 3> q = p;
  q[axis] = p[axis] + h;
  double f1 = eval(t, q[0], q[1], q[2], s);
  q[axis] = p[axis] - h;
  double f0 = eval(t, q[0], q[1], q[2], s);
  return (f1 - f0) / (2 * h);
}

TEST(ExprEval, GradientsMatchFiniteDifferences) {
  Rng r(4242);
  std::vector<Gradient> gs;
  std::vector<double> ps;
  int compared = 0, attempts = 0;
  for (int n = 0; n < 2000; ++n) {
    Builder b;
    Tape t = b.finish(random_expr(b, r, 1 + r.pick(5)));
    std::array<double, 3> p{r.uniform(-2, 2), r.uniform(-2, 2), r.uniform(-2, 2)};
    Gradient g = eval_gradient(t, p[0], p[1], p[2], gs);
    double v = eval(t, p[0], p[1], p[2], ps);
    ASSERT_TRUE(same(g.value, v));
    if (!std::isfinite(v) || std::fabs(v) > 1e6) continue;
    double d[3] = {g.dx, g.dy, g.dz};
    for (int axis = 0; axis < 3; ++axis) {
      ++attempts;
      // Away from kinks and singularities: two step sizes must agree, else the point is skipped.
      double fd1 = central(t, p, axis, 1e-5), fd2 = central(t, p, axis, 5e-6);
      double scale = std::max(1.0, std::fabs(fd1));
      if (!std::isfinite(fd1) || std::fabs(fd1 - fd2) > 1e-7 * scale) continue;
      ++compared;
      ASSERT_NEAR(d[axis], fd2, 1e-5 * std::max(1.0, std::fabs(d[axis])))
          << "case " << n << " axis " << axis << " at " << p[0] << " " << p[1] << " " << p[2] << "\n" << dump(t);
    }
  }
  EXPECT_GT(compared, attempts / 2);
}

TEST(ExprEval, GradientConventions) {
  std::vector<Gradient> gs;
  Tape s = parse("sqrt(x^2 + y^2)", {}, "t");
  Gradient g = eval_gradient(s, 0, 0, 0, gs);  // sqrt at 0: derivative 0, not NaN
  EXPECT_EQ(g.value, 0);
  EXPECT_EQ(g.dx, 0);
  EXPECT_EQ(g.dy, 0);
  Gradient g2 = eval_gradient(s, 3, 4, 0, gs);
  EXPECT_DOUBLE_EQ(g2.dx, 0.6);
  EXPECT_DOUBLE_EQ(g2.dy, 0.8);
  EXPECT_EQ(eval_gradient(parse("abs(x)", {}, "t"), 0, 0, 0, gs).dx, 1);
  Gradient mn = eval_gradient(parse("min(x, 2*y)", {}, "t"), 1, 0.5, 0, gs);  // tie: operand b
  EXPECT_FALSE(std::isnan(mn.dx) || std::isnan(mn.dy));
  EXPECT_EQ(mn.dx + mn.dy, 2);
  Gradient at = eval_gradient(parse("atan2(y, x)", {}, "t"), 0, 0, 0, gs);
  EXPECT_EQ(at.dx, 0);
  EXPECT_EQ(at.dy, 0);
  Gradient gy = eval_gradient(parse(kGyroid, {}, "g"), 0.1, 0.2, 0.3, gs);
  EXPECT_TRUE(std::isfinite(gy.dx) && std::isfinite(gy.dy) && std::isfinite(gy.dz));
}

// ----------------------------------------------------------------- .vm import ---

const char* kSphereVm = R"(# sphere of radius 0.5, fidget's convention (negative inside)
_0 var-x
_1 var-y
_2 var-z
_3 square _0
_4 square _1
_5 add _3 _4
_6 square _2
_7 add _5 _6   # trailing comment
_8 sqrt _7

_9 const 0.5
_a sub _8 _9
)";

TEST(ExprVm, SphereMatchesInfix) {
  Tape v = parse_vm(kSphereVm, "sphere.vm");
  Tape f = parse("sqrt(x^2 + y^2 + z^2) - 0.5", {}, "t");
  EXPECT_EQ(v.size(), f.size());
  Rng r(5);
  for (int i = 0; i < 200; ++i) {
    double x = r.uniform(-1, 1), y = r.uniform(-1, 1), z = r.uniform(-1, 1);
    ASSERT_EQ(ev(v, x, y, z), ev(f, x, y, z));
    ASSERT_EQ(ev(negated(v), x, y, z), ev(parse("0.5 - sqrt(x^2 + y^2 + z^2)", {}, "t"), x, y, z));
  }
  EXPECT_LT(ev(v, 0, 0, 0), 0);  // not negated on import
}

TEST(ExprVm, EveryOpcode) {
  struct Case {
    const char* op;
    int args;
    double (*ref)(double, double);
  };
  const Case cases[] = {
      {"add", 2, [](double a, double b) { return a + b; }},
      {"sub", 2, [](double a, double b) { return a - b; }},
      {"mul", 2, [](double a, double b) { return a * b; }},
      {"div", 2, [](double a, double b) { return a / b; }},
      {"min", 2, [](double a, double b) { return std::min(a, b); }},
      {"max", 2, [](double a, double b) { return std::max(a, b); }},
      {"atan2", 2, [](double a, double b) { return std::atan2(a, b); }},
      {"mod", 2, [](double a, double b) { double m = std::fmod(a, b); return m < 0 ? m + std::fabs(b) : m; }},
      {"neg", 1, [](double a, double) { return -a; }},
      {"abs", 1, [](double a, double) { return std::fabs(a); }},
      {"square", 1, [](double a, double) { return a * a; }},
      {"sqrt", 1, [](double a, double) { return std::sqrt(a); }},
      {"exp", 1, [](double a, double) { return std::exp(a); }},
      {"ln", 1, [](double a, double) { return std::log(a); }},
      {"sin", 1, [](double a, double) { return std::sin(a); }},
      {"cos", 1, [](double a, double) { return std::cos(a); }},
      {"tan", 1, [](double a, double) { return std::tan(a); }},
      {"floor", 1, [](double a, double) { return std::floor(a); }},
      {"ceil", 1, [](double a, double) { return std::ceil(a); }},
      {"round", 1, [](double a, double) { return std::floor(a + 0.5); }},
      {"recip", 1, [](double a, double) { return 1 / a; }},
      {"atan", 1, [](double a, double) { return std::atan(a); }},
      {"asin", 1, [](double a, double) { return std::asin(a); }},
      {"acos", 1, [](double a, double) { return std::acos(a); }},
  };
  Rng r(77);
  for (const Case& c : cases) {
    std::string vm = "_x var-x\n_y var-y\n_r " + std::string(c.op) + (c.args == 2 ? " _x _y\n" : " _x\n");
    Tape t = parse_vm(vm, "ops.vm");
    for (int i = 0; i < 50; ++i) {
      const std::string op = c.op;
      double a = r.uniform(-0.99, 0.99) * (op == "asin" || op == "acos" ? 1 : 3), b = r.uniform(0.5, 3);
      if (op == "ln" || op == "sqrt") a = std::fabs(a);
      double want = c.ref(a, b), got = ev(t, a, b);
      // Exact where the op is native or an exact rewrite; a few ulps for the libm rewrites.
      ASSERT_NEAR(got, want, 2e-15 * std::max(1.0, std::fabs(want))) << op << "(" << a << ", " << b << ")";
    }
  }
  EXPECT_EQ(ev(parse_vm("_0 var-z\n_1 const 3\n_2 mul _0 _1\n", "z.vm"), 0, 0, 2), 6);
}

TEST(ExprVm, Errors) {
  EXPECT_EQ(vm_error_of("_0 var-x\n_1 foo _0\n"), "model.vm: line 2: unknown opcode 'foo'");
  EXPECT_EQ(vm_error_of("# c\n_0 var-x\n_1 add _0 _7\n"), "model.vm: line 3: _7 is not defined");
  EXPECT_EQ(vm_error_of("_0 var-x\n_1 add _0\n"), "model.vm: line 2: 'add' takes 2 arguments, got 1");
  EXPECT_EQ(vm_error_of("_0 var-x\n_0 var-y\n"), "model.vm: line 2: _0 is defined twice");
  EXPECT_EQ(vm_error_of("_0 const 1.5x\n"), "model.vm: line 1: bad constant '1.5x'");
  EXPECT_EQ(vm_error_of("_0\n"), "model.vm: line 1: expected '<name> <opcode> <arguments>'");
  EXPECT_EQ(vm_error_of("_0 var-x\n_1 compare _0 _0\n"),
            "model.vm: line 2: opcode 'compare' is not supported (expressions have no comparisons or logic)");
  EXPECT_EQ(vm_error_of("# nothing\n\n"), "model.vm: no instructions");
  try {
    read_vm("/nonexistent/model.vm");
    FAIL();
  } catch (const barcast::Error& e) {
    EXPECT_EQ(std::string(e.what()), "/nonexistent/model.vm: cannot open the file");
  }
}

struct Sphere {
  double c[3], r;
};

std::vector<Sphere> random_spheres(int n) {
  Rng r(1000);
  std::vector<Sphere> s(static_cast<size_t>(n));
  for (Sphere& q : s) q = {{r.uniform(-0.9, 0.9), r.uniform(-0.9, 0.9), r.uniform(-0.9, 0.9)}, r.uniform(0.02, 0.08)};
  return s;
}

/// A .vm in fidget's style: min over spheres of |p - c| - r (negative inside), hexadecimal names.
std::string spheres_vm(const std::vector<Sphere>& spheres) {
  std::ostringstream o;
  o.precision(17);
  int id = 0;
  auto name = [](int i) {
    char b[16];
    std::snprintf(b, sizeof b, "_%x", i);
    return std::string(b);
  };
  o << "# " << spheres.size() << " spheres\n";
  o << name(id++) << " var-x\n" << name(id++) << " var-y\n" << name(id++) << " var-z\n";
  int acc = -1;
  for (const Sphere& s : spheres) {
    int sq[3];
    for (int k = 0; k < 3; ++k) {
      int c = id++;
      o << name(c) << " const " << s.c[k] << "\n";
      int d = id++;
      o << name(d) << " sub " << name(k) << " " << name(c) << "\n";
      sq[k] = id++;
      o << name(sq[k]) << " square " << name(d) << "\n";
    }
    int a = id++;
    o << name(a) << " add " << name(sq[0]) << " " << name(sq[1]) << "\n";
    int a2 = id++;
    o << name(a2) << " add " << name(a) << " " << name(sq[2]) << "\n";
    int rt = id++;
    o << name(rt) << " sqrt " << name(a2) << "\n";
    int rc = id++;
    o << name(rc) << " const " << s.r << "\n";
    int d = id++;
    o << name(d) << " sub " << name(rt) << " " << name(rc) << "\n";
    if (acc < 0) {
      acc = d;
    } else {
      int m = id++;
      o << name(m) << " min " << name(acc) << " " << name(d) << "\n";
      acc = m;
    }
  }
  return o.str();
}

TEST(ExprVm, ThousandSpheresImportAndPrune) {
  std::vector<Sphere> spheres = random_spheres(1000);
  std::string text = spheres_vm(spheres);
  std::string path = ::testing::TempDir() + "spheres1000.vm";
  {
    std::ofstream f(path);
    f << text;
  }
  Tape t = read_vm(path);
  std::printf("1000 spheres: %zu lines, tape of %zu ops\n", size_t(std::count(text.begin(), text.end(), '\n')), t.size());
  EXPECT_GT(t.size(), 7000u);
  EXPECT_EQ(count_op(t, Opcode::Min), 999u);

  std::vector<Interval> is;
  std::vector<uint8_t> choices;
  std::vector<double> ps;
  Rng r(8);
  size_t longest = 0;
  double seconds = 0;
  for (int k = 0; k < 40; ++k) {
    const Sphere& s = spheres[size_t(r.pick(1000))];
    // A small box straddling the surface of sphere s.
    double dir[3] = {r.uniform(-1, 1), r.uniform(-1, 1), r.uniform(-1, 1)};
    double len = std::sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
    Box box;
    for (int i = 0; i < 3; ++i) {
      double p = s.c[i] + s.r * dir[i] / len;
      box.v[i] = {p - 0.002, p + 0.002};
    }
    auto t0 = std::chrono::steady_clock::now();
    Interval res = eval_interval(t, box.v[0], box.v[1], box.v[2], is, &choices);
    Tape p = prune(t, choices);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    longest = std::max(longest, p.size());
    // Where another sphere overlaps this one, both stay: the tape still shrinks to a handful.
    EXPECT_LT(p.size(), t.size() / 10) << "sphere box " << k;
    EXPECT_LT(res.lo, 0);  // (hi may be < 0 too: where another sphere contains this one's surface)
    for (auto& q : samples(box, r, 30)) ASSERT_EQ(eval(p, q[0], q[1], q[2], ps), eval(t, q[0], q[1], q[2], ps));
  }
  std::printf("pruned to at most %zu ops; eval_interval + prune of the whole tape %.0f us\n", longest,
              seconds / 40 * 1e6);
  // Empty space far from every sphere: certainly outside (positive in fidget's convention).
  Interval far = eval_interval(t, {1.5, 1.6}, {1.5, 1.6}, {1.5, 1.6}, is, &choices);
  EXPECT_GT(far.lo, 0);
  std::remove(path.c_str());
}

// --------------------------------------------------------------------- noise ---

TEST(Noise, PermutationAndDeterminism) {
  std::vector<int> seen(256, 0);
  for (int i = 0; i < 256; ++i) ++seen[kPerlinPermutation[i]];
  EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
  EXPECT_EQ(noise(0.37, 1.21, -3.3), noise(0.37, 1.21, -3.3));
  EXPECT_EQ(noise(1, 2, 3), 0);  // zero at lattice points
  EXPECT_EQ(noise(-7, 0, 250), 0);
  // Perlin's reference implementation (ImprovedNoise.java) gives this value.
  EXPECT_NEAR(noise(3.14, 42, 7), 0.13691995878400012, 1e-15);
  EXPECT_TRUE(std::isnan(noise(kInf, 0, 0)));
  EXPECT_TRUE(std::isnan(noise(0, std::nan(""), 0)));
  EXPECT_TRUE(std::isfinite(noise(1e300, -1e300, 3.5)));
}

TEST(Noise, RangeAndLipschitzBySampling) {
  Rng r(12);
  double max_abs = 0, max_slope = 0;
  for (int i = 0; i < 400000; ++i) {
    double x = r.uniform(-50, 50), y = r.uniform(-50, 50), z = r.uniform(-50, 50);
    NoiseGradient g = noise_gradient(x, y, z);
    max_abs = std::max(max_abs, std::fabs(g.value));
    max_slope = std::max({max_slope, std::fabs(g.dx), std::fabs(g.dy), std::fabs(g.dz)});
    ASSERT_EQ(g.value, noise(x, y, z));
    if (i % 40 == 0) {
      // The gradient is the derivative (central differences), and the Lipschitz bound holds.
      const double h = 1e-6;
      double fd[3] = {(noise(x + h, y, z) - noise(x - h, y, z)) / (2 * h), (noise(x, y + h, z) - noise(x, y - h, z)) / (2 * h),
                      (noise(x, y, z + h) - noise(x, y, z - h)) / (2 * h)};
      ASSERT_NEAR(g.dx, fd[0], 1e-6);
      ASSERT_NEAR(g.dy, fd[1], 1e-6);
      ASSERT_NEAR(g.dz, fd[2], 1e-6);
      double u = x + r.uniform(-0.3, 0.3), v = y + r.uniform(-0.3, 0.3), w = z + r.uniform(-0.3, 0.3);
      ASSERT_LE(std::fabs(noise(u, v, w) - noise(x, y, z)),
                kNoiseSlope * (std::fabs(u - x) + std::fabs(v - y) + std::fabs(w - z)) + 1e-15);
    }
  }
  std::printf("noise: max |value| %.6f, max |partial| %.4f (bound %.4f)\n", max_abs, max_slope, kNoiseSlope);
  EXPECT_LT(max_abs, 1.0);
  EXPECT_LE(max_slope, kNoiseSlope);
}

TEST(Noise, BoundContainsSamples) {
  Rng r(13);
  double widest_small = 0;
  for (int n = 0; n < 3000; ++n) {
    Box box;
    double h = std::pow(10.0, r.uniform(-8, 0.5));
    for (auto& v : box.v) {
      double c = r.uniform(-20, 20);
      v = {c - h * r.uniform(0.1, 1), c + h * r.uniform(0.1, 1)};
    }
    Interval b = noise_bound(box.v[0], box.v[1], box.v[2]);
    ASSERT_GE(b.lo, -1.0);
    ASSERT_LE(b.hi, 1.0);
    if (h < 1e-4) widest_small = std::max(widest_small, b.width());
    for (auto& p : samples(box, r, 20)) {
      double v = noise(p[0], p[1], p[2]);
      ASSERT_TRUE(b.lo <= v && v <= b.hi) << n;
    }
  }
  EXPECT_LT(widest_small, 0.01);  // tight for small boxes
  EXPECT_EQ(noise_bound({-100.0, 100.0}, {0.0, 1.0}, {0.0, 1.0}).hi, 1.0);
  // Through the tape: fbm hypertexture bound.
  Tape t = parse("sqrt(x^2+y^2+z^2) - 0.8 + 0.2*fbm(4*x, 4*y, 4*z, 4)", {}, "hyper");
  std::vector<Interval> is;
  std::vector<double> ps;
  for (int n = 0; n < 300; ++n) {
    Box box = random_box(r);
    Interval res = eval_interval(t, box.v[0], box.v[1], box.v[2], is);
    for (auto& p : samples(box, r, 8)) ASSERT_TRUE(encloses(res, eval(t, p[0], p[1], p[2], ps)));
  }
}

}  // namespace
