// Meshes to level sets: reading and repairing (CGAL), topology counts, signing by flood fill and by
// winding number, round trips against analytic shapes, the surface-error measure, and readers fed
// truncated and garbage files. Real scanned meshes: $BARCAST_SCANNED_MESHES (set by ctest's
// fetch_scanned_meshes fixture to the pybullet wheel's pybullet_data).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <glm/geometric.hpp>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>

#include "barcast/error.h"
#include "barcast/mesh_soup.h"
#include "barcast/mesh_to_level_set.h"
#include "barcast/winding_number.h"
#include "error_of.h"

namespace fs = std::filesystem;
using barcast::MeshReport;
using barcast::MeshSign;
using barcast::TriangleMesh;

namespace {

using barcast::testing::error_of;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("barcast_mesh_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

/// A unit cube [-1,1]^3 as 12 outward triangles.
TriangleMesh cube(double h = 1.0) {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) m.points.push_back({i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h});
  // Quads by outward normal, counter-clockwise seen from outside.
  const std::uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.push_back({q[0], q[1], q[2]});
    m.triangles.push_back({q[0], q[2], q[3]});
  }
  return m;
}

/// An icosphere of `levels` subdivisions, points on the sphere of radius r.
TriangleMesh icosphere(int levels, double r) {
  const double t = (1 + std::sqrt(5.0)) / 2;
  TriangleMesh m;
  m.points = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
              {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  m.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                 {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                 {3, 8, 9},  {4, 9, 5},  {2, 4, 11},  {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> mid;
    auto middle = [&](std::uint32_t a, std::uint32_t b) {
      auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.points.push_back((m.points[a] + m.points[b]) * 0.5);
      return mid[key] = std::uint32_t(m.points.size() - 1);
    };
    std::vector<std::array<std::uint32_t, 3>> next;
    for (const auto& f : m.triangles) {
      const std::uint32_t a = middle(f[0], f[1]), b = middle(f[1], f[2]), c = middle(f[2], f[0]);
      next.push_back({f[0], a, c}), next.push_back({f[1], b, a}), next.push_back({f[2], c, b}), next.push_back({a, b, c});
    }
    m.triangles = next;
  }
  for (auto& p : m.points) p = glm::normalize(p) * r;
  return m;
}

double box_sdf(const openvdb::Vec3d& p, double h) {
  const openvdb::Vec3d q(std::abs(p.x()) - h, std::abs(p.y()) - h, std::abs(p.z()) - h);
  const openvdb::Vec3d outside(std::max(q.x(), 0.0), std::max(q.y(), 0.0), std::max(q.z(), 0.0));
  return outside.length() + std::min(std::max({q.x(), q.y(), q.z()}), 0.0);
}

/// Largest |phi - exact| over the active voxels within `within` voxels of the surface, in voxels.
template <typename F>
double max_band_error(const openvdb::FloatGrid& grid, F exact, double within = 1e9) {
  double worst = 0;
  const double voxel = grid.voxelSize()[0];
  for (auto it = grid.cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d p = grid.indexToWorld(it.getCoord());
    if (std::abs(exact(p)) <= within * voxel) worst = std::max(worst, std::abs(double(*it) - exact(p)) / voxel);
  }
  return worst;
}

MeshReport closed_report() {
  MeshReport r;
  return r;  // no border, no non-manifold edge, oriented
}

}  // namespace

TEST(mesh_soup, reads_every_format_through_cgal_and_repairs_a_soup) {
  TempDir dir;
  // A triangle soup: every triangle has its own three vertices, as STL stores them.
  const TriangleMesh c = cube();
  TriangleMesh soup;
  for (const auto& t : c.triangles) {
    for (std::uint32_t v : t) soup.points.push_back(c.points[v]);
    const std::uint32_t n = std::uint32_t(soup.points.size());
    soup.triangles.push_back({n - 3, n - 2, n - 1});
  }
  soup.triangles.push_back(soup.triangles[0]);  // a duplicate triangle
  barcast::write_obj(soup, dir.file("soup.obj"));
  MeshReport r;
  const TriangleMesh m = barcast::read_mesh(dir.file("soup.obj"), &r);
  EXPECT_EQ(r.input_points, 36u);
  EXPECT_EQ(r.input_polygons, 13u);
  EXPECT_EQ(m.points.size(), 8u);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_EQ(r.merged_points, 28u);
  EXPECT_EQ(r.removed_polygons, 1u);
  EXPECT_TRUE(r.closed());
  EXPECT_EQ(r.holes, 0u);

  // OFF with quads, PLY and STL (text) of the same cube.
  {
    std::ofstream off(dir.file("cube.off"));
    off << "OFF\n8 6 0\n";
    for (const auto& p : c.points) off << p.x << ' ' << p.y << ' ' << p.z << '\n';
    off << "4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 2 6 7 3\n4 0 4 6 2\n4 1 3 7 5\n";
    std::ofstream ply(dir.file("cube.ply"));
    ply << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
           "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    for (const auto& p : c.points) ply << p.x << ' ' << p.y << ' ' << p.z << '\n';
    for (const auto& t : c.triangles) ply << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
    std::ofstream stl(dir.file("cube.stl"));
    stl << "solid cube\n";
    for (const auto& t : c.triangles) {
      stl << "facet normal 0 0 0\nouter loop\n";
      for (std::uint32_t v : t) stl << "vertex " << c.points[v].x << ' ' << c.points[v].y << ' ' << c.points[v].z << '\n';
      stl << "endloop\nendfacet\n";
    }
    stl << "endsolid cube\n";
  }
  for (const char* name : {"cube.off", "cube.ply", "cube.stl"}) {
    MeshReport rr;
    const TriangleMesh mm = barcast::read_mesh(dir.file(name), &rr);
    EXPECT_EQ(mm.points.size(), 8u) << name;
    EXPECT_EQ(mm.triangles.size(), 12u) << name;
    EXPECT_TRUE(rr.closed()) << name;
  }
  MeshReport off_report;
  barcast::read_mesh(dir.file("cube.off"), &off_report);
  EXPECT_EQ(off_report.split_polygons, 6u);
}

TEST(mesh_soup, counts_holes_and_non_manifold_edges) {
  TriangleMesh open = cube();
  open.triangles.resize(10);  // one face removed: a square hole of 4 border edges
  MeshReport r;
  barcast::count_topology(open, r);
  EXPECT_EQ(r.border_edges, 4u);
  EXPECT_EQ(r.holes, 1u);
  EXPECT_EQ(r.non_manifold_edges, 0u);
  EXPECT_FALSE(r.closed());

  TriangleMesh fin = cube();
  fin.points.push_back({0, 3, 0});
  fin.triangles.push_back({2, 3, 8});  // a fin on the edge 2-3, which now has three triangles
  MeshReport f;
  barcast::count_topology(fin, f);
  EXPECT_EQ(f.non_manifold_edges, 1u);
  EXPECT_EQ(f.border_edges, 2u);
  EXPECT_EQ(f.holes, 1u);
}

TEST(mesh_soup, bad_files_are_errors_naming_the_file_and_line) {
  TempDir dir;
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir.file(name), std::ios::binary) << text;
    return dir.file(name);
  };
  EXPECT_EQ(error_of([&] { barcast::read_mesh(dir.file("none.obj")); }), dir.file("none.obj") + ": no such file");
  const std::string bad_index = write("idx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n");
  EXPECT_EQ(error_of([&] { barcast::read_mesh(bad_index); }),
            bad_index + ": line 4: face index 4 refers to no vertex (3 defined so far)");
  const std::string short_v = write("v.obj", "v 0 0 0\nv 1 0\n");
  EXPECT_EQ(error_of([&] { barcast::read_mesh(short_v); }), short_v + ": line 2: a vertex needs three numbers");
  const std::string nan = write("nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_NE(error_of([&] { barcast::read_mesh(nan); }).find(nan + ": "), std::string::npos);
  const std::string stl = write("short.stl", std::string(80, 'x') + std::string("\x05\0\0\0", 4) + std::string(60, '\0'));
  EXPECT_EQ(error_of([&] { barcast::read_mesh(stl); }),
            stl + ": binary STL header says 5 triangles (334 bytes) but the file has 144 bytes");
  EXPECT_EQ(error_of([&] { barcast::read_mesh(write("x.fbx", "x")); }),
            dir.file("x.fbx") + ": unknown mesh format \"fbx\" (expected .obj, .ply, .stl or .off)");
  EXPECT_EQ(error_of([&] { barcast::read_mesh(write("empty.ply", "")); }), dir.file("empty.ply") + ": empty file");
}

