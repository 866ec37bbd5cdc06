// Depth against exact answers: every pixel's Z from the renderer against the exact first point
// inside on that pixel's ray, computed with CGAL (quadrics by exact quadratics, polynomials and
// freeforms by algebraic root isolation). Within tolerance, no missed and no extra hits; the only
// disagreements allowed are grazing rays, where inflating the surface by the tolerance flips the answer.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <variant>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "barcast/camera.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "exact_reference.h"
#include "quartic_from_roots.h"

namespace ex = barcast::exact;
using CGAL::Gmpq;
using nlohmann::json;

namespace {

/// One exact world-space leaf of a union, and how much its value changes per world unit of offset
/// near the surface (|grad F| bound), used to inflate it by the tolerance for the grazing test.
struct ExactLeaf {
  std::variant<ex::QuadricCoeffs, std::vector<ex::Term>, std::pair<ex::QuadricCoeffs, std::vector<ex::Perturbation>>> f;
  double gradient_bound;
};

ex::QuadricCoeffs sphere(double cx, double cy, double cz, double r) {
  return {-1, -1, -1, 0, 0, 0, 2 * cx, 2 * cy, 2 * cz, r * r - cx * cx - cy * cy - cz * cz};
}

/// First hit of the union of `leaves` on the ray, with every leaf offset by `delta` x its gradient bound.
ex::FirstHit first_hit(const std::vector<ExactLeaf>& leaves, const std::array<double, 3>& o,
                       const std::array<double, 3>& d, double t0, double t1, double delta) {
  ex::FirstHit best{false, std::numeric_limits<double>::infinity(), false};
  for (const ExactLeaf& l : leaves) {
    ex::FirstHit h;
    double off = delta * l.gradient_bound;
    if (auto* q = std::get_if<ex::QuadricCoeffs>(&l.f)) {
      ex::QuadricCoeffs qq = *q;
      qq.c += off;
      h = ex::first_nonnegative(ex::quadric_along_ray(qq, o, d), Gmpq(t0), Gmpq(t1));
    } else if (auto* p = std::get_if<std::vector<ex::Term>>(&l.f)) {
      std::vector<ex::Term> pp = *p;
      pp.push_back({off, 0, 0, 0});
      h = ex::first_nonnegative(ex::polynomial_along_ray(pp, o, d), Gmpq(t0), Gmpq(t1));
    } else {
      auto ff = std::get<2>(l.f);
      ff.first.c += off;
      h = ex::freeform_first_hit(ff.first, ff.second, o, d, t0, t1);
    }
    if (h.hit && !h.tangent && h.t < best.t) best = h;
  }
  return best;
}

/// A scene of these tests rendered with depths in double precision: the scene, its view (for the
/// pixels' rays), the frame and the stats.
struct Rendered {
  barcast::Scene scene;
  barcast::View view;
  barcast::FrameBuffer fb;
  barcast::RenderStats stats;
};
Rendered render_double_depth(const json& doc, int threads = 0) {
  barcast::Scene scene = barcast::parse_scene(doc, "test");
  barcast::RenderOptions opt;
  opt.double_depth = true;
  opt.threads = threads;
  barcast::RenderStats st;
  barcast::FrameBuffer fb = barcast::render(scene, opt, &st);
  const barcast::View view(scene.camera, scene.width, scene.height);
  return {std::move(scene), view, std::move(fb), st};
}

/// The view of `doc`'s camera and image, without rendering (for tests that place their objects by
/// the pixels' rays).
barcast::View view_of(const json& doc) {
  const barcast::Scene scene = barcast::parse_scene(doc, "test");
  return barcast::View(scene.camera, scene.width, scene.height);
}

struct Report {
  int hits = 0, misses = 0, grazing = 0;
  double max_error = 0;
  uint64_t unreachable = 0;  ///< RenderStats::unreachable_tolerance
};

/// Renders `doc` and checks the pixels where `(i + j) % stride == 0`.
Report check_scene(const json& doc, const std::vector<ExactLeaf>& leaves, int stride = 1) {
  const Rendered rendered = render_double_depth(doc, 2);
  const barcast::Scene& scene = rendered.scene;
  const barcast::View& view = rendered.view;
  const barcast::FrameBuffer& fb = rendered.fb;
  const barcast::RenderStats& st = rendered.stats;
  const double tol = scene.tolerance;
  glm::dvec3 fwd = glm::normalize(scene.camera.look_at - scene.camera.position);
  Report rep;
  for (int j = 0; j < scene.height; ++j)
    for (int i = 0; i < scene.width; ++i) {
      if ((i + j) % stride) continue;
      glm::dvec3 og, dg;
      view.pixel_ray(i, j, og, dg);
      std::array<double, 3> o = {og.x, og.y, og.z}, d = {dg.x, dg.y, dg.z};
      // The visible span of the ray is between the near and far planes.
      double c = glm::dot(dg, fwd);
      double t0 = view.perspective() ? scene.camera.near / c : 0.0;
      double t1 = view.perspective() ? scene.camera.far / c : scene.camera.far - scene.camera.near;
      ex::FirstHit h = first_hit(leaves, o, d, t0, t1, 0);
      double z = fb.depth[fb.index(i, j)];
      bool got = std::isfinite(z);
      // Z is measured from the eye (perspective) or the camera plane (orthographic).
      double z_exact = view.perspective() ? h.t * glm::length(dg) : scene.camera.near + h.t;
      if (got == h.hit && got) {
        double e = std::fabs(z - z_exact);
        rep.max_error = std::max(rep.max_error, e);
        EXPECT_LE(e, tol * (1 + 1e-9)) << "pixel " << i << "," << j << ": Z " << z << " exact " << z_exact;
        ++rep.hits;
        continue;
      }
      if (got == h.hit) {
        ++rep.misses;
        continue;
      }
      // Disagreement: allowed only where the tolerance decides it.
      bool in = first_hit(leaves, o, d, t0, t1, +tol).hit, out = first_hit(leaves, o, d, t0, t1, -tol).hit;
      EXPECT_TRUE(in != out) << "pixel " << i << "," << j << (got ? ": extra hit at Z " : ": missed hit at Z ")
                             << (got ? z : z_exact);
      if (got) {  // an accepted extra hit must still lie on the inflated surface's span
        ex::FirstHit hi = first_hit(leaves, o, d, t0, t1, +tol);
        double zi = view.perspective() ? hi.t * glm::length(dg) : scene.camera.near + hi.t;
        EXPECT_LE(std::fabs(z - zi), 2 * tol + std::sqrt(tol)) << "pixel " << i << "," << j;
      }
      ++rep.grazing;
    }
  std::printf("hits %d, misses %d, grazing %d, max |Z error| %.3g (tolerance %.3g), unreachable %llu\n", rep.hits,
              rep.misses, rep.grazing, rep.max_error, tol, (unsigned long long)st.unreachable_tolerance);
  EXPECT_LE(rep.grazing, (rep.hits + rep.misses) / 100 + 4);
  rep.unreachable = st.unreachable_tolerance;
  return rep;
}

json ortho_camera() {
  return {{"type", "orthographic"}, {"position", {0, 0, 1}}, {"look_at", {0, 0, 0}}, {"height", 2}, {"near", 0}, {"far", 2}};
}

json quadric_scene_objects() {
  return json::array({
      {{"type", "sphere"}, {"center", {-0.375, 0.25, 0}}, {"radius", 0.5}},
      {{"type", "sphere"}, {"center", {0.5, 0.5, 0.25}}, {"radius", 0.25}},
      {{"type", "ellipsoid"}, {"center", {0.25, -0.5, -0.125}}, {"radii", {0.5, 0.25, 0.375}}},
      {{"type", "cylinder"}, {"center", {-0.75, 0, -0.5}}, {"axis", {0, 1, 0}}, {"radius", 0.125}},
  });
}

std::vector<ExactLeaf> quadric_scene_leaves() {
  // Ellipsoid: 1 - x'^2/a^2 - ...; cylinder along y: r^2 - x'^2 - z'^2. Values chosen dyadic so the
  // doubles here are the exact coefficients of what the scene describes.
  double ex0 = 0.25, ey0 = -0.5, ez0 = -0.125, a = 4, b = 16, cc = 1.0 / (0.375 * 0.375);
  ex::QuadricCoeffs ell = {-a, -b, -cc, 0, 0, 0, 2 * a * ex0, 2 * b * ey0, 2 * cc * ez0,
                           1 - a * ex0 * ex0 - b * ey0 * ey0 - cc * ez0 * ez0};
  ex::QuadricCoeffs cyl = {-1, 0, -1, 0, 0, 0, 2 * -0.75, 0, 2 * -0.5, 0.125 * 0.125 - 0.5625 - 0.25};
  return {{sphere(-0.375, 0.25, 0, 0.5), 1.0}, {sphere(0.5, 0.5, 0.25, 0.25), 0.5}, {ell, 2 * 16 * 0.25}, {cyl, 0.25}};
}

}  // namespace

