// The level-set reference (tests/exact/levelset_reference.h) against analytic answers and against
// OpenVDB's own BoxSampler: first crossings of rays with the trilinear interpolant of a grid.
#include <gtest/gtest.h>

#include <openvdb/math/Transform.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <glm/geometric.hpp>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "levelset_reference.h"

namespace ref = barcast::reference;
using glm::dvec3;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

struct VdbInit : ::testing::Environment {
  void SetUp() override { openvdb::initialize(); }
};
const auto* const kInit = ::testing::AddGlobalTestEnvironment(new VdbInit);

/// OpenVDB's BoxSampler code (getValues + trilinearInterpolation) run in double at a world point,
/// so a check at t +- 1e-9 is not swamped by the float rounding of the float version.
double box_sample_double(const openvdb::FloatGrid& grid, const dvec3& w) {
  const openvdb::Vec3d p = grid.worldToIndex(openvdb::Vec3d(w.x, w.y, w.z));
  const openvdb::Coord c(int(std::floor(p[0])), int(std::floor(p[1])), int(std::floor(p[2])));
  double data[2][2][2];
  openvdb::tools::BoxSampler::getValues(data, grid.tree(), c);
  return openvdb::tools::BoxSampler::trilinearInterpolation(data, p - c.asVec3d());
}

/// The float version, as a renderer would call it.
double box_sample_float(const openvdb::FloatGrid& grid, const dvec3& w) {
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(grid);
  return s.wsSample(openvdb::Vec3d(w.x, w.y, w.z));
}

dvec3 at(const ref::Ray& r, double t) { return r.origin + t * r.direction; }

/// t is a true crossing: the interpolant is > iso just before and <= iso just after.
void expect_crossing(const openvdb::FloatGrid& grid, const ref::Ray& r, double t, double iso = 0) {
  ASSERT_TRUE(std::isfinite(t));
  EXPECT_GT(box_sample_double(grid, at(r, t - 1e-9)), iso) << "t = " << t;
  EXPECT_LE(box_sample_double(grid, at(r, t + 1e-9)), iso) << "t = " << t;
  EXPECT_GT(box_sample_float(grid, at(r, t - 1e-6)), iso) << "t = " << t;
  EXPECT_LE(box_sample_float(grid, at(r, t + 1e-6)), iso) << "t = " << t;
}

dvec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  for (;;) {
    const dvec3 v(n(rng), n(rng), n(rng));
    if (glm::length(v) > 1e-3) return glm::normalize(v);
  }
}

/// Any unit vector perpendicular to the unit vector d.
dvec3 perpendicular(const dvec3& d) {
  const dvec3 a = std::abs(d.x) < 0.9 ? dvec3(1, 0, 0) : dvec3(0, 1, 0);
  return glm::normalize(glm::cross(d, a));
}

constexpr double kVoxel = 0.02;
const dvec3 kCentre(0.1, -0.2, 0.3);

openvdb::FloatGrid::Ptr unit_sphere() {
  static const openvdb::FloatGrid::Ptr g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(
      1.0f, openvdb::Vec3f(float(kCentre.x), float(kCentre.y), float(kCentre.z)), float(kVoxel), 3.0f);
  return g;
}

}  // namespace

// ------------------------------------------------------------------------ sphere ---

TEST(LevelSetReference, SphereRaysThroughTheCentreHitTheAnalyticSphere) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  std::mt19937_64 rng(7);
  double worst = 0;
  for (int n = 0; n < 300; ++n) {
    const dvec3 d = random_unit(rng);
    const ref::Ray r{kCentre - 2.5 * d, d};
    const double t = lsr.first_crossing(r, 0.0);
    ASSERT_TRUE(std::isfinite(t)) << n;
    worst = std::max(worst, std::abs(t - 1.5) / kVoxel);
    EXPECT_NEAR(t, 1.5, 0.5 * kVoxel) << n;
    expect_crossing(*grid, r, t);
    if (n < 5) {
      EXPECT_EQ(t, ref::first_crossing(*grid, r, 0.0));  // the one-shot version agrees
    }
  }
  // The trilinear interpolant of a sampled signed distance is much closer than half a voxel.
  EXPECT_LT(worst, 0.05);
}

