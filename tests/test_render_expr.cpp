// Expression objects rendered (issue 3): an expression sphere against the quadric sphere, in CSG and
// under transforms against the equivalent all-quadric scenes, the gyroid-in-sphere against a dense
// reference march, thin features, NaN and domain errors, determinism, tape pruning of a 1000-sphere
// formula, and the scene errors of expression objects.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "barcast/camera.h"
#include "barcast/error.h"
#include "barcast/expr_parse.h"
#include "barcast/expr_tape.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "barcast/work_scene.h"
#include "expression_reference.h"

using nlohmann::json;
namespace ex = barcast::expr;
using barcast::reference::DenseReference;
using barcast::reference::pixel_ray;
using barcast::reference::PixelRay;
using barcast::reference::RefPixel;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kTol = 2.0 / 1024;

json ortho() {
  return {{"type", "orthographic"}, {"position", {0, 0, 1}}, {"look_at", {0, 0, 0}}, {"height", 2}, {"near", 0}, {"far", 2}};
}
// Eye at distance 4 on +z, the plane through the origin spanning [-1,1] (as bench_render's perspective views).
json persp() {
  return {{"type", "perspective"}, {"position", {0, 0, 4}}, {"look_at", {0, 0, 0}},
          {"fov", 2 * std::atan(0.25) * 180 / M_PI}, {"near", 2}, {"far", 6}};
}

json scene(const json& camera, int w, int h, const json& objects, double tol = kTol) {
  return {{"image", {{"width", w}, {"height", h}}}, {"tolerance", tol}, {"camera", camera},
          {"lights", json::array({{{"type", "directional"}, {"direction", {-1, -1, -2}}}})}, {"objects", objects}};
}

struct Rendered {
  barcast::Scene scene;
  barcast::FrameBuffer fb;
  barcast::RenderStats stats;
  barcast::View view() const { return barcast::View(scene.camera, scene.width, scene.height); }
  bool hit(size_t k) const { return std::isfinite(fb.depth[k]); }
};

/// Off by default: these tests are of the expression evaluators, and a sphere formula would
/// otherwise render as a quadric (expr_lower.h); the lowering tests turn it on.
Rendered render(const json& doc, int threads = 2, bool lower_expressions = false) {
  Rendered r;
  r.scene = barcast::parse_scene(doc, "test");
  barcast::RenderOptions o;
  o.threads = threads;
  o.lower_expressions = lower_expressions;
  o.double_depth = true;
  r.fb = barcast::render(r.scene, o, &r.stats);
  return r;
}

bool same_bits(const barcast::AovChannel<float>& a, const barcast::AovChannel<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

struct Sphere {
  glm::dvec3 c;
  double r;
};

/// The first t in [t0, t1] inside sphere s (radius + grow) on the ray, or +inf. Long double.
double sphere_entry(const Sphere& s, const PixelRay& ray, double grow = 0) {
  long double oc[3] = {(long double)ray.o.x - s.c.x, (long double)ray.o.y - s.c.y, (long double)ray.o.z - s.c.z};
  long double d[3] = {ray.d.x, ray.d.y, ray.d.z};
  long double r = (long double)s.r + grow;
  long double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  long double b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
  long double c = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
  long double disc = b * b - a * c;
  if (disc < 0) return kInf;
  long double q = std::sqrt(disc);
  long double t_in = (-b - q) / a, t_out = (-b + q) / a;
  if (t_out < ray.t0 || t_in > ray.t1) return kInf;
  return double(std::max<long double>(t_in, ray.t0));
}

/// Per-pixel comparison of an expression render with the same shape made of sphere objects and with
/// the exact union of `spheres`. A pixel is grazing (decided by the tolerance, excluded) when some
/// sphere, grown and shrunk by the tolerance, gives different hit answers on its ray in front of the
/// exact hit (or anywhere, on a miss).
struct SphereComparison {
  int pixels = 0, hits = 0, grazing = 0, mask_mismatch = 0, z_bad = 0, normal_bad = 0, creases = 0;
  double max_z_error = 0, max_z_diff = 0, min_normal_dot = 1;
};

SphereComparison compare_spheres(const Rendered& e, const Rendered& q, const std::vector<Sphere>& spheres, double tol) {
  SphereComparison c;
  barcast::View view = e.view();
  for (int j = 0; j < view.height(); ++j)
    for (int i = 0; i < view.width(); ++i) {
      size_t k = e.fb.index(i, j);
      PixelRay ray = pixel_ray(view, i, j);
      double exact = kInf, second = kInf;  // the nearest entry, and the next sphere's
      for (const Sphere& s : spheres) {
        double t = sphere_entry(s, ray);
        if (t < exact) second = exact, exact = t;
        else second = std::min(second, t);
      }
      bool grazing = false;
      for (const Sphere& s : spheres) {
        double grown = sphere_entry(s, ray, tol), shrunk = sphere_entry(s, ray, -tol);
        if (std::isfinite(grown) != std::isfinite(shrunk) && grown <= exact + tol) grazing = true;
      }
      ++c.pixels;
      if (grazing) {
        ++c.grazing;
        continue;
      }
      const bool he = e.hit(k), hq = q.hit(k), hx = std::isfinite(exact);
      if (he != hx || hq != hx) {
        ++c.mask_mismatch;
        continue;
      }
      if (!hx) continue;
      ++c.hits;
      const double ze = ray.z_offset + exact;
      double err = std::fabs(e.fb.depth[k] - ze), diff = std::fabs(e.fb.depth[k] - q.fb.depth[k]);
      c.max_z_error = std::max(c.max_z_error, err), c.max_z_diff = std::max(c.max_z_diff, diff);
      if (err > tol * (1 + 1e-9) || diff > 2 * tol * (1 + 1e-9)) ++c.z_bad;
      // Where two spheres' entries are within two tolerances (their crease), either may be hit.
      if (second - exact <= 2 * tol) {
        ++c.creases;
        continue;
      }
      glm::dvec3 ne(e.fb.nx[k], e.fb.ny[k], e.fb.nz[k]), nq(q.fb.nx[k], q.fb.ny[k], q.fb.nz[k]);
      double dot = glm::dot(ne, nq);
      c.min_normal_dot = std::min(c.min_normal_dot, dot);
      if (!(dot > 0.999)) ++c.normal_bad;
    }
  return c;
}

void print(const char* what, const SphereComparison& c) {
  std::printf("%s: %d px, %d hits compared, %d grazing excluded, mask mismatches %d, max |Z-exact| %.3g, max |Z-Zq| %.3g, "
              "min normal dot %.6f (%d crease pixels not compared)\n",
              what, c.pixels, c.hits, c.grazing, c.mask_mismatch, c.max_z_error, c.max_z_diff, c.min_normal_dot, c.creases);
}

/// Hit mask and Z of an expression render against the equivalent quadric scene. Grazing pixels are
/// those where the quadric scene with its surfaces moved out (`grown`) and in (`shrunk`) by the
/// tolerance disagrees about hit/miss, or where their depths jump (> 0.1: one of them grazes a
/// feature the other does not see); the rest must agree in hit/miss and be within 2 tolerances in Z.
struct SceneComparison {
  int pixels = 0, hits = 0, grazing = 0, mask_mismatch = 0, z_bad = 0, normal_bad = 0, edges = 0;
  double max_z_diff = 0;
};

SceneComparison compare_scenes(const Rendered& e, const Rendered& q, const Rendered& grown, const Rendered& shrunk, double tol) {
  SceneComparison c;
  for (size_t k = 0; k < e.fb.depth.size(); ++k) {
    ++c.pixels;
    bool hg = grown.hit(k), hs = shrunk.hit(k);
    if (hg != hs || (hg && std::fabs(grown.fb.depth[k] - shrunk.fb.depth[k]) > 0.1)) {
      ++c.grazing;
      continue;
    }
    if (e.hit(k) != hg || q.hit(k) != hg) {
      ++c.mask_mismatch;
      continue;
    }
    if (!hg) continue;
    ++c.hits;
    double diff = std::fabs(e.fb.depth[k] - q.fb.depth[k]);
    c.max_z_diff = std::max(c.max_z_diff, diff);
    if (diff > 2 * tol * (1 + 1e-9)) ++c.z_bad;
    // Near a CSG edge either face may be hit within the tolerance: normals are compared where the
    // quadric scene and its grown and shrunk versions all see the same face (their normals agree).
    auto normal = [k](const Rendered& r) { return glm::dvec3(r.fb.nx[k], r.fb.ny[k], r.fb.nz[k]); };
    if (glm::dot(normal(q), normal(grown)) < 0.999 || glm::dot(normal(q), normal(shrunk)) < 0.999) {
      ++c.edges;
      continue;
    }
    if (!(glm::dot(normal(e), normal(q)) > 0.999)) ++c.normal_bad;
  }
  return c;
}

void expect_no_nan(const barcast::FrameBuffer& fb, const char* what) {
  int nan = 0;
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::g, &barcast::FrameBuffer::b, &barcast::FrameBuffer::a,
                  &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx, &barcast::FrameBuffer::ny, &barcast::FrameBuffer::nz,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::py, &barcast::FrameBuffer::pz, &barcast::FrameBuffer::id}) {
    EXPECT_EQ((fb.*ch).size(), size_t(fb.width) * size_t(fb.height)) << what;
    for (float v : fb.*ch) nan += std::isnan(v);
  }
  for (double v : fb.depth) nan += std::isnan(v);
  EXPECT_EQ(nan, 0) << what << ": NaN values in the frame";
}

