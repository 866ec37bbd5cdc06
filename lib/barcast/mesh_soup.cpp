#include "mesh_soup.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <numeric>
#include <sstream>
#include <unordered_map>

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/IO/polygon_soup_io.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>

#include "atomic_file.h"
#include "error.h"
#include "file_name.h"

namespace barcast {

namespace {

namespace fs = std::filesystem;
namespace PMP = CGAL::Polygon_mesh_processing;
using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Polygon = std::vector<std::size_t>;

/// OBJ is read by CGAL, which says only that it failed; this pass finds the line. It checks what
/// barcast relies on: vertex lines have three numbers, face indices exist (1-based, or negative
/// relative to the last vertex, as the format allows).
void check_obj_lines(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::uint64_t vertices = 0, number = 0;
  while (std::getline(in, line)) {
    ++number;
    std::istringstream s(line);
    std::string tag;
    if (!(s >> tag)) continue;
    const std::string where = path + ": line " + std::to_string(number) + ": ";
    if (tag == "v") {
      double x, y, z;
      if (!(s >> x >> y >> z)) throw Error(where + "a vertex needs three numbers");
      ++vertices;
    } else if (tag == "f") {
      int count = 0;
      for (std::string item; s >> item; ++count) {
        long index = 0;
        try {
          index = std::stol(item.substr(0, item.find('/')));
        } catch (const std::exception&) {
          throw Error(where + "face index \"" + item + "\" is not a number");
        }
        const long resolved = index < 0 ? long(vertices) + index + 1 : index;
        if (resolved < 1 || resolved > long(vertices))
          throw Error(where + "face index " + std::to_string(index) + " refers to no vertex (" +
                      std::to_string(vertices) + " defined so far)");
      }
      if (count < 3) throw Error(where + "a face needs at least three vertices");
    }
  }
}

/// A binary STL's size is fixed by its triangle count; a text STL starts with "solid" and has facets.
void check_stl_size(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char header[84] = {};
  in.read(header, 84);
  const std::uint64_t size = fs::file_size(path);
  if (size < 84) {
    if (std::string(header, std::min<std::size_t>(5, std::size_t(size))) == "solid") return;
    throw Error(path + ": " + std::to_string(size) + " bytes is too short for a binary STL (84-byte header)");
  }
  std::uint32_t count = 0;
  std::memcpy(&count, header + 80, 4);
  if (84 + 50 * std::uint64_t(count) == size) return;
  std::ifstream text(path);
  std::string word;
  text >> word;
  if (word == "solid") return;  // text STL
  throw Error(path + ": binary STL header says " + std::to_string(count) + " triangles (" +
              std::to_string(84 + 50 * std::uint64_t(count)) + " bytes) but the file has " + std::to_string(size) + " bytes");
}

}  // namespace

void count_topology(const TriangleMesh& mesh, MeshReport& report) {
  // Each undirected edge with the number of triangles on it.
  std::unordered_map<std::uint64_t, std::uint32_t> edges;
  edges.reserve(mesh.triangles.size() * 2);
  auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t(std::min(a, b)) << 32) | std::max(a, b); };
  for (const auto& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) ++edges[key(t[k], t[(k + 1) % 3])];
  report.border_edges = report.non_manifold_edges = report.holes = 0;
  // Holes: connected components of the border edges (a union-find over their vertices).
  std::unordered_map<std::uint32_t, std::uint32_t> parent;
  auto find = [&](std::uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (const auto& [e, n] : edges) {
    if (n > 2) ++report.non_manifold_edges;
    if (n != 1) continue;
    ++report.border_edges;
    const std::uint32_t a = std::uint32_t(e >> 32), b = std::uint32_t(e);
    if (!parent.count(a)) parent[a] = a;
    if (!parent.count(b)) parent[b] = b;
    parent[find(a)] = find(b);
  }
  for (const auto& [v, p] : parent)
    if (find(v) == v) ++report.holes;
}