TEST(DepthExact, QuadricsOrthographic) {
  json doc = {{"image", {{"width", 128}, {"height", 128}}}, {"tolerance", 1e-3}, {"camera", ortho_camera()},
              {"objects", quadric_scene_objects()}};
  Report r = check_scene(doc, quadric_scene_leaves());
  EXPECT_GT(r.hits, 4000);
  EXPECT_GT(r.misses, 2000);
}

TEST(DepthExact, QuadricsPerspective) {
  json cam = {{"type", "perspective"}, {"position", {0.3, 0.4, 4}}, {"look_at", {0, 0, 0}}, {"fov", 40}, {"near", 0.5}, {"far", 20}};
  json doc = {{"image", {{"width", 120}, {"height", 80}}}, {"tolerance", 1e-4}, {"camera", cam}, {"objects", quadric_scene_objects()}};
  Report r = check_scene(doc, quadric_scene_leaves());
  EXPECT_GT(r.hits, 1000);
}

TEST(DepthExact, TanglecubeAlongEveryRay) {
  // X^4 - 5X^2 + ... + 10 <= 0 with X = 4.5x, written directly in x so the coefficients are exact.
  const double c4 = 410.0625, c2 = -101.25;
  json terms = json::array({{c4, 4, 0, 0}, {c2, 2, 0, 0}, {c4, 0, 4, 0}, {c2, 0, 2, 0}, {c4, 0, 0, 4}, {c2, 0, 0, 2}, {10, 0, 0, 0}});
  json doc = {{"image", {{"width", 128}, {"height", 128}}}, {"tolerance", 2.0 / 1024}, {"camera", ortho_camera()},
              {"objects", json::array({{{"type", "polynomial"}, {"inside", "negative"}, {"terms", terms}}})}};
  std::vector<ex::Term> t;
  for (auto& v : terms) t.push_back({-v[0].get<double>(), v[1].get<int>(), v[2].get<int>(), v[3].get<int>()});
  // |grad| of the negated quartic over the region where it is near zero: at most 4*410*0.6^3 + 2*101*0.6 per axis.
  Report r = check_scene(doc, {{t, std::sqrt(3.0) * (4 * c4 * 0.216 + 2 * 101.25 * 0.6)}});
  EXPECT_GT(r.hits, 2000);
}

