// Renderer behaviour that is not about exact depth: determinism across thread counts, culling,
// CSG semantics, normals, ids and materials, and the perspective/orthographic paths agreeing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "barcast/camera.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "barcast/shading.h"

using nlohmann::json;

namespace {

json ortho() {
  return {{"type", "orthographic"}, {"position", {0, 0, 1}}, {"look_at", {0, 0, 0}}, {"height", 2}, {"near", 0}, {"far", 2}};
}

barcast::FrameBuffer render(const json& doc, int threads = 2, barcast::RenderStats* st = nullptr) {
  barcast::RenderOptions o;
  o.threads = threads;
  return barcast::render(barcast::parse_scene(doc, "test"), o, st);
}

bool same_bits(const barcast::AovChannel<float>& a, const barcast::AovChannel<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

}  // namespace

TEST(Render, IdenticalForAnyThreadCount) {
  std::ifstream in(std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/spheres1000.json");
  json doc = json::parse(in);
  doc["image"] = {{"width", 256}, {"height", 192}};
  barcast::FrameBuffer a = render(doc, 1), b = render(doc, 2), c = render(doc, 8);
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::a, &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::id}) {
    EXPECT_TRUE(same_bits(a.*ch, b.*ch));
    EXPECT_TRUE(same_bits(a.*ch, c.*ch));
  }
}

TEST(Render, DifferenceCutsAHole) {
  // A sphere minus a cylinder along the view axis: the centre pixel sees the far background, pixels
  // just outside the cylinder see the sphere.
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"camera", ortho()},
              {"objects", json::array({{{"type", "difference"}, {"children", json::array({
                  {{"type", "sphere"}, {"radius", 0.8}},
                  {{"type", "cylinder"}, {"axis", {0, 0, 1}}, {"radius", 0.25}}})}}})}};
  barcast::FrameBuffer fb = render(doc);
  EXPECT_EQ(fb.a[fb.index(32, 32)], 0.f);
  EXPECT_FALSE(std::isfinite(fb.z[fb.index(32, 32)]));
  size_t ring = fb.index(32 + 12, 32);  // x = 0.39: outside the hole, inside the sphere's disc
  EXPECT_EQ(fb.a[ring], 1.f);
  EXPECT_NEAR(fb.z[ring], 1 - std::sqrt(0.64 - 0.390625 * 0.390625), 2e-3);
}

TEST(Render, IntersectionAndComplement) {
  // Intersection of two spheres is a lens: only the overlap is hit, at the far sphere's front.
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"camera", ortho()},
              {"objects", json::array({{{"type", "intersection"}, {"children", json::array({
                  {{"type", "sphere"}, {"radius", 0.5}, {"center", {-0.25, 0, 0}}},
                  {{"type", "sphere"}, {"radius", 0.5}, {"center", {0.25, 0, 0}}}})}}})}};
  barcast::FrameBuffer fb = render(doc);
  EXPECT_EQ(fb.a[fb.index(32, 32)], 1.f);
  EXPECT_EQ(fb.a[fb.index(4, 32)], 0.f);   // x = -0.86: in neither overlap
  EXPECT_EQ(fb.a[fb.index(20, 32)], 0.f);  // x = -0.36: in the left sphere only
  // The complement of a small sphere inside a big one is a shell seen from outside: the big sphere.
  json doc2 = {{"image", {{"width", 32}, {"height", 32}}}, {"camera", ortho()},
               {"objects", json::array({{{"type", "intersection"}, {"children", json::array({
                   {{"type", "sphere"}, {"radius", 0.9}},
                   {{"type", "complement"}, {"child", {{"type", "sphere"}, {"radius", 0.3}}}}})}}})}};
  barcast::FrameBuffer fb2 = render(doc2);
  EXPECT_NEAR(fb2.z[fb2.index(16, 16)], 1 - std::sqrt(0.81 - 2 * (1 / 32.0) * (1 / 32.0)), 2e-3);
}

