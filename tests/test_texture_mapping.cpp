// Texture mappings M -> T (mapping.h), the pixel footprint (pixel_footprint.h) and the seam of the
// periodic mappings, from known points to a rendered sphere.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>

#include "barcast/mapping.h"
#include "barcast/pixel_footprint.h"
#include "texture_filter_check.h"

using nlohmann::json;

namespace {

constexpr double kPi = 3.141592653589793;

// The mapping of a texture parsed from scene JSON (an expression texture needs no file), so the
// "transform" convention is the one a scene file gets: it places the mapping frame in the object's.
barcast::Mapping parsed_mapping(const json& mapping) {
  const json doc = {
      {"textures", {{"t", {{"type", "expression"}, {"formula", "x"}, {"mapping", mapping}}}}},
      {"objects", json::array({{{"type", "sphere"}, {"radius", 1}, {"textures", {{"color", "t"}}}}})}};
  return barcast::parse_scene(doc, "test").textures.at(0).mapping;
}

// The transform every mapping below uses: translate (1, -2, 0.5), rotate 90 degrees about z, scale 2.
const json kTransform = {{"translate", {1, -2, 0.5}}, {"rotate", {0, 0, 90}}, {"scale", 2}};
glm::dmat4 placement() {
  return glm::translate(glm::dmat4(1.0), {1, -2, 0.5}) * glm::rotate(glm::dmat4(1.0), kPi / 2, {0, 0, 1}) *
         glm::scale(glm::dmat4(1.0), glm::dvec3(2));
}
// The object-frame point whose mapping-frame coordinates are q.
glm::dvec3 object_point(const glm::dvec3& q) { return glm::dvec3(placement() * glm::dvec4(q, 1)); }

glm::dvec3 mapped(const barcast::Mapping& m, const glm::dvec3& q) {
  std::array<barcast::MappedPoint, 3> out;
  EXPECT_EQ(barcast::map_point(m, object_point(q), {0, 0, 1}, out), 1);
  EXPECT_EQ(out[0].weight, 1.0);
  return out[0].uvw;
}

void expect_near(const glm::dvec3& a, const glm::dvec3& b, double tol = 1e-12) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

}  // namespace

TEST(TextureMapping, LinearAndPlanarAreTheMappingFrame) {
  for (const char* type : {"linear", "planar"}) {
    const barcast::Mapping m = parsed_mapping({{"type", type}, {"transform", kTransform}});
    for (const glm::dvec3 q : {glm::dvec3(0.3, -0.2, 0.7), glm::dvec3(-1.5, 4, 0), glm::dvec3(0)}) expect_near(mapped(m, q), q);
  }
}

TEST(TextureMapping, CylindricalKnownPoints) {
  const barcast::Mapping m = parsed_mapping({{"type", "cylindrical"}, {"transform", kTransform}});
  ASSERT_TRUE(m.periodic_u());
  // u = atan2(x, z) / 2pi + 1/2: +z is the middle of the texture, +x three quarters, -x one quarter.
  expect_near(mapped(m, {0, 0.5, 1}), {0.5, 0.5, 1});
  expect_near(mapped(m, {1, -0.25, 0}), {0.75, -0.25, 1});
  expect_near(mapped(m, {-2, 3, 0}), {0.25, 3, 2});
  expect_near(mapped(m, {std::sin(kPi / 6), 0, std::cos(kPi / 6)}), {0.5 + 1.0 / 12, 0, 1});
  // On the seam (-z) u is 0, not 1: one line, u in [0, 1).
  const glm::dvec3 seam = mapped(m, {0, 0, -1});
  EXPECT_GE(seam.x, 0.0);
  EXPECT_LT(seam.x, 1e-12);
}

TEST(TextureMapping, SphericalKnownPoints) {
  const barcast::Mapping m = parsed_mapping({{"type", "spherical"}, {"transform", kTransform}});
  ASSERT_TRUE(m.periodic_u());
  expect_near(mapped(m, {1, 0, 0}), {0.75, 0.5, 1});
  // 30 degrees north of +z at radius 2: v = 1/2 + (pi/6)/pi.
  expect_near(mapped(m, {0, 2 * std::sin(kPi / 6), 2 * std::cos(kPi / 6)}), {0.5, 2.0 / 3, 2});
  // 45 degrees south of -x.
  expect_near(mapped(m, {-std::sqrt(0.5), -std::sqrt(0.5), 0}), {0.25, 0.25, 1});
  // The poles: v = 1 and 0.
  EXPECT_NEAR(mapped(m, {0, 3, 0}).y, 1.0, 1e-12);
  EXPECT_NEAR(mapped(m, {0, -3, 0}).y, 0.0, 1e-12);
}