TEST(DepthExact, TanglecubePerspectiveSampled) {
  const double c4 = 410.0625, c2 = -101.25;
  json terms = json::array({{c4, 4, 0, 0}, {c2, 2, 0, 0}, {c4, 0, 4, 0}, {c2, 0, 2, 0}, {c4, 0, 0, 4}, {c2, 0, 0, 2}, {10, 0, 0, 0}});
  json cam = {{"type", "perspective"}, {"position", {1.2, 0.9, 1.6}}, {"look_at", {0, 0, 0}}, {"fov", 45}, {"near", 0.1}, {"far", 10}};
  json doc = {{"image", {{"width", 96}, {"height", 96}}}, {"tolerance", 1e-3}, {"camera", cam},
              {"objects", json::array({{{"type", "polynomial"}, {"inside", "negative"}, {"terms", terms}}})}};
  std::vector<ex::Term> t;
  for (auto& v : terms) t.push_back({-v[0].get<double>(), v[1].get<int>(), v[2].get<int>(), v[3].get<int>()});
  Report r = check_scene(doc, {{t, std::sqrt(3.0) * (4 * c4 * 0.216 + 2 * 101.25 * 0.6)}}, 2);
  EXPECT_GT(r.hits, 1000);
}

TEST(DepthExact, ThinLayerAboveAThickOneInPerspective) {
  // F = S (z - 0.32)(0.3 - z)(z + 0.2)(z + 0.9) - k (x^4 + y^4): a layer 0.02 thick at z = 0.31
  // above one 0.7 thick, seen from above in perspective (the searches along the eye's rays, and
  // rising_root() in them): every ray's first root is the thin layer's where it has one, within
  // the tolerance of the exact one. (rising_root()'s own test is the one that fails when it takes
  // a root without proving p rises.)
  const double S = 100, k = 0.01;
  // (z - 0.32)(0.3 - z)(z + 0.2)(z + 0.9) = -(z^4 + a3 z^3 + a2 z^2 + a1 z + a0), expanded exactly
  // enough: the exact reference uses these same double coefficients.
  const double r[4] = {0.32, 0.3, -0.2, -0.9};
  const std::array<double, 5> c = barcast::testing::quartic_from_roots(r);
  json terms = json::array({{-k, 4, 0, 0}, {-k, 0, 4, 0}});
  for (int e = 0; e <= 4; ++e) terms.push_back({-S * c[size_t(e)], 0, 0, e});
  json cam = {{"type", "perspective"}, {"position", {0.2, 0.1, 3}}, {"look_at", {0, 0, 0}}, {"fov", 40}, {"near", 1}, {"far", 5}};
  json doc = {{"image", {{"width", 96}, {"height", 96}}}, {"tolerance", 1e-4}, {"camera", cam},
              {"objects", json::array({{{"type", "polynomial"}, {"terms", terms}}})}};
  std::vector<ex::Term> t;
  for (auto& v : terms) t.push_back({v[0].get<double>(), v[1].get<int>(), v[2].get<int>(), v[3].get<int>()});
  // |grad F| over the view: |dF/dz| <= S * 4 * 1.5^3, the lateral part below 4 k 2^3.
  Report rep = check_scene(doc, {{t, std::sqrt(2.0) * (S * 4 * 3.375 + 4 * k * 8)}});
  EXPECT_GT(rep.hits, 4000);
}

