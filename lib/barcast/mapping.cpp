#include "mapping.h"

#include <algorithm>
#include <cmath>

#include <glm/mat3x3.hpp>

namespace barcast {

namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;

// u in [0, 1) around the y axis: 0 at -z, 1/4 at -x, 1/2 at +z, 3/4 at +x. atan2 is in [-pi, pi];
// its +pi end folds onto 0 so the seam (the -z half plane) is one line.
double around_y(const glm::dvec3& q) {
  double u = std::atan2(q.x, q.z) / kTwoPi + 0.5;
  return u >= 1 ? u - 1 : u;
}

glm::dvec3 single(Mapping::Kind kind, const glm::dvec3& q) {
  switch (kind) {
    case Mapping::Kind::Cylindrical:
      return {around_y(q), q.y, std::hypot(q.x, q.z)};
    case Mapping::Kind::Spherical: {
      const double r = glm::length(q);
      // At the centre every direction is as good as another; v = 1/2 keeps it finite.
      const double v = r > 0 ? 0.5 + std::asin(std::clamp(q.y / r, -1.0, 1.0)) / kPi : 0.5;
      return {around_y(q), v, r};
    }
    default:
      return q;
  }
}

// Triplanar's projections: the two axes of the plane each one faces, then the depth along its axis.
glm::dvec3 projection(int axis, const glm::dvec3& q) {
  if (axis == 0) return {q.y, q.z, q.x};
  if (axis == 1) return {q.x, q.z, q.y};
  return q;
}

// Weights |n_i|^k, normalised; a zero normal weighs the three equally.
std::array<double, 3> triplanar_weights(const Mapping& m, const glm::dvec3& n_object) {
  // Normals map by the inverse transpose of the point map.
  const glm::dvec3 n = glm::transpose(glm::inverse(glm::dmat3(m.object_to_mapping))) * n_object;
  std::array<double, 3> w;
  double sum = 0;
  for (int k = 0; k < 3; ++k) sum += w[size_t(k)] = std::pow(std::fabs(n[k]), m.sharpness);
  for (double& x : w) x = sum > 0 ? x / sum : 1.0 / 3;
  return w;
}

glm::dvec3 to_mapping(const Mapping& m, const glm::dvec3& p) { return glm::dvec3(m.object_to_mapping * glm::dvec4(p, 1)); }

}  // namespace

double wrap_difference(double a, double b) {
  double d = b - a;
  return d - std::round(d);
}

int map_point(const Mapping& m, const glm::dvec3& p, const glm::dvec3& n, std::array<MappedPoint, 3>& out) {
  const glm::dvec3 q = to_mapping(m, p);
  if (m.kind != Mapping::Kind::Triplanar) {
    out[0] = {single(m.kind, q), 1.0};
    return 1;
  }
  const std::array<double, 3> w = triplanar_weights(m, n);
  int used = 0;
  for (int k = 0; k < 3; ++k)
    if (w[size_t(k)] > 0) out[size_t(used++)] = {projection(k, q), w[size_t(k)]};
  return used;
}

int map_footprint(const Mapping& m, const glm::dvec3& p, const glm::dvec3& n, const glm::dvec3& dpdx,
                  const glm::dvec3& dpdy, std::array<MappedFootprint, 3>& out) {
  const glm::dvec3 q = to_mapping(m, p), qx = to_mapping(m, p + dpdx), qy = to_mapping(m, p + dpdy);
  auto difference = [&](const glm::dvec3& a, const glm::dvec3& b) {
    glm::dvec3 d = b - a;
    if (m.periodic_u()) d.x = wrap_difference(a.x, b.x);
    return d;
  };
  if (m.kind != Mapping::Kind::Triplanar) {
    const glm::dvec3 t = single(m.kind, q);
    out[0] = {t, difference(t, single(m.kind, qx)), difference(t, single(m.kind, qy)), 1.0};
    return 1;
  }
  const std::array<double, 3> w = triplanar_weights(m, n);
  int used = 0;
  for (int k = 0; k < 3; ++k) {
    if (!(w[size_t(k)] > 0)) continue;
    const glm::dvec3 t = projection(k, q);
    out[size_t(used++)] = {t, projection(k, qx) - t, projection(k, qy) - t, w[size_t(k)]};
  }
  return used;
}

}  // namespace barcast
