// Hypertexture volumes: an expression sampled into a sparse fog grid (expression_density.h), and
// fog objects made from formulas in scene files.
#include <gtest/gtest.h>

#include <cmath>

#include <nlohmann/json.hpp>
#include <tbb/global_control.h>

#include "barcast/expr_eval.h"
#include "barcast/expr_parse.h"
#include "barcast/expression_density.h"
#include "barcast/scene_json.h"
#include "error_of.h"

using barcast::testing::error_of;

namespace {

barcast::expr::Tape formula(const std::string& f) { return barcast::expr::parse(f, {}, "test"); }

}  // namespace

TEST(expression_density, voxels_hold_the_positive_values_at_their_centres_and_nothing_else) {
  const auto f = formula("0.5 - sqrt(x^2 + y^2 + z^2) + 0.1 * noise(5*x, 5*y, 5*z)");
  barcast::DensitySampling s;
  s.lo = glm::dvec3(-1), s.hi = glm::dvec3(1), s.voxels = 40;
  const auto grid = barcast::sample_density(f, s, "cloud");
  EXPECT_EQ(grid->getGridClass(), openvdb::GRID_FOG_VOLUME);
  EXPECT_EQ(grid->background(), 0.0f);
  // Brute force over every voxel centre of the box.
  std::vector<double> scratch;
  std::uint64_t positive = 0;
  double worst = 0;
  auto acc = grid->getConstAccessor();
  for (int i = 0; i < 40; ++i)
    for (int j = 0; j < 40; ++j)
      for (int k = 0; k < 40; ++k) {
        const openvdb::Vec3d p = grid->indexToWorld(openvdb::Coord(i, j, k));
        const double v = barcast::expr::eval(f, p.x(), p.y(), p.z(), scratch);
        const bool on = acc.isValueOn(openvdb::Coord(i, j, k));
        EXPECT_EQ(on, v > 0) << i << " " << j << " " << k;
        if (v > 0) ++positive, worst = std::max(worst, std::abs(double(acc.getValue(openvdb::Coord(i, j, k))) - v));
      }
  EXPECT_EQ(grid->activeVoxelCount(), positive);
  EXPECT_LT(worst, 1e-7);  // float storage
  EXPECT_NEAR(grid->voxelSize()[0], 0.05, 1e-12);
  // The centre of voxel (0,0,0) is half a voxel inside the box's corner.
  const openvdb::Vec3d c = grid->indexToWorld(openvdb::Coord(0, 0, 0));
  EXPECT_NEAR(c.x(), -0.975, 1e-12);
  // Empty space has no leaves: far fewer than the box's 125 blocks.
  EXPECT_LT(grid->tree().leafCount(), 80u);
}

TEST(expression_density, the_grid_does_not_depend_on_the_thread_count) {
  const auto f = formula("0.6 - sqrt(x^2 + (2*y)^2 + z^2) + 0.4 * fbm(3*x, 3*y, 3*z, 4)");
  barcast::DensitySampling s;
  s.voxels = 64;
  openvdb::FloatGrid::Ptr one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = barcast::sample_density(f, s, "a");
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = barcast::sample_density(f, s, "a");
  }
  ASSERT_EQ(one->activeVoxelCount(), two->activeVoxelCount());
  ASSERT_GT(one->activeVoxelCount(), 1000u);
  auto b = two->getConstAccessor();
  for (auto it = one->cbeginValueOn(); it; ++it) ASSERT_EQ(*it, b.getValue(it.getCoord()));
}

TEST(expression_density, fog_objects_from_formulas_in_scene_files) {
  const nlohmann::json scene = {
      {"objects",
       {{{"type", "fog"},
         {"voxels", 32},
         {"bounds", {{-1, -1, -1}, {1, 1, 1}}},
         {"expression", {{"formula", "0.5 - sqrt(x^2 + y^2 + z^2)"}}}}}}};
  const barcast::Scene s = barcast::parse_scene(scene, "s.json");
  ASSERT_EQ(s.volumes.size(), 1u);
  // A ball of radius 0.5 in voxels of 2/32: (4/3) pi 8^3 = 2145 voxel centres inside.
  EXPECT_NEAR(double(s.volumes[0].density->grid().activeVoxelCount()), 2145.0, 0.03 * 2145);
  nlohmann::json both = scene;
  both["objects"][0]["file"] = "x.vdb";
  EXPECT_EQ(error_of([&] { barcast::parse_scene(both, "s.json"); }),
            "s.json: (root).objects[0]: give either \"file\" (a .vdb) or \"expression\" (a density formula)");
  nlohmann::json bad_bounds = scene;
  bad_bounds["objects"][0]["bounds"] = {{1, -1, -1}, {-1, 1, 1}};
  EXPECT_EQ(error_of([&] { barcast::parse_scene(bad_bounds, "s.json"); }),
            "s.json: (root).objects[0].bounds: expected each min below its max");
  nlohmann::json bad_formula = scene;
  bad_formula["objects"][0]["expression"]["formula"] = "0.5 - sqrt(x^2 + y^2 +)";
  EXPECT_NE(error_of([&] { barcast::parse_scene(bad_formula, "s.json"); })
                .find("s.json: (root).objects[0].expression.formula: column "),
            std::string::npos);
}