TEST(DepthExact, FreeformAlongSampledRays) {
  // Sphere r = 0.5 with two bumps and a dent; supports are spheres of radius 0.25 and 0.375.
  json base = {{"type", "sphere"}, {"radius", 0.5}};
  auto support = [](double x, double y, double z, double r) {
    return json{{"type", "sphere"}, {"center", {x, y, z}}, {"radius", r}};
  };
  double w1 = 4096, w2 = 2048, w3 = -1024;  // 0.25^6 * 4096 = 1: a bump of about the base's size
  json ff = {{"type", "freeform"}, {"base", base},
             {"perturbations", json::array({{{"weight", w1}, {"support", support(0.5, 0.25, 0.25, 0.25)}},
                                            {{"weight", w2}, {"support", support(-0.25, -0.5, 0.25, 0.25)}},
                                            {{"weight", w3}, {"support", support(0, 0, 0.5, 0.375)}}})}};
  json doc = {{"image", {{"width", 128}, {"height", 128}}}, {"tolerance", 1e-3}, {"camera", ortho_camera()},
              {"objects", json::array({ff})}};
  std::vector<ex::Perturbation> p = {{w1, sphere(0.5, 0.25, 0.25, 0.25)}, {w2, sphere(-0.25, -0.5, 0.25, 0.25)},
                                     {w3, sphere(0, 0, 0.5, 0.375)}};
  // |grad F| near the surface: base 2|x| <= 2, bumps 3 w Q^2 |grad Q| <= 3 * 4096 * 0.0039 * 0.5.
  Report r = check_scene(doc, {{std::make_pair(sphere(0, 0, 0, 0.5), p), 40.0}}, 3);
  EXPECT_GT(r.hits, 1000);
}

// ---- numerical stress ----

TEST(DepthStress, NearFarRatio1e7) {
  json cam = {{"type", "perspective"}, {"position", {0, 0, 10}}, {"look_at", {0, 0, 0}}, {"fov", 20}, {"near", 1e-3}, {"far", 1e4}};
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"tolerance", 1e-4}, {"camera", cam},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 1}}})}};
  Report r = check_scene(doc, {{sphere(0, 0, 0, 1), 2.0}});
  EXPECT_GT(r.hits, 1000);
}

