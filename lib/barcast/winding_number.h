#pragma once
/// The generalized winding number of a triangle mesh (Jacobson et al. 2013), evaluated fast with a
/// hierarchy of dipole approximations (Barill et al. 2018, "Fast winding numbers for soups and
/// clouds", first order).
///
/// w(q) = (1/4pi) * sum of the signed solid angles of the triangles seen from q: 1 inside a closed
/// outward-oriented mesh, 0 outside, and a smooth, robust in-between for meshes with holes, cracks
/// or self-intersections. Thresholding it at 1/2 is what signs the distance field of meshes a flood
/// fill cannot (see mesh_to_level_set.h).
///
/// Far clusters of triangles (distance > accuracy * radius) are replaced by their area-weighted
/// normal as one dipole at their area centroid; near triangles use the exact solid angle
/// (Van Oosterom & Strackee). Errors are far below the 1/2 threshold for the default accuracy 2.
#include <vector>

#include <glm/vec3.hpp>

#include "mesh_soup.h"

namespace barcast {

class WindingNumber {
 public:
  /// Builds the hierarchy (O(n log n)); `mesh` must outlive this object.
  explicit WindingNumber(const TriangleMesh& mesh, double accuracy = 2.0);
  /// w(q), fast; thread-safe.
  double operator()(const glm::dvec3& q) const;
  /// w(q) summed exactly over every triangle (for tests).
  double exact(const glm::dvec3& q) const;

 private:
  struct Node {
    glm::dvec3 centre{0.0};     // area-weighted centroid of the triangles below
    glm::dvec3 normal{0.0};     // sum of area vectors (half cross products), outward for outward triangles
    double radius = 0;          // distance from centre to the farthest vertex below
    int first = 0, count = 0;   // leaves: the triangles order_[first, first + count)
    int left = -1, right = -1;  // inner nodes: the children
  };
  double solid_angle(int triangle, const glm::dvec3& q) const;
  int build(int begin, int end);

  const TriangleMesh& mesh_;
  double accuracy_;
  std::vector<int> order_;
  std::vector<Node> nodes_;
};

}  // namespace barcast
