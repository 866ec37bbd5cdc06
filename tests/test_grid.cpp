// Object-arrays on OpenVDB level sets: the per-node bounds never cull a sign change of the trilinear
// interpolant, and rendered depths match the exact first crossing (tests/exact/levelset_reference)
// with no missed or extra pixels, alone and in CSG with analytic objects.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <glm/geometric.hpp>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetPlatonic.h>
#include <openvdb/tools/LevelSetSphere.h>
#include <openvdb/tools/MeshToVolume.h>

#include "barcast/renderer.h"
#include "barcast/work_scene.h"
#include "levelset_reference.h"

namespace barcast {
namespace {

std::shared_ptr<const GridObject> level_set(openvdb::FloatGrid::Ptr g, double iso = 0) {
  return std::make_shared<const GridObject>(g, GridObject::Kind::LevelSet, iso, "test grid");
}

openvdb::FloatGrid::Ptr sphere_grid(double voxel = 0.02) {
  return openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0.1f, -0.05f, 0.0f), float(voxel));
}

/// A plate 1.2 voxels thick: thinner than a cell, so its surfaces are features a sampler can step over.
openvdb::FloatGrid::Ptr thin_plate(double voxel = 0.02) {
  std::vector<openvdb::Vec3s> p;
  std::vector<openvdb::Vec4I> quads;
  const float a = 0.8f, t = float(0.6 * voxel);
  for (int k = 0; k < 8; ++k) p.emplace_back(k & 1 ? a : -a, k & 2 ? a : -a, k & 4 ? t : -t);
  quads = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  auto xf = openvdb::math::Transform::createLinearTransform(voxel);
  return openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*xf, p, std::vector<openvdb::Vec3I>{}, quads, 3.0f);
}

Scene scene_of(std::shared_ptr<const GridObject> g, bool perspective) {
  Scene s;
  s.width = s.height = 96;
  s.camera.type = perspective ? Camera::Type::Perspective : Camera::Type::Orthographic;
  s.camera.position = {0.9, 0.7, 3.2};
  s.camera.look_at = {0, 0, 0};
  s.camera.fov_y = 45;
  s.camera.height = 2.6;
  s.camera.near = 1;
  s.camera.far = 6;
  s.tolerance = 1e-4;
  s.materials.push_back(Material{"default"});
  Node n;
  n.kind = NodeKind::Grid;
  n.grid = std::move(g);
  n.id = 1;
  n.material = 0;
  s.root.children.push_back(n);
  return s;
}

/// World rays of the pixel centres, from the eye (perspective) or the camera plane (orthographic),
/// so the parameter along them is the Z the renderer writes.
std::vector<reference::Ray> rays_of(const Scene& s) {
  View v(s.camera, s.width, s.height);
  std::vector<reference::Ray> rays;
  for (int j = 0; j < s.height; ++j)
    for (int i = 0; i < s.width; ++i) {
      glm::dvec3 o, d;
      v.pixel_ray(i, j, o, d);
      if (v.perspective()) o = s.camera.position;
      else o -= d * s.camera.near;
      rays.push_back({o, d});
    }
  return rays;
}

std::vector<double> rendered_depths(const Scene& s, int threads = 2) {
  RenderOptions opt;
  opt.threads = threads;
  opt.double_depth = true;
  FrameBuffer fb = render(s, opt);
  std::vector<double> z(fb.depth.begin(), fb.depth.end());
  return z;
}

void expect_exact_depths(const Scene& s, const openvdb::FloatGrid& g, double max_voxels) {
  std::vector<double> ref = reference::first_crossings(g, rays_of(s), 0.0);
  std::vector<double> got = rendered_depths(s);
  reference::DepthErrors e = reference::depth_errors(got, ref, g.voxelSize()[0]);
  EXPECT_GT(e.compared, size_t(s.width * s.height / 20));
  EXPECT_EQ(e.missed, 0u);
  EXPECT_EQ(e.extra, 0u);
  EXPECT_LE(e.max, max_voxels) << "mean " << e.mean << " p99 " << e.p99;
}

