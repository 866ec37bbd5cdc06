// Height grids (a terrain object-array from an image): the min/max pyramid's bounds contain F over
// random boxes, bar and ray bounds contain the point values, renders match a brute-force march of
// the bilinear heights (written out here from the documented convention, not with HeightGrid), flat
// land is decided above the cell level, images of every kind read as documented, and bad input is
// reported with the file and JSON path.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <unistd.h>

#include <glm/geometric.hpp>
#include <glm/gtc/matrix_transform.hpp>
#include <nlohmann/json.hpp>
#include <OpenImageIO/imageio.h>

#include "barcast/height_grid.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "barcast/work_scene.h"
#include "error_of.h"

namespace barcast {
namespace {

namespace fs = std::filesystem;

/// F of a height grid from its samples and placement, as docs/scene-format.md defines it: sample
/// (i, j) at x = (i / (W - 1) - 0.5) size_x, z = (j / (H - 1) - 0.5) size_z, heights stored as
/// floats, bilinear between samples, clamped beyond the footprint.
struct ReferenceTerrain {
  std::vector<float> values;
  int w, h;
  HeightGrid::Placement p;
  double floor;

  double sample(int i, int j) const { return double(float(p.base + p.scale * double(values[size_t(j) * w + i]))); }
  double height(double x, double z) const {
    const double u = std::clamp((x / p.size_x + 0.5) * (w - 1), 0.0, w - 1.0);
    const double v = std::clamp((z / p.size_z + 0.5) * (h - 1), 0.0, h - 1.0);
    const int i = std::min(int(std::floor(u)), w - 2), j = std::min(int(std::floor(v)), h - 2);
    const double a = u - i, b = v - j;
    return (1 - a) * (1 - b) * sample(i, j) + a * (1 - b) * sample(i + 1, j) + (1 - a) * b * sample(i, j + 1) +
           a * b * sample(i + 1, j + 1);
  }
  double f(const glm::dvec3& q) const {
    const double ax = p.size_x / 2, az = p.size_z / 2;
    return std::min({height(q.x, q.z) - q.y, q.y - floor, q.x + ax, ax - q.x, q.z + az, az - q.z});
  }
  /// The exact range of h over a rectangle: a bilinear patch is linear along each axis, so its
  /// extremes are at the rectangle's corners, its crossings with grid lines and the samples inside.
  std::pair<double, double> height_range(double x0, double x1, double z0, double z1) const {
    std::vector<double> xs = {x0, x1}, zs = {z0, z1};
    for (int i = 0; i < w; ++i) {
      const double x = (double(i) / (w - 1) - 0.5) * p.size_x;
      if (x > x0 && x < x1) xs.push_back(x);
    }
    for (int j = 0; j < h; ++j) {
      const double z = (double(j) / (h - 1) - 0.5) * p.size_z;
      if (z > z0 && z < z1) zs.push_back(z);
    }
    double lo = INFINITY, hi = -INFINITY;
    for (double x : xs)
      for (double z : zs) lo = std::min(lo, height(x, z)), hi = std::max(hi, height(x, z));
    return {lo, hi};
  }
};

ReferenceTerrain noise_terrain(int w, int h, unsigned seed) {
  ReferenceTerrain t{std::vector<float>(size_t(w) * h), w, h, {}, 0};
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  for (float& v : t.values) v = u(rng);
  t.p.size_x = 3, t.p.size_z = 2, t.p.base = -0.3, t.p.scale = 0.9, t.p.floor = -0.6;
  t.floor = -0.6;
  return t;
}

/// Smooth hills: sums of sines over the samples.
ReferenceTerrain hills(int n) {
  ReferenceTerrain t{std::vector<float>(size_t(n) * n), n, n, {}, -0.2};
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const double x = double(i) / (n - 1), z = double(j) / (n - 1);
      t.values[size_t(j) * n + i] = float(0.5 + 0.3 * std::sin(7 * x + 1) * std::cos(5 * z) + 0.15 * std::sin(17 * x * z + 3 * z));
    }
  t.p.size_x = 2, t.p.size_z = 2, t.p.base = 0, t.p.scale = 0.5, t.p.floor = -0.2;
  return t;
}

std::shared_ptr<const HeightGrid> grid_of(const ReferenceTerrain& t) {
  return std::make_shared<const HeightGrid>(t.values, t.w, t.h, t.p, "test terrain");
}

TEST(HeightGrid, PyramidRangesContainFOverRandomBoxes) {
  const ReferenceTerrain t = noise_terrain(61, 45, 5);
  const HeightGrid g(t.values, t.w, t.h, t.p, "noise");
  ASSERT_EQ(g.levels(), 7);  // 60 x 44 cells: 30x22, 15x11, 8x6, 4x3, 2x2, 1x1 above
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> cx(-2, 2), cy(-0.9, 0.8), cz(-1.4, 1.4), e(-4, 0.3);
  int straddling = 0, negative = 0, positive = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    glm::dvec3 c(cx(rng), cy(rng), cz(rng)), r;
    for (int k = 0; k < 3; ++k) r[k] = std::pow(10.0, e(rng));
    if (trial % 5 == 0) r.y *= 1e-3;  // thin slabs, as rays' segments are
    const glm::dvec3 lo = c - r, hi = c + r;
    double flo = INFINITY, fhi = -INFINITY;
    auto visit = [&](const glm::dvec3& q) {
      // The bounds must hold the object's own point values (what the renderer evaluates), which
      // agree with the reference up to rounding.
      const double f = g.value(q);
      flo = std::min(flo, f), fhi = std::max(fhi, f);
      ASSERT_NEAR(f, t.f(q), 1e-12 * (1 + std::fabs(f)));
    };
    constexpr int kDense = 7;
    for (int a = 0; a < kDense; ++a)
      for (int b = 0; b < kDense; ++b)
        for (int d = 0; d < kDense; ++d)  // clamped: lo + (hi - lo) * 1 can round past hi
          visit(glm::clamp(lo + (hi - lo) * glm::dvec3(a, b, d) / double(kDense - 1), lo, hi));
    // Every sample inside the box's footprint, at the box's lowest and highest y.
    for (int j = 0; j < t.h; ++j)
      for (int i = 0; i < t.w; ++i) {
        const double x = (double(i) / (t.w - 1) - 0.5) * t.p.size_x, z = (double(j) / (t.h - 1) - 0.5) * t.p.size_z;
        if (x < lo.x || x > hi.x || z < lo.z || z > hi.z) continue;
        visit({x, lo.y, z}), visit({x, hi.y, z});
      }
    const Interval full = g.range(lo, hi, false);
    ASSERT_LE(full.lo, flo) << trial;
    ASSERT_GE(full.hi, fhi) << trial;
    const Interval sign = g.range(lo, hi, true);
    // Sign-only answers may stop widening early, but never claim a sign the samples contradict.
    if (fhi >= 0) ASSERT_FALSE(sign.negative()) << trial;
    if (flo < 0) ASSERT_FALSE(sign.nonnegative()) << trial;
    straddling += flo < 0 && fhi >= 0, negative += fhi < 0, positive += flo >= 0;
  }
  EXPECT_GT(straddling, 400);  // the boxes do test the surface
  EXPECT_GT(negative, 400);
  EXPECT_GT(positive, 100);
}