TEST(Render, NormalsIdsAndMaterials) {
  json doc = {{"image", {{"width", 64}, {"height", 64}}}, {"camera", ortho()},
              {"materials", {{"red", {{"color", {1, 0, 0}}, {"specular", 0}, {"ambient", 0}}}}},
              {"lights", json::array({{{"type", "directional"}, {"direction", {0, 0, -1}}}})},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 0.5}, {"center", {-0.5, 0, 0}}, {"material", "red"}},
                                        {{"type", "sphere"}, {"radius", 0.4}, {"center", {0.5, 0, 0}}, {"id", 9}}})}};
  barcast::FrameBuffer fb = render(doc);
  size_t l = fb.index(16, 32), r = fb.index(48, 32);
  EXPECT_EQ(fb.id[l], 1.f);
  EXPECT_EQ(fb.id[r], 9.f);
  EXPECT_EQ(fb.id[fb.index(0, 0)], 0.f);
  EXPECT_GT(fb.r[l], 0.5f);
  EXPECT_EQ(fb.g[l], 0.f);
  // The normal of a sphere is (P - c) / r, outward.
  glm::dvec3 p(fb.px[l], fb.py[l], fb.pz[l]), n(fb.nx[l], fb.ny[l], fb.nz[l]);
  glm::dvec3 expect = (p - glm::dvec3(-0.5, 0, 0)) / 0.5;
  EXPECT_NEAR(glm::length(n - expect), 0, 1e-3);
  // Lambert with the light along the view axis: brightness is n.z.
  EXPECT_NEAR(fb.r[l], 0.8 * n.z, 1e-3);
}

TEST(Render, BlendAndRFunctionsJoinShapes) {
  // Two spheres that do not touch: a plain union leaves a gap between them, a blend fills it.
  json kids = json::array({{{"type", "sphere"}, {"radius", 0.3}, {"center", {-0.35, 0, 0}}},
                           {{"type", "sphere"}, {"radius", 0.3}, {"center", {0.35, 0, 0}}}});
  auto centre_alpha = [&](json node) {
    json doc = {{"image", {{"width", 65}, {"height", 65}}}, {"camera", ortho()}, {"objects", json::array({node})}};
    barcast::FrameBuffer fb = render(doc);
    return fb.a[fb.index(32, 32)];
  };
  EXPECT_EQ(centre_alpha({{"type", "union"}, {"children", kids}}), 0.f);
  EXPECT_EQ(centre_alpha({{"type", "blend_union"}, {"children", kids}, {"a0", 0.5}, {"a1", 0.5}, {"a2", 0.5}}), 1.f);
  EXPECT_EQ(centre_alpha({{"type", "r_union"}, {"children", kids}, {"alpha", 0.0}}), 0.f);
}

TEST(Render, PerspectiveMatchesOrthographicOnTheAxis) {
  // The centre pixel of a perspective view sees the same depth as an orthographic one.
  json objs = json::array({{{"type", "sphere"}, {"radius", 1}}});
  json p = {{"image", {{"width", 33}, {"height", 33}}}, {"tolerance", 1e-5},
            {"camera", {{"position", {0, 0, 5}}, {"fov", 30}, {"near", 1}, {"far", 10}}}, {"objects", objs}};
  barcast::FrameBuffer fb = render(p);
  EXPECT_NEAR(fb.z[fb.index(16, 16)], 4.0, 1e-5);
}

// p = -K (z - r1)(z - r2)(z - r3)(z - r4): inside on a layer 0.4 tolerances thick at [r2, r1], then
// a gap of 2 tolerances, then a thick slab (`kThinLayerFront` is r1).
constexpr double kThinLayerFront = 0.3;
json thin_layer_before_a_slab(double tol) {
  const double r1 = kThinLayerFront, r2 = r1 - 0.4 * tol, r3 = r2 - 2 * tol, r4 = r3 - 0.4, K = 1e6;
  const double e1 = r1 + r2 + r3 + r4, e2 = r1 * r2 + r1 * r3 + r1 * r4 + r2 * r3 + r2 * r4 + r3 * r4,
               e3 = r1 * r2 * r3 + r1 * r2 * r4 + r1 * r3 * r4 + r2 * r3 * r4, e4 = r1 * r2 * r3 * r4;
  return {{"type", "polynomial"},
          {"terms", {{-K, 0, 0, 4}, {K * e1, 0, 0, 3}, {-K * e2, 0, 0, 2}, {K * e3, 0, 0, 1}, {-K * e4, 0, 0, 0}}}};
}