TEST(mesh_soup, truncated_and_garbage_files_never_crash) {
  TempDir dir;
  // Valid files of every format, then every one cut at many lengths and overwritten with noise.
  const TriangleMesh sphere = icosphere(1, 1.0);
  barcast::write_obj(sphere, dir.file("s.obj"));
  std::string obj;
  {
    std::ifstream in(dir.file("s.obj"));
    obj.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::ostringstream off, ply, stl_bin;
  off << "OFF\n" << sphere.points.size() << ' ' << sphere.triangles.size() << " 0\n";
  ply << "ply\nformat binary_little_endian 1.0\nelement vertex " << sphere.points.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nelement face " << sphere.triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& p : sphere.points) {
    off << p.x << ' ' << p.y << ' ' << p.z << '\n';
    const float xyz[3] = {float(p.x), float(p.y), float(p.z)};
    ply.write(reinterpret_cast<const char*>(xyz), 12);
  }
  stl_bin << std::string(80, ' ');
  const std::uint32_t n = std::uint32_t(sphere.triangles.size());
  stl_bin.write(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : sphere.triangles) {
    off << "3 " << t[0] << ' ' << t[1] << ' ' << t[2] << '\n';
    const unsigned char three = 3;
    const std::int32_t idx[3] = {std::int32_t(t[0]), std::int32_t(t[1]), std::int32_t(t[2])};
    ply.write(reinterpret_cast<const char*>(&three), 1);
    ply.write(reinterpret_cast<const char*>(idx), 12);
    float facet[12] = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) facet[3 + 3 * k + c] = float(sphere.points[t[std::size_t(k)]][c]);
    stl_bin.write(reinterpret_cast<const char*>(facet), 48);
    stl_bin.write("\0\0", 2);
  }
  const std::map<std::string, std::string> files = {
      {"obj", obj}, {"off", off.str()}, {"ply", ply.str()}, {"stl", stl_bin.str()}};
  std::mt19937 rng(7);
  int errors = 0, reads = 0;
  for (const auto& [ext, data] : files) {
    // The intact file reads and is closed.
    const std::string good = dir.file("good." + ext);
    std::ofstream(good, std::ios::binary) << data;
    MeshReport r;
    EXPECT_EQ(barcast::read_mesh(good, &r).triangles.size(), sphere.triangles.size()) << ext;
    EXPECT_TRUE(r.closed()) << ext;
    std::vector<std::string> variants;
    for (double f : {0.0, 0.01, 0.1, 0.3, 0.5, 0.77, 0.99}) variants.push_back(data.substr(0, std::size_t(f * double(data.size()))));
    for (int k = 0; k < 4; ++k) {
      std::string noise = data;
      for (std::size_t i = noise.size() / 8; i < noise.size(); i += 1 + rng() % 13) noise[i] = char(rng());
      variants.push_back(noise);
      std::string garbage(1000 + rng() % 3000, '\0');
      for (char& ch : garbage) ch = char(rng());
      variants.push_back(garbage);
    }
    for (std::size_t v = 0; v < variants.size(); ++v) {
      const std::string path = dir.file("bad" + std::to_string(v) + "." + ext);
      std::ofstream(path, std::ios::binary) << variants[v];
      const std::string e = error_of([&] { barcast::read_mesh(path); });
      if (e == "NO ERROR") {
        ++reads;  // a cut or noisy file can still be a valid smaller mesh; it must then be usable
        continue;
      }
      ++errors;
      EXPECT_EQ(e.rfind(path + ": ", 0), 0u) << ext << " variant " << v << ": " << e;
    }
  }
  EXPECT_GT(errors, 30) << "most damaged files must be refused (" << reads << " read)";
}