TEST(TextureMapping, TriplanarWeightsAndProjections) {
  const barcast::Mapping m = parsed_mapping({{"type", "triplanar"}, {"transform", kTransform}, {"sharpness", 2}});
  // A normal that is (1, 2, 2)/3 in the mapping frame: weights |n_i|^2 = 1/9, 4/9, 4/9. The object
  // normal is the mapping-frame one rotated by the placement (uniform scale keeps directions).
  const glm::dvec3 n_map = glm::dvec3(1, 2, 2) / 3.0;
  const glm::dvec3 n_obj = glm::dvec3(placement() * glm::dvec4(n_map, 0));
  const glm::dvec3 q(0.25, -0.5, 0.75);
  std::array<barcast::MappedPoint, 3> out;
  ASSERT_EQ(barcast::map_point(m, object_point(q), n_obj, out), 3);
  EXPECT_NEAR(out[0].weight, 1.0 / 9, 1e-12);
  EXPECT_NEAR(out[1].weight, 4.0 / 9, 1e-12);
  EXPECT_NEAR(out[2].weight, 4.0 / 9, 1e-12);
  // Each projection reads the plane it faces: (y, z), (x, z), (x, y), then the depth.
  expect_near(out[0].uvw, {q.y, q.z, q.x});
  expect_near(out[1].uvw, {q.x, q.z, q.y});
  expect_near(out[2].uvw, q);
  // A face of the mapping frame's box gets one projection only.
  const glm::dvec3 up_obj = glm::dvec3(placement() * glm::dvec4(0, 1, 0, 0));
  ASSERT_EQ(barcast::map_point(m, object_point(q), up_obj, out), 1);
  EXPECT_NEAR(out[0].weight, 1.0, 1e-12);
  expect_near(out[0].uvw, {q.x, q.z, q.y});
}

TEST(TextureMapping, FootprintAcrossTheSeamIsSmall) {
  // Points just either side of the seam (the mapping frame's -z half plane), their neighbour across
  // it: du must be the short way round (about step / 2pi), not nearly a whole turn.
  for (const char* type : {"cylindrical", "spherical"}) {
    const barcast::Mapping m = parsed_mapping({{"type", type}, {"transform", kTransform}});
    const double step = 1e-3;  // mapping-frame units at radius 1: du = step / 2pi
    for (const double side : {-1.0, 1.0}) {
      const glm::dvec3 q(side * step / 4, 0.1, -1), dq(-side * step, 0, 0), dq2(0, step, 0);
      // The offsets in the object frame: the placement's linear part.
      const glm::dvec3 dx = glm::dvec3(placement() * glm::dvec4(dq, 0)), dy = glm::dvec3(placement() * glm::dvec4(dq2, 0));
      std::array<barcast::MappedFootprint, 3> fp;
      ASSERT_EQ(barcast::map_footprint(m, object_point(q), {0, 0, 1}, dx, dy, fp), 1);
      // Going -x at -z is going +u (u increases from -z through +x... and wraps): |du| = step / 2pi.
      EXPECT_NEAR(std::fabs(fp[0].duvw_dx.x), step / (2 * kPi), 1e-6) << type << " side " << side;
      EXPECT_LT(std::fabs(fp[0].duvw_dy.x), 1e-9) << type;
      // The two points really are on either side: their u differ by nearly a whole turn.
      std::array<barcast::MappedPoint, 3> a, b;
      barcast::map_point(m, object_point(q), {0, 0, 1}, a);
      barcast::map_point(m, object_point(q + dq), {0, 0, 1}, b);
      EXPECT_GT(std::fabs(a[0].uvw.x - b[0].uvw.x), 0.99) << type;
    }
  }
  EXPECT_DOUBLE_EQ(barcast::wrap_difference(0.999, 0.001), 0.002);
  EXPECT_DOUBLE_EQ(barcast::wrap_difference(0.001, 0.999), -0.002);
}

