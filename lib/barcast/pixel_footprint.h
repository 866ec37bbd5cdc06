#pragma once
/// Ray differentials (pbrt's): the footprint of a pixel on the surface it sees, for texture filters.
///
/// The rays through the centres of the neighbouring pixels, one to the right and one below, are cut
/// with the tangent plane at the hit; their offsets from the hit span the pixel's footprint there.
/// That is exact for planes and first-order right for curved surfaces, in perspective and
/// orthographic views alike, and costs two ray-plane intersections, no extra casting.
#include <glm/vec3.hpp>

#include "camera.h"

namespace barcast {

struct PixelFootprint {
  glm::dvec3 dpdx{0.0}, dpdy{0.0};  ///< world offsets to the neighbouring pixels' points on the tangent plane
};

/// The footprint at world point `p` with unit normal `n`, seen through the pixel whose centre is
/// (x, y) in M. Near grazing the tangent plane is met at most `max_stretch` pixel widths (measured
/// at p's distance) away, so a silhouette cannot ask a filter for the whole texture.
PixelFootprint pixel_footprint(const View& view, double x, double y, const glm::dvec3& p, const glm::dvec3& n,
                               double max_stretch = 1000);

}  // namespace barcast