TEST(HeightGrid, HeightRangesAreTheExactRangeOfTheInterpolant) {
  const ReferenceTerrain t = noise_terrain(37, 53, 9);
  const HeightGrid g(t.values, t.w, t.h, t.p, "noise");
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> cx(-1.6, 1.6), cz(-1.1, 1.1), e(-3, 0);
  for (int trial = 0; trial < 3000; ++trial) {
    const double x = cx(rng), z = cz(rng), rx = std::pow(10.0, e(rng)), rz = std::pow(10.0, e(rng));
    const double x0 = std::clamp(x - rx, -1.5, 1.5), x1 = std::clamp(x + rx, -1.5, 1.5);
    const double z0 = std::clamp(z - rz, -1.0, 1.0), z1 = std::clamp(z + rz, -1.0, 1.0);
    const auto [lo, hi] = t.height_range(x0, x1, z0, z1);
    const Interval r = g.heights(x0, x1, z0, z1);
    ASSERT_LE(r.lo, lo) << trial;
    ASSERT_GE(r.hi, hi) << trial;
    // Value-mode ranges are tight: only rounding separates them from the exact range.
    ASSERT_NEAR(r.lo, lo, 1e-9) << trial;
    ASSERT_NEAR(r.hi, hi, 1e-9) << trial;
  }
}