TEST(Render, ThinPolynomialLayerBeforeASlabIsNotSteppedOver) {
  // thin_layer_before_a_slab(). No term mixes z with x or y, so in an orthographic view every
  // pixel's restriction differs in its constant only, and the bars over it decide their pixels
  // together with shared probe values and shared certificates (lone_polynomial_block): probes a
  // tolerance apart and more step over the layer and land in the slab, and the certificate of the
  // span before them must find the layer. Several camera offsets move where the probes fall.
  const double tol = 2.0 / 1024, r1 = kThinLayerFront;
  const json layers = thin_layer_before_a_slab(tol);
  int wrong = 0, checked = 0;
  for (int k = 0; k < 8; ++k) {
    const double d = k * tol / 8;
    json camera = {{"type", "orthographic"}, {"position", {0, 0, 1 + d}}, {"look_at", {0, 0, d}}, {"height", 2}, {"near", 0}, {"far", 2}};
    json doc = {{"image", {{"width", 256}, {"height", 256}}}, {"tolerance", tol}, {"camera", camera}, {"objects", json::array({layers})}};
    barcast::FrameBuffer fb = render(doc);
    const double expected = 1 + d - r1;  // distance from the camera plane to the layer's front
    for (float z : fb.z) wrong += !(std::fabs(z - expected) <= tol * (1 + 1e-6)), ++checked;
  }
  std::printf("thin polynomial layer: %d of %d pixels not at its front\n", wrong, checked);
  EXPECT_EQ(wrong, 0);
}

TEST(Render, ThinPolynomialLayerBeforeASlabIsNotSteppedOverInPerspective) {
  // The same layers seen in perspective: the polynomial is separable, so its bars follow the rays
  // from the eye (eye_polynomial_block). Probes that step over the layer into the slab fail their
  // certificate, and the eye search that takes those pixels on (eye_search, whose first slab spans
  // the probes) must bound its way back to the layer rather than pass it. Several camera offsets
  // move where the probes fall; every pixel's hit must lie on the layer's front plane.
  const double tol = 2.0 / 1024;
  const json layers = thin_layer_before_a_slab(tol);
  int wrong = 0, checked = 0;
  for (int k = 0; k < 8; ++k) {
    const double d = k * tol / 8;
    json camera = {{"position", {0, 0, 1 + d}}, {"look_at", {0, 0, d}}, {"fov", 30}, {"near", 0.2}, {"far", 3}};
    json doc = {{"image", {{"width", 128}, {"height", 128}}}, {"tolerance", tol}, {"camera", camera}, {"objects", json::array({layers})}};
    barcast::FrameBuffer fb = render(doc);
    // Within the tolerance along the ray, so within it in z too.
    for (size_t i = 0; i < fb.pz.size(); ++i) wrong += !(std::fabs(fb.pz[i] - kThinLayerFront) <= tol * (1 + 1e-6)), ++checked;
  }
  std::printf("thin polynomial layer in perspective: %d of %d pixels not at its front\n", wrong, checked);
  EXPECT_EQ(wrong, 0);
}

// View::to_world2 (the hits' geometry, two at a time) must give each lane what to_world() and
// distance() give its point, bit for bit, in both kinds of view and off the axis.
TEST(Render, PairedHitGeometryIsThePointwiseOneBitForBit) {
  for (const char* type : {"perspective", "orthographic"}) {
    barcast::Camera cam;
    cam.type = std::string(type) == "perspective" ? barcast::Camera::Type::Perspective : barcast::Camera::Type::Orthographic;
    cam.position = {3.1, -2.2, 7.3}, cam.look_at = {0.2, 0.4, -0.3}, cam.up = {0.1, 1, 0.2};
    cam.near = 0.7, cam.far = 23;
    const barcast::View view(cam, 97, 61);
    int checked = 0;
    for (int k = 0; k < 500; ++k) {
      const double x[2] = {std::sin(0.37 * k), std::cos(0.91 * k)}, y[2] = {std::cos(1.3 * k), std::sin(0.11 * k)},
                   z[2] = {std::sin(2.9 * k), std::cos(0.23 * k)};
      barcast::Lanes2 p[3], distance;
      view.to_world2(barcast::Lanes2{x[0], x[1]}, barcast::Lanes2{y[0], y[1]}, barcast::Lanes2{z[0], z[1]}, p, distance);
      for (int l = 0; l < 2; ++l) {
        const glm::dvec3 w = view.to_world(x[l], y[l], z[l]);
        ASSERT_EQ(p[0][l], w.x) << type << " " << k;
        ASSERT_EQ(p[1][l], w.y) << type << " " << k;
        ASSERT_EQ(p[2][l], w.z) << type << " " << k;
        ASSERT_EQ(distance[l], view.distance(x[l], y[l], z[l])) << type << " " << k;
        ++checked;
      }
    }
    EXPECT_EQ(checked, 1000);
  }
}

