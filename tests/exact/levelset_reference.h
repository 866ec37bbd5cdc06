// Reference first hits of rays on OpenVDB level sets, on the trilinear interpolant.
//
// The surface is the iso-contour of exactly the function tools::BoxSampler evaluates: at an index
// position p, the cell floor(p) and the trilinear interpolation of the 8 voxel values at its
// corners (active or inactive voxels, tiles and the background all count). Along a ray that
// function is, inside one cell, a cubic in the ray parameter; the reference builds its coefficients
// in double, splits it into monotonic pieces at the roots of its derivative and bisects the first
// piece that crosses the iso-value down to adjacent doubles. It is exact up to the double rounding
// of the world-to-index transform and of the cubic's coefficients (about 1e-15 relative), which is
// far below the float precision of the voxel values themselves.
//
// Level sets are negative inside: a ray hits where the interpolant goes from > iso to <= iso.
// Only grids with an affine (linear) transform are supported; others throw std::invalid_argument.
#pragma once

#include <openvdb/openvdb.h>

#include <glm/vec3.hpp>

#include <cstddef>
#include <limits>
#include <vector>

namespace barcast::reference {

/// A world-space ray origin + t * direction. With a unit direction t is the world distance.
struct Ray {
  glm::dvec3 origin;
  glm::dvec3 direction;
};

inline constexpr double kNoHit = std::numeric_limits<double>::infinity();

/// A grid prepared for many first-crossing queries: the index bounding box of every node that can
/// hold a non-background value, padded by 2 voxels, and a dense lower bound of the interpolant per
/// block of cells (8^3 cells, leaf-aligned; coarser when the box spans more than 2^21 such blocks)
/// so empty space is skipped block by block.
/// Construction is O(number of leaf voxels + tiles). The grid must outlive this object and must not
/// change while it is used; every const member is thread-safe (each call uses its own accessor).
class LevelSetReference {
 public:
  explicit LevelSetReference(const openvdb::FloatGrid& grid);

  /// The smallest t in [t_min, t_max] where the trilinear interpolant crosses from > isovalue to
  /// <= isovalue, or kNoHit. If the interpolant is already <= isovalue at t_min (the ray starts
  /// inside), returns t_min. The result t satisfies f(t) <= iso (up to the rounding noted above)
  /// and f > iso on [t_min, t).
  double first_crossing(const Ray& ray, double isovalue, double t_min = 0,
                        double t_max = kNoHit) const;

  /// The trilinear interpolant at a world point (what BoxSampler gives, evaluated in double).
  double value_at(const glm::dvec3& world) const;

  /// World-space gradient of the trilinear interpolant at a world point (cell floor(p), as
  /// BoxSampler; one-sided on cell faces).
  glm::dvec3 gradient_at(const glm::dvec3& world) const;

  const openvdb::FloatGrid& grid() const { return grid_; }
  /// Continuous index-space box outside which the interpolant is the background everywhere.
  const openvdb::BBoxd& index_bounds() const { return bounds_; }
  /// Cells per block edge of the empty-space skipping (8 unless the grid is huge).
  int block_size() const { return block_; }

 private:
  struct Walk;
  float block_lower_bound(const openvdb::Coord& block) const;

  const openvdb::FloatGrid& grid_;
  openvdb::math::MapBase::ConstPtr map_;
  double background_;
  bool empty_;
  openvdb::BBoxd bounds_;            // padded, continuous index coordinates
  openvdb::Coord cell_min_, cell_max_;  // cells (lower corners) inside bounds_
  int block_, block_shift_;
  openvdb::Coord block_min_, block_dims_;
  std::vector<float> block_bound_;   // min of the 8 corners over every cell of the block
};

/// One-shot versions. Each call prepares the grid (O(voxels)), so for many rays use
/// LevelSetReference or first_crossings.
double first_crossing(const openvdb::FloatGrid& grid, const Ray& ray, double isovalue,
                      double t_min = 0, double t_max = kNoHit);
glm::dvec3 gradient_at(const openvdb::FloatGrid& grid, const glm::dvec3& world);

/// first_crossing for every ray (t_min = 0, t_max = inf), in parallel with tbb::parallel_for.
/// Deterministic: each result depends on its ray only.
std::vector<double> first_crossings(const openvdb::FloatGrid& grid, const std::vector<Ray>& rays,
                                    double isovalue);

/// Depth errors of a method against the reference, per ray (kNoHit = no hit).
struct DepthErrors {
  std::size_t compared = 0;  // rays where both hit
  std::size_t missed = 0;    // reference hits, method does not
  std::size_t extra = 0;     // method hits, reference does not
  double mean = 0;           // of |method - reference| / unit over the compared rays
  double p99 = 0;            // 99th percentile (nearest rank) of the same
  double max = 0;
};

/// `unit` scales the errors (pass the voxel size to report them in voxels). A NaN in either vector
/// counts as no hit. Throws std::invalid_argument if the sizes differ or unit <= 0.
DepthErrors depth_errors(const std::vector<double>& method, const std::vector<double>& reference,
                         double unit);

}  // namespace barcast::reference