TEST(HeightGrid, GradientIsTheInterpolantsDerivative) {
  const ReferenceTerrain t = hills(33);
  const HeightGrid g(t.values, t.w, t.h, t.p, "hills");
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-0.95, 0.95);
  for (int trial = 0; trial < 500; ++trial) {
    const double x = u(rng), z = u(rng);
    const glm::dvec3 p(x, t.height(x, z) - 0.01, z);  // just under the terrain: its term is the least
    glm::dvec3 grad;
    g.value(p, &grad);
    const double d = 1e-7;
    const glm::dvec3 fd((t.f(p + glm::dvec3(d, 0, 0)) - t.f(p - glm::dvec3(d, 0, 0))) / (2 * d),
                        (t.f(p + glm::dvec3(0, d, 0)) - t.f(p - glm::dvec3(0, d, 0))) / (2 * d),
                        (t.f(p + glm::dvec3(0, 0, d)) - t.f(p - glm::dvec3(0, 0, d))) / (2 * d));
    EXPECT_NEAR(grad.x, fd.x, 1e-5 * (1 + std::fabs(fd.x))) << x << " " << z;
    EXPECT_EQ(grad.y, -1.0);
    EXPECT_NEAR(grad.z, fd.z, 1e-5 * (1 + std::fabs(fd.z))) << x << " " << z;
  }
}

Scene terrain_scene(std::shared_ptr<const HeightGrid> g, bool perspective, const glm::dmat4& placement, int size = 96) {
  Scene s;
  s.width = s.height = size;
  s.tolerance = 1e-4;
  Camera& c = s.camera;
  if (perspective) {
    c.type = Camera::Type::Perspective, c.fov_y = 45, c.near = 0.5, c.far = 8;
    c.position = {2.0, 1.6, 2.4}, c.look_at = {0, 0.1, 0};
  } else {  // from above, -z up the screen
    c.type = Camera::Type::Orthographic, c.height = 2.4, c.near = 0.1, c.far = 6;
    c.position = {0, 3, 0}, c.look_at = {0, 0, 0}, c.up = {0, 0, -1};
  }
  Node terrain;
  terrain.kind = NodeKind::HeightGrid, terrain.height_grid = std::move(g), terrain.to_parent = placement;
  terrain.id = 1, terrain.material = 0;
  s.materials = {Material{"default"}};
  s.root.children = {terrain};
  return s;
}

/// The world ray of pixel (i, j), from the eye (perspective) or the camera plane (orthographic), so
/// the distance along it is the Z the renderer writes.
void world_ray(const Scene& s, const View& v, int i, int j, glm::dvec3& o, glm::dvec3& d) {
  v.pixel_ray(i, j, o, d);
  o = v.perspective() ? s.camera.position : o - d * s.camera.near;
}

/// The first crossing of each pixel ray with the reference F: a march of 1/40-cell steps through
/// the solid's bounding box, then bisection. +inf where the march finds no point inside.
std::vector<double> reference_depths(const Scene& s, const ReferenceTerrain& t, const glm::dmat4& placement) {
  View v(s.camera, s.width, s.height);
  const glm::dmat4 to_local = glm::inverse(placement);
  double top = -INFINITY;
  for (int j = 0; j < t.h; ++j)
    for (int i = 0; i < t.w; ++i) top = std::max(top, t.sample(i, j));
  const glm::dvec3 blo(-t.p.size_x / 2, t.floor, -t.p.size_z / 2), bhi(t.p.size_x / 2, top, t.p.size_z / 2);
  const double step = std::min(t.p.size_x / (t.w - 1), t.p.size_z / (t.h - 1)) / 40;
  std::vector<double> out;
  for (int j = 0; j < s.height; ++j)
    for (int i = 0; i < s.width; ++i) {
      glm::dvec3 o, d;
      world_ray(s, v, i, j, o, d);
      // The ray in local coordinates, parameterized by world distance.
      const glm::dvec3 lo = glm::dvec3(to_local * glm::dvec4(o, 1)), ld = glm::dvec3(to_local * glm::dvec4(d, 0));
      double t0 = 0, t1 = s.camera.far * 2;
      for (int k = 0; k < 3; ++k) {
        if (ld[k] == 0) {
          if (lo[k] < blo[k] || lo[k] > bhi[k]) t1 = -1;
          continue;
        }
        double a = (blo[k] - lo[k]) / ld[k], b = (bhi[k] - lo[k]) / ld[k];
        if (a > b) std::swap(a, b);
        t0 = std::max(t0, a - 1e-9), t1 = std::min(t1, b + 1e-9);
      }
      double hit = INFINITY;
      auto f = [&](double tt) { return t.f(lo + tt * ld); };
      for (double a = t0; a < t1; a += step) {
        const double b = std::min(a + step, t1);
        if (f(b) < 0) continue;
        double l = a, r = b;
        if (f(l) >= 0) {
          hit = l;
          break;
        }
        for (int it = 0; it < 80; ++it) {
          const double m = 0.5 * (l + r);
          (f(m) >= 0 ? r : l) = m;
        }
        hit = r;
        break;
      }
      out.push_back(hit);
    }
  return out;
}

