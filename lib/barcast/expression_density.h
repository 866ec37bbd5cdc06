#pragma once
/// Hypertexture as a volume: an expression whose positive values are a density (clouds, fur, the
/// "internal structure" of a freeform), sampled into a sparse OpenVDB fog grid so it renders with
/// the fog integrator (emission-absorption, single scattering, cached shadows).
///
/// The box is cut into 8^3-voxel blocks, the size of OpenVDB's leaf nodes; each block's interval
/// bound decides whether it can hold density at all, so empty space is never sampled. Blocks that
/// can are point-sampled at voxel centres (expr::eval_batch) and become leaf nodes. Deterministic:
/// the grid does not depend on the thread count.
#include <string>

#include <glm/vec3.hpp>
#include <openvdb/openvdb.h>

#include "expr_tape.h"

namespace barcast {

struct DensitySampling {
  glm::dvec3 lo{-1.0}, hi{1.0};  ///< the world box sampled (outside it the density is 0)
  int voxels = 128;              ///< voxels across the box's longest side
};

/// max(0, f) at voxel centres of `sampling`'s box, as a fog-volume grid named `name` (background 0,
/// inactive where 0). NaN samples count as 0. Throws barcast::Error for an empty box or bad voxels.
openvdb::FloatGrid::Ptr sample_density(const expr::Tape& f, const DensitySampling& sampling, const std::string& name);

}  // namespace barcast