TEST(LevelSetReference, SphereFromFarAwayAndAlongTheAxes) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  // Far outside the padded bounding box.
  {
    const dvec3 d = glm::normalize(dvec3(-1, 2, -0.5));
    const ref::Ray r{kCentre - 100.0 * d, d};
    const double t = lsr.first_crossing(r, 0.0);
    EXPECT_NEAR(t, 99.0, 0.5 * kVoxel);
    expect_crossing(*grid, r, t);
  }
  // Axis-aligned rays (two direction components zero), through the centre and along a voxel
  // plane (index coordinates integer: the DDA sits on cell boundaries).
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {1.0, -1.0}) {
      dvec3 d(0);
      d[axis] = sign;
      for (const dvec3& off : {dvec3(0), dvec3(0.02, -0.04, 0.06), dvec3(0.013, 0.027, -0.031)}) {
        const ref::Ray r{kCentre + off - 3.0 * d, d};
        const double t = lsr.first_crossing(r, 0.0);
        dvec3 offp = off;
        offp[axis] = 0;
        const double analytic = 3.0 - glm::dot(off, d) - std::sqrt(1.0 - glm::dot(offp, offp));
        EXPECT_NEAR(t, analytic, 0.5 * kVoxel) << axis << " " << sign;
        expect_crossing(*grid, r, t);
      }
    }
}

TEST(LevelSetReference, SphereNonZeroIsovalue) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  std::mt19937_64 rng(11);
  for (double iso : {kVoxel, -1.5 * kVoxel}) {
    for (int n = 0; n < 50; ++n) {
      const dvec3 d = random_unit(rng);
      const ref::Ray r{kCentre - 2.5 * d, d};
      const double t = lsr.first_crossing(r, iso);
      EXPECT_NEAR(t, 1.5 - iso, 0.5 * kVoxel);
      expect_crossing(*grid, r, t, iso);
    }
  }
}

TEST(LevelSetReference, SphereMissesAndGrazingRays) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  std::mt19937_64 rng(3);
  for (int n = 0; n < 100; ++n) {
    const dvec3 d = random_unit(rng);
    const dvec3 side = perpendicular(d);
    // Closest approach well outside, just inside the narrow band, a tenth of a voxel outside: miss.
    for (double b : {1.5, 1.2, 1.0 + 2 * kVoxel, 1.0 + 0.1 * kVoxel}) {
      const ref::Ray r{kCentre + b * side - 3.0 * d, d};
      EXPECT_EQ(lsr.first_crossing(r, 0.0), kInf) << n << " b=" << b;
    }
    // A tenth of a voxel inside: a grazing hit, a true crossing near the analytic one.
    for (double b : {1.0 - 0.1 * kVoxel, 1.0 - 0.5 * kVoxel, 0.99}) {
      const ref::Ray r{kCentre + b * side - 3.0 * d, d};
      const double t = lsr.first_crossing(r, 0.0);
      ASSERT_TRUE(std::isfinite(t)) << n << " b=" << b;
      expect_crossing(*grid, r, t);
      const double analytic = 3.0 - std::sqrt(1.0 - b * b);
      EXPECT_NEAR(t, analytic, 2 * kVoxel) << n << " b=" << b;  // grazing: depth is ill-conditioned
    }
  }
  // Pointing away, and a segment that ends before the surface.
  const dvec3 d(0, 0, 1);
  EXPECT_EQ(lsr.first_crossing({kCentre + 2.0 * d, d}, 0.0), kInf);
  EXPECT_EQ(lsr.first_crossing({kCentre - 3.0 * d, d}, 0.0, 0.0, 1.9), kInf);
  EXPECT_NEAR(lsr.first_crossing({kCentre - 3.0 * d, d}, 0.0, 0.0, 2.1), 2.0, 0.5 * kVoxel);
  EXPECT_EQ(lsr.first_crossing({kCentre - 3.0 * d, d}, 0.0, 2.5, 1.0), kInf);  // empty segment
}