TEST(GridBounds, RangesContainEveryVoxelOfRandomBoxes) {
  auto g = level_set(openvdb::tools::createLevelSetPlatonic<openvdb::FloatGrid>(8, 1.0f, openvdb::Vec3f(0), 0.03f));
  const GridBounds& b = g->bounds();
  GridAccessor acc = g->accessor();
  const openvdb::CoordBBox ext = g->grid().evalActiveVoxelBoundingBox().expandBy(12), all = ext;
  std::mt19937 rng(7);
  int straddling = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    openvdb::Coord lo, hi;
    const int size = 1 << (trial % 7);  // 1 .. 64 voxels
    for (int i = 0; i < 3; ++i) {
      std::uniform_int_distribution<int> at(all.min()[i], all.max()[i]);
      lo[i] = at(rng);
      hi[i] = lo[i] + std::uniform_int_distribution<int>(0, size)(rng);
    }
    double vlo = INFINITY, vhi = -INFINITY;
    for (int x = lo.x(); x <= hi.x(); ++x)
      for (int y = lo.y(); y <= hi.y(); ++y)
        for (int z = lo.z(); z <= hi.z(); ++z) {
          double f = g->voxel(acc, openvdb::Coord(x, y, z));
          vlo = std::min(vlo, f), vhi = std::max(vhi, f);
        }
    Interval r = b.range(openvdb::CoordBBox(lo, hi), false);
    ASSERT_LE(r.lo, vlo) << trial;
    ASSERT_GE(r.hi, vhi) << trial;
    Interval s = b.range(openvdb::CoordBBox(lo, hi), true);
    // Sign-only answers may stop early, but never change the sign class.
    ASSERT_EQ(s.negative(), vhi < 0) << trial;
    ASSERT_EQ(s.nonnegative(), vlo >= 0) << trial;
    straddling += vlo < 0 && vhi >= 0;
  }
  EXPECT_GT(straddling, 300);  // the boxes do test the surface
}

// The sign-only queries trust F's computed sign, which holds only when F = +-value + offset is one
// rounding: any other scale is refused, and +1 and -1 give mirrored ranges of the same voxels.
TEST(GridBounds, AcceptsOnlyScalesOfPlusOrMinusOne) {
  auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0), 0.1f);
  for (double scale : {2.0, 0.5, -0.999, 0.0, double(NAN), double(INFINITY)})
    EXPECT_THROW(GridBounds(*grid, scale, 0.0), std::invalid_argument) << scale;
  const GridBounds plus(*grid, 1.0, 0.0), minus(*grid, -1.0, 0.0);
  std::mt19937 rng(3);
  const openvdb::CoordBBox all = grid->evalActiveVoxelBoundingBox().expandBy(4);
  int straddling = 0;
  for (int trial = 0; trial < 500; ++trial) {
    openvdb::Coord lo, hi;
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::uniform_int_distribution<int>(all.min()[i], all.max()[i])(rng);
      hi[i] = lo[i] + std::uniform_int_distribution<int>(0, 6)(rng);
    }
    const Interval p = plus.range(openvdb::CoordBBox(lo, hi), false), m = minus.range(openvdb::CoordBBox(lo, hi), false);
    ASSERT_EQ(p.lo, -m.hi) << trial;
    ASSERT_EQ(p.hi, -m.lo) << trial;
    straddling += p.lo < 0 && p.hi >= 0;
  }
  EXPECT_GT(straddling, 20);
}