std::string error_of(const json& doc, const std::string& source = "scene.json") {
  try {
    barcast::parse_scene(doc, source);
  } catch (const barcast::Error& e) {
    return e.what();
  }
  return "(no error)";
}

json sphere_expr(double r, const char* inside = "negative") {
  char f[128];
  std::snprintf(f, sizeof f, "sqrt(x^2+y^2+z^2) - %.17g", r);
  return {{"type", "expression"}, {"formula", f}, {"inside", inside}};
}

}  // namespace

// --------------------------------------------------------------- expression sphere = quadric sphere ---

TEST(RenderExpr, SphereEqualsQuadricSphere) {
  for (const json& cam : {ortho(), persp()}) {
    const bool perspective = cam["type"] == "perspective";
    json e = scene(cam, 96, 80, json::array({sphere_expr(0.5)}));
    json q = scene(cam, 96, 80, json::array({{{"type", "sphere"}, {"radius", 0.5}}}));
    Rendered re = render(e), rq = render(q);
    SphereComparison c = compare_spheres(re, rq, {{{0, 0, 0}, 0.5}}, kTol);
    print(perspective ? "expression sphere, perspective" : "expression sphere, orthographic", c);
    EXPECT_GT(c.hits, 1000);
    EXPECT_EQ(c.mask_mismatch, 0);
    EXPECT_EQ(c.z_bad, 0);
    EXPECT_EQ(c.normal_bad, 0);
    EXPECT_LT(c.grazing, 60);  // the silhouette ring only
    EXPECT_EQ(re.stats.hit_pixels, size_t(std::count_if(re.fb.depth.begin(), re.fb.depth.end(),
                                                        [](double z) { return std::isfinite(z); })));
  }
}

TEST(RenderExpr, InsideConventionsAndVmFileAgree) {
  // The same sphere written positive-inside, negative-inside, with defines, and as a fidget .vm file
  // (negative inside by default): the same image.
  std::string vm = ::testing::TempDir() + "render_expr_sphere.vm";
  {
    std::ofstream f(vm);
    f << "# sphere of radius 0.5, fidget convention\n_0 var-x\n_1 var-y\n_2 var-z\n_3 square _0\n_4 square _1\n"
         "_5 square _2\n_6 add _3 _4\n_7 add _6 _5\n_8 sqrt _7\n_9 const 0.5\n_a sub _8 _9\n";
  }
  json variants = json::array({
      sphere_expr(0.5),
      {{"type", "expression"}, {"formula", "0.5 - sqrt(x^2+y^2+z^2)"}},
      {{"type", "expression"}, {"formula", "r - sqrt(rr)"}, {"define", {{"rr", "x^2+y^2+z^2"}, {"r", "0.5"}}}, {"inside", "positive"}},
      {{"type", "expression"}, {"file", vm}},
  });
  Rendered first = render(scene(ortho(), 64, 64, json::array({variants[0]})));
  EXPECT_GT(first.stats.hit_pixels, 700u);  // pi (0.5 * 32)^2 = 804
  for (size_t v = 1; v < variants.size(); ++v) {
    Rendered r = render(scene(ortho(), 64, 64, json::array({variants[v]})));
    EXPECT_EQ(r.stats.hit_pixels, first.stats.hit_pixels) << variants[v].dump();
    for (size_t k = 0; k < r.fb.depth.size(); ++k) {
      ASSERT_EQ(r.hit(k), first.hit(k)) << variants[v].dump() << " pixel " << k;
      if (r.hit(k)) ASSERT_NEAR(r.fb.depth[k], first.fb.depth[k], 2 * kTol) << variants[v].dump() << " pixel " << k;
    }
  }
  // The wrong convention is the complement: everything outside the ball, so the frame is full.
  Rendered inverted = render(scene(ortho(), 64, 64, json::array({sphere_expr(0.5, "positive")})));
  EXPECT_EQ(inverted.stats.hit_pixels, 64u * 64u);
  std::remove(vm.c_str());
}