void expect_reference_depths(const char* name, const ReferenceTerrain& t, bool perspective, const glm::dmat4& placement) {
  const Scene s = terrain_scene(grid_of(t), perspective, placement);
  RenderOptions opt;
  opt.threads = 2;
  opt.double_depth = true;
  const FrameBuffer fb = render(s, opt);
  const std::vector<double> ref = reference_depths(s, t, placement);
  View v(s.camera, s.width, s.height);
  const glm::dmat4 to_local = glm::inverse(placement);
  size_t hits = 0, missed = 0, unverified = 0, nearer = 0;
  double max_error = 0;
  for (int j = 0; j < s.height; ++j)
    for (int i = 0; i < s.width; ++i) {
      const size_t k = size_t(j) * s.width + i;
      const double z = fb.depth[k];
      hits += std::isfinite(ref[k]);
      if (std::isfinite(ref[k]) && !std::isfinite(z)) {
        ++missed;
        continue;
      }
      if (!std::isfinite(z)) continue;
      // A hit the march has not found or found farther: the march stepped over a thin feature, or the
      // renderer is wrong; the reference F at the hit (world) point decides which.
      if (!std::isfinite(ref[k]) || z < ref[k] - s.tolerance) {
        ++nearer;
        glm::dvec3 o, d;
        world_ray(s, v, i, j, o, d);
        const glm::dvec3 p = glm::dvec3(to_local * glm::dvec4(o + z * d, 1));
        const glm::dvec3 q = glm::dvec3(to_local * glm::dvec4(o + (z + s.tolerance) * d, 1));
        unverified += !(t.f(p) >= 0 || t.f(q) >= 0);
        continue;
      }
      max_error = std::max(max_error, std::fabs(z - ref[k]));
    }
  std::printf("%s: %zu hits, %zu missed, %zu nearer than the march (%zu not inside), max |Z - Zref| %.3g (tolerance %g)\n",
              name, hits, missed, nearer, unverified, max_error, s.tolerance);
  EXPECT_GT(hits, size_t(s.width * s.height / 4));
  EXPECT_EQ(missed, 0u);
  EXPECT_EQ(unverified, 0u) << nearer << " hits nearer than the march's";
  EXPECT_LE(nearer, hits / 200);
  EXPECT_LE(max_error, s.tolerance);
}

TEST(HeightGridRender, OrthographicFromAboveMatchesTheMarch) { expect_reference_depths("orthographic", hills(33), false, glm::dmat4(1.0)); }

TEST(HeightGridRender, PerspectiveMatchesTheMarch) { expect_reference_depths("perspective", hills(33), true, glm::dmat4(1.0)); }

TEST(HeightGridRender, TransformedPerspectiveMatchesTheMarch) {
  const glm::dmat4 place = glm::translate(glm::dmat4(1.0), {0.1, -0.05, 0.15}) *
                           glm::rotate(glm::dmat4(1.0), glm::radians(25.0), {0, 1, 0}) *
                           glm::scale(glm::dmat4(1.0), {0.9, 1.4, 0.8});
  expect_reference_depths("transformed", hills(33), true, place);
}