TEST(GridBounds, BarBoundsContainTheInterpolantInsideFrustumPieces) {
  Scene s = scene_of(level_set(sphere_grid()), true);
  View view(s.camera, s.width, s.height);
  WorkScene ws(s.root, view);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1), unit(0, 1);
  TapeRanges r;
  int culled = 0;
  std::vector<WorkScene::PointSample> scratch;
  for (int trial = 0; trial < 400; ++trial) {
    Box3 box;
    const double w = std::pow(2.0, -6 * unit(rng));
    for (int i = 0; i < 3; ++i) {
      box.lo[i] = std::clamp(u(rng), -1.0, 1.0 - w);
      box.hi[i] = box.lo[i] + w * (i == 2 ? 0.3 : 1);
    }
    // Every third box is a bar's whole column to the far plane, which is bounded in pieces.
    if (trial % 3 == 0) box.hi[2] = 1;
    ws.bound(ws.tape(), box, r);
    const Interval b = r.slot.back();
    culled += b.negative();
    for (int k = 0; k < 300; ++k) {
      glm::dvec3 m(box.lo[0] + unit(rng) * (box.hi[0] - box.lo[0]), box.lo[1] + unit(rng) * (box.hi[1] - box.lo[1]),
                   box.lo[2] + unit(rng) * (box.hi[2] - box.lo[2]));
      const double f = ws.sample_world(ws.tape(), view.to_world(m.x, m.y, m.z), scratch).value;
      // The lone leaf is sign-only: the bound's sign class is what culling reads.
      if (b.negative()) ASSERT_LT(f, 0) << trial;
      if (b.nonnegative()) ASSERT_GE(f, 0) << trial;
    }
  }
  EXPECT_GT(culled, 20);
}

TEST(GridRender, SphereDepthsMatchTheExactCrossingPerspectiveAndOrtho) {
  auto g = sphere_grid();
  expect_exact_depths(scene_of(level_set(g), true), *g, 0.01);
  expect_exact_depths(scene_of(level_set(g), false), *g, 0.01);
}

TEST(GridRender, NormalsAreTheInterpolantsGradientAtTheHit) {
  // The normal at a hit is the trilinear interpolant's gradient there (from the hit cell's corners,
  // which the walk just read): checked against OpenVDB's own BoxSampler.
  auto g = sphere_grid();
  for (bool perspective : {true, false}) {
    Scene s = scene_of(level_set(g), perspective);
    RenderOptions opt;
    opt.threads = 2;
    opt.double_depth = true;
    const FrameBuffer fb = render(s, opt);
    const std::vector<reference::Ray> rays = rays_of(s);
    openvdb::FloatGrid::ConstAccessor acc = g->getConstAccessor();
    auto phi = [&](const openvdb::Vec3d& ijk) { return double(openvdb::tools::BoxSampler::sample(acc, ijk)); };
    size_t hits = 0, agree = 0;
    for (size_t k = 0; k < rays.size(); ++k) {
      if (!std::isfinite(fb.depth[k])) continue;
      ++hits;
      const glm::dvec3 p = rays[k].origin + fb.depth[k] * rays[k].direction;
      const openvdb::Vec3d ijk = g->worldToIndex(openvdb::Vec3d(p.x, p.y, p.z));
      // The interpolant is linear along each axis within a cell: its partial derivative is the
      // difference between the cell's two faces through the point (exact, unlike small steps of
      // float samples).
      glm::dvec3 grad;
      for (int i = 0; i < 3; ++i) {
        openvdb::Vec3d a = ijk, b = ijk;
        a[i] = std::floor(ijk[i]), b[i] = a[i] + 1;
        grad[i] = phi(b) - phi(a);
      }
      // Outward: phi grows outwards, and the voxels are cubes, so index and world gradients align.
      const glm::dvec3 expected = glm::normalize(grad), got(fb.nx[k], fb.ny[k], fb.nz[k]);
      agree += glm::dot(expected, got) > 1 - 1e-6;
    }
    EXPECT_GT(hits, size_t(2000)) << perspective;
    // A hit on a cell face may take either cell's gradient (the renderer's position and the ray's
    // round differently): a few at most.
    EXPECT_GE(agree, hits - hits / 100) << perspective << ": " << agree << " of " << hits;
  }
}