// The highlight's power: repeated squaring for integral exponents up to 1024 (within a few
// ulps of pow), pow itself for every other exponent.
TEST(Render, SpecularPowerIsPowForEveryExponent) {
  const double exponents[] = {0, 1, 2, 3, 10, 90, 1023, 1024, 0.5, 2.5, 89.999, 1024.5, 1025, 4096};
  for (double e : exponents)
    for (int k = 0; k <= 64; ++k) {
      const double x = k / 64.0, expect = std::pow(x, e), got = barcast::specular_power(x, e);
      if (e == std::floor(e) && e <= 1024) EXPECT_NEAR(got, expect, 1e-12 * expect + 1e-300) << "x " << x << ", e " << e;
      else EXPECT_EQ(got, expect) << "x " << x << ", e " << e;
    }
}

// The hits' geometry is made two hits at a time (hit_geometries: positions, gradients, normals and
// eye directions in SSE2 lanes), in the quadric rows, the orthographic polynomial blocks and the
// perspective eye blocks. Every hit pixel of each, both lanes and the odd hit of a batch, must carry
// its own geometry: the normal of the analytic gradient at its own point, and a specular highlight
// that only its own direction to the eye gives. (Giving one lane the other's gradient length, or
// its direction to the eye in perspective, fails every case by 1e-2 or more. The tolerance is one
// the blocks certify at: far finer, the blocks' probes find no hit and the pixels search one by one,
// through hit_geometry.)
TEST(Render, EveryHitShadesWithItsOwnNormalAndEyeDirection) {
  const json ortho_camera = {{"type", "orthographic"}, {"position", {0, 0, 1}}, {"look_at", {0, 0, 0}},
                             {"up", {0, 1, 0}}, {"height", 2}, {"near", 0}, {"far", 2}};
  const json eye_camera = {{"position", {0.4, -0.3, 4}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}},
                           {"fov", 30}, {"near", 2}, {"far", 6}};
  json tanglecube = {{"type", "polynomial"}, {"inside", "negative"}, {"material", "shiny"},
                     {"terms", {{1, 4, 0, 0}, {-5, 2, 0, 0}, {1, 0, 4, 0}, {-5, 0, 2, 0}, {1, 0, 0, 4}, {-5, 0, 0, 2}, {10, 0, 0, 0}}},
                     {"transform", {{"scale", 1 / 4.5}}}};
  // An ellipsoid rather than a sphere: its gradients differ in length from hit to hit.
  const glm::dvec3 radii(0.8, 0.5, 0.65);
  json ellipsoid = {{"type", "ellipsoid"}, {"radii", {radii.x, radii.y, radii.z}}, {"material", "shiny"}};
  // The outward unit normal at world point p.
  auto tanglecube_normal = [](const glm::dvec3& p) {
    const glm::dvec3 q = 4.5 * p;
    return glm::normalize(glm::dvec3(4 * q.x * q.x * q.x - 10 * q.x, 4 * q.y * q.y * q.y - 10 * q.y, 4 * q.z * q.z * q.z - 10 * q.z));
  };
  auto ellipsoid_normal = [radii](const glm::dvec3& p) { return glm::normalize(p / (radii * radii)); };
  struct Case {
    const char* name;
    json camera, object;
    std::function<glm::dvec3(const glm::dvec3&)> normal;
  };
  const Case cases[] = {{"tanglecube, orthographic", ortho_camera, tanglecube, tanglecube_normal},
                        {"tanglecube, perspective", eye_camera, tanglecube, tanglecube_normal},
                        {"ellipsoid, orthographic", ortho_camera, ellipsoid, ellipsoid_normal},
                        {"ellipsoid, perspective", eye_camera, ellipsoid, ellipsoid_normal}};
  for (const Case& c : cases) {
    // Specular only, so a pixel's colour depends on its direction to the eye as much as its normal.
    const json doc = {{"image", {{"width", 97}, {"height", 83}}}, {"tolerance", 1e-3}, {"camera", c.camera},
                      {"materials", {{"shiny", {{"color", {1, 1, 1}}, {"ambient", 0}, {"diffuse", 0}, {"specular", 1}, {"shininess", 3}}}}},
                      {"lights", json::array({{{"type", "directional"}, {"direction", {-1, -1, -2}}}})},
                      {"objects", json::array({c.object})}};
    const barcast::Scene scene = barcast::parse_scene(doc, "test");
    barcast::RenderOptions o;
    o.double_depth = true;
    const barcast::FrameBuffer fb = barcast::render(scene, o);
    const barcast::View view(scene.camera, scene.width, scene.height);
    const barcast::PhongShader shader(scene);
    const bool persp = scene.camera.type == barcast::Camera::Type::Perspective;
    int hits = 0, lit = 0;
    for (int j = 0; j < scene.height; ++j)
      for (int i = 0; i < scene.width; ++i) {
        const size_t k = fb.index(i, j);
        if (!std::isfinite(fb.depth[k])) continue;
        glm::dvec3 origin, dir;
        view.pixel_ray(i, j, origin, dir);
        const glm::dvec3 p = origin + fb.depth[k] * dir, n(fb.nx[k], fb.ny[k], fb.nz[k]);
        ASSERT_NEAR(glm::length(n - c.normal(p)), 0, 1e-5) << c.name << ", pixel " << i << "," << j;
        const glm::dvec3 to_eye = persp ? glm::normalize(scene.camera.position - p) : -dir;
        const glm::dvec3 expect = shader.shade(scene.materials[1], p, n, to_eye);
        ASSERT_NEAR(fb.r[k], expect.r, 1e-5) << c.name << ", pixel " << i << "," << j;
        ++hits, lit += expect.r > 0.05;
      }
    std::printf("%s: %d hits, %d with a highlight\n", c.name, hits, lit);
    EXPECT_GT(hits, 1000) << c.name;
    EXPECT_GT(lit, 300) << c.name;
  }
}

