// Reading .vdb files: the info read from metadata alone matches the grids written, grids are read
// by name and type, and every bad file or grid is a barcast::Error naming the file and the detail.
// (The suite is named vdb_file so that `ctest -R vdb_file` selects it.)
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>
#include <openvdb/tools/LevelSetSphere.h>

#include "barcast/error.h"
#include "barcast/vdb_file.h"
#include "error_of.h"

namespace fs = std::filesystem;
using openvdb::Coord;
using openvdb::FloatGrid;
using openvdb::Vec3SGrid;

namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();

using barcast::testing::error_of;

std::string text(const Coord& c) {
  std::ostringstream s;
  s << c;
  return s.str();
}

FloatGrid::Ptr sphere(const std::string& name, double voxel = 0.05, double radius = 1.0) {
  auto g = openvdb::tools::createLevelSetSphere<FloatGrid>(float(radius), openvdb::Vec3f(0.1f, -0.2f, 0.3f),
                                                           float(voxel), 3.0f);
  g->setName(name);
  return g;
}

/// Fog volume: a 16^3 block filled as tiles, one voxel beside it, a non-uniform scale and an offset.
FloatGrid::Ptr fog(const std::string& name) {
  auto g = FloatGrid::create(0.0f);
  g->setName(name);
  g->setGridClass(openvdb::GRID_FOG_VOLUME);
  g->fill(openvdb::CoordBBox(Coord(0), Coord(15)), 0.5f, true);
  g->tree().setValueOn(Coord(40, 3, 5), 1.0f);
  auto xf = openvdb::math::Transform::createLinearTransform(1.0);
  xf->postScale(openvdb::Vec3d(0.1, 0.2, 0.3));
  xf->postTranslate(openvdb::Vec3d(1, 2, 3));
  g->setTransform(xf);
  g->insertMeta("creator", openvdb::StringMetadata("barcast test"));
  g->insertMeta("density_scale", openvdb::FloatMetadata(2.5f));
  return g;
}

Vec3SGrid::Ptr velocity(const std::string& name) {
  auto g = Vec3SGrid::create(openvdb::Vec3s(0.0f));
  g->setName(name);
  g->setGridClass(openvdb::GRID_STAGGERED);
  g->fill(openvdb::CoordBBox(Coord(-3), Coord(4)), openvdb::Vec3s(1, 2, 3), true);
  g->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
  return g;
}

class vdb_file : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { openvdb::initialize(); }
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("barcast_test_vdb_file_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  template <typename... G>
  std::string write(const std::string& name, G... grids) {
    std::string p = path(name);
    openvdb::GridPtrVec v{grids...};
    openvdb::MetaMap meta;
    meta.insertMeta("file_note", openvdb::StringMetadata("written by test_vdb_file"));
    openvdb::io::File(p).write(v, meta);
    return p;
  }

  static std::string bytes_of(const std::string& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static void put_bytes(const std::string& p, const std::string& bytes) {
    std::ofstream(p, std::ios::binary | std::ios::trunc) << bytes;
  }

  fs::path dir_;
};

}  // namespace