TEST(HeightGridRender, NormalsAreTheInterpolantsInWorldSpace) {
  const ReferenceTerrain t = hills(33);
  const glm::dmat4 place = glm::rotate(glm::dmat4(1.0), glm::radians(30.0), {0, 1, 0}) * glm::scale(glm::dmat4(1.0), {1, 2, 1});
  const Scene s = terrain_scene(grid_of(t), true, place, 48);
  RenderOptions opt;
  opt.threads = 2;
  const FrameBuffer fb = render(s, opt);
  const glm::dmat4 to_local = glm::inverse(place);
  int checked = 0;
  for (size_t k = 0; k < fb.nx.size(); ++k) {
    if (!std::isfinite(fb.z[k])) continue;
    const glm::dvec3 p(fb.px[k], fb.py[k], fb.pz[k]);
    // Central differences of the reference F composed with the placement: the world gradient.
    const double d = 1e-5;
    glm::dvec3 g;
    for (int a = 0; a < 3; ++a) {
      glm::dvec3 e(0);
      e[a] = d;
      g[a] = (t.f(glm::dvec3(to_local * glm::dvec4(p + e, 1))) - t.f(glm::dvec3(to_local * glm::dvec4(p - e, 1)))) / (2 * d);
    }
    if (glm::length(g) == 0) continue;
    const glm::dvec3 n = -glm::normalize(g), got(fb.nx[k], fb.ny[k], fb.nz[k]);
    // Away from creases (cell edges, the walls' rims) the two agree closely.
    if (glm::dot(n, got) > 0.9) {
      EXPECT_GT(glm::dot(n, got), 0.999) << k;
      ++checked;
    }
  }
  EXPECT_GT(checked, 48 * 48 / 4);
}

/// Flat land with one bump in a corner: 129 x 129 samples.
ReferenceTerrain mostly_flat() {
  const int n = 129;
  ReferenceTerrain t{std::vector<float>(size_t(n) * n, 0.0f), n, n, {}, -0.1};
  for (int j = 0; j < 24; ++j)
    for (int i = 0; i < 24; ++i) t.values[size_t(j) * n + i] = float(std::exp(-((i - 12) * (i - 12) + (j - 12) * (j - 12)) / 30.0));
  t.p.size_x = 4, t.p.size_z = 4, t.p.scale = 0.5, t.p.floor = -0.1;
  return t;
}

RenderStats culling_stats(const ReferenceTerrain& t) {
  Scene s = terrain_scene(grid_of(t), true, glm::dmat4(1.0), 256);
  s.camera.position = {0.3, 2.5, 4.5};
  s.camera.look_at = {0, 0, 0};
  s.tolerance = 1e-3;
  RenderOptions opt;
  opt.threads = 2;
  RenderStats st;
  render(s, opt, &st);
  return st;
}

TEST(HeightGridRender, FlatLandIsDecidedAboveTheCellLevel) {
  const RenderStats flat = culling_stats(mostly_flat());
  ASSERT_GT(flat.height_bar_tests, 1000u);
  ASSERT_GT(flat.hit_pixels, 256u * 256 / 4);
  const double flat_share = double(flat.height_bar_tests_above_cells) / double(flat.height_bar_tests);
  EXPECT_GT(flat_share, 0.8);
  // The same footprint and relief with rough ground: the share measures the pyramid's work, it is
  // not a constant.
  ReferenceTerrain rough = noise_terrain(129, 129, 3);
  rough.p = mostly_flat().p, rough.floor = mostly_flat().floor;
  const RenderStats r = culling_stats(rough);
  const double rough_share = double(r.height_bar_tests_above_cells) / double(r.height_bar_tests);
  std::printf("height bar tests decided above the cell level: flat %.3f of %llu, rough %.3f of %llu\n", flat_share,
              (unsigned long long)flat.height_bar_tests, rough_share, (unsigned long long)r.height_bar_tests);
  EXPECT_LT(rough_share, flat_share - 0.1);
}