TEST(Render, CullingSkipsEmptySpace) {
  // One small sphere in a big frame: nearly every bar is culled high in the tree, so the bar tests
  // per pixel are far below one.
  json doc = {{"image", {{"width", 512}, {"height", 512}}}, {"camera", ortho()},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 0.05}}})}};
  barcast::RenderStats st;
  render(doc, 2, &st);
  EXPECT_GT(st.hit_pixels, 400u);  // pi (0.05 * 256)^2 = 515
  EXPECT_LT(double(st.bar_tests) / double(st.pixels), 0.05);
}

TEST(Render, TapePruningKeepsTapesShort) {
  std::ifstream in(std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/spheres1000.json");
  json doc = json::parse(in);
  doc["image"] = {{"width", 256}, {"height", 256}};
  barcast::RenderStats st;
  render(doc, 2, &st);
  // The root tape has 1001 instructions: the root bar tests all of it, and pruning shrinks it level
  // by level to a handful at the smallest bars tested.
  ASSERT_TRUE(st.tape_length_by_bar_size.count(256));
  EXPECT_EQ(st.tape_length_by_bar_size.at(256), 1001.0);
  double previous = 1001;
  for (auto [size, length] : st.tape_length_by_bar_size) std::printf("bar size %4d: mean tape length %.1f\n", size, length);
  for (auto it = st.tape_length_by_bar_size.rbegin(); it != st.tape_length_by_bar_size.rend(); ++it) {
    EXPECT_LE(it->second, previous) << "bar size " << it->first;
    previous = it->second;
  }
  EXPECT_LT(st.tape_length_by_bar_size.begin()->second, 20.0);  // 2% of the root tape
  // The bar tests by size account for every bar test, at the sizes that report a tape length, and
  // their counts times those lengths for every instruction the bar tests evaluated.
  uint64_t tests = 0;
  double instructions = 0;
  for (auto [size, count] : st.bar_tests_by_bar_size) {
    ASSERT_TRUE(st.tape_length_by_bar_size.count(size)) << size;
    tests += count, instructions += double(count) * st.tape_length_by_bar_size.at(size);
  }
  EXPECT_EQ(st.bar_tests_by_bar_size.size(), st.tape_length_by_bar_size.size());
  EXPECT_EQ(tests, st.bar_tests);
  EXPECT_NEAR(instructions, double(st.tape_instructions), 1e-6 * double(st.tape_instructions));
  EXPECT_GE(st.bar_tests_by_bar_size.at(256), 1u);
}

TEST(Render, NormalsStayPreciseFarFromTheOrigin) {
  // A unit sphere 1.3e5 units out: the world quadric's value loses 10 digits there, its gradient must
  // not, so normals still match (P - c) / r.
  const double c = 131072;
  json doc = {{"image", {{"width", 32}, {"height", 32}}},
              {"camera", {{"position", {c + 0.5, c + 1, c + 5}}, {"look_at", {c, c, c}}, {"fov", 30}, {"near", 0.5}, {"far", 50}}},
              {"objects", json::array({{{"type", "sphere"}, {"center", {c, c, c}}, {"radius", 1}}})}};
  barcast::RenderOptions o;
  o.double_depth = true;
  barcast::Scene scene = barcast::parse_scene(doc, "test");
  barcast::FrameBuffer fb = barcast::render(scene, o);
  barcast::View view(scene.camera, 32, 32);
  int checked = 0;
  for (int j = 0; j < 32; ++j)
    for (int i = 0; i < 32; ++i) {
      size_t k = fb.index(i, j);
      if (!std::isfinite(fb.depth[k])) continue;
      glm::dvec3 o3, d3;
      view.pixel_ray(i, j, o3, d3);
      glm::dvec3 p = o3 + fb.depth[k] * d3, n(fb.nx[k], fb.ny[k], fb.nz[k]);
      EXPECT_NEAR(glm::length(n - (p - glm::dvec3(c)) / 1.0), 0, 1e-4) << i << "," << j;
      ++checked;
    }
  EXPECT_GT(checked, 100);
}

TEST(Render, TranslucentSurfacesShowWhatIsBehind) {
  // A half-opaque red sphere in front of an opaque blue one, lit along the view axis with no
  // ambient or specular: the centre pixel is half red (front surface), half of what shows through,
  // which is the red sphere's back surface (again half) and then blue.
  json doc = {{"image", {{"width", 33}, {"height", 33}}}, {"camera", ortho()},
              {"materials", {{"glass", {{"color", {1, 0, 0}}, {"opacity", 0.5}, {"ambient", 0}, {"specular", 0}, {"diffuse", 1}}},
                             {"blue", {{"color", {0, 0, 1}}, {"ambient", 0}, {"specular", 0}, {"diffuse", 1}}}}},
              {"lights", json::array({{{"type", "directional"}, {"direction", {0, 0, -1}}}})},
              {"objects", json::array({{{"type", "sphere"}, {"radius", 0.3}, {"center", {0, 0, 0.5}}, {"material", "glass"}},
                                        {{"type", "sphere"}, {"radius", 0.5}, {"center", {0, 0, -0.4}}, {"material", "blue"}}})}};
  barcast::FrameBuffer fb = render(doc);
  size_t k = fb.index(16, 16);
  EXPECT_NEAR(fb.a[k], 1.0, 1e-6);
  EXPECT_NEAR(fb.r[k], 0.5 + 0.25, 1e-3);  // front face, then the back face (its normal faces us too)
  EXPECT_NEAR(fb.b[k], 0.25, 1e-3);
  EXPECT_NEAR(fb.z[k], 1 - 0.8, 2e-3);     // Z, N, P and id are the first surface's
  EXPECT_EQ(fb.id[k], 1.f);
  // Beside the red sphere only blue shows, opaque.
  size_t side = fb.index(16 + 6, 16);
  EXPECT_NEAR(fb.a[side], 1.0, 1e-6);
  EXPECT_EQ(fb.r[side], 0.f);
  EXPECT_EQ(fb.id[side], 2.f);
}

TEST(Render, OnlyTheAovsAskedForAreProduced) {
  // Depth and normals only (a heightmap with normals): no colour channels, no shading, and the depth
  // and normals identical to a full render's. On each path a hit takes: a quadric's rows, a lone
  // polynomial's blocks of pixels, and a CSG tree's pixel searches.
  const json tanglecube = {{"type", "polynomial"},
                           {"inside", "negative"},
                           {"terms", {{1, 4, 0, 0}, {-5, 2, 0, 0}, {1, 0, 4, 0}, {-5, 0, 2, 0}, {1, 0, 0, 4}, {-5, 0, 0, 2}, {10, 0, 0, 0}}},
                           {"transform", {{"scale", 1 / 4.5}}}};
  const json sphere = {{"type", "sphere"}, {"radius", 0.7}};
  const json tree = {{"type", "union"}, {"children", {tanglecube, {{"type", "sphere"}, {"radius", 0.3}, {"center", {0.6, 0.6, 0}}}}}};
  for (const json& object : {sphere, tanglecube, tree}) {
    for (const json& camera : {ortho(), json{{"type", "perspective"}, {"position", {0, 0, 4}}, {"look_at", {0, 0, 0}}, {"fov", 30}}}) {
      json doc = {{"image", {{"width", 48}, {"height", 40}}}, {"camera", camera}, {"objects", json::array({object})}};
      barcast::Scene scene = barcast::parse_scene(doc, "test");
      barcast::RenderOptions o;
      barcast::FrameBuffer full = barcast::render(scene, o);
      o.aovs = barcast::Aovs{false, true, true, false, false};
      barcast::FrameBuffer zn = barcast::render(scene, o);
      SCOPED_TRACE(object.dump() + " " + camera.dump());
      EXPECT_TRUE(zn.r.empty() && zn.a.empty() && zn.px.empty() && zn.id.empty());
      EXPECT_TRUE(same_bits(zn.z, full.z));
      EXPECT_TRUE(same_bits(zn.nx, full.nx));
      EXPECT_TRUE(same_bits(zn.nz, full.nz));
      size_t hits = 0;
      for (float z : zn.z) hits += std::isfinite(z);
      EXPECT_GT(hits, 100u);  // the object is in view
    }
  }
}

TEST(Render, ReusedFrameBufferMatchesAFreshOne) {
  // Frame sequences render into one buffer: nothing of the previous frame may survive.
  json a = {{"image", {{"width", 40}, {"height", 30}}}, {"camera", ortho()},
            {"objects", json::array({{{"type", "sphere"}, {"radius", 0.9}}})}};
  json b = a;
  b["objects"] = json::array({{{"type", "sphere"}, {"radius", 0.3}, {"center", {0.5, 0, 0}}}});
  barcast::RenderOptions o;
  o.double_depth = true;
  barcast::FrameBuffer reused;
  barcast::render(barcast::parse_scene(a, "a"), o, reused);
  barcast::render(barcast::parse_scene(b, "b"), o, reused);
  barcast::FrameBuffer fresh = barcast::render(barcast::parse_scene(b, "b"), o);
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::a, &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::id})
    EXPECT_TRUE(same_bits(reused.*ch, fresh.*ch));
  EXPECT_EQ(reused.depth, fresh.depth);
}