TEST_F(vdb_file, LevelSetInfo) {
  auto g = sphere("sphere");
  std::string p = write("sphere.vdb", g);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 1u);
  const barcast::VdbGridInfo& i = infos[0];
  EXPECT_EQ(i.name, "sphere");
  EXPECT_EQ(i.grid_class, "level set");
  EXPECT_EQ(i.value_type, "float");
  const double voxel = double(0.05f);  // createLevelSetSphere takes a float
  for (int c = 0; c < 3; ++c) EXPECT_DOUBLE_EQ(i.voxel_size[c], voxel);
  EXPECT_TRUE(i.linear_transform);
  EXPECT_TRUE(i.uniform_voxels);
  EXPECT_EQ(i.transform_type, "UniformScaleMap");
  const openvdb::CoordBBox b = g->evalActiveVoxelBoundingBox();
  ASSERT_TRUE(i.index_bbox && i.world_bbox);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(i.index_bbox->min[c], b.min()[c]);
    EXPECT_EQ(i.index_bbox->max[c], b.max()[c]);
    EXPECT_NEAR(i.world_bbox->min[c], voxel * (b.min()[c] - 0.5), 1e-12);
    EXPECT_NEAR(i.world_bbox->max[c], voxel * (b.max()[c] + 0.5), 1e-12);
  }
  ASSERT_TRUE(i.active_voxel_count);
  EXPECT_EQ(*i.active_voxel_count, g->activeVoxelCount());
  ASSERT_TRUE(i.memory_bytes);
  EXPECT_EQ(*i.memory_bytes, g->memUsage());
  EXPECT_FALSE(i.background);  // metadata only
  EXPECT_EQ(i.metadata.count("name"), 0u);
  EXPECT_EQ(i.metadata.count("file_voxel_count"), 0u);

  FloatGrid::Ptr r = barcast::read_float_grid(p, "sphere");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->activeVoxelCount(), g->activeVoxelCount());
  EXPECT_EQ(r->getGridClass(), openvdb::GRID_LEVEL_SET);
  barcast::VdbGridInfo loaded = barcast::grid_info(*r, /*tree_loaded=*/true);
  EXPECT_EQ(loaded.background, std::optional<std::string>("0.15"));
  EXPECT_EQ(loaded.active_voxel_count, i.active_voxel_count);
  EXPECT_EQ(loaded.index_bbox->min, i.index_bbox->min);
  EXPECT_EQ(loaded.index_bbox->max, i.index_bbox->max);
  EXPECT_TRUE(barcast::read_float_grid(p, ""));  // "" : the first float grid
}

TEST_F(vdb_file, FogVolumeWithTilesNonUniformVoxelsAndMetadata) {
  auto g = fog("density");
  ASSERT_GT(g->tree().activeTileCount(), 0u);
  std::string p = write("fog.vdb", g);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 1u);
  const barcast::VdbGridInfo& i = infos[0];
  EXPECT_EQ(i.grid_class, "fog volume");
  EXPECT_FALSE(i.uniform_voxels);
  EXPECT_TRUE(i.linear_transform);
  EXPECT_NEAR(i.voxel_size.x, 0.1, 1e-12);
  EXPECT_NEAR(i.voxel_size.y, 0.2, 1e-12);
  EXPECT_NEAR(i.voxel_size.z, 0.3, 1e-12);
  ASSERT_TRUE(i.active_voxel_count);
  EXPECT_EQ(*i.active_voxel_count, g->activeVoxelCount());
  EXPECT_EQ(*i.active_voxel_count, 16u * 16 * 16 + 1);
  ASSERT_TRUE(i.index_bbox && i.world_bbox);
  EXPECT_EQ(i.index_bbox->min, glm::ivec3(0, 0, 0));
  EXPECT_EQ(i.index_bbox->max, glm::ivec3(40, 15, 15));
  const glm::dvec3 lo(1 - 0.05, 2 - 0.1, 3 - 0.15), hi(1 + 0.1 * 40.5, 2 + 0.2 * 15.5, 3 + 0.3 * 15.5);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(i.world_bbox->min[c], lo[c], 1e-12);
    EXPECT_NEAR(i.world_bbox->max[c], hi[c], 1e-12);
  }
  EXPECT_EQ(i.metadata.at("creator"), "barcast test");
  EXPECT_EQ(i.metadata.at("density_scale"), "2.5");

  FloatGrid::Ptr r = barcast::read_float_grid(p, "density");
  EXPECT_EQ(r->activeVoxelCount(), g->activeVoxelCount());
  EXPECT_EQ(r->tree().getValue(Coord(7, 7, 7)), 0.5f);
}