TEST(HeightGridBounds, BarAndRayBoundsContainPointValues) {
  const ReferenceTerrain t = hills(33);
  const glm::dmat4 place = glm::rotate(glm::dmat4(1.0), glm::radians(-35.0), {0, 1, 0});
  const Scene s = terrain_scene(grid_of(t), true, place);
  View view(s.camera, s.width, s.height);
  WorkScene ws(s.root, view);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1, 1), unit(0, 1);
  TapeRanges r;
  PixelProgram pp;
  const glm::dmat4 to_local = glm::inverse(place);
  int straddling = 0;
  for (int trial = 0; trial < 1500; ++trial) {
    Box3 box;
    for (int k = 0; k < 3; ++k) {
      const double a = u(rng), w = std::pow(10.0, -3 * unit(rng));
      box.lo[k] = std::max(-1.0, a - w), box.hi[k] = std::min(1.0, a + w);
    }
    ws.bound(ws.tape(), box, r);
    const Interval b = r.slot.back();
    ASSERT_GE(r.height_finest, 0);
    double lo = INFINITY, hi = -INFINITY;
    for (int k = 0; k < 64; ++k) {
      const glm::dvec3 m(box.lo[0] + unit(rng) * (box.hi[0] - box.lo[0]), box.lo[1] + unit(rng) * (box.hi[1] - box.lo[1]),
                         box.lo[2] + unit(rng) * (box.hi[2] - box.lo[2]));
      const double f = t.f(glm::dvec3(to_local * glm::dvec4(view.to_world(m.x, m.y, m.z), 1)));
      lo = std::min(lo, f), hi = std::max(hi, f);
      ASSERT_TRUE(hi < 0 || !b.negative()) << trial;
      ASSERT_TRUE(lo >= 0 || !b.nonnegative()) << trial;
    }
    straddling += lo < 0 && hi >= 0;
    // The ray through the box's centre column: span bounds contain the program's values.
    const double x = 0.5 * (box.lo[0] + box.hi[0]), y = 0.5 * (box.lo[1] + box.hi[1]);
    ws.restrict_to_ray(ws.tape(), x, y, pp);
    const Interval span = pp.bound(box.lo[2], box.hi[2]);
    for (int k = 0; k < 32; ++k) {
      const double z = box.lo[2] + unit(rng) * (box.hi[2] - box.lo[2]);
      const double v = pp.value(z);
      ASSERT_TRUE(v < 0 || !span.negative()) << trial;
      ASSERT_TRUE(v >= 0 || !span.nonnegative()) << trial;
      const double f = t.f(glm::dvec3(to_local * glm::dvec4(view.to_world(x, y, z), 1)));
      ASSERT_NEAR(v, f, 1e-9);
    }
  }
  EXPECT_GT(straddling, 50);
}

// ---- images and scene files

class HeightGridFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("barcast_test_height_grid_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  /// Writes an image of `channels` channels in `type` from float pixels.
  std::string image(const std::string& name, int w, int h, int channels, OIIO::TypeDesc type, const std::vector<float>& px) {
    const std::string p = path(name);
    auto out = OIIO::ImageOutput::create(p);
    EXPECT_TRUE(out);
    OIIO::ImageSpec spec(w, h, channels, type);
    EXPECT_TRUE(out->open(p, spec));
    EXPECT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
    out->close();
    return p;
  }
  std::string scene(const nlohmann::json& object) {
    const std::string p = path("scene.json");
    std::ofstream(p) << nlohmann::json{{"objects", {object}}}.dump();
    return p;
  }
  fs::path dir_;
};

TEST_F(HeightGridFiles, ImagesOfEveryDepthReadAsDocumented) {
  const int w = 5, h = 3;
  std::vector<float> px(size_t(w) * h);
  for (size_t k = 0; k < px.size(); ++k) px[k] = float(k) / float(px.size());  // row j, column i: (j * w + i) / 15
  HeightGrid::Placement p;
  p.base = 1, p.scale = 2;
  for (auto [name, type, step] : {std::tuple{"a.png", OIIO::TypeDesc::UINT8, 1.0 / 255}, {"b.png", OIIO::TypeDesc::UINT16, 1.0 / 65535},
                                  {"c.tif", OIIO::TypeDesc::FLOAT, 1e-6}}) {
    auto g = HeightGrid::read(image(name, w, h, 1, type, px), p);
    ASSERT_EQ(g->width(), w);
    ASSERT_EQ(g->rows(), h);
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i)  // sample (i, j) is column i of image row j, normalized to [0, 1]
        EXPECT_NEAR(g->sample(i, j), 1 + 2 * px[size_t(j) * w + i], 2 * step) << name << " " << i << " " << j;
  }
  // RGB: the luminance; grey + alpha: the first channel.
  std::vector<float> rgb, ya;
  for (float v : px) rgb.insert(rgb.end(), {v, 0.5f, 1 - v}), ya.insert(ya.end(), {v, 0.25f});
  auto g = HeightGrid::read(image("rgb.tif", w, h, 3, OIIO::TypeDesc::FLOAT, rgb), p);
  EXPECT_NEAR(g->sample(3, 2), 1 + 2 * (0.2126 * px[13] + 0.7152 * 0.5 + 0.0722 * (1 - px[13])), 1e-6);
  g = HeightGrid::read(image("ya.tif", w, h, 2, OIIO::TypeDesc::FLOAT, ya), p);
  EXPECT_NEAR(g->sample(3, 2), 1 + 2 * px[13], 1e-6);
  // The default floor: 5% of the relief below the lowest sample.
  EXPECT_NEAR(g->floor(), 1 - 0.05 * 2 * px[14], 1e-6);
}

