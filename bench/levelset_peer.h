// OpenVDB's own level-set ray casting as a timed peer, and the benchmark level set.
//
// The peer is openvdb::tools::LevelSetRayIntersector (what vdb_render and tools/RayTracer.h use):
// a hierarchical DDA to the voxels of the narrow band, then a linear search along the ray between
// the BoxStencil values at two points. Its hits are compared with barcast::reference's exact first
// crossing of the trilinear interpolant (tests/exact/levelset_reference.h).
#pragma once

#include <openvdb/openvdb.h>

#include <vector>

#include "levelset_reference.h"

namespace barcast::peer {

/// For each world-space ray (unit direction), the distance from its origin to the hit point that
/// LevelSetRayIntersector<FloatGrid>(grid, isovalue).intersectsWS(ray, xyz) reports, |xyz - origin|,
/// or +inf where it reports no hit. One intersector copy per task, in a tbb::task_arena of
/// `threads` threads (<= 0: TBB's default), over chunks of 1024 rays (a pixel row of a 1024-wide
/// image). Throws what the intersector throws (the grid must be a level set with uniform voxels).
std::vector<double> openvdb_intersector_distances(const openvdb::FloatGrid& grid,
                                                  const std::vector<barcast::reference::Ray>& rays,
                                                  double isovalue, int threads);

/// The benchmark level set: a (3,2) torus knot tube (a trefoil) whose radius varies along the knot
/// between 0.16 and 0.56 (knot on a torus of radii 2 and 1), fluted by six helical ridges of 12% of the
/// radius, as a procedural triangle mesh converted with tools::meshToLevelSet. The voxel size makes
/// the mesh's largest bounding-box extent exactly `voxels_across` voxels; narrow band half width 3
/// voxels. Grid name "ls_bench", class level set. Deterministic for a given `voxels_across`.
/// Throws std::invalid_argument if voxels_across < 16.
openvdb::FloatGrid::Ptr make_benchmark_levelset(int voxels_across);

}  // namespace barcast::peer
