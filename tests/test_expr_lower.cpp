// Lowering of expression tapes to quadric and polynomial CSG (expr_lower.h): the lowered tree has the
// tape's inside set, what cannot be lowered is left alone, and quadrics far from the origin stay exact.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <string>

#include <glm/matrix.hpp>

#include "barcast/expr_eval.h"
#include "barcast/expr_lower.h"
#include "barcast/expr_parse.h"
#include "barcast/expression_scene.h"
#include "temp_dir.h"

namespace {

using barcast::Node;
using barcast::NodeKind;
namespace ex = barcast::expr;

/// The lowered tree's value at a world point (its sign is what lowering keeps).
double value(const Node& n, const glm::dvec3& p) {
  const glm::dvec3 x = glm::dvec3(glm::inverse(n.to_parent) * glm::dvec4(p, 1));
  switch (n.kind) {
    case NodeKind::Quadric: return n.quadric.eval(x);
    case NodeKind::Polynomial: return n.polynomial.eval(x);
    case NodeKind::Union:
    case NodeKind::Intersection: {
      double r = value(n.children.at(0), x);
      for (size_t i = 1; i < n.children.size(); ++i) {
        const double c = value(n.children[i], x);
        r = n.kind == NodeKind::Union ? std::max(r, c) : std::min(r, c);
      }
      return r;
    }
    default: ADD_FAILURE() << "unexpected node kind " << int(n.kind); return NAN;
  }
}

size_t leaves(const Node& n) {
  if (n.children.empty()) return 1;
  size_t k = 0;
  for (const Node& c : n.children) k += leaves(c);
  return k;
}

/// Random formulas of min, max and negation over lowerable terms: spheres written both ways round,
/// ellipsoids, planes, a tanglecube, scaled by constants of either sign.
struct FormulaMaker {
  std::mt19937_64 rng{11};
  double u(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
  std::string num(double v) {
    char s[40];
    std::snprintf(s, sizeof s, "(%.17g)", v);
    return s;
  }
  std::string squares(double a, double b, double c) {
    return "(x-" + num(a) + ")^2+(y-" + num(b) + ")^2+(z-" + num(c) + ")^2";
  }
  std::string term() {
    switch (rng() % 7) {
      case 0: return num(u(0.1, 0.8)) + " - sqrt(" + squares(u(-1, 1), u(-1, 1), u(-1, 1)) + ")";
      case 1: return "sqrt(" + squares(u(-1, 1), u(-1, 1), u(-1, 1)) + ") - " + num(u(0.1, 0.8));
      case 2: return "1 - (x-" + num(u(-1, 1)) + ")^2/" + num(u(0.05, 0.5)) + " - (y/" + num(u(0.2, 1)) + ")^2 - z^2*" + num(u(1, 9));
      case 3: return num(u(-1, 1)) + "*x + " + num(u(-1, 1)) + "*y + " + num(u(-1, 1)) + "*z + " + num(u(-0.5, 0.5));
      case 4: return "-((4.5*x)^4 - 5*(4.5*x)^2 + (4.5*y)^4 - 5*(4.5*y)^2 + (4.5*z)^4 - 5*(4.5*z)^2 + 10)";
      case 5: return num(u(0.5, 3)) + "*(" + term() + ")";
      default: return "(" + term() + ")/" + num(-u(0.5, 3));
    }
  }
  std::string formula(int depth) {
    if (depth == 0) return term();
    switch (rng() % 4) {
      case 0: return "max(" + formula(depth - 1) + ", " + formula(depth - 1) + ", " + formula(depth - 1) + ")";
      case 1: return "min(" + formula(depth - 1) + ", " + formula(depth - 1) + ")";
      case 2: return "-(" + formula(depth - 1) + ")";
      default: return term();
    }
  }
};

TEST(ExprLower, RandomCsgOfTermsKeepsTheInsideSet) {
  FormulaMaker m;
  std::mt19937_64 points(5);
  std::uniform_real_distribution<double> p(-1.5, 1.5);
  std::vector<double> scratch;
  int compared = 0, inside = 0;
  for (int f = 0; f < 150; ++f) {
    const std::string text = m.formula(3);
    const ex::Tape t = ex::parse(text, {}, "f");
    const std::optional<Node> n = ex::lowered(t);
    ASSERT_TRUE(n) << text;
    for (int k = 0; k < 2000; ++k) {
      const glm::dvec3 x(p(points), p(points), p(points));
      const double fv = ex::eval(t, x.x, x.y, x.z, scratch);
      ASSERT_TRUE(std::isfinite(fv)) << text;
      if (std::fabs(fv) < 1e-9) continue;  // within rounding of the surface
      const double lv = value(*n, x);
      ASSERT_EQ(fv >= 0, lv >= 0) << text << " at " << x.x << " " << x.y << " " << x.z << ": " << fv << " vs " << lv;
      ++compared, inside += fv >= 0;
    }
  }
  // Both sides of the surfaces were sampled, in quantity.
  EXPECT_GT(compared, 290000);
  EXPECT_GT(inside, 20000);
  EXPECT_LT(inside, compared - 20000);
}

TEST(ExprLower, ShapesOfTheTree) {
  // A union of spheres (the 1000-sphere benchmark's form) is one n-ary union of centred quadrics.
  const ex::Tape u = ex::parse("max(0.3 - sqrt((x-0.5)^2+y^2+z^2), 0.2 - sqrt(x^2+(y+0.25)^2+(z-1)^2), 0.1 - sqrt(x^2+y^2+z^2))", {}, "u");
  std::optional<Node> n = ex::lowered(u);
  ASSERT_TRUE(n);
  EXPECT_EQ(n->kind, NodeKind::Union);
  ASSERT_EQ(n->children.size(), 3u);
  int centred = 0;
  for (const Node& c : n->children) {
    EXPECT_EQ(c.kind, NodeKind::Quadric);
    const glm::dvec3 centre(c.to_parent[3]);
    centred += centre == glm::dvec3(0.5, 0, 0) || centre == glm::dvec3(0, -0.25, 1) || centre == glm::dvec3(0);
  }
  EXPECT_EQ(centred, 3);
  // fidget's convention (negative inside) negated: the complement's De Morgan dual.
  n = ex::lowered(ex::negated(ex::parse("min(sqrt(x^2+y^2+z^2) - 0.5, max(x, y))", {}, "n")));
  ASSERT_TRUE(n);
  EXPECT_EQ(n->kind, NodeKind::Union);
  ASSERT_EQ(n->children.size(), 2u);
  EXPECT_EQ(n->children[1].kind, NodeKind::Intersection);
  // A quartic is a polynomial node.
  n = ex::lowered(ex::parse("1 - x^4 - y^4 - z^4", {}, "q"));
  ASSERT_TRUE(n);
  EXPECT_EQ(n->kind, NodeKind::Polynomial);
  EXPECT_EQ(n->polynomial.degree(), 4);
  EXPECT_EQ(n->polynomial.coefficient(4, 0, 0), -1);
  EXPECT_EQ(n->polynomial.coefficient(0, 0, 0), 1);
}

TEST(ExprLower, WhatCannotBeLoweredIsLeftAlone) {
  for (const char* f : {
           "0.5 - sqrt(x)",                      // x < 0: NaN (outside) where 0.25 - x is inside
           "max(0.5 - sqrt(x + y^2), z)",        // the same inside a union
           "sqrt(x^2 + y^2 + z^2) + 0.5",        // inside everywhere: not a surface
           "0.5 - sqrt(x^2 + y^2 + z^2 - 0.01)", // not a sum of squares
           "max(1, x)",                          // a constant term
           "x^9 - y",                            // beyond kMaxLoweredDegree
           "max(sin(x), y)", "abs(x) - 0.5", "exp(x) - 2", "x / y", "0.5 - sqrt(x^2 + y^2) * 2",
       }) {
    const ex::Tape t = ex::parse(f, {}, "f");
    EXPECT_FALSE(ex::lowered(t)) << f;
  }
}

TEST(ExprLower, SpheresFarFromTheOriginStayExact) {
  // Expanded about the origin, (x - 100000.1)^2 would round 100000.1^2 (an error of 1e-6 in F, a
  // depth error of 1e-6 / r); about its centre the translation is exact.
  const ex::Tape t = ex::parse("0.5 - sqrt((x-100000.1)^2 + (y+2e5)^2 + (z-3.25e5)^2)", {}, "far");
  const std::optional<Node> n = ex::lowered(t);
  ASSERT_TRUE(n);
  ASSERT_EQ(n->kind, NodeKind::Quadric);
  EXPECT_EQ(glm::dvec3(n->to_parent[3]), glm::dvec3(100000.1, -2e5, 3.25e5));
  const std::array<double, 10> c = n->quadric.coefficients();
  const std::array<double, 10> want{-1, -1, -1, 0, 0, 0, 0, 0, 0, 0.25};
  EXPECT_EQ(c, want);
}

TEST(ExprLower, DagsThatWouldGrowAndDeepNestingAreNotLowered) {
  // Every level uses the one below twice: lowered as a tree it would have 2^40 leaves.
  ex::Builder b;
  uint32_t s = b.sub(b.x(), b.constant(0.5));
  for (int i = 0; i < 40; ++i) s = b.op(ex::Opcode::Max, s, b.neg(b.op(ex::Opcode::Min, s, b.neg(s))));
  EXPECT_FALSE(ex::lowered(b.finish(s)));
  // Alternating min and max nest the lowering's recursion: 100 levels are lowered, 1000 (what a
  // .vm file may hold) are refused rather than risk the stack.
  auto alternating = [](int levels) {
    ex::Builder c;
    uint32_t r = c.sub(c.x(), c.constant(0.5));
    for (int i = 0; i < levels; ++i)
      r = c.op(i % 2 ? ex::Opcode::Max : ex::Opcode::Min, r, c.sub(c.y(), c.constant(0.001 * i)));
    return c.finish(r);
  };
  EXPECT_TRUE(ex::lowered(alternating(100)));
  EXPECT_FALSE(ex::lowered(alternating(1000)));
}

TEST(ExprLower, VmFilesAreLoweredWhenLoaded) {
  barcast::testing::TempDir dir;
  const std::string path = dir / "sphere.vm";
  std::ofstream(path) << "_0 var-x\n_1 var-y\n_2 var-z\n_3 square _0\n_4 square _1\n_5 add _3 _4\n_6 square _2\n"
                         "_7 add _5 _6\n_8 sqrt _7\n_9 const 0.5\n_a sub _8 _9\n";
  const barcast::Scene s = barcast::expression_file_scene(path, 16, 16);
  const Node& n = s.root.children.at(0);
  EXPECT_TRUE(n.lowered.tried);
  ASSERT_TRUE(n.lowered.tree);
  ASSERT_EQ(n.lowered.tree->kind, NodeKind::Quadric);
  EXPECT_GT(n.lowered.tree->quadric.eval({0.49, 0, 0}), 0);  // fidget's inside is barcast's inside
  EXPECT_LT(n.lowered.tree->quadric.eval({0.51, 0, 0}), 0);
}

}  // namespace