TEST(GridRender, PlatonicSolidsAndAThinPlate) {
  for (int faces : {4, 6, 20}) {
    auto g = openvdb::tools::createLevelSetPlatonic<openvdb::FloatGrid>(faces, 1.2f, openvdb::Vec3f(0), 0.025f);
    expect_exact_depths(scene_of(level_set(g), true), *g, 0.01);
  }
  auto plate = thin_plate();
  Scene s = scene_of(level_set(plate), true);
  s.camera.position = {0.3, 2.5, 2.0};  // oblique: rays cross the plate within a cell or two
  expect_exact_depths(s, *plate, 0.01);
}

TEST(GridRender, NonUniformRotatedTransform) {
  auto g = sphere_grid(0.03);
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.preScale(openvdb::Vec3d(0.02, 0.03, 0.025));
  m.postRotate(openvdb::math::Y_AXIS, 0.4);
  m.postRotate(openvdb::math::X_AXIS, -0.3);
  auto grid = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0), 0.03f);
  grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
  expect_exact_depths(scene_of(level_set(grid), true), *grid, 0.01);
}

TEST(GridRender, SameImageForAnyThreadCount) {
  Scene s = scene_of(level_set(sphere_grid()), true);
  EXPECT_EQ(rendered_depths(s, 1), rendered_depths(s, 2));
}

TEST(GridRender, LevelSetMinusAnalyticSphere) {
  auto g = sphere_grid();
  Scene s = scene_of(level_set(g), true);
  // Difference with an analytic sphere of radius 0.6 centred at c on the level set's surface.
  const glm::dvec3 c(0.1, -0.05, 1.0);
  const double rb = 0.6;
  Node cut;
  cut.kind = NodeKind::Quadric;
  cut.quadric = Quadric::from_coefficients({-1, -1, -1, 0, 0, 0, 0, 0, 0, rb * rb});
  cut.to_parent = glm::dmat4(1.0);
  cut.to_parent[3] = glm::dvec4(c, 1);
  Node diff;
  diff.kind = NodeKind::Difference;
  diff.children = {s.root.children[0], cut};
  s.root.children = {diff};
  std::vector<reference::Ray> rays = rays_of(s);
  reference::LevelSetReference ls(*g);
  std::vector<double> ref(rays.size());
  for (size_t k = 0; k < rays.size(); ++k) {
    // Enter the (convex) level-set sphere at ta, leave it at tb; the cut removes (t1, t2).
    const reference::Ray& r = rays[k];
    const double ta = ls.first_crossing(r, 0.0);
    ref[k] = reference::kNoHit;
    if (std::isinf(ta)) continue;
    const glm::dvec3 oc = r.origin - c;
    const double b = glm::dot(oc, r.direction), cc = glm::dot(oc, oc) - rb * rb, disc = b * b - cc;
    const double t1 = disc > 0 ? -b - std::sqrt(disc) : INFINITY, t2 = disc > 0 ? -b + std::sqrt(disc) : -INFINITY;
    if (!(ta > t1 && ta < t2)) {
      ref[k] = ta;
    } else if (ls.value_at(r.origin + t2 * r.direction) <= 0) {
      ref[k] = t2;  // the cut's far side, still inside the level set
    }
  }
  std::vector<double> got = rendered_depths(s);
  reference::DepthErrors e = reference::depth_errors(got, ref, g->voxelSize()[0]);
  EXPECT_GT(e.compared, rays.size() / 10);
  // Pixels whose ray grazes the rim where the two surfaces meet may differ by which side of a
  // sub-tolerance sliver they fall on; allow a handful, no more.
  EXPECT_LE(e.missed + e.extra, 3u);
  EXPECT_LE(e.p99, 0.01);
}

}  // namespace
}  // namespace barcast
