#pragma once
/// The optical path from any point of a fog volume towards a directional light, cached per grid and
/// light, so a primary ray's light samples cost a lookup instead of a march each.
///
/// The cache is a lattice whose columns run exactly along the light: layer q is the plane
/// p_a = -s h q across the light direction's dominant index axis a, and each column (u, v) is a line
/// parallel to the light. The path at a lattice point is integrated exactly, cell by cell, along its
/// own column (nothing is interpolated while paths accumulate, so shadows do not blur with depth as
/// in a layer-by-layer sweep); lookups interpolate the lattice trilinearly.
///
/// Lattice bricks (4 x 4 columns of 8 points) are computed on first lookup and kept: only the part of the volume
/// that rays actually sample near the eye, usually a shell a few voxels deep, is ever computed, so
/// a dense medium of hundreds of voxels across costs neither time nor memory for its hidden inside.
/// Values do not depend on which thread computes them, so images stay deterministic.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>

#include <glm/vec3.hpp>
#include <oneapi/tbb/concurrent_hash_map.h>
#include <openvdb/openvdb.h>

#include "grid_object.h"

namespace barcast {

class ShadowCache {
 public:
  /// One thread's most recently used lattice bricks, one per parity of the brick coordinates.
  struct Accessor {
    static constexpr int kSize = 8;
    uint64_t key[kSize] = {};
    const float* data[kSize] = {};
  };

  /// `to_light`: the direction towards the light in the density grid's index space (any length);
  /// `spacing`: lattice spacing in voxels; `dark_path`: a path beyond which no light is left to
  /// speak of (marches stop there, and longer paths are reported as at least it).
  ShadowCache(const GridObject& density, const glm::dvec3& to_light, double spacing,
              double dark_path = std::numeric_limits<double>::infinity());

  /// Optical path (integral of density over index length) from index point p towards the light.
  double path(const glm::dvec3& p, Accessor& a) const;
  Accessor accessor() const { return {}; }
  size_t memory_bytes() const;
  size_t lattice_bricks() const { return bricks_.size(); }

 private:
  glm::dvec3 lattice(const glm::dvec3& p) const;
  glm::dvec3 index_point(double u, double v, double q) const;
  const float* brick(const openvdb::Coord& origin, Accessor& a) const;
  void compute(const openvdb::Coord& origin, float* out) const;

  const GridObject& density_;
  int a_ = 0, b_ = 1, c_ = 2;  ///< the dominant axis of the light direction, and the other two
  double sign_ = 1, rb_ = 0, rc_ = 0, h_ = 1;
  double segment_ = 1;         ///< index length of one layer step along a column
  double dark_path_;
  glm::dvec3 to_light_{0}, away_{0};
  mutable tbb::concurrent_hash_map<uint64_t, std::unique_ptr<float[]>> bricks_;
};

}  // namespace barcast