TEST(winding_number, fast_agrees_with_exact_and_is_one_inside) {
  const TriangleMesh s = icosphere(3, 1.0);
  const barcast::WindingNumber w(s);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2, 2);
  double worst = 0;
  for (int i = 0; i < 2000; ++i) {
    const glm::dvec3 q(u(rng), u(rng), u(rng));
    const double exact = w.exact(q), fast = w(q);
    worst = std::max(worst, std::abs(exact - fast));
    if (std::abs(exact - 0.5) > 0.1) EXPECT_EQ(exact > 0.5, fast > 0.5) << "the sign decision";
    const double r = glm::length(q);
    if (r < 0.9) EXPECT_NEAR(exact, 1.0, 1e-9);
    if (r > 1.1) EXPECT_NEAR(exact, 0.0, 1e-9);
  }
  EXPECT_LT(worst, 0.05) << "dipole approximation error (first order, accuracy 2)";
}

TEST(mesh_to_level_set, cube_round_trip_is_exact_in_the_band_with_both_signs) {
  const TriangleMesh c = cube(1.0);
  for (MeshSign sign : {MeshSign::flood_fill, MeshSign::winding_number}) {
    barcast::MeshToLevelSetOptions o;
    o.voxel_size = 0.05;
    o.sign = sign;
    barcast::MeshConversion conv;
    const auto grid = barcast::mesh_to_level_set(c, closed_report(), o, &conv);
    EXPECT_EQ(grid->getGridClass(), openvdb::GRID_LEVEL_SET);
    EXPECT_EQ(conv.sign, sign);
    EXPECT_GT(conv.active_voxels, 6u * 40 * 40 * 4);
    EXPECT_LT(max_band_error(*grid, [](const openvdb::Vec3d& p) { return box_sdf(p, 1.0); }), 1e-3) << to_string(sign);
    // Inside, far from the band, inactive values are negative; outside positive.
    EXPECT_LT(grid->tree().getValue(openvdb::Coord(0, 0, 0)), 0.f);
    EXPECT_GT(grid->tree().getValue(openvdb::Coord(0, 0, 60)), 0.f);
    const barcast::SurfaceError e = barcast::surface_error(c, *grid, 20000);
    EXPECT_EQ(e.samples, 20000u);
    EXPECT_EQ(e.outside_band, 0u);
    EXPECT_LT(e.max, 1e-3);
  }
}