TEST(DepthStress, FarFromOrigin) {
  // A unit sphere 1e5 units out on every axis, seen from 5 units away: translations must cancel
  // before anything is squared, or the quadric's constant term (3e10) swamps the radius.
  const double c = 131072;  // 2^17: exact, and about 1.3e5
  json cam = {{"type", "perspective"}, {"position", {c + 1, c + 1.5, c + 5}}, {"look_at", {c, c, c}}, {"fov", 30}, {"near", 0.5}, {"far", 50}};
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"tolerance", 1e-4}, {"camera", cam},
              {"objects", json::array({{{"type", "sphere"}, {"center", {c, c, c}}, {"radius", 1}}})}};
  Report r = check_scene(doc, {{sphere(c, c, c, 1), 2.0}});
  EXPECT_GT(r.hits, 500);
}

TEST(DepthStress, GrazingPlane) {
  // Ground plane y <= 0 seen from 0.05 above it, looking almost along it: depth derivative is huge.
  json cam = {{"type", "perspective"}, {"position", {0, 0.05, 0}}, {"look_at", {0, 0.0, -10}}, {"fov", 30}, {"near", 0.01}, {"far", 100}};
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"tolerance", 1e-3}, {"camera", cam},
              {"objects", json::array({{{"type", "half_space"}, {"normal", {0, 1, 0}}, {"point", {0, 0, 0}}}})}};
  Report r = check_scene(doc, {{ex::QuadricCoeffs{0, 0, 0, 0, 0, 0, 0, -1, 0, 0}, 1.0}});
  EXPECT_GT(r.hits, 1000);
}

TEST(DepthStress, TinyAndHugeScales) {
  for (double s : {1.0 / 16384, 16384.0}) {
    json cam = {{"type", "perspective"}, {"position", {0, 0, 5 * s}}, {"look_at", {0, 0, 0}}, {"fov", 30}, {"near", 0.5 * s}, {"far", 20 * s}};
    json doc = {{"image", {{"width", 48}, {"height", 48}}}, {"tolerance", 1e-4 * s}, {"camera", cam},
                {"objects", json::array({{{"type", "sphere"}, {"radius", s}}})}};
    Report r = check_scene(doc, {{sphere(0, 0, 0, s), 2.0}});
    EXPECT_GT(r.hits, 300);
  }
}

TEST(DepthStress, SubPixelSpheres) {
  // Spheres far smaller than a pixel: any hit reported must be real (or grazing), nothing crashes.
  json objs = json::array();
  std::vector<ExactLeaf> leaves;
  for (int k = 0; k < 20; ++k) {
    double x = -0.9 + 0.09 * k, y = 0.05 * k - 0.5, r = 1.0 / 4096;  // a pixel is 2/64
    objs.push_back({{"type", "sphere"}, {"center", {x, y, 0}}, {"radius", r}});
    leaves.push_back({sphere(x, y, 0, r), 2 * r});
  }
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"tolerance", 1e-3}, {"camera", ortho_camera()}, {"objects", objs}};
  check_scene(doc, leaves);
}

TEST(DepthStress, UnreachableToleranceIsReported) {
  // Near 1e-6 and far 1e9: at 1e8 units the depth resolution of M is far coarser than 1e-6.
  json cam = {{"type", "perspective"}, {"position", {0, 0, 1e8}}, {"look_at", {0, 0, 0}}, {"fov", 10}, {"near", 1e-6}, {"far", 1e9}};
  json doc = {{"image", {{"width", 16}, {"height", 16}}}, {"tolerance", 1e-6}, {"camera", cam},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 5e6}}})}};
  barcast::Scene scene = barcast::parse_scene(doc, "test");
  barcast::RenderStats st;
  barcast::render(scene, {}, &st);
  EXPECT_GT(st.hit_pixels, 50u);
  EXPECT_GT(st.unreachable_tolerance, 0u);
}

