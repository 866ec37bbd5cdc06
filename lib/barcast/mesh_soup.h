#pragma once
/// Reading triangle meshes (OBJ, PLY, STL, OFF) as polygon soups and repairing them with CGAL, so
/// scanned and exported meshes, which are rarely clean, convert to level sets.
///
/// The soup is read by CGAL's readers, checked (indices in range, finite coordinates), repaired
/// (duplicate points merged, degenerate and duplicate polygons removed, isolated points dropped),
/// consistently oriented where it can be, and fan-triangulated. What the repair found and what is
/// left (holes, non-manifold edges) is reported, because it decides how the mesh can be signed:
/// only a closed, manifold, oriented mesh has an inside that a flood fill finds.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <glm/vec3.hpp>

namespace barcast {

/// An indexed triangle mesh in the file's coordinates.
struct TriangleMesh {
  std::vector<glm::dvec3> points;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// What reading and repairing a mesh found.
struct MeshReport {
  std::string format;                       ///< "obj", "ply", "stl" or "off"
  std::uint64_t input_points = 0, input_polygons = 0;
  std::uint64_t merged_points = 0;          ///< duplicate points merged into one
  std::uint64_t removed_polygons = 0;       ///< degenerate or duplicate polygons removed
  std::uint64_t removed_points = 0;         ///< points no polygon uses, dropped
  std::uint64_t split_polygons = 0;         ///< polygons of more than 3 vertices fan-triangulated
  bool oriented = true;                     ///< CGAL oriented the soup without duplicating non-manifold points
  std::uint64_t border_edges = 0;           ///< edges with one triangle
  std::uint64_t holes = 0;                  ///< closed loops of border edges
  std::uint64_t non_manifold_edges = 0;     ///< edges with more than two triangles
  /// No border and no non-manifold edge, consistently oriented: the inside is well defined.
  bool closed() const { return border_edges == 0 && non_manifold_edges == 0 && oriented; }
};

/// Reads, checks and repairs the mesh at `path` (format by extension, case-insensitive).
/// Throws barcast::Error naming the file and, where known, the line or polygon: missing or
/// unreadable file, unknown extension, a file CGAL cannot parse, a polygon index out of range,
/// non-finite coordinates, no triangle left after repair.
TriangleMesh read_mesh(const std::string& path, MeshReport* report = nullptr);

/// Counts border edges, holes and non-manifold edges of `mesh` into `report`.
void count_topology(const TriangleMesh& mesh, MeshReport& report);

/// Whether two triangles of `mesh` that do not share an edge or vertex intersect (CGAL's
/// does_self_intersect with exact predicates). A soup that is not a valid polygon mesh (as open or
/// non-manifold soups may not be) counts as self-intersecting: nothing can be assumed of it.
bool self_intersects(const TriangleMesh& mesh);

/// Writes `mesh` as OBJ (for tests and tools that make meshes).
void write_obj(const TriangleMesh& mesh, const std::string& path);

}  // namespace barcast