TEST(TextureMapping, SphereSeamHasNoCrack) {
  // A checker sphere seen from -z, so the spherical seam (the -z half plane) runs down the middle of
  // the image, against the same sphere with the mapping turned 180 degrees about y (the seam at the
  // back). The turn shifts u by 1/2 = 8 squares of the 16, so the pattern is the same: any pixel
  // that differs is the seam's doing (a wrapped-around footprint blurs the seam column to grey).
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "barcast_test_texture_mapping";
  std::filesystem::create_directories(dir);
  const std::string file = (dir / "checker.exr").string();
  const barcast::texcheck::Checker ck;
  ck.write(file);
  auto scene = [&](double turn) {
    return json{{"image", {{"width", 128}, {"height", 128}}},
                {"camera", {{"type", "orthographic"}, {"position", {0, 0, -4}}, {"look_at", {0, 0, 0}}, {"height", 2.4},
                            {"near", 0.1}, {"far", 10}}},
                {"ambient_light", {1, 1, 1}},
                {"lights", json::array()},
                {"textures", {{"checker", {{"type", "image"}, {"file", file}, {"colorspace", "linear"},
                                           {"mapping", {{"type", "spherical"}, {"transform", {{"rotate", {0, turn, 0}}}}}}}}}},
                {"materials", {{"m", {{"ambient", 1}, {"diffuse", 0}, {"specular", 0}, {"textures", {{"color", "checker"}}}}}}},
                {"objects", json::array({{{"type", "sphere"}, {"radius", 1}, {"material", "m"}}})}};
  };
  barcast::RenderOptions o;
  o.threads = 2;
  const barcast::Scene front = barcast::parse_scene(scene(0), "test");
  const barcast::FrameBuffer a = barcast::render(front, o), b = barcast::render(barcast::parse_scene(scene(180), "test"), o);
  const barcast::View view(front.camera, front.width, front.height);
  int seam_pixels = 0;
  double worst = 0, worst_seam = 0;
  for (int j = 0; j < a.height; ++j)
    for (int i = 0; i < a.width; ++i) {
      const size_t k = a.index(i, j);
      if (a.a[k] == 0) continue;
      const double d = std::fabs(double(a.r[k]) - double(b.r[k]));
      worst = std::max(worst, d);
      // A pixel whose footprint straddles the seam: its point and its right neighbour's on the
      // plane through the hit are on either side of x = 0 (z < 0: the front).
      const glm::dvec3 p(a.px[k], a.py[k], a.pz[k]), n = glm::normalize(glm::dvec3(a.nx[k], a.ny[k], a.nz[k]));
      const barcast::PixelFootprint fp = barcast::pixel_footprint(view, view.pixel_x(i), view.pixel_y(j), p, n);
      // Away from the poles, where u converges and every footprint is large anyway.
      if (p.z < 0 && std::fabs(p.y) < 0.8 && (p.x < 0) != (p.x + fp.dpdx.x < 0)) {
        ++seam_pixels;
        worst_seam = std::max(worst_seam, d);
      }
    }
  EXPECT_GE(seam_pixels, 60);  // the seam column was really seen
  EXPECT_LT(worst_seam, 1e-3);
  EXPECT_LT(worst, 1e-3);
}

