#pragma once
/// A fog volume in a scene: a participating medium of OpenVDB grids, composited front to back over
/// the surfaces along each ray (emission-absorption with single scattering from the scene's lights).
///
/// Units are those of OpenVDB's `vdb_render`: absorption and scattering coefficients per voxel of the
/// density grid (index-space length), steps in voxels, the same cutoff for density and transmittance.
/// Plain data; the grids are shared, read once per file.
#include <memory>
#include <string>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>
#include <openvdb/openvdb.h>

#include "grid_object.h"

namespace barcast {

struct Volume {
  /// The density as an object F = density - cutoff (GridObject::Kind::Density with isovalue cutoff):
  /// its bounds and cell masks say where density reaches the cutoff; cells whose corners are all
  /// below it are empty.
  std::shared_ptr<const GridObject> density;
  openvdb::Vec3SGrid::ConstPtr color;     ///< optional: multiplies the scattering albedo per channel
  openvdb::FloatGrid::ConstPtr emission;  ///< optional: times emission_color, the medium's own radiance
  glm::dvec3 absorb{0.1}, scatter{1.5};   ///< per voxel of density 1
  glm::dvec3 emission_color{1};
  double phase_g = 0;        ///< Henyey-Greenstein asymmetry in (-1, 1); 0 is isotropic
  double step = 1;           ///< voxels: the longest stretch between two light samples along a ray
  double shadow_step = 1;    ///< voxels: spacing of the shadow cache's lattice
  double cutoff = 0.005;     ///< density below which cells are empty; rays stop when |T|^2 < cutoff
  glm::dmat4 to_world{1.0};  ///< the grids' world frame placed in the scene (affine)
  std::string where;         ///< for messages: file and grid, or the scene path
};

}  // namespace barcast