// ------------------------------------------------------------------------------------------ CSG ---

TEST(RenderExpr, CsgWithQuadricsAndTransforms) {
  // Each case: the scene with expressions, and the all-quadric scene as a function of an offset
  // `grow` of its surfaces (0 for the comparison, +-tolerance to find the grazing pixels).
  struct Case {
    const char* name;
    json with_expr;
    std::function<json(double grow)> quadric;
  };
  auto sph = [](double r, std::array<double, 3> c) { return json{{"type", "sphere"}, {"radius", r}, {"center", c}}; };
  auto cyl = [](double r) { return json{{"type", "cylinder"}, {"axis", {0, 0, 1}}, {"radius", r}}; };
  const json tf = {{"rotate", {30, 45, 10}}, {"scale", {1, 0.6, 0.8}}, {"translate", {0.1, -0.1, 0}}};
  std::vector<Case> cases = {
      {"union of an expression sphere and a quadric sphere",
       json::array({{{"type", "union"}, {"children", json::array({
           {{"type", "expression"}, {"formula", "0.4 - sqrt((x+0.3)^2 + y^2 + z^2)"}},
           sph(0.4, {0.3, 0.1, -0.2})})}}}),
       [&](double g) { return json::array({{{"type", "union"}, {"children", json::array({
           sph(0.4 + g, {-0.3, 0, 0}), sph(0.4 + g, {0.3, 0.1, -0.2})})}}}); }},
      {"expression sphere minus a quadric cylinder",
       json::array({{{"type", "difference"}, {"children", json::array({sphere_expr(0.8), cyl(0.25)})}}}),
       [&](double g) { return json::array({{{"type", "difference"}, {"children", json::array({
           sph(0.8 + g, {0, 0, 0}), cyl(0.25 - g)})}}}); }},
      {"quadric sphere minus an expression cylinder, intersected with an expression half space",
       json::array({{{"type", "intersection"}, {"children", json::array({
           {{"type", "difference"}, {"children", json::array({
               sph(0.8, {0, 0, 0}),
               {{"type", "expression"}, {"formula", "sqrt(x^2+y^2) - 0.25"}, {"inside", "negative"}}})}},
           {{"type", "expression"}, {"formula", "0.3 - y"}}})}}}),
       [&](double g) { return json::array({{{"type", "intersection"}, {"children", json::array({
           {{"type", "difference"}, {"children", json::array({sph(0.8 + g, {0, 0, 0}), cyl(0.25 - g)})}},
           {{"type", "half_space"}, {"normal", {0, 1, 0}}, {"point", {0, 0.3 + g, 0}}}})}}}); }},
      {"expression sphere under a rotate/scale/translate transform (an ellipsoid)",
       json::array({{{"type", "group"}, {"transform", tf}, {"children", json::array({sphere_expr(0.7)})}}}),
       [&](double g) { return json::array({{{"type", "group"}, {"transform", tf}, {"children", json::array({
           sph(0.7 + g / 0.6, {0, 0, 0})})}}}); }},
      {"transform on the expression leaf itself, in a union with a quadric",
       json::array({{{"type", "union"}, {"children", json::array({
           {{"type", "expression"}, {"formula", "0.3 - sqrt(x^2 + y^2 + z^2)"},
            {"transform", {{"translate", {-0.4, 0.2, 0.1}}, {"scale", {1.5, 1, 0.5}}}}},
           sph(0.3, {0.4, -0.2, 0})})}}}),
       [&](double g) { return json::array({{{"type", "union"}, {"children", json::array({
           {{"type", "sphere"}, {"radius", 0.3 + g / 0.5}, {"transform", {{"translate", {-0.4, 0.2, 0.1}}, {"scale", {1.5, 1, 0.5}}}}},
           sph(0.3 + g, {0.4, -0.2, 0})})}}}); }},
  };
  for (const Case& cs : cases)
    for (const json& cam : {ortho(), persp()}) {
      Rendered e = render(scene(cam, 96, 96, cs.with_expr));
      Rendered q = render(scene(cam, 96, 96, cs.quadric(0)));
      Rendered g = render(scene(cam, 96, 96, cs.quadric(kTol)));
      Rendered s = render(scene(cam, 96, 96, cs.quadric(-kTol)));
      SceneComparison c = compare_scenes(e, q, g, s, kTol);
      std::printf("%s (%s): %d hits compared, %d grazing excluded, mask mismatches %d, Z beyond 2 tol %d, "
                  "max |dZ| %.3g, normals off %d (%d edge pixels not compared)\n",
                  cs.name, cam["type"].get<std::string>().c_str(), c.hits, c.grazing, c.mask_mismatch, c.z_bad,
                  c.max_z_diff, c.normal_bad, c.edges);
      EXPECT_GT(c.hits, 800) << cs.name;
      EXPECT_LT(c.grazing, c.pixels / 20) << cs.name;
      EXPECT_EQ(c.mask_mismatch, 0) << cs.name;
      EXPECT_EQ(c.z_bad, 0) << cs.name;
      EXPECT_EQ(c.normal_bad, 0) << cs.name;
    }
}

// ------------------------------------------------------------- gyroid against a dense reference ---
// The reference (dense march of expr::eval, bisected; graze and sliver pixels not compared) is
// tests/exact/expression_reference.h.