TEST(mesh_to_level_set, sphere_round_trip_against_the_analytic_sphere) {
  const double r = 1.0;
  const TriangleMesh s = icosphere(5, r);  // facets deviate from the sphere by at most ~1.2e-4
  barcast::MeshToLevelSetOptions o;
  o.dim = 80;  // voxel 0.025
  barcast::MeshConversion conv;
  const auto grid = barcast::mesh_to_level_set(s, closed_report(), o, &conv);
  EXPECT_NEAR(conv.voxel_size, 2.0 / 80, 1e-6);
  // Next to the surface the distances are exact to the mesh, which deviates from the sphere by
  // ~0.005 voxels. Farther out OpenVDB extends the band from neighbours' closest triangles, which
  // on a curved surface need not be the closest: up to ~0.16 voxels too far at 3 voxels.
  auto sphere_sdf = [&](const openvdb::Vec3d& p) { return p.length() - r; };
  EXPECT_LT(max_band_error(*grid, sphere_sdf, 1.0), 0.02);
  EXPECT_LT(max_band_error(*grid, sphere_sdf), 0.25);
  const barcast::SurfaceError e = barcast::surface_error(s, *grid, 20000);
  EXPECT_LT(e.mean, 0.01);
  EXPECT_LT(e.max, 0.05);
}

TEST(mesh_to_level_set, open_mesh_is_signed_by_the_winding_number) {
  TriangleMesh open = cube(1.0);
  open.triangles.resize(10);  // the +x face removed: a flood fill would leak into the box
  MeshReport r;
  barcast::count_topology(open, r);
  ASSERT_FALSE(r.closed());
  barcast::MeshToLevelSetOptions o;
  o.voxel_size = 0.05;
  barcast::MeshConversion conv;
  const auto grid = barcast::mesh_to_level_set(open, r, o, &conv);
  EXPECT_EQ(conv.sign, MeshSign::winding_number);
  // Band voxels near the intact faces, inside the box, are negative; outside, positive.
  EXPECT_LT(grid->tree().getValue(openvdb::Coord(0, 0, 19)), 0.f);   // z = 0.95, below the +z face
  EXPECT_GT(grid->tree().getValue(openvdb::Coord(0, 0, 21)), 0.f);   // z = 1.05
  EXPECT_LT(grid->tree().getValue(openvdb::Coord(-19, 0, 0)), 0.f);
  EXPECT_GT(grid->tree().getValue(openvdb::Coord(-21, 0, 0)), 0.f);
  EXPECT_LT(grid->tree().getValue(openvdb::Coord(0, 0, 0)), 0.f);   // the centre, far from the band
  // Where the faces are intact the distances are the box's.
  double worst = 0;
  for (auto it = grid->cbeginValueOn(); it; ++it) {
    const openvdb::Vec3d p = grid->indexToWorld(it.getCoord());
    if (p.x() > 0.7) continue;  // away from the hole
    worst = std::max(worst, std::abs(double(*it) - box_sdf(p, 1.0)) / 0.05);
  }
  EXPECT_LT(worst, 1e-3);
}