TEST_F(vdb_file, Vec3GridAndWrongTypes) {
  auto v = velocity("vel");
  std::string p = write("vel.vdb", v);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 1u);
  EXPECT_EQ(infos[0].value_type, "vec3s");
  EXPECT_EQ(infos[0].grid_class, "staggered");
  EXPECT_EQ(*infos[0].active_voxel_count, v->activeVoxelCount());

  Vec3SGrid::Ptr r = barcast::read_vec3_grid(p, "vel");
  EXPECT_EQ(r->tree().getValue(Coord(0)), openvdb::Vec3s(1, 2, 3));
  EXPECT_TRUE(barcast::read_vec3_grid(p, ""));

  std::string e = error_of([&] { barcast::read_float_grid(p, "vel"); });
  EXPECT_NE(e.find(p), std::string::npos) << e;
  EXPECT_NE(e.find("'vel'"), std::string::npos) << e;
  EXPECT_NE(e.find("holds vec3s values, expected float"), std::string::npos) << e;
  e = error_of([&] { barcast::read_float_grid(p, ""); });
  EXPECT_NE(e.find(p + ": no float grid"), std::string::npos) << e;
  EXPECT_NE(e.find("'vel' (vec3s, staggered)"), std::string::npos) << e;

  std::string ps = write("sphere.vdb", sphere("ls"));
  e = error_of([&] { barcast::read_vec3_grid(ps, "ls"); });
  EXPECT_NE(e.find(ps + ": grid 'ls': holds float values, expected vec3s"), std::string::npos) << e;
}

TEST_F(vdb_file, SeveralGridsInOneFile) {
  std::string p = write("three.vdb", sphere("b_sphere"), fog("a_fog"), velocity("c_vel"));
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 3u);
  EXPECT_EQ(infos[0].name, "a_fog");  // OpenVDB lists grids by name
  EXPECT_EQ(infos[1].name, "b_sphere");
  EXPECT_EQ(infos[2].name, "c_vel");
  EXPECT_EQ(infos[1].grid_class, "level set");
  EXPECT_EQ(infos[0].grid_class, "fog volume");

  EXPECT_EQ(barcast::read_float_grid(p, "b_sphere")->getGridClass(), openvdb::GRID_LEVEL_SET);
  EXPECT_EQ(barcast::read_float_grid(p, "")->getName(), "a_fog");
  EXPECT_EQ(barcast::read_vec3_grid(p, "")->getName(), "c_vel");

  std::string e = error_of([&] { barcast::read_float_grid(p, "nope"); });
  EXPECT_NE(e.find(p + ": no grid named 'nope'"), std::string::npos) << e;
  for (const char* n : {"'a_fog' (float, fog volume)", "'b_sphere' (float, level set)", "'c_vel' (vec3s, staggered)"})
    EXPECT_NE(e.find(n), std::string::npos) << e;
}

TEST_F(vdb_file, RepeatedNamesAreAddressedWithAnIndex) {
  auto v = velocity("d");
  auto f = fog("d");
  std::string p = write("dup.vdb", v, f);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 2u);
  EXPECT_EQ(infos[0].value_type, "vec3s");
  EXPECT_EQ(infos[1].value_type, "float");
  EXPECT_EQ(barcast::read_float_grid(p, "")->activeVoxelCount(), f->activeVoxelCount());
  EXPECT_EQ(barcast::read_float_grid(p, "d[1]")->activeVoxelCount(), f->activeVoxelCount());
  EXPECT_EQ(barcast::read_vec3_grid(p, "d")->activeVoxelCount(), v->activeVoxelCount());
  std::string e = error_of([&] { barcast::read_float_grid(p, "d"); });
  EXPECT_NE(e.find("grid 'd': holds vec3s values"), std::string::npos) << e;
}

TEST_F(vdb_file, EmptyGrid) {
  auto g = FloatGrid::create(0.0f);
  g->setName("nothing");
  std::string p = write("empty.vdb", g);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 1u);
  EXPECT_EQ(infos[0].active_voxel_count, std::optional<std::uint64_t>(0));
  EXPECT_FALSE(infos[0].index_bbox);
  EXPECT_FALSE(infos[0].world_bbox);
  EXPECT_EQ(infos[0].grid_class, "unknown");
  std::string e = error_of([&] { barcast::read_float_grid(p, "nothing"); });
  EXPECT_NE(e.find(p + ": grid 'nothing'"), std::string::npos) << e;
  EXPECT_NE(e.find("empty (no active voxels and no tiles)"), std::string::npos) << e;
  EXPECT_NE(barcast::format_info(p, infos).find("empty"), std::string::npos);
}