namespace {

json gyroid_doc() {
  std::ifstream in(std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/gyroid_sphere.json");
  return json::parse(in);
}

}  // namespace

TEST(RenderExpr, GyroidMatchesDenseReference) {
  json doc = gyroid_doc();
  const int n = 128;
  doc["image"] = {{"width", n}, {"height", n}};
  const double tol = doc["tolerance"].get<double>();
  Rendered r = render(doc);
  // The renderer's own tape (parse, then negated: the scene's formula is negative inside).
  ex::Tape tape = ex::negated(ex::parse(doc["objects"][0]["formula"].get<std::string>(), {}, "gyroid"));
  const int steps = 20000;
  // |grad f| <= 50: the sphere part has 1, the gyroid part at most 3 terms * 10 sqrt(2) = 42.4.
  DenseReference ref{tape, 50, steps, 0.9};
  std::vector<RefPixel> px = ref.pixels(r.view());
  const double step = 2.0 / steps;
  int hits = 0, misses = 0, grazes = 0, slivers = 0, mask_mismatch = 0, z_bad = 0;
  double max_err = 0;
  for (int k = 0; k < n * n; ++k) {
    const RefPixel& p = px[size_t(k)];
    if (p.kind == RefPixel::Graze || p.kind == RefPixel::Sliver) {
      ++(p.kind == RefPixel::Graze ? grazes : slivers);
      continue;
    }
    const bool rh = r.hit(size_t(k));
    if (rh != (p.kind == RefPixel::Hit)) {
      ++mask_mismatch;
      std::printf("mismatch at pixel (%d, %d): render %s (Z %.6f), reference %s\n", k % n, k / n, rh ? "hit" : "miss",
                  r.fb.depth[size_t(k)], rh ? "miss" : "hit");
      continue;
    }
    if (!rh) {
      ++misses;
      continue;
    }
    ++hits;
    double err = std::fabs(r.fb.depth[size_t(k)] - p.z);
    max_err = std::max(max_err, err);
    if (err > tol + step) {
      ++z_bad;
      std::printf("Z off at pixel (%d, %d): render %.6f, reference %.6f\n", k % n, k / n, r.fb.depth[size_t(k)], p.z);
    }
  }
  std::printf("gyroid %dx%d: %d hits, %d misses, excluded %d grazes + %d slivers, %d mask mismatches, %d Z beyond "
              "tol + step, max |Z - Zref| %.3g (tol %.3g, step %.3g)\n",
              n, n, hits, misses, grazes, slivers, mask_mismatch, z_bad, max_err, tol, step);
  EXPECT_GT(hits, n * n / 2);
  EXPECT_GT(misses, n * n / 8);
  EXPECT_LT(grazes + slivers, n * n / 200);
  EXPECT_EQ(mask_mismatch, 0);
  EXPECT_EQ(z_bad, 0);
}

// ------------------------------------------------------------------------------ thin features ---

/// Missed pixels and Z errors of an orthographic render (ortho(), 128x128) whose first surface is the
/// tilted plane 0.6 x + 0.8 z = u_front, entered from z = +1 downwards.
struct TiltedFront {
  int missed = 0, z_bad = 0;
  double max_err = 0;
};
TiltedFront tilted_front_errors(const Rendered& r, double u_front, double tol) {
  barcast::View view = r.view();
  TiltedFront t;
  for (int j = 0; j < 128; ++j)
    for (int i = 0; i < 128; ++i) {
      size_t k = r.fb.index(i, j);
      if (!r.hit(k)) {
        ++t.missed;
        continue;
      }
      const double z = (u_front - 0.6 * view.pixel_x(i)) / 0.8;
      const double err = std::fabs(r.fb.depth[k] - (1 - z));
      t.max_err = std::max(t.max_err, err);
      t.z_bad += err > tol;
    }
  return t;
}

TEST(RenderExpr, ThinFeaturesAreNeverMissed) {
  // Tilted slabs (normal (0.6, 0, 0.8)) crossing every ray of the view: 0.025 thick along the ray for
  // the first, 0.0025 for the second. A point march at the tolerance (0.1 in the first case) steps
  // over them on most rays; the bar tests and the depth search are conservative, so every pixel
  // hits, at the slab's front within the tolerance.
  struct Case {
    const char* formula;
    double half, tol;
  };
  for (const Case& cs : {Case{"0.01 - abs(0.6*x + 0.8*z)", 0.01, 0.1}, Case{"0.01 - abs(0.6*x + 0.8*z)", 0.01, kTol},
                         Case{"0.001 - abs(0.6*x + 0.8*z)", 0.001, kTol}, Case{"0.001 - abs(0.6*x + 0.8*z)", 0.001, 0.05}}) {
    Rendered r = render(scene(ortho(), 128, 128, json::array({{{"type", "expression"}, {"formula", cs.formula}}}), cs.tol));
    const TiltedFront t = tilted_front_errors(r, cs.half, cs.tol);
    std::printf("%s at tolerance %g: %d of %d pixels missed, max Z error %.3g\n", cs.formula, cs.tol, t.missed, 128 * 128, t.max_err);
    EXPECT_EQ(t.missed, 0) << cs.formula << " tol " << cs.tol;
    EXPECT_EQ(t.z_bad, 0) << cs.formula << " tol " << cs.tol;
  }
}

TEST(RenderExpr, ThinLayerJustBeforeASurfaceIsNotSteppedOver) {
  // A tilted layer 0.4 tolerances thick along the ray, then a gap of 2 tolerances, then a thick
  // slab. Pixel searches first probe with point values a tolerance apart and more (see
  // probe_entry()), which step over the layer on most rays and land in the slab behind it; the one
  // bound that must then certify the span before the probe finds the layer, so every pixel's Z is
  // the layer's front within the tolerance (without that certificate, half of them are the slab's).
  const double along = 1 / 0.8;  // distance along the ray per unit of u = 0.6 x + 0.8 z
  const double h = 0.2 * kTol / along, gap = 2 * kTol / along, c2 = -h - gap - 0.2;
  char formula[200];
  std::snprintf(formula, sizeof formula, "max(%.17g - abs(0.6*x + 0.8*z), 0.2 - abs(0.6*x + 0.8*z - (%.17g)))", h, c2);
  Rendered r = render(scene(ortho(), 128, 128, json::array({{{"type", "expression"}, {"formula", formula}}})));
  const TiltedFront t = tilted_front_errors(r, h, kTol);
  std::printf("thin layer before a slab: %d missed, %d beyond tolerance, max Z error %.3g\n", t.missed, t.z_bad, t.max_err);
  EXPECT_EQ(t.missed, 0);
  EXPECT_EQ(t.z_bad, 0);
}

// --------------------------------------------------------------------------- NaN and domains ---

TEST(RenderExpr, DomainErrorsGiveNoNaNAndTheRightPixels) {
  // A coarse tolerance: where the formula is NaN on a whole ray, every depth slab is undecided (see
  // the report printed below), so the cost of a NaN ray grows with depth / tolerance.
  const int n = 32;
  const double tol = 1.0 / 64;
  // (formula, expected hit for the ortho ray through pixel centre (x, y) along z in [-1, 1]);
  // pixel centres are odd multiples of 1/64, never on these boundaries.
  struct Case {
    const char* formula;
    std::function<bool(double x, double y)> hit;
  };
  std::vector<Case> cases = {
      // NaN outside the ball, >= 0 inside it.
      {"sqrt(0.25 - x^2 - y^2 - z^2)", [](double x, double y) { return x * x + y * y <= 0.25; }},
      // NaN for x < 0, -inf at 0, inside for x >= 0.5.
      {"log(2*x)", [](double x, double) { return x >= 0.5; }},
      // +-inf across x = 0: inside only for 0 < x <= 0.25.
      {"1/x - 4", [](double x, double) { return x > 0 && x <= 0.25; }},
      // NaN where x < 0 inside a CSG union with a finite object.
      // Max propagates NaN: where x < 0 the union is NaN (outside), even inside the small ball.
      {"max(sqrt(x) - 0.7, 0.3 - sqrt(x^2 + y^2 + z^2))",
       [](double x, double y) { return x >= 0.49 || (x >= 0 && x * x + y * y <= 0.09); }},
      // Everywhere NaN: nothing is inside.
      {"sqrt(-1 - x^2)", [](double, double) { return false; }},
      // log of a negative everywhere except a small cylinder.
      {"log(0.04 - x^2 - y^2) - log(0.04)", [](double x, double y) { return x * x + y * y <= 0; }},
  };
  for (const Case& cs : cases) {
    Rendered r = render(scene(ortho(), n, n, json::array({{{"type", "expression"}, {"formula", cs.formula}}}), tol));
    expect_no_nan(r.fb, cs.formula);
    barcast::View view = r.view();
    int wrong = 0, skipped = 0, hits = 0;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        double x = view.pixel_x(i), y = view.pixel_y(j);
        // The ball's silhouette: rays within a tolerance of it are decided by the tolerance.
        double rr = std::sqrt(x * x + y * y);
        if (std::fabs(rr - 0.5) < tol || std::fabs(rr - 0.3) < tol || std::fabs(x - 0.49) < tol) {
          ++skipped;
          continue;
        }
        bool h = r.hit(r.fb.index(i, j));
        hits += h;
        if (h != cs.hit(x, y)) {
          if (++wrong <= 5) std::printf("  %s: pixel (%d, %d) x=%.4f y=%.4f: %s\n", cs.formula, i, j, x, y, h ? "hit" : "miss");
        }
      }
    std::printf("%s: %d hits, %d wrong, %d on a boundary skipped; %.0f depth steps per pixel, %.0f ms\n", cs.formula, hits,
                wrong, skipped, double(r.stats.depth_steps) / (n * n), r.stats.render_seconds * 1e3);
    EXPECT_EQ(wrong, 0) << cs.formula;
    // Hit pixels have finite, unit normals and a point on the ray.
    for (size_t k = 0; k < r.fb.depth.size(); ++k)
      if (r.hit(k)) {
        double len = std::sqrt(double(r.fb.nx[k]) * r.fb.nx[k] + double(r.fb.ny[k]) * r.fb.ny[k] + double(r.fb.nz[k]) * r.fb.nz[k]);
        EXPECT_NEAR(len, 1.0, 1e-3) << cs.formula << " pixel " << k;
        if (std::fabs(len - 1) > 1e-3) break;
      }
  }
}