TEST(Render, ReusedFrameBufferIsOverwrittenEverywhere) {
  // A reused buffer is not cleared (the caster writes every pixel, culled bars larger than a tile as
  // blocks of no-hit values): poisoned with NaN, it must still come out equal to a fresh render. An
  // odd size and a small object, so tiles are cut at the edges and large bars are dropped.
  json a = {{"image", {{"width", 301}, {"height", 171}}}, {"camera", ortho()},
            {"objects", json::array({{{"type", "sphere"}, {"radius", 0.2}, {"center", {0.3, -0.2, 0}}}})}};
  barcast::RenderOptions o;
  o.double_depth = true;
  const barcast::Scene scene = barcast::parse_scene(a, "a");
  barcast::FrameBuffer reused;
  barcast::render(scene, o, reused);
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::g, &barcast::FrameBuffer::b, &barcast::FrameBuffer::a,
                  &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx, &barcast::FrameBuffer::ny, &barcast::FrameBuffer::nz,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::py, &barcast::FrameBuffer::pz, &barcast::FrameBuffer::id})
    std::fill((reused.*ch).begin(), (reused.*ch).end(), std::nanf(""));
  std::fill(reused.depth.begin(), reused.depth.end(), std::nan(""));
  barcast::RenderStats st;
  barcast::render(scene, o, reused, &st);
  EXPECT_GT(st.hit_pixels, 500u);
  EXPECT_LT(st.hit_pixels, 301u * 171u / 2);
  const barcast::FrameBuffer fresh = barcast::render(scene, o);
  for (auto ch : {&barcast::FrameBuffer::r, &barcast::FrameBuffer::g, &barcast::FrameBuffer::b, &barcast::FrameBuffer::a,
                  &barcast::FrameBuffer::z, &barcast::FrameBuffer::nx, &barcast::FrameBuffer::ny, &barcast::FrameBuffer::nz,
                  &barcast::FrameBuffer::px, &barcast::FrameBuffer::py, &barcast::FrameBuffer::pz, &barcast::FrameBuffer::id})
    EXPECT_TRUE(same_bits(reused.*ch, fresh.*ch));
  EXPECT_EQ(reused.depth, fresh.depth);
}