TEST_F(vdb_file, NonFiniteVoxelsAreFoundActiveOrNot) {
  auto g = sphere("ls");
  // An inactive voxel in the first leaf and an active one in the last: the smaller coordinate is reported.
  Coord inactive, active;
  {
    auto first = g->tree().cbeginLeaf();
    inactive = first->cbeginValueOff().getCoord();
    for (auto leaf = g->tree().cbeginLeaf(); leaf; ++leaf) active = leaf->cbeginValueOn().getCoord();
  }
  ASSERT_TRUE(inactive < active);
  g->tree().setValueOnly(inactive, kNaN);
  g->tree().setValueOn(active, std::numeric_limits<float>::infinity());
  ASSERT_FALSE(g->tree().isValueOn(inactive));
  std::string p = write("nan.vdb", g);
  EXPECT_EQ(barcast::read_vdb_info(p).size(), 1u);  // info does not look at values
  std::string e = error_of([&] { barcast::read_float_grid(p, "ls"); });
  EXPECT_NE(e.find(p + ": grid 'ls': non-finite value nan at voxel " + text(inactive)), std::string::npos) << e;

  g->tree().setValueOnly(inactive, -0.15f);
  p = write("inf.vdb", g);
  e = error_of([&] { barcast::read_float_grid(p, "ls"); });
  EXPECT_NE(e.find(p + ": grid 'ls': non-finite value inf at voxel " + text(active)), std::string::npos) << e;

  auto v = velocity("vel");
  v->tree().setValueOn(Coord(2, 3, 4), openvdb::Vec3s(1, kNaN, 0));
  p = write("vnan.vdb", v);
  e = error_of([&] { barcast::read_vec3_grid(p, "vel"); });
  EXPECT_NE(e.find(p + ": grid 'vel': non-finite value"), std::string::npos) << e;
  EXPECT_NE(e.find("at voxel [2, 3, 4]"), std::string::npos) << e;
}

TEST_F(vdb_file, NonFiniteTilesAndBackground) {
  auto g = fog("tiles");
  g->tree().addTile(1, Coord(800, 0, 0), kNaN, /*active=*/false);
  std::string p = write("nan_tile.vdb", g);
  std::string e = error_of([&] { barcast::read_float_grid(p, "tiles"); });
  EXPECT_NE(e.find(p + ": grid 'tiles': non-finite value nan in the tile of 8^3 voxels at [800, 0, 0]"), std::string::npos)
      << e;

  auto h = fog("tiles2");
  h->tree().addTile(2, Coord(-1024, 128, 0), kNaN, /*active=*/true);
  p = write("nan_tile2.vdb", h);
  e = error_of([&] { barcast::read_float_grid(p, ""); });
  EXPECT_NE(e.find("grid 'tiles2': non-finite value nan in the tile of 128^3 voxels at [-1024, 128, 0]"), std::string::npos)
      << e;

  auto b = FloatGrid::create(kNaN);
  b->setName("bg");
  b->tree().setValueOn(Coord(1, 2, 3), 1.0f);
  p = write("nan_bg.vdb", b);
  e = error_of([&] { barcast::read_float_grid(p, "bg"); });
  EXPECT_NE(e.find(p + ": grid 'bg': the background value is not finite"), std::string::npos) << e;
}