TEST(RenderExpr, NaNIsOutsideUnderComplementToo) {
  // NaN reads as "not inside" (expr_eval.h), so subtracting an expression removes only where it is
  // inside: a sphere minus sqrt(x) - 2 (inside nowhere in view, NaN for x < 0) is the whole sphere,
  // and the complement of that expression is everything in view.
  const int n = 32;
  const double tol = 1.0 / 64;
  json diff = json::array({{{"type", "difference"}, {"children", json::array({{{"type", "sphere"}, {"radius", 0.8}},
      {{"type", "expression"}, {"formula", "sqrt(x) - 2"}}})}}});
  json sphere = json::array({{{"type", "sphere"}, {"radius", 0.8}}});
  Rendered d = render(scene(ortho(), n, n, diff, tol)), s = render(scene(ortho(), n, n, sphere, tol));
  expect_no_nan(d.fb, "difference");
  int differ = 0;
  for (size_t k = 0; k < d.fb.depth.size(); ++k) differ += d.hit(k) != s.hit(k);
  std::printf("sphere minus an expression NaN for x < 0: %d of %d pixels differ from the sphere (hits %llu vs %llu)\n",
              differ, n * n, (unsigned long long)d.stats.hit_pixels, (unsigned long long)s.stats.hit_pixels);
  EXPECT_EQ(differ, 0);
  json comp = json::array({{{"type", "complement"}, {"child", {{"type", "expression"}, {"formula", "sqrt(x) - 2"}}}}});
  Rendered c = render(scene(ortho(), n, n, comp, tol));
  expect_no_nan(c.fb, "complement");
  std::printf("complement of an expression NaN for x < 0: %llu of %d pixels hit\n", (unsigned long long)c.stats.hit_pixels, n * n);
  EXPECT_EQ(c.stats.hit_pixels, uint64_t(n) * n);
  // The same where the expression is NaN on every point of the view (no bound of any bar is finite).
  for (const char* f : {"sqrt(-1 - x^2)", "sqrt(x - 2)"}) {
    json all_nan = json::array({{{"type", "difference"}, {"children", json::array({{{"type", "sphere"}, {"radius", 0.8}},
        {{"type", "expression"}, {"formula", f}}})}}});
    Rendered dn = render(scene(ortho(), n, n, all_nan, tol));
    json comp_nan = json::array({{{"type", "complement"}, {"child", {{"type", "expression"}, {"formula", f}}}}});
    Rendered cn = render(scene(ortho(), n, n, comp_nan, tol));
    std::printf("%s (NaN everywhere in view): sphere minus it hits %llu px (the sphere %llu), its complement %llu of %d\n", f,
                (unsigned long long)dn.stats.hit_pixels, (unsigned long long)s.stats.hit_pixels,
                (unsigned long long)cn.stats.hit_pixels, n * n);
    EXPECT_EQ(dn.stats.hit_pixels, s.stats.hit_pixels) << f;
    // Intersection with its complement, in both orders: CSG must not depend on the operand order.
    for (bool sphere_first : {true, false}) {
      json a = {{"type", "sphere"}, {"radius", 0.8}};
      json b = {{"type", "complement"}, {"child", {{"type", "expression"}, {"formula", f}}}};
      json in = json::array({{{"type", "intersection"}, {"children", sphere_first ? json::array({a, b}) : json::array({b, a})}}});
      Rendered ri = render(scene(ortho(), n, n, in, tol));
      std::printf("  intersection(%s): %llu px\n", sphere_first ? "sphere, complement" : "complement, sphere",
                  (unsigned long long)ri.stats.hit_pixels);
      EXPECT_EQ(ri.stats.hit_pixels, s.stats.hit_pixels) << f << (sphere_first ? " sphere first" : " complement first");
    }
    EXPECT_EQ(cn.stats.hit_pixels, uint64_t(n) * n) << f;
  }
}