TEST(LevelSetReference, StartingInsideReturnsTMin) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  const dvec3 d = glm::normalize(dvec3(0.3, -0.7, 0.2));
  EXPECT_EQ(lsr.first_crossing({kCentre, d}, 0.0), 0.0);
  EXPECT_EQ(lsr.first_crossing({kCentre, d}, 0.0, 0.4), 0.4);
  // From outside with t_min past the surface: the start is inside.
  EXPECT_EQ(lsr.first_crossing({kCentre - 2.5 * d, d}, 0.0, 2.0), 2.0);
  // Deep inside, where the interior is inactive tiles of -background.
  EXPECT_EQ(lsr.first_crossing({kCentre + 0.1 * d, -d}, 0.0, 0.0, 5.0), 0.0);
  // After the far side: hits nothing more.
  EXPECT_EQ(lsr.first_crossing({kCentre - 2.5 * d, d}, 0.0, 3.6), kInf);
}

TEST(LevelSetReference, AffineTransformWithRotation) {
  // The sphere's tree under a rotated and translated transform of the same voxel size: still a unit
  // sphere (the values are world distances), centred where the transform puts the index centre.
  const auto src = unit_sphere();
  openvdb::FloatGrid::Ptr grid = src->deepCopy();
  openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
  m.preScale(openvdb::Vec3d(kVoxel));
  m.postRotate(openvdb::math::X_AXIS, 0.4);
  m.postRotate(openvdb::math::Z_AXIS, -1.1);
  m.postTranslate(openvdb::Vec3d(5.0, -3.0, 2.0));
  grid->setTransform(openvdb::math::Transform::createLinearTransform(m));
  const openvdb::Vec3d ci = src->worldToIndex(openvdb::Vec3d(kCentre.x, kCentre.y, kCentre.z));
  const openvdb::Vec3d cw = grid->indexToWorld(ci);
  const dvec3 c(cw.x(), cw.y(), cw.z());
  const ref::LevelSetReference lsr(*grid);
  std::mt19937_64 rng(5);
  for (int n = 0; n < 100; ++n) {
    const dvec3 d = random_unit(rng);
    const ref::Ray r{c - 2.5 * d, d};
    const double t = lsr.first_crossing(r, 0.0);
    EXPECT_NEAR(t, 1.5, 0.05 * kVoxel) << n;
    expect_crossing(*grid, r, t);
    // The gradient at the hit is the outward unit normal.
    const dvec3 g = lsr.gradient_at(at(r, t));
    const dvec3 nrm = glm::normalize(at(r, t) - c);
    EXPECT_NEAR(glm::length(g), 1.0, 0.02);
    EXPECT_GT(glm::dot(glm::normalize(g), nrm), 0.999);
  }
}

TEST(LevelSetReference, NonAffineTransformThrows) {
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(1.0f);
  grid->setTransform(openvdb::math::Transform::createFrustumTransform(
      openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(10)), 0.5, 2.0, 0.1));
  grid->tree().setValue(openvdb::Coord(1, 1, 1), -1.0f);
  EXPECT_THROW(ref::LevelSetReference{*grid}, std::invalid_argument);
  EXPECT_THROW(ref::first_crossing(*grid, {dvec3(0), dvec3(1, 0, 0)}, 0.0), std::invalid_argument);
}

TEST(LevelSetReference, GradientMatchesFiniteDifferences) {
  const auto grid = unit_sphere();
  const ref::LevelSetReference lsr(*grid);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0.2, 0.8);  // stay inside one cell
  for (int n = 0; n < 50; ++n) {
    const dvec3 d = random_unit(rng);
    const openvdb::Vec3d pi = grid->worldToIndex(openvdb::Vec3d(kCentre.x + d.x, kCentre.y + d.y, kCentre.z + d.z));
    const openvdb::Vec3d base(std::floor(pi[0]) + u(rng), std::floor(pi[1]) + u(rng), std::floor(pi[2]) + u(rng));
    const openvdb::Vec3d w = grid->indexToWorld(base);
    const dvec3 p(w.x(), w.y(), w.z());
    const dvec3 g = lsr.gradient_at(p);
    EXPECT_EQ(g, ref::gradient_at(*grid, p));
    const double h = 1e-6;
    for (int a = 0; a < 3; ++a) {
      dvec3 e(0);
      e[a] = h;
      const double fd = (lsr.value_at(p + e) - lsr.value_at(p - e)) / (2 * h);
      EXPECT_NEAR(g[a], fd, 1e-6) << n << " " << a;
    }
    EXPECT_NEAR(lsr.value_at(p), box_sample_double(*grid, p), 1e-12);
  }
}

