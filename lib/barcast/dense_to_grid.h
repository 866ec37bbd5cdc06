#pragma once
/// Converting a DenseVolume (dense_volume.h) to a sparse OpenVDB FloatGrid: a fog volume of its
/// values, or a narrow-band level set of one of its iso surfaces.
///
/// Index space is the dense volume's: voxel (x, y, z) of the volume is voxel (x, y, z) of the grid,
/// and the transform maps it to origin + (x, y, z) * spacing (OpenVDB's voxel centres). Uniform
/// spacing gives a UniformScaleTranslateMap, non-uniform spacing a ScaleTranslateMap (fog only:
/// a level set needs cubic voxels, so non-uniform spacing is an Error unless voxel_size is given).
///
/// Every value is checked: a NaN, or a value that becomes infinite after scale and offset, is an
/// Error naming the file and the first such voxel, "ct.raw: voxel (3, 4, 5): value nan is not
/// finite"; nothing non-finite ever reaches a grid. Other failures (bad options, empty level
/// set) are Errors naming the file too.
#include <cstdint>
#include <optional>
#include <string>

#include <openvdb/openvdb.h>

#include "dense_volume.h"

namespace barcast {

struct DenseToGridOptions {
  /// value' = value * scale + offset (in double, then rounded to float), applied first.
  double scale = 1, offset = 0;
  /// Fog: the grid's background. Voxels with |value' - background| <= tolerance are inactive
  /// (they read as the background); then tools::prune(tree, tolerance) merges leaves (and
  /// tiles) whose values all lie within tolerance of each other into tiles. Level sets ignore
  /// both: their background is half_width voxels in world units, as OpenVDB's level sets have.
  float background = 0;
  float tolerance = 0;
  /// Overrides the file's spacing with this uniform voxel size (the origin stays the file's).
  std::optional<double> voxel_size;
  /// The grid's name; empty means "density" for fog and "surface" for level sets.
  std::string name;
};

struct ConversionReport {
  std::uint64_t dense_bytes = 0;   ///< the dense float values in memory (voxels * 4)
  std::uint64_t source_bytes = 0;  ///< the samples as stored in the file (DenseVolume::source_bytes)
  std::uint64_t grid_bytes = 0;    ///< the grid's memUsage()
  std::uint64_t active_voxels = 0; ///< activeVoxelCount(): voxels of active tiles included
  std::uint64_t leaf_nodes = 0;
  std::uint64_t tiles = 0;         ///< active tiles, at any level
  double seconds = 0;              ///< wall time of the conversion
};

/// A GRID_FOG_VOLUME grid of value' through openvdb::tools::copyFromDense (with the tolerance)
/// and tools::prune. `report` may be null.
openvdb::FloatGrid::Ptr dense_to_fog(const DenseVolume& volume, const DenseToGridOptions& options,
                                     ConversionReport* report = nullptr);

/// A GRID_LEVEL_SET grid: the narrow-band signed distance (world units) to the surface
/// value' == iso, negative inside (value' > iso, as for a density), positive outside, with
/// `half_width_voxels` (>= 1) voxels of band on each side and background half_width * voxel size.
/// The steps of OpenVDB's tools::levelSetRebuild: the surface is meshed by tools::volumeToMesh
/// and the mesh turned back into distances by tools::meshToVolume, but as an unsigned distance
/// (levelSetRebuild's sign classification floods from outside and drops the surfaces of cavities);
/// the sign of every band voxel is then taken from the dense values themselves (so a cavity is
/// outside), and inactive values are flood filled (tools::signedFloodFill). Beyond the box of the dense volume counts as
/// outside, so a region that reaches the box's faces is closed there. No voxel with value' > iso
/// is an Error (the surface would be empty). `report` may be null.
openvdb::FloatGrid::Ptr dense_to_level_set(const DenseVolume& volume, double iso, float half_width_voxels,
                                           const DenseToGridOptions& options, ConversionReport* report = nullptr);

}  // namespace barcast