// ------------------------------------------------------------------------------- determinism ---

TEST(RenderExpr, GyroidIdenticalForAnyThreadCount) {
  json doc = gyroid_doc();
  doc["image"] = {{"width", 256}, {"height", 256}};
  Rendered a = render(doc, 1), b = render(doc, 2);
  EXPECT_GT(a.stats.hit_pixels, 20000u);
  EXPECT_EQ(a.stats.hit_pixels, b.stats.hit_pixels);
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::g, &barcast::FrameBuffer::b, &barcast::FrameBuffer::a,
                  &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx, &barcast::FrameBuffer::ny, &barcast::FrameBuffer::nz,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::py, &barcast::FrameBuffer::pz, &barcast::FrameBuffer::id}) {
    EXPECT_TRUE(same_bits(a.fb.*ch, b.fb.*ch));
  }
  EXPECT_EQ(0, std::memcmp(a.fb.depth.data(), b.fb.depth.data(), a.fb.depth.size() * sizeof(double)));
}

TEST(RenderExpr, DepthOnlyReboundEqualsFullBound) {
  // A bar's front steps its slabs in depth only; WorkScene::bound(..., deeper) then re-evaluates
  // only the instructions of each expression that depend on depth. Its ranges must be bit for bit
  // those of a full bound of the same slab: for an axis-aligned gyroid (x and y constant along
  // depth), a rotated one (every local axis varies: no shortcut) and a formula with a domain edge
  // (the flagged evaluation), in one union.
  json doc = gyroid_doc();
  const json gyroid = doc["objects"][0];
  json rotated = gyroid;
  rotated["transform"] = {{"rotate", {20, 35, 0}}, {"translate", {0.2, 0, 0}}};
  const json edge = {{"type", "expression"}, {"formula", "sqrt(0.3 - x^2 - y^2) - 0.2 + 0 * log(z + 0.5)"}};
  doc["objects"] = json::array({{{"type", "union"}, {"children", json::array({gyroid, rotated, edge})}}});
  const barcast::Scene scene = barcast::parse_scene(doc, "test");
  const barcast::View view(scene.camera, 64, 64);
  const barcast::WorkScene ws(scene.root, view);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1), unit(0, 1);
  barcast::TapeRanges stepped, fresh;
  int compared = 0, undecided = 0;
  for (int trial = 0; trial < 300; ++trial) {
    barcast::Box3 box;
    const double w = std::pow(2.0, -7 * unit(rng));
    for (int i = 0; i < 2; ++i) box.lo[i] = std::clamp(u(rng), -1.0, 1.0 - w), box.hi[i] = box.lo[i] + w;
    double z = u(rng);
    for (int slab = 0; slab < 6 && z < 1; ++slab) {
      box.lo[2] = z, box.hi[2] = std::min(1.0, z + w * (0.25 + unit(rng)));
      ws.bound(ws.tape(), box, stepped, slab > 0);
      ws.bound(ws.tape(), box, fresh);
      ASSERT_EQ(stepped.slot.size(), fresh.slot.size());
      for (size_t k = 0; k < fresh.slot.size(); ++k) {
        ASSERT_TRUE(same_bits(stepped.slot[k].lo, fresh.slot[k].lo)) << trial << " " << slab << " " << k;
        ASSERT_TRUE(same_bits(stepped.slot[k].hi, fresh.slot[k].hi)) << trial << " " << slab << " " << k;
      }
      ++compared;
      undecided += !fresh.slot.back().negative() && !fresh.slot.back().nonnegative();
      z = box.hi[2];
    }
  }
  EXPECT_GT(compared, 800);
  EXPECT_GT(undecided, 100);  // slabs that do cross the surfaces
}

TEST(RenderExpr, GyroidSearchWorkStaysBounded) {
  // Work counters, not time: deterministic for any thread count, and what the galloping searches
  // decide. At 256x256 (tolerance 2/1024, finer than a pixel) the searches measured 1.65 bar tests
  // and 4.21 depth steps a pixel; before they resumed galloping past a refined slab and stepped
  // evenly over their first empty slabs, 2.06 and 5.94. Since pixels probe with point values before
  // they bound (a point value of the gyroid costs a fifth of a bound), 2.45 depth steps and 3.17
  // point values a pixel (1.15 before probing).
  json doc = gyroid_doc();
  doc["image"] = {{"width", 256}, {"height", 256}};
  Rendered a = render(doc, 1), b = render(doc, 2);
  EXPECT_EQ(a.stats.bar_tests, b.stats.bar_tests);
  EXPECT_EQ(a.stats.depth_steps, b.stats.depth_steps);
  EXPECT_EQ(a.stats.point_evals, b.stats.point_evals);
  const double px = double(a.stats.pixels);
  // Bars of 4x4 pixels march their pixels together with point values a tolerance apart
  // (lone_expression_block), from their 8x8 parent's front: 0.085 bar tests, 0.061 depth steps (the
  // pixels that search alone) and 29.2 point values a pixel (every lane of every step; the
  // tolerance is a quarter of a pixel here, so a pixel-wide change of depth is four steps). With
  // the slope's cone alone, half-tolerance steps: 0.23 depth steps and 61.1 point values.
  EXPECT_LT(double(a.stats.bar_tests) / px, 0.15);
  EXPECT_LT(double(a.stats.depth_steps) / px, 0.1);
  EXPECT_LT(double(a.stats.point_evals) / px, 35);
}