TEST_F(vdb_file, FrustumTransformsAreReportedNotRead) {
  auto g = fog("frustum");
  g->setTransform(openvdb::math::Transform::createFrustumTransform(
      openvdb::BBoxd(openvdb::Vec3d(0), openvdb::Vec3d(63)), 0.5, 10.0, 1.0));
  std::string p = write("frustum.vdb", g);
  auto infos = barcast::read_vdb_info(p);
  ASSERT_EQ(infos.size(), 1u);
  EXPECT_FALSE(infos[0].linear_transform);
  EXPECT_EQ(infos[0].transform_type, "NonlinearFrustumMap");
  EXPECT_NE(barcast::format_info(p, infos).find("not supported"), std::string::npos);
  std::string e = error_of([&] { barcast::read_float_grid(p, "frustum"); });
  EXPECT_NE(e.find(p + ": grid 'frustum': has a NonlinearFrustumMap (frustum) transform, which is not supported"),
            std::string::npos)
      << e;
}

TEST_F(vdb_file, MissingTextAndDirectoryPaths) {
  std::string missing = path("missing.vdb");
  EXPECT_EQ(error_of([&] { barcast::read_vdb_info(missing); }), missing + ": no such file");
  EXPECT_EQ(error_of([&] { barcast::read_float_grid(missing, "x"); }), missing + ": no such file");

  std::string txt = path("notes.vdb");
  put_bytes(txt, "These are notes, not voxels.\n");
  EXPECT_EQ(error_of([&] { barcast::read_vdb_info(txt); }), txt + ": not a VDB file (no VDB magic number)");
  EXPECT_EQ(error_of([&] { barcast::read_vec3_grid(txt, ""); }), txt + ": not a VDB file (no VDB magic number)");
  std::string tiny = path("tiny.vdb");
  put_bytes(tiny, "hi\n");
  EXPECT_EQ(error_of([&] { barcast::read_vdb_info(tiny); }), tiny + ": not a VDB file (3 bytes)");

  EXPECT_EQ(error_of([&] { barcast::read_vdb_info(dir_.string()); }), dir_.string() + ": is a directory, not a .vdb file");
}

TEST_F(vdb_file, EveryTruncationIsAnError) {
  // Two small grids, so cuts fall in the header, the file metadata, either descriptor and either grid.
  std::string good = write("good.vdb", sphere("ls", 0.1, 0.3), velocity("vel"));
  const std::string bytes = bytes_of(good);
  ASSERT_GT(bytes.size(), 500u);
  ASSERT_EQ(barcast::read_vdb_info(good).size(), 2u);
  std::string cut = path("cut.vdb");
  // Every cut in the first 600 bytes (header, file metadata, first descriptor), then about 800 more.
  const size_t step = std::max<size_t>(1, (bytes.size() - 600) / 800);
  for (size_t n = 0; n < bytes.size(); n += (n < 600 ? 1 : step)) {
    put_bytes(cut, bytes.substr(0, n));
    std::string e = error_of([&] { barcast::read_vdb_info(cut); });
    ASSERT_EQ(e.rfind(cut + ": ", 0), 0u) << n << " bytes: " << e;
    ASSERT_TRUE(e.find("truncated") != std::string::npos || e.find("not a VDB file") != std::string::npos)
        << n << " bytes: " << e;
    e = error_of([&] { barcast::read_float_grid(cut, "ls"); });
    ASSERT_EQ(e.rfind(cut + ": ", 0), 0u) << n << " bytes: " << e;
  }
  put_bytes(cut, bytes.substr(0, bytes.size() - 1));
  std::string e = error_of([&] { barcast::read_vec3_grid(cut, "vel"); });
  EXPECT_NE(e.find(cut + ": truncated VDB file (grid '"), std::string::npos) << e;
  EXPECT_NE(e.find("but the file has " + std::to_string(bytes.size() - 1) + " bytes"), std::string::npos) << e;
}

TEST_F(vdb_file, UnregisteredGridTypeIsAnError) {
  std::string p = write("odd.vdb", sphere("ls", 0.1, 0.3));
  std::string bytes = bytes_of(p);
  size_t at = bytes.find("Tree_float_5_4_3");
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at, 16, "Tree_flaot_5_4_3");
  put_bytes(p, bytes);
  std::string e = error_of([&] { barcast::read_vdb_info(p); });
  EXPECT_EQ(e.rfind(p + ": not a readable VDB file", 0), 0u) << e;
  EXPECT_NE(e.find("Tree_flaot_5_4_3"), std::string::npos) << e;
}