TEST(DepthStress, BigSphereAtFineTolerance) {
  // A sphere of radius 8192.5 centred 8192 behind the view's middle depth: its front cap crosses
  // every ray near M's depth 0.5 while the far root is 16000 away (the near root's closed form must
  // not cancel), its coefficients are near 1e8 (their rounding allowance near 1e-6, against values
  // of 1.6e-9 one tolerance from the surface), and every hit is certified (the tolerance is below
  // 2^-20 of the view depth). Every coefficient is dyadic, so the rays' quadratics are exact.
  // Measured: within 1.1e-16 of the exact roots, none counted as unreachable.
  const double c = 8192, r = 8192.5;
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"tolerance", 1e-13}, {"camera", ortho_camera()},
              {"objects", json::array({{{"type", "sphere"}, {"center", {0, 0, -c}}, {"radius", r}}})}};
  Report rep = check_scene(doc, {{sphere(0, 0, -c, r), 2 * r}});
  EXPECT_EQ(rep.hits, 64 * 64);
  EXPECT_EQ(rep.unreachable, 0u);
}

/// A sphere whose silhouette passes 1e-12 inside the centres of a few pixels of a 60-pixel image
/// (whose centres are not dyadic, so forming the rays' equations rounds): there the rounding of
/// the discriminant moves the root by about 1e-11, beyond the tolerance of 1e-12. Such a pixel may
/// not pass for one within tolerance: each is within it of the exact root, or counted in
/// unreachable_tolerance; and only the few grazing pixels are counted. As a sphere object (the
/// concave quadric rows) and as a quartic (the polynomial search, which spends its step budget on
/// the grazing rays: it used to finish with a coarse march that missed their 2e-6 chords).
void expect_tangent_rays_certified_or_reported(bool polynomial) {
  const double x = -1 + 45.5 / 30, y = -1 + 29.5 / 30;  // near the centres of pixel (45, 30) and its mirror images
  const double r = std::sqrt(x * x + y * y + 1e-12);
  // (r^2 - |X|^2)(r^2 + |X|^2) = r^4 - |X|^4: the same ball, as a quartic.
  const json quartic = {{"type", "polynomial"},
                        {"terms", {{r * r * r * r, 0, 0, 0}, {-1, 4, 0, 0}, {-1, 0, 4, 0}, {-1, 0, 0, 4}, {-2, 2, 2, 0},
                                   {-2, 2, 0, 2}, {-2, 0, 2, 2}}}};
  const json object = polynomial ? quartic : json{{"type", "sphere"}, {"radius", r}};
  json doc = {{"image", {{"width", 60}, {"height", 60}}}, {"tolerance", 1e-12}, {"camera", ortho_camera()},
              {"objects", json::array({object})}};
  const Rendered rendered = render_double_depth(doc);
  const barcast::Scene& scene = rendered.scene;
  const barcast::View& view = rendered.view;
  const barcast::FrameBuffer& fb = rendered.fb;
  const barcast::RenderStats& st = rendered.stats;
  const ex::QuadricCoeffs q = sphere(0, 0, 0, r);
  int beyond = 0, hits = 0;
  for (int j = 0; j < scene.height; ++j)
    for (int i = 0; i < scene.width; ++i) {
      glm::dvec3 og, dg;
      view.pixel_ray(i, j, og, dg);
      ex::FirstHit h = ex::first_nonnegative(ex::quadric_along_ray(q, {og.x, og.y, og.z}, {dg.x, dg.y, dg.z}), Gmpq(0), Gmpq(2));
      const double z = fb.depth[fb.index(i, j)];
      ASSERT_EQ(std::isfinite(z), h.hit) << "pixel " << i << "," << j;
      if (!h.hit) continue;
      ++hits;
      if (std::fabs(z - h.t) > 1e-12 * (1 + 1e-9)) ++beyond;
    }
  std::printf("%s: hits %d, beyond tolerance %d, unreachable %llu\n", polynomial ? "polynomial" : "sphere", hits, beyond,
              (unsigned long long)st.unreachable_tolerance);
  EXPECT_GT(hits, 700);
  EXPECT_GT(beyond, 0);  // the rays this test is about exist
  EXPECT_LE(uint64_t(beyond), st.unreachable_tolerance);
  EXPECT_LE(st.unreachable_tolerance, 64u);
}