TEST(mesh_to_level_set, renormalizes_only_meshes_that_self_intersect) {
  const TriangleMesh one = cube(1.0);
  EXPECT_FALSE(barcast::self_intersects(one));
  // Two overlapping cubes in one soup: closed and oriented, but their faces cross.
  TriangleMesh two = one;
  for (const auto& p : one.points) two.points.push_back(p + glm::dvec3(0.7, 0.4, 0.3));
  for (const auto& t : one.triangles) two.triangles.push_back({t[0] + 8, t[1] + 8, t[2] + 8});
  EXPECT_TRUE(barcast::self_intersects(two));
  MeshReport r1, r2;
  barcast::count_topology(one, r1);
  barcast::count_topology(two, r2);
  ASSERT_TRUE(r1.closed() && r2.closed());
  barcast::MeshToLevelSetOptions o;
  o.voxel_size = 0.1;
  o.renormalize = barcast::Renormalize::automatic;
  barcast::MeshConversion c1, c2, c3;
  barcast::mesh_to_level_set(one, r1, o, &c1);
  barcast::mesh_to_level_set(two, r2, o, &c2);
  o.renormalize = barcast::Renormalize::on;
  barcast::mesh_to_level_set(one, r1, o, &c3);
  EXPECT_FALSE(c1.renormalized);
  EXPECT_FALSE(c1.self_intersecting);
  EXPECT_TRUE(c2.renormalized);
  EXPECT_TRUE(c2.self_intersecting);
  EXPECT_TRUE(c3.renormalized);
}

TEST(mesh_to_level_set, bad_options_are_errors) {
  const TriangleMesh c = cube();
  barcast::MeshToLevelSetOptions o;
  EXPECT_NE(error_of([&] { barcast::mesh_to_level_set(c, closed_report(), o); }).find("give a voxel size or a dim"),
            std::string::npos);
  o.voxel_size = 1e-6;
  EXPECT_NE(error_of([&] { barcast::mesh_to_level_set(c, closed_report(), o); }).find("at most 65536"), std::string::npos);
  o.voxel_size = 0.1;
  o.half_width = 0.5;
  EXPECT_NE(error_of([&] { barcast::mesh_to_level_set(c, closed_report(), o); }).find("at least 1 voxel"), std::string::npos);
}

TEST(mesh_to_level_set, scanned_meshes_convert_with_sub_voxel_surface_error) {
  const char* dir = std::getenv("BARCAST_SCANNED_MESHES");
  if (!dir || !fs::is_directory(dir)) GTEST_SKIP() << "BARCAST_SCANNED_MESHES not set (the pybullet_data fixture)";
  // The Stanford bunny scan (closed) and a robot link exported from CAD (visual mesh, with holes).
  int converted = 0;
  for (const char* name : {"bunny.obj", "franka_panda/meshes/visual/link1.obj", "differential/diff_ring.stl"}) {
    const std::string path = (fs::path(dir) / name).string();
    if (!fs::exists(path)) continue;
    MeshReport r;
    const TriangleMesh m = barcast::read_mesh(path, &r);
    barcast::MeshToLevelSetOptions o;
    o.dim = 128;
    barcast::MeshConversion conv;
    const auto grid = barcast::mesh_to_level_set(m, r, o, &conv);
    const barcast::SurfaceError e = barcast::surface_error(m, *grid, 20000);
    EXPECT_LT(e.mean, 0.1) << name;
    EXPECT_LT(e.p99, 0.5) << name;
    EXPECT_LT(double(e.outside_band), 0.001 * double(e.samples)) << name;
    ++converted;
  }
  EXPECT_GE(converted, 1);
}