TEST_F(vdb_file, InfoReadsNoVoxels) {
  // A large level set whose voxel data (the back half of the file: leaf buffers follow the
  // topology) is then overwritten: the metadata-only read still gives the written grid's info.
  auto g = sphere("big", 0.01, 1.0);
  ASSERT_GT(g->activeVoxelCount(), 500000u);
  std::string p = write("big.vdb", g);
  const auto before = barcast::read_vdb_info(p);
  std::string bytes = bytes_of(p);
  for (size_t k = bytes.size() / 2; k + 1 < bytes.size(); ++k) bytes[k] = char(0xA5);
  put_bytes(p, bytes);
  const auto after = barcast::read_vdb_info(p);
  ASSERT_EQ(after.size(), 1u);
  EXPECT_EQ(*after[0].active_voxel_count, g->activeVoxelCount());
  EXPECT_EQ(after[0].index_bbox->min, before[0].index_bbox->min);
  EXPECT_EQ(after[0].index_bbox->max, before[0].index_bbox->max);
  EXPECT_EQ(after[0].memory_bytes, before[0].memory_bytes);
  EXPECT_EQ(barcast::info_json(after), barcast::info_json(before));
  // ...while reading the grid itself does meet the overwritten bytes.
  std::string e = error_of([&] { barcast::read_float_grid(p, "big"); });
  EXPECT_EQ(e.rfind(p + ": grid 'big': cannot be read (OpenVDB: ", 0), 0u) << e;
}

TEST_F(vdb_file, JsonAndTable) {
  auto empty = FloatGrid::create(0.0f);
  empty->setName("empty");
  auto s = sphere("sphere");
  std::string p = write("two.vdb", s, empty);
  auto infos = barcast::read_vdb_info(p);
  nlohmann::json j = barcast::info_json(infos);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["name"], "empty");
  EXPECT_TRUE(j[0]["index_bbox"].is_null());
  EXPECT_EQ(j[0]["active_voxel_count"], 0);
  EXPECT_EQ(j[1]["name"], "sphere");
  EXPECT_EQ(j[1]["class"], "level set");
  EXPECT_EQ(j[1]["value_type"], "float");
  EXPECT_EQ(j[1]["active_voxel_count"], s->activeVoxelCount());
  const double voxel = double(0.05f);
  EXPECT_EQ(j[1]["voxel_size"], nlohmann::json::array({voxel, voxel, voxel}));
  EXPECT_EQ(j[1]["index_bbox"]["min"][0], s->evalActiveVoxelBoundingBox().min().x());
  EXPECT_EQ(j[1]["linear_transform"], true);
  EXPECT_FALSE(j[1].contains("background"));
  EXPECT_EQ(j[1]["metadata"]["file_compression"].get<std::string>().empty(), false);

  std::string t = barcast::format_info(p, infos);
  EXPECT_EQ(t.rfind(p + ": 2 grids\n", 0), 0u) << t;
  for (const std::string& part : {std::string("sphere"), std::string("level set"), std::string("float"),
                                  std::to_string(s->activeVoxelCount()), std::string("0.05"), std::string("MiB")})
    EXPECT_NE(t.find(part), std::string::npos) << part << " in\n" << t;
  EXPECT_EQ(t.back(), '\n');
}

TEST_F(vdb_file, FileWithoutGrids) {
  std::string p = path("none.vdb");
  openvdb::io::File(p).write(openvdb::GridPtrVec{});
  auto infos = barcast::read_vdb_info(p);
  EXPECT_TRUE(infos.empty());
  EXPECT_EQ(barcast::format_info(p, infos), p + ": no grids\n");
  std::string e = error_of([&] { barcast::read_float_grid(p, ""); });
  EXPECT_EQ(e, p + ": no float grid (the file has no grids)");
}