TEST(DepthStress, NearlyTangentRaysAreCertifiedOrReported) { expect_tangent_rays_certified_or_reported(false); }
TEST(DepthStress, NearlyTangentRaysOfAPolynomialAreCertifiedOrReported) { expect_tangent_rays_certified_or_reported(true); }

TEST(DepthStress, NearlyTangentEyeRaysOfASeparablePolynomialAreCertifiedOrReported) {
  // The perspective counterpart of the two tests above, on the polynomial path that searches along
  // the eye's rays (PolynomialRays: x^4 and z^4 are separable): the prism x^4 + z^4 <= r^4, infinite
  // in y, seen from (0, 0, 4), with r chosen so that the rays of pixel column 45 (and, by symmetry,
  // column 14) pass 1e-12 in r^4 inside its silhouette. Every row of those columns grazes, with a
  // chord near 1e-6 long: one tolerance past its root the quartic is below its own rounding, so no
  // such hit can be certified. Each hit must be within the tolerance of the exact root or counted in
  // unreachable_tolerance, and no grazing pixel may be missed. Measured: 1920 hits, the 120 grazing
  // ones all beyond the tolerance and all counted.
  const json cam = {{"type", "perspective"}, {"position", {0, 0, 4}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}},
                    {"fov", 28}, {"near", 2}, {"far", 6}};
  json doc = {{"image", {{"width", 60}, {"height", 60}}}, {"tolerance", 1e-12}, {"camera", cam},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 1}}})}};
  // The tangency, in long double: along the ray X = o + t d, x^4 + z^4 is least where x^3 dx = -z^3 dz.
  glm::dvec3 og, dg;
  view_of(doc).pixel_ray(45, 0, og, dg);  // (the sphere is replaced below)
  const long double k = -std::cbrt((long double)dg.z / dg.x);  // x = k z at the tangency
  const long double t = (k * og.z - og.x) / ((long double)dg.x - k * dg.z);
  const long double xt = og.x + t * dg.x, zt = og.z + t * dg.z;
  const double r4 = double(xt * xt * xt * xt + zt * zt * zt * zt + 1e-12L);
  doc["objects"][0] = json({{"type", "polynomial"}, {"terms", {{r4, 0, 0, 0}, {-1, 4, 0, 0}, {-1, 0, 0, 4}}}});
  const Rendered rendered = render_double_depth(doc);
  const barcast::Scene& scene = rendered.scene;
  const barcast::View& view = rendered.view;
  const barcast::FrameBuffer& fb = rendered.fb;
  const barcast::RenderStats& st = rendered.stats;
  const std::vector<ex::Term> terms = {{r4, 0, 0, 0}, {-1, 4, 0, 0}, {-1, 0, 0, 4}};
  int beyond = 0, hits = 0, grazing_hits = 0;
  for (int j = 0; j < scene.height; ++j)
    for (int i = 0; i < scene.width; ++i) {
      view.pixel_ray(i, j, og, dg);
      const double c = -dg.z;  // the view looks down -z
      ex::FirstHit h = ex::first_nonnegative(ex::polynomial_along_ray(terms, {og.x, og.y, og.z}, {dg.x, dg.y, dg.z}),
                                             Gmpq(scene.camera.near / c), Gmpq(scene.camera.far / c));
      const double z = fb.depth[fb.index(i, j)];
      ASSERT_EQ(std::isfinite(z), h.hit) << "pixel " << i << "," << j;
      if (!h.hit) continue;
      ++hits;
      grazing_hits += i == 14 || i == 45;
      if (std::fabs(z - h.t) > 1e-12 * (1 + 1e-9)) ++beyond;
    }
  std::printf("hits %d (%d in the grazing columns), beyond tolerance %d, unreachable %llu\n", hits, grazing_hits, beyond,
              (unsigned long long)st.unreachable_tolerance);
  EXPECT_EQ(grazing_hits, 2 * 60);  // the rays this test is about exist, and every one is hit
  EXPECT_GT(hits, 30 * 60);
  EXPECT_GT(beyond, 0);
  EXPECT_LE(uint64_t(beyond), st.unreachable_tolerance);
  EXPECT_LE(st.unreachable_tolerance, uint64_t(2 * 60 + 16));
}