// --------------------------------------------------------------- hand-made grids ---

namespace {

/// Background 1 everywhere except cell (0,0,0), whose trilinear function is close to
/// (1 - 3x - 3y + 6xy) varied in z: along a diagonal ray it dips below 0 and comes back.
openvdb::FloatGrid::Ptr double_crossing_grid() {
  openvdb::FloatGrid::Ptr g = openvdb::FloatGrid::create(1.0f);
  openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(0.5);
  xf->postTranslate(openvdb::Vec3d(0.25, -0.1, 0.3));
  g->setTransform(xf);
  g->setGridClass(openvdb::GRID_LEVEL_SET);
  auto& t = g->tree();
  using openvdb::Coord;
  t.setValue(Coord(0, 0, 0), 1.0f);
  t.setValue(Coord(1, 1, 0), 1.0f);
  t.setValue(Coord(1, 0, 0), -2.0f);
  t.setValue(Coord(0, 1, 0), -2.0f);
  t.setValue(Coord(0, 0, 1), 1.2f);
  t.setValue(Coord(1, 1, 1), 0.8f);
  t.setValue(Coord(1, 0, 1), -1.5f);
  t.setValue(Coord(0, 1, 1), -2.5f);
  return g;
}

}  // namespace

TEST(LevelSetReference, TwoCrossingsInOneCellReturnsTheFirst) {
  const auto grid = double_crossing_grid();
  const ref::LevelSetReference lsr(*grid);
  // Index space: enters cell (0,0,0) through x = 0 at (0, 0.05, 0.3), leaves through x = 1 at
  // (1, 0.95, 0.6); the ray starts two cells before.
  const openvdb::Vec3d ia(0, 0.05, 0.3), ib(1, 0.95, 0.6);
  const openvdb::Vec3d wa = grid->indexToWorld(ia), wb = grid->indexToWorld(ib);
  const dvec3 a(wa.x(), wa.y(), wa.z()), b(wb.x(), wb.y(), wb.z());
  const dvec3 d = glm::normalize(b - a);
  const ref::Ray r{a - 1.0 * d, d};
  const double t_enter = 1.0, t_exit = 1.0 + glm::length(b - a);
  const double t = lsr.first_crossing(r, 0.0);
  ASSERT_TRUE(std::isfinite(t));
  EXPECT_GT(t, t_enter);
  EXPECT_LT(t, t_exit);
  expect_crossing(*grid, r, t);

  // A dense scan of BoxSampler along the cell: the first sample <= 0 comes right after t, and the
  // interpolant goes back above 0 before the cell ends (so there really are two roots).
  constexpr int kSamples = 1000000;
  const double step = (t_exit - t_enter) / kSamples;
  int first_inside = -1, back_outside = -1;
  for (int k = 0; k <= kSamples; ++k) {
    const double tk = t_enter + k * step;
    const double v = box_sample_float(*grid, at(r, tk));
    if (first_inside < 0 && v <= 0) first_inside = k;
    if (first_inside >= 0 && v > 0) {
      back_outside = k;
      break;
    }
  }
  ASSERT_GT(first_inside, 0);
  ASSERT_GT(back_outside, first_inside);
  const double t_scan = t_enter + first_inside * step;
  EXPECT_LE(t, t_scan + 1e-12);
  EXPECT_GT(t, t_scan - step - 1e-12);
  EXPECT_LT(t_scan, t_enter + 0.5 * (t_exit - t_enter));  // the first root, not the second
  // Starting between the two roots: inside. Starting after the second: the far side misses.
  const double t_back = t_enter + back_outside * step;
  EXPECT_EQ(lsr.first_crossing(r, 0.0, 0.5 * (t + t_back)), 0.5 * (t + t_back));
  EXPECT_EQ(lsr.first_crossing(r, 0.0, t_back + 1e-3), kInf);
}

