#pragma once
/// Triangle meshes to OpenVDB narrow-band level sets (negative inside, world units), and how far the
/// result's zero set lies from the mesh.
///
/// Closed, manifold, oriented meshes go through OpenVDB's tools::meshToLevelSet, whose sign comes
/// from a flood fill of the outside. Meshes with holes or non-manifold edges leak under a flood
/// fill, so they are converted to an unsigned distance band (tools::meshToUnsignedDistanceField) and
/// each band voxel is signed by the mesh's generalized winding number (inside where w >= 1/2; see
/// winding_number.h); inactive space then takes its sign from the band (tools::signedFloodFill).
#include <cstdint>
#include <string>

#include <openvdb/openvdb.h>

#include "mesh_soup.h"

namespace barcast {

enum class MeshSign {
  automatic,       ///< flood fill for closed meshes, the winding number otherwise
  flood_fill,      ///< OpenVDB's meshToLevelSet whatever the mesh
  winding_number,  ///< unsigned distance signed by the winding number whatever the mesh
};

/// OpenVDB's renormalization pass after a flood-fill conversion smooths the bumps that
/// self-intersecting or overlapping parts of a mesh leave in the distances, and makes the outer band
/// a better distance field, but it moves the zero set of clean meshes too. Measured at dim 256: on
/// the bunny the zero set is within 0.86 voxel of the mesh without it and 1.49 with it; on a sphere
/// the band 3 voxels out errs by 0.63 voxel without it and 0.16 with it.
enum class Renormalize {
  on,         ///< always (vdb_tool's and OpenVDB's meshToLevelSet's behaviour)
  automatic,  ///< only for meshes that self-intersect (CGAL's exact test) or are not closed
  off,
};

struct MeshToLevelSetOptions {
  double voxel_size = 0;    ///< world size of a voxel; 0: from `dim`
  int dim = 0;              ///< voxels across the longest side of the mesh's box, when voxel_size is 0
  double half_width = 3;    ///< narrow band half width in voxels (OpenVDB's default 3)
  MeshSign sign = MeshSign::automatic;
  Renormalize renormalize = Renormalize::on;
  std::string name = "surface";
};

/// What the conversion did.
struct MeshConversion {
  double voxel_size = 0;
  MeshSign sign = MeshSign::automatic;  ///< the method used (never automatic)
  bool renormalized = false;            ///< OpenVDB's renormalization ran (flood fill only)
  bool self_intersecting = false;       ///< CGAL found intersecting triangles (asked only when it matters)
  std::uint64_t active_voxels = 0, memory_bytes = 0;
  double seconds = 0;
};

/// The level set of `mesh` (`report` from read_mesh says whether it is closed). Throws
/// barcast::Error for a bad voxel size or dim, a half width below 1, or a grid that would exceed
/// 2^16 voxels along an axis.
openvdb::FloatGrid::Ptr mesh_to_level_set(const TriangleMesh& mesh, const MeshReport& report,
                                          const MeshToLevelSetOptions& options, MeshConversion* conversion = nullptr);

/// A fog volume of a level set (OpenVDB's tools::sdfToFogVolume: 0 outside, rising to 1 across the
/// inner half of the band, 1 inside), named "density".
openvdb::FloatGrid::Ptr level_set_to_fog(const openvdb::FloatGrid& level_set);

/// Distances from points spread over the mesh to the level set's zero set, in voxels: |phi(p)| /
/// voxel size with phi interpolated trilinearly. Samples are area-uniform and deterministic.
struct SurfaceError {
  std::uint64_t samples = 0;
  std::uint64_t outside_band = 0;  ///< samples where phi is the background (farther than the band)
  double mean = 0, rms = 0, p99 = 0, max = 0;  ///< over samples inside the band, in voxels
};
SurfaceError surface_error(const TriangleMesh& mesh, const openvdb::FloatGrid& level_set, int samples = 100000);

/// "auto", "flood" or "winding" (for messages and reports).
const char* to_string(MeshSign sign);

}  // namespace barcast