TEST(DepthExact, ThinLayerBehindANeighboursShallowerEntryInOneBar) {
  // p = a(x) + g(z), a(x) = -s (x - x6): a thin layer (0.4 tolerances) 2 tolerances before a thick
  // slab, as g, tilted by a ramp in x so that within each orthographic 4x4 bar over columns 4..7
  // the pixels differ: in column 6 (a = 0) the thin layer is the first inside; in columns 4 and 5
  // (a > 0) the entry is 3 and 1.5 tolerances nearer; in column 7 (a < 0) the layer is gone and
  // the slab is first. The bar's pixels share g's probe values and certificates; a certificate of
  // column 6's span must be g's bound over that pixel's own span (which holds the layer), not one
  // made for a neighbour's shallower bracket end (which stops short of it). Every pixel within the
  // tolerance of CGAL's exact first root; several camera offsets move where the probes fall.
  const double tol = 2.0 / 64, w = 64;  // one tolerance step per pixel width, as the benchmark's 2/1024 at 1024
  const double r1 = 0.3, r2 = r1 - 0.4 * tol, r3 = r2 - 2 * tol, r4 = r3 - 0.4, K = 1e3;
  const double roots[4] = {r1, r2, r3, r4};
  const std::array<double, 5> q = barcast::testing::quartic_from_roots(roots);
  auto camera = [](double d) {
    return json{{"type", "orthographic"}, {"position", {0, 0, 1 + d}}, {"look_at", {0, 0, d}}, {"height", 2}, {"near", 0}, {"far", 2}};
  };
  json doc = {{"image", {{"width", int(w)}, {"height", 16}}}, {"tolerance", tol}, {"camera", camera(0)},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 1}}})}};  // (for its view: replaced below)
  glm::dvec3 o6, o7, dg;
  const barcast::View probe = view_of(doc);
  probe.pixel_ray(6, 0, o6, dg);
  probe.pixel_ray(7, 0, o7, dg);
  const double x6 = o6.x, pixel = o7.x - o6.x;  // column 6's x, and a column's width
  const double slope = K * (r1 - r2) * (r1 - r3) * (r1 - r4);  // |g'| at r1
  const double s = 3 * tol * slope / (2 * pixel);  // column 4 (two columns left) enters 3 tolerances early
  std::vector<ex::Term> terms = {{-s, 1, 0, 0}};
  for (int e = 0; e <= 4; ++e) terms.push_back({-K * q[size_t(e)] + (e == 0 ? s * x6 : 0), 0, 0, e});
  json jterms = json::array();
  for (const ex::Term& t : terms) jterms.push_back({t.coef, t.i, t.j, t.k});
  doc["objects"][0] = json({{"type", "polynomial"}, {"terms", jterms}});
  int wrong = 0, checked = 0, layer_hits = 0;
  for (int k = 0; k < 8; ++k) {
    const double d = k * tol / 8;
    doc["camera"] = camera(d);
    const Rendered rendered = render_double_depth(doc);
    const barcast::Scene& scene = rendered.scene;
    const barcast::View& view = rendered.view;
    const barcast::FrameBuffer& fb = rendered.fb;
    for (int j = 0; j < scene.height; ++j)
      for (int i = 0; i < scene.width; ++i) {
        glm::dvec3 og, dg;
        view.pixel_ray(i, j, og, dg);
        ex::FirstHit h = ex::first_nonnegative(ex::polynomial_along_ray(terms, {og.x, og.y, og.z}, {dg.x, dg.y, dg.z}), Gmpq(0), Gmpq(2));
        const double z = fb.depth[fb.index(i, j)];
        ++checked;
        if (!h.hit) {
          wrong += std::isfinite(z);
          continue;
        }
        layer_hits += i == 6 && std::fabs(h.t - (1 + d - r1)) < tol;
        wrong += !(std::fabs(z - h.t) <= tol * (1 + 1e-9));
      }
  }
  std::printf("thin layer behind a neighbour's entry: %d of %d pixels wrong, %d layer pixels\n", wrong, checked, layer_hits);
  EXPECT_EQ(layer_hits, 8 * 16);  // column 6 sees the layer, in every row and view
  EXPECT_EQ(wrong, 0);
}