TEST(LevelSetReference, TilesAndInactiveValuesCount) {
  // An inactive tile region of -1 in a background of 1: the interpolant crosses 0 half way between
  // the last background voxel and the first tile voxel.
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(1.0f);
  grid->fill(openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(15)), -1.0f, /*active=*/false);
  ASSERT_EQ(grid->tree().leafCount(), 0u);  // tiles only
  const ref::LevelSetReference lsr(*grid);
  // Index = world (voxel size 1).
  const ref::Ray r{dvec3(-10, 7.3, 7.6), dvec3(1, 0, 0)};
  EXPECT_DOUBLE_EQ(lsr.first_crossing(r, 0.0), 9.5);
  const ref::Ray back{dvec3(30, 7.3, 7.6), dvec3(-1, 0, 0)};
  EXPECT_DOUBLE_EQ(lsr.first_crossing(back, 0.0), 30 - 15.5);
  // Iso -0.5: three quarters of the way.
  EXPECT_DOUBLE_EQ(lsr.first_crossing(r, -0.5), 9.75);
  // Missing the block.
  EXPECT_EQ(lsr.first_crossing({dvec3(-10, 17.5, 7.6), dvec3(1, 0, 0)}, 0.0), kInf);
  // An empty grid: nothing to hit unless the background itself is inside.
  openvdb::FloatGrid::Ptr empty = openvdb::FloatGrid::create(1.0f);
  EXPECT_EQ(ref::first_crossing(*empty, r, 0.0), kInf);
  EXPECT_EQ(ref::first_crossing(*empty, r, 2.0, 3.0), 3.0);
}

TEST(LevelSetReference, HugeSparseGridUsesCoarserBlocks) {
  // Two small blobs 20000 voxels apart: the dense block bounds need blocks coarser than a leaf.
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(1.0f);
  for (int base : {0, 20000})
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j)
        for (int k = 0; k < 4; ++k) grid->tree().setValue(openvdb::Coord(base + i, base + j, base + k), -1.0f);
  // And a tile of -1 in between (leaf-sized, inactive).
  grid->fill(openvdb::CoordBBox(openvdb::Coord(10000), openvdb::Coord(10007)), -1.0f, false);
  const ref::LevelSetReference lsr(*grid);
  EXPECT_GT(lsr.block_size(), 8);
  EXPECT_DOUBLE_EQ(lsr.first_crossing({dvec3(-10, 1.5, 1.5), dvec3(1, 0, 0)}, 0.0), 9.5);
  EXPECT_DOUBLE_EQ(lsr.first_crossing({dvec3(19990, 20001.5, 20002.5), dvec3(1, 0, 0)}, 0.0), 9.5);
  EXPECT_DOUBLE_EQ(lsr.first_crossing({dvec3(20010, 20001.5, 20002.5), dvec3(-1, 0, 0)}, 0.0), 20010 - 20003.5);
  EXPECT_DOUBLE_EQ(lsr.first_crossing({dvec3(10003.5, 10002.5, 20000), dvec3(0, 0, -1)}, 0.0), 20000 - 10007.5);
  // The long diagonal through all three, from outside. It enters each through a corner: in the
  // cell before, only the far corner is -1, so f = 1 - 2 u^3 and the root is at u = 2^(-1/3).
  const dvec3 d = glm::normalize(dvec3(1, 1, 1));
  const double u = std::cbrt(0.5), s3 = std::sqrt(3.0);
  EXPECT_NEAR(lsr.first_crossing({dvec3(-5.0), d}, 0.0), s3 * (4 + u), 1e-9);
  // Past the first blob: the tile, then the second blob.
  EXPECT_NEAR(lsr.first_crossing({dvec3(-5.0), d}, 0.0, 100.0), s3 * (5 + 9999 + u), 1e-6);
  EXPECT_NEAR(lsr.first_crossing({dvec3(-5.0), d}, 0.0, s3 * 10015), s3 * (5 + 19999 + u), 1e-6);
  // Between them, off the diagonal: nothing.
  EXPECT_EQ(lsr.first_crossing({dvec3(-10, 5000.5, 5000.5), dvec3(1, 0, 0)}, 0.0), kInf);
}

