#include "pixel_footprint.h"

#include <cmath>

#include <glm/geometric.hpp>

namespace barcast {

PixelFootprint pixel_footprint(const View& view, double x, double y, const glm::dvec3& p, const glm::dvec3& n,
                               double max_stretch) {
  // Pixel spacing in M; rows go down the image as y decreases.
  const double dx = 2.0 / view.width(), dy = -2.0 / view.height();
  auto offset = [&](double xx, double yy) {
    const glm::dvec3 o = view.to_world(xx, yy, -1), d = view.to_world(xx, yy, 1) - o;
    // The same offset without the plane: the neighbouring ray at p's depth (its point of closest
    // approach), whose length bounds how far a grazing plane may stretch the footprint.
    const double along = glm::dot(p - o, d) / glm::dot(d, d);
    const glm::dvec3 beside = o + along * d - p;
    const double limit = max_stretch * glm::length(beside);
    const double nd = glm::dot(n, d);
    if (nd == 0) return beside * max_stretch;
    const glm::dvec3 hit = o + (glm::dot(n, p - o) / nd) * d - p;
    const double len = glm::length(hit);
    return len > limit && len > 0 ? hit * (limit / len) : hit;
  };
  return {offset(x + dx, y), offset(x, y + dy)};
}

}  // namespace barcast