TEST(PixelFootprint, OrthographicFacingPlaneIsThePixel) {
  barcast::Camera cam;
  cam.type = barcast::Camera::Type::Orthographic;
  cam.position = {0, 0, 5}, cam.look_at = {0, 0, 0}, cam.height = 3, cam.near = 0.1, cam.far = 10;
  const barcast::View view(cam, 200, 150);
  const double pixel = 3.0 / 150;  // world size of a pixel (square pixels: width 4 over 200)
  // The hit of pixel (110, 60)'s ray on the plane z = 0 (a footprint is of the point the pixel sees).
  const double x = view.pixel_x(110), y = view.pixel_y(60);
  const glm::dvec3 o = view.to_world(x, y, -1), d = view.to_world(x, y, 1) - o, p = o + (-o.z / d.z) * d;
  EXPECT_NEAR(p.x, 4 * x / 2, 1e-12);  // the view is 4 wide, 3 high, centred on the axis
  EXPECT_NEAR(p.y, 3 * y / 2, 1e-12);
  const barcast::PixelFootprint fp = barcast::pixel_footprint(view, x, y, p, {0, 0, 1});
  EXPECT_NEAR(fp.dpdx.x, pixel, 1e-12);
  EXPECT_NEAR(fp.dpdx.y, 0, 1e-12);
  EXPECT_NEAR(fp.dpdx.z, 0, 1e-12);
  EXPECT_NEAR(fp.dpdy.x, 0, 1e-12);
  EXPECT_NEAR(fp.dpdy.y, -pixel, 1e-12);  // the next row is below
  EXPECT_NEAR(fp.dpdy.z, 0, 1e-12);

  // Tilted by a about x: the vertical offset stretches by 1/cos(a) and stays on the plane; the
  // horizontal one, along the tilt axis, does not change. Same about y for the horizontal one.
  for (const double deg : {30.0, 60.0, 80.0, 89.0}) {
    const double a = deg * kPi / 180;
    const glm::dvec3 nx(0, std::sin(a), std::cos(a)), ny(std::sin(a), 0, std::cos(a));
    const barcast::PixelFootprint tx = barcast::pixel_footprint(view, x, y, p, nx);
    EXPECT_NEAR(glm::length(tx.dpdy), pixel / std::cos(a), 1e-9 * pixel / std::cos(a)) << deg;
    EXPECT_NEAR(glm::dot(tx.dpdy, nx), 0, 1e-12) << deg;
    EXPECT_NEAR(glm::length(tx.dpdx), pixel, 1e-12) << deg;
    const barcast::PixelFootprint ty = barcast::pixel_footprint(view, x, y, p, ny);
    EXPECT_NEAR(glm::length(ty.dpdx), pixel / std::cos(a), 1e-9 * pixel / std::cos(a)) << deg;
    EXPECT_NEAR(glm::length(ty.dpdy), pixel, 1e-12) << deg;
  }
  // Near grazing the stretch is capped at max_stretch pixels.
  const glm::dvec3 graze(0, std::cos(1e-7), 1e-7);
  const barcast::PixelFootprint g = barcast::pixel_footprint(view, x, y, p, graze, 50);
  EXPECT_NEAR(glm::length(g.dpdy), 50 * pixel, 1e-9);
}

TEST(PixelFootprint, PerspectivePlaneMeetsTheNeighbouringRays) {
  // On a plane the footprint is exact: p + dpdx and p + dpdy are where the rays through the next
  // pixel to the right and the next one down meet the plane, at every view angle of the grazing
  // view that test_texture_filter uses (up to 88 degrees; max_stretch does not bind there).
  const barcast::texcheck::PlaneSetup ps;
  const std::string file = (std::filesystem::temp_directory_path() / "barcast_test_footprint_checker.exr").string();
  barcast::texcheck::Checker{16, 4}.write(file);  // the scene needs a file; this test reads none of it
  const barcast::Scene s = barcast::parse_scene(barcast::texcheck::plane_scene(ps, file, "nearest"), "test");
  const barcast::View view(s.camera, s.width, s.height);
  auto hit = [&](double x, double y) {
    const glm::dvec3 o = view.to_world(x, y, -1), d = view.to_world(x, y, 1) - o;
    return o + (-o.y / d.y) * d;
  };
  for (int j = 0; j < s.height; j += 7)
    for (int i = 0; i < s.width; i += 11) {
      const double x = view.pixel_x(i), y = view.pixel_y(j);
      const glm::dvec3 p = hit(x, y);
      const barcast::PixelFootprint fp = barcast::pixel_footprint(view, x, y, p, {0, 1, 0});
      const glm::dvec3 ex = hit(view.pixel_x(i + 1), y) - p, ey = hit(x, view.pixel_y(j + 1)) - p;
      EXPECT_LT(glm::length(fp.dpdx - ex), 1e-9 * glm::length(ex)) << i << "," << j;
      EXPECT_LT(glm::length(fp.dpdy - ey), 1e-9 * glm::length(ey)) << i << "," << j;
    }
}