TEST(RenderExpr, ThinSheetsAreNeverSteppedOver) {
  // Two wavy sheets 2e-4 and 1e-4 thick, a tenth and a twentieth of the tolerance-long steps the
  // lockstep blocks take (lone_expression_block): a step is proved empty by the sheets' slopes and
  // bends, never assumed, so the step across a sheet stays unproved (no value inside it) and its
  // pixel searches on alone. Every pixel finds the upper sheet's top face, z = g(x, y) + 1e-4, within
  // the tolerance, with the same image on one thread as on two.
  const json sheets = {{"type", "expression"}, {"inside", "negative"},
                       {"formula", "min(abs(z - 0.3*sin(5*x)*cos(3*y)) - 0.0001, abs(z + 0.6 - 0.2*x) - 0.00005)"}};
  const json doc = scene(ortho(), 128, 128, json::array({sheets}));
  Rendered a = render(doc, 1), b = render(doc, 2);
  ASSERT_EQ(a.fb.depth.size(), b.fb.depth.size());
  for (size_t k = 0; k < a.fb.depth.size(); ++k) ASSERT_TRUE(same_bits(a.fb.depth[k], b.fb.depth[k])) << k;
  const barcast::View view = a.view();
  int hits = 0;
  double worst = 0;
  for (int j = 0; j < view.height(); ++j)
    for (int i = 0; i < view.width(); ++i) {
      const size_t k = a.fb.index(i, j);
      ASSERT_TRUE(a.hit(k)) << i << " " << j;
      const PixelRay ray = pixel_ray(view, i, j);
      const double top = 0.3 * std::sin(5 * ray.o.x) * std::cos(3 * ray.o.y) + 0.0001;
      worst = std::max(worst, std::fabs(a.fb.depth[k] - (1 - top)));
      ++hits;
    }
  EXPECT_EQ(hits, 128 * 128);
  EXPECT_LE(worst, kTol);
  // The blocks marched (few bar tests), then the pixels searched alone (interval steps).
  EXPECT_LT(double(a.stats.bar_tests) / hits, 0.5);
  EXPECT_GT(double(a.stats.depth_steps) / hits, 1);
}

// ------------------------------------------------------------------------------- tape pruning ---

TEST(RenderExpr, ThousandSphereFormulaIsPrunedAndMatchesSphereObjects) {
  // 1000 spheres of radius 0.05, centres uniform in [-0.9,0.9]^3 (std::mt19937_64, seed 3): one
  // formula max(0.05 - sqrt((x-a)^2+(y-b)^2+(z-c)^2), ...) (positive inside: union = max), and the
  // same as 1000 sphere objects.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.9, 0.9);
  std::vector<Sphere> spheres;
  std::string formula = "max(";
  json objects = json::array();
  auto term = [](char v, double a) {
    char s[64];
    std::snprintf(s, sizeof s, "(%c%c%.17g)^2", v, a < 0 ? '+' : '-', std::fabs(a));
    return std::string(s);
  };
  for (int k = 0; k < 1000; ++k) {
    Sphere s{{u(rng), u(rng), u(rng)}, 0.05};
    spheres.push_back(s);
    formula += (k ? ", " : "") + std::string("0.05 - sqrt(") + term('x', s.c.x) + "+" + term('y', s.c.y) + "+" + term('z', s.c.z) + ")";
    objects.push_back({{"type", "sphere"}, {"center", {s.c.x, s.c.y, s.c.z}}, {"radius", s.r}});
  }
  formula += ")";
  const int n = 256;
  const json formula_scene = scene(ortho(), n, n, json::array({{{"type", "expression"}, {"formula", formula}}}));
  // Pruning alone: the formula through the expression evaluators (lowering off).
  Rendered e = render(formula_scene);
  Rendered q = render(scene(ortho(), n, n, objects));
  const size_t full = ex::parse(formula, {}, "spheres").size();
  const auto& by_size = e.stats.tape_length_by_bar_size;
  ASSERT_GE(by_size.size(), 3u);
  for (auto [size, length] : by_size) std::printf("bar size %4d: mean tape length %.1f\n", size, length);
  const double top = by_size.rbegin()->second, bottom = by_size.begin()->second;
  std::printf("formula tape %zu instructions; top level %.1f, smallest bars (%d px) %.1f: %.0fx shorter; %.0f ms vs %.0f ms "
              "for the sphere objects\n",
              full, top, by_size.begin()->first, bottom, top / bottom, e.stats.render_seconds * 1e3, q.stats.render_seconds * 1e3);
  EXPECT_GT(full, 10000u);
  EXPECT_EQ(top, double(full + 1));  // the root bar tests all of it (and the scene tape's one Expr leaf)
  EXPECT_LE(bottom * 10, top);
  EXPECT_LT(bottom, 100.0);

  auto expect_exact = [&](const Rendered& r, const char* label) {
    SphereComparison c = compare_spheres(r, q, spheres, kTol);
    print(label, c);
    EXPECT_GT(c.hits, n * n / 4) << label;
    EXPECT_EQ(c.mask_mismatch, 0) << label;
    EXPECT_EQ(c.z_bad, 0) << label;
    EXPECT_EQ(c.normal_bad, 0) << label;
  };
  expect_exact(e, "1000 spheres, formula vs objects");

  // Lowered (the default): the formula is a union of 1000 quadrics, tested and pruned per bar like
  // the objects (the same tape lengths at every bar size), and as exact.
  Rendered l = render(formula_scene, 2, true);
  EXPECT_EQ(l.stats.tape_length_by_bar_size, q.stats.tape_length_by_bar_size);
  EXPECT_LE(l.stats.bar_tests, q.stats.bar_tests + q.stats.bar_tests / 10);
  EXPECT_LT(l.stats.bar_tests * 5, e.stats.bar_tests);
  expect_exact(l, "1000 spheres, lowered formula vs objects");
}

