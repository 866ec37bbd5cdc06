#pragma once
/// Texture mappings M -> T: where on a texture a point of an object falls (the seed's linear,
/// cylindrical and spherical mappings, plus planar and triplanar projections).
///
/// A mapping has its own frame, placed in the textured object's frame by an affine transform, so a
/// texture can be moved, scaled and rotated on the object. In that frame:
///  - linear:      (u, v, w) = (x, y, z), the full 3-D map for solid textures; 2-D images read (u, v);
///  - planar:      the same, named for images projected along the frame's z axis;
///  - cylindrical: around y (up, as the scene's cylinders), u = atan2(x, z) / 2pi + 1/2 in [0, 1)
///                (the seam is the -z half plane), v = y, w = sqrt(x^2 + z^2);
///  - spherical:   around y, u as cylindrical, v = 1/2 + asin(y / r) / pi in [0, 1] (latitude,
///                the poles on the y axis), w = r;
///  - triplanar:   three planar projections, (y, z), (x, z) and (x, y), weighted by the normal's
///                 components raised to `sharpness` (so each face of a box gets its own projection).
/// u is periodic for cylindrical and spherical: differences across the seam at u = 0 / 1 are taken the
/// short way round (wrap_difference), so filter footprints there are as small as anywhere else.
#include <array>

#include <glm/mat4x4.hpp>
#include <glm/vec3.hpp>

namespace barcast {

struct Mapping {
  enum class Kind { Linear, Planar, Cylindrical, Spherical, Triplanar };
  Kind kind = Kind::Linear;
  glm::dmat4 object_to_mapping{1.0};  ///< inverse of the mapping frame's placement in the object frame
  double sharpness = 4;               ///< triplanar: exponent of the normal's weights

  /// u wraps at 1 (cylindrical and spherical).
  bool periodic_u() const { return kind == Kind::Cylindrical || kind == Kind::Spherical; }
};

/// One texture coordinate of a point, with its weight (1 but for triplanar's projections).
struct MappedPoint {
  glm::dvec3 uvw;
  double weight;
};

/// The texture coordinates of a point `p` (object frame) with normal `n` (object frame, any length;
/// only triplanar reads it). Returns how many of `out`'s entries are used (1, or up to 3).
int map_point(const Mapping& m, const glm::dvec3& p, const glm::dvec3& n, std::array<MappedPoint, 3>& out);

/// The texture coordinates of p and of its neighbours p + dpdx, p + dpdy (the pixel footprint): for
/// each projection its uvw and the differences d/dx, d/dy, seams taken the short way round.
struct MappedFootprint {
  glm::dvec3 uvw, duvw_dx, duvw_dy;
  double weight;
};
int map_footprint(const Mapping& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& dpdx,
                  const glm::dvec3& dpdy, std::array<MappedFootprint, 3>& out);

/// b - a for a coordinate of period 1, in [-1/2, 1/2].
double wrap_difference(double a, double b);

}  // namespace barcast