TEST_F(HeightGridFiles, SceneObjectsTakeTheirPlacement) {
  const std::vector<float> px = {0, 0.5f, 1, 0.25f};
  image("t.tif", 2, 2, 1, OIIO::TypeDesc::FLOAT, px);
  const Scene s = load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}, {"size", {4, 2}}, {"height", 3},
                                    {"base", -1}, {"floor", -2}, {"transform", {{"translate", {0, 5, 0}}}}}));
  ASSERT_EQ(s.root.children.size(), 1u);
  const Node& n = s.root.children[0];
  ASSERT_EQ(n.kind, NodeKind::HeightGrid);
  EXPECT_EQ(n.height_grid->floor(), -2);
  EXPECT_EQ(n.height_grid->sample(1, 1), -1 + 3 * 0.25);
  EXPECT_EQ(n.height_grid->height(2, -1), -1 + 3 * 0.5);  // sample (1, 0): x = +size_x/2, z = -size_z/2
  EXPECT_EQ(n.to_parent[3][1], 5);
}

TEST_F(HeightGridFiles, BadInputNamesTheFileAndPath) {
  using testing::error_of;
  const std::string sj = path("scene.json");
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "nope.png"}, {"size", {1, 1}}})); }),
            sj + ": (root).objects[0].file: " + path("nope.png") + ": no such file");
  std::ofstream(path("text.png")) << "not an image\n";
  const std::string e = error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "text.png"}, {"size", {1, 1}}})); });
  EXPECT_EQ(e.rfind(sj + ": (root).objects[0].file: " + path("text.png") + ": cannot read as an image (", 0), 0u) << e;
  image("t.tif", 2, 2, 1, OIIO::TypeDesc::FLOAT, {0, 1, 0, 1});
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}, {"size", {1}}})); }),
            sj + ": (root).objects[0].size: expected [size_x, size_z]: the footprint along x and z");
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}, {"size", {1, -2}}})); }),
            sj + ": (root).objects[0].size[1]: expected a positive number");
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}})); }),
            sj + ": (root).objects[0]: missing field \"size\"");
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}, {"size", {1, 1}}, {"height", "tall"}})); }),
            sj + ": (root).objects[0].height: expected a number");
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "t.tif"}, {"size", {1, 1}}, {"scale", 2}})); })
                .rfind(sj + ": (root).objects[0].scale: unknown field (expected one of: ", 0),
            0u);
  image("row.tif", 4, 1, 1, OIIO::TypeDesc::FLOAT, {0, 1, 0, 1});
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "row.tif"}, {"size", {1, 1}}})); }),
            sj + ": (root).objects[0].file: " + path("row.tif") + ": a height grid needs at least 2x2 samples, this one has 4x1");
  image("nan.tif", 2, 2, 1, OIIO::TypeDesc::FLOAT, {0, NAN, 0, 1});
  EXPECT_EQ(error_of([&] { load_scene(scene({{"type", "height_grid"}, {"file", "nan.tif"}, {"size", {1, 1}}})); }),
            sj + ": (root).objects[0].file: " + path("nan.tif") + ": sample (1, 0) is not a finite number");
}

TEST(HeightGridScene, ShippedTerrainSceneRenders) {
  Scene s = load_scene(std::string(BARCAST_SOURCE_DATA_DIR) + "/scenes/terrain.json");
  ASSERT_EQ(s.root.children.at(0).kind, NodeKind::HeightGrid);
  EXPECT_EQ(s.root.children[0].height_grid->width(), 256);
  s.width = 128, s.height = 96;
  RenderOptions opt;
  opt.threads = 2;
  RenderStats st;
  render(s, opt, &st);
  EXPECT_GT(st.hit_pixels, st.pixels / 4);
  EXPECT_GT(st.height_bar_tests, 0u);
}

}  // namespace
}  // namespace barcast