// ------------------------------------------------------------------------------ scene errors ---

TEST(RenderExpr, SceneErrors) {
  auto with = [](json object) { return scene(ortho(), 8, 8, json::array({object})); };
  EXPECT_EQ(error_of(with({{"type", "expression"}, {"formula", "x + 2*sinn(y)"}})),
            "scene.json: (root).objects[0].formula: column 7: unknown function 'sinn'");
  EXPECT_EQ(error_of(with({{"type", "union"}, {"children", json::array({sphere_expr(0.5), {{"type", "expression"}, {"formula", "x +"}}})}})),
            "scene.json: (root).objects[0].children[1].formula: column 4: expected an expression, found end of formula");
  // An error in a define names it and the column in its own formula.
  std::string d = error_of(with({{"type", "expression"}, {"formula", "r - x"}, {"define", {{"r", "2*(y"}}}}));
  EXPECT_NE(d.find("scene.json: (root).objects[0].formula"), std::string::npos) << d;
  EXPECT_NE(d.find("define 'r': column 5: expected ')'"), std::string::npos) << d;
  // Cycles name the definitions.
  std::string cyc = error_of(with({{"type", "expression"}, {"formula", "a"}, {"define", {{"a", "b + 1"}, {"b", "2*a"}, {"c", "x"}}}}));
  EXPECT_NE(cyc.find("scene.json: (root).objects[0].define"), std::string::npos) << cyc;
  EXPECT_NE(cyc.find("a, b"), std::string::npos) << cyc;
  EXPECT_NE(cyc.find("the definitions a, b refer"), std::string::npos) << cyc;  // not c, which is fine
  std::string self = error_of(with({{"type", "expression"}, {"formula", "a"}, {"define", {{"a", "a + 1"}}}}));
  EXPECT_NE(self.find("(root).objects[0].define.a"), std::string::npos) << self;
  EXPECT_NE(self.find("itself"), std::string::npos) << self;
  // Exactly one of formula and file.
  std::string both = error_of(with({{"type", "expression"}, {"formula", "x"}, {"file", "m.vm"}}));
  EXPECT_NE(both.find("scene.json: (root).objects[0]"), std::string::npos) << both;
  EXPECT_NE(both.find("either"), std::string::npos) << both;
  std::string neither = error_of(with({{"type", "expression"}}));
  EXPECT_NE(neither.find("either"), std::string::npos) << neither;
  // A missing .vm file is named, with the JSON path.
  std::string missing = error_of(with({{"type", "expression"}, {"file", "/nonexistent/model.vm"}}));
  EXPECT_NE(missing.find("(root).objects[0].file"), std::string::npos) << missing;
  EXPECT_NE(missing.find("/nonexistent/model.vm"), std::string::npos) << missing;
  // Bad "inside", unknown fields, define with a file.
  EXPECT_NE(error_of(with({{"type", "expression"}, {"formula", "x"}, {"inside", "outside"}})).find("(root).objects[0].inside"),
            std::string::npos);
  EXPECT_NE(error_of(with({{"type", "expression"}, {"formula", "x"}, {"formulas", "x"}})).find("(root).objects[0].formulas"),
            std::string::npos);
  EXPECT_NE(error_of(with({{"type", "expression"}, {"file", "m.vm"}, {"define", {{"a", "1"}}}})).find("(root).objects[0].define"),
            std::string::npos);
  // The same through load_scene: the message names the scene file.
  std::string path = ::testing::TempDir() + "scene.json";
  {
    std::ofstream f(path);
    f << with({{"type", "expression"}, {"formula", "x + 2*sinn(y)"}}).dump();
  }
  try {
    barcast::load_scene(path);
    ADD_FAILURE() << "no error";
  } catch (const barcast::Error& e) {
    EXPECT_NE(std::string(e.what()).find("scene.json: (root).objects[0].formula: column 7: unknown function 'sinn'"),
              std::string::npos)
        << e.what();
  }
  std::remove(path.c_str());
}

// ------------------------------------------------------------------------------- lowering ---

TEST(RenderExpr, OnlyExpressionsWhoseSignAloneMattersAreLowered) {
  // A sphere formula blended with a sphere object: the blend reads the formula's values, which the
  // lowered quadric (r^2 - |x|^2 for r - |x|) does not have, so it must render as the formula.
  json ball = {{"type", "sphere"}, {"center", {0.35, 0, 0}}, {"radius", 0.4}};
  json formula = sphere_expr(0.5);
  formula["transform"] = {{"translate", {-0.3, 0, 0}}};
  const json blend = scene(ortho(), 64, 64, json::array({{{"type", "blend_union"}, {"children", {formula, ball}},
                                                           {"a0", 0.3}, {"a1", 0.5}, {"a2", 0.5}}}));
  Rendered on = render(blend, 2, true), off = render(blend, 2, false);
  ASSERT_EQ(on.fb.depth.size(), off.fb.depth.size());
  int hits = 0;
  for (size_t k = 0; k < on.fb.depth.size(); ++k) {
    EXPECT_TRUE(same_bits(on.fb.depth[k], off.fb.depth[k])) << k;
    hits += on.hit(k);
  }
  EXPECT_GT(hits, 500);
  EXPECT_EQ(on.stats.depth_steps, off.stats.depth_steps);
  // In a plain union the same formula is lowered: a quadric's bar tests and closed-form rays, at
  // the same depths within the tolerance.
  const json plain = scene(ortho(), 64, 64, json::array({{{"type", "union"}, {"children", {formula, ball}}}}));
  Rendered lo = render(plain, 2, true), ex = render(plain, 2, false);
  // (The formula's rays march in lockstep blocks: few interval steps, many point values; 50 bar
  // tests and 7,776 point values lowered against 604 and 156,968.)
  EXPECT_LT(lo.stats.bar_tests, ex.stats.bar_tests);
  EXPECT_LT(lo.stats.point_evals, ex.stats.point_evals);
  int both = 0;
  for (size_t k = 0; k < lo.fb.depth.size(); ++k) {
    ASSERT_EQ(lo.hit(k), ex.hit(k)) << k;
    if (!lo.hit(k)) continue;
    EXPECT_NEAR(lo.fb.depth[k], ex.fb.depth[k], 2 * kTol) << k;
    ++both;
  }
  EXPECT_GT(both, 500);
}
