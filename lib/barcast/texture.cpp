#include "texture.h"

#include <glm/common.hpp>

namespace barcast {

glm::dvec3 ColorRamp::at(double s) const {
  if (stops.empty()) return glm::dvec3(s);
  if (!(s > stops.front().first)) return stops.front().second;  // NaN takes the first stop too
  for (size_t k = 1; k < stops.size(); ++k)
    if (s <= stops[k].first) {
      const auto& [s0, c0] = stops[k - 1];
      const auto& [s1, c1] = stops[k];
      return s1 > s0 ? glm::mix(c0, c1, (s - s0) / (s1 - s0)) : c1;
    }
  return stops.back().second;
}

}  // namespace barcast