TriangleMesh read_mesh(const std::string& path, MeshReport* out) {
  MeshReport report;
  report.format = lower_extension(path);
  if (!report.format.empty()) report.format.erase(0, 1);  // "obj", without the dot
  if (report.format != "obj" && report.format != "ply" && report.format != "stl" && report.format != "off")
    throw Error(path + ": unknown mesh format \"" + report.format + "\" (expected .obj, .ply, .stl or .off)");
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path + ": no such file");
  if (!fs::is_regular_file(path, ec)) throw Error(path + ": not a regular file");
  if (!std::ifstream(path)) throw Error(path + ": cannot open");
  if (fs::file_size(path, ec) == 0) throw Error(path + ": empty file");
  if (report.format == "obj") check_obj_lines(path);
  if (report.format == "stl") check_stl_size(path);

  std::vector<Point> points;
  std::vector<Polygon> polygons;
  bool ok = false;
  try {
    ok = CGAL::IO::read_polygon_soup(path, points, polygons);
  } catch (const std::exception& e) {
    throw Error(path + ": cannot read as " + report.format + ": " + e.what());
  }
  if (!ok) throw Error(path + ": not a valid " + report.format + " file (CGAL's reader stopped)");
  report.input_points = points.size();
  report.input_polygons = polygons.size();
  if (polygons.empty()) throw Error(path + ": no polygons");
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!std::isfinite(points[i].x()) || !std::isfinite(points[i].y()) || !std::isfinite(points[i].z()))
      throw Error(path + ": vertex " + std::to_string(i) + " has a non-finite coordinate");
  for (std::size_t i = 0; i < polygons.size(); ++i) {
    if (polygons[i].size() < 3) throw Error(path + ": polygon " + std::to_string(i) + " has fewer than 3 vertices");
    for (std::size_t v : polygons[i])
      if (v >= points.size())
        throw Error(path + ": polygon " + std::to_string(i) + " refers to vertex " + std::to_string(v) + " of " +
                    std::to_string(points.size()));
  }

  report.merged_points = PMP::merge_duplicate_points_in_polygon_soup(points, polygons);
  const std::size_t points_before = points.size(), polygons_before = polygons.size();
  PMP::repair_polygon_soup(points, polygons);
  report.removed_points = points_before - points.size();
  report.removed_polygons = polygons_before - polygons.size();
  if (polygons.empty()) throw Error(path + ": no polygon is left after removing degenerate ones");
  report.oriented = PMP::orient_polygon_soup(points, polygons);  // duplicates non-manifold points when it must

  TriangleMesh mesh;
  mesh.points.reserve(points.size());
  for (const Point& p : points) mesh.points.emplace_back(p.x(), p.y(), p.z());
  if (mesh.points.size() >= (std::size_t(1) << 32)) throw Error(path + ": more than 2^32 points");
  mesh.triangles.reserve(polygons.size());
  for (const Polygon& poly : polygons) {
    if (poly.size() > 3) ++report.split_polygons;
    for (std::size_t k = 1; k + 1 < poly.size(); ++k)
      mesh.triangles.push_back({std::uint32_t(poly[0]), std::uint32_t(poly[k]), std::uint32_t(poly[k + 1])});
  }
  count_topology(mesh, report);
  if (out) *out = report;
  return mesh;
}

bool self_intersects(const TriangleMesh& mesh) {
  std::vector<Point> points;
  points.reserve(mesh.points.size());
  for (const glm::dvec3& p : mesh.points) points.emplace_back(p.x, p.y, p.z);
  std::vector<std::array<std::size_t, 3>> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) triangles.push_back({t[0], t[1], t[2]});
  if (!PMP::is_polygon_soup_a_polygon_mesh(triangles)) return true;
  CGAL::Surface_mesh<Point> surface;
  PMP::polygon_soup_to_polygon_mesh(points, triangles, surface);
  return PMP::does_self_intersect<CGAL::Parallel_if_available_tag>(surface);
}

void write_obj(const TriangleMesh& mesh, const std::string& path) {
  write_atomically(path, [&](const fs::path& tmp) {
    std::ofstream out(tmp);
    out.precision(17);
    for (const glm::dvec3& p : mesh.points) out << "v " << p.x << ' ' << p.y << ' ' << p.z << '\n';
    for (const auto& t : mesh.triangles) out << "f " << t[0] + 1 << ' ' << t[1] + 1 << ' ' << t[2] + 1 << '\n';
    out.close();
    if (!out) throw Error(path + ": cannot write file");
  });
}

}  // namespace barcast