TEST(LevelSetReference, RandomGridsAgainstADenseScan) {
  // Random voxel values in [-1, 1] in a 6^3 block (many crossings per ray), background 1: the
  // reference's t is a crossing, and no sample of a dense scan before it is inside.
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> val(-1, 1), pos(-0.5, 6.5);
  for (int g = 0; g < 4; ++g) {
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(1.0f);
    openvdb::math::Transform::Ptr xf = openvdb::math::Transform::createLinearTransform(0.25);
    xf->postTranslate(openvdb::Vec3d(-0.3, 0.7, 0.1));
    grid->setTransform(xf);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j)
        for (int k = 0; k < 6; ++k) grid->tree().setValue(openvdb::Coord(i, j, k), float(val(rng)) + 0.4f);
    const ref::LevelSetReference lsr(*grid);
    std::vector<ref::Ray> rays;
    for (int n = 0; n < 200; ++n) {
      const openvdb::Vec3d pa = grid->indexToWorld(openvdb::Vec3d(-3, pos(rng), pos(rng)));
      const openvdb::Vec3d pb = grid->indexToWorld(openvdb::Vec3d(pos(rng), pos(rng), pos(rng)));
      const dvec3 a(pa.x(), pa.y(), pa.z()), b(pb.x(), pb.y(), pb.z());
      rays.push_back({a, glm::normalize(b - a)});
    }
    const std::vector<double> all = ref::first_crossings(*grid, rays, 0.0);
    int hits = 0;
    for (size_t n = 0; n < rays.size(); ++n) {
      const ref::Ray& r = rays[n];
      const double t = lsr.first_crossing(r, 0.0);
      EXPECT_EQ(all[n], t);  // parallel == serial, bit for bit
      constexpr int kSamples = 20000;
      const double t_end = 6.0;  // well past the block (index length 24)
      const double step = t_end / kSamples;
      double t_scan = kInf;
      for (int k = 0; k <= kSamples; ++k)
        if (box_sample_double(*grid, at(r, k * step)) <= 0) {
          t_scan = k * step;
          break;
        }
      if (!std::isfinite(t)) {
        EXPECT_EQ(t_scan, kInf) << g << " " << n;
        continue;
      }
      ++hits;
      EXPECT_LE(t, t_scan + 1e-12) << g << " " << n;
      EXPECT_GT(box_sample_double(*grid, at(r, t - 1e-9)), 0) << g << " " << n;
      EXPECT_LE(box_sample_double(*grid, at(r, t + 1e-9)), 1e-12) << g << " " << n;
      if (std::isfinite(t_scan) && t < t_scan - step) {
        // The scan stepped over a dip: it must be a real one.
        EXPECT_LE(box_sample_double(*grid, at(r, t + 1e-12)), 1e-9) << g << " " << n;
      }
    }
    EXPECT_GT(hits, 100);
  }
}

// ---------------------------------------------------------------- depth errors ---

TEST(LevelSetReference, DepthErrors) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  {
    const std::vector<double> method{1.0, 2.0, kInf, 3.0, kInf, nan, 4.05};
    const std::vector<double> reference{1.1, 2.0, 5.0, kInf, kInf, 1.0, 4.0};
    const ref::DepthErrors e = ref::depth_errors(method, reference, 0.1);
    EXPECT_EQ(e.compared, 3u);
    EXPECT_EQ(e.missed, 2u);
    EXPECT_EQ(e.extra, 1u);
    EXPECT_NEAR(e.max, 1.0, 1e-12);
    EXPECT_NEAR(e.mean, (1.0 + 0.0 + 0.5) / 3, 1e-12);
    EXPECT_NEAR(e.p99, 1.0, 1e-12);
  }
  {
    // Errors 1..1000 (in units of 0.5): p99 is the 990th smallest.
    std::vector<double> method, reference;
    for (int i = 1000; i >= 1; --i) {
      method.push_back(10.0 + 0.5 * i);
      reference.push_back(10.0);
    }
    const ref::DepthErrors e = ref::depth_errors(method, reference, 0.5);
    EXPECT_EQ(e.compared, 1000u);
    EXPECT_EQ(e.missed + e.extra, 0u);
    EXPECT_DOUBLE_EQ(e.p99, 990.0);
    EXPECT_DOUBLE_EQ(e.max, 1000.0);
    EXPECT_DOUBLE_EQ(e.mean, 500.5);
  }
  {
    const ref::DepthErrors e = ref::depth_errors({kInf}, {kInf}, 1.0);
    EXPECT_EQ(e.compared, 0u);
    EXPECT_EQ(e.mean, 0.0);
  }
  EXPECT_THROW(ref::depth_errors({1.0}, {1.0, 2.0}, 1.0), std::invalid_argument);
  EXPECT_THROW(ref::depth_errors({1.0}, {1.0}, 0.0), std::invalid_argument);
}
