#include "winding_number.h"

#include <algorithm>
#include <cmath>

#include <glm/common.hpp>
#include <glm/geometric.hpp>

namespace barcast {

namespace {
constexpr int kLeafSize = 8;
constexpr double kFourPi = 4.0 * 3.14159265358979323846;
}  // namespace

WindingNumber::WindingNumber(const TriangleMesh& mesh, double accuracy) : mesh_(mesh), accuracy_(accuracy) {
  order_.resize(mesh.triangles.size());
  for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = int(i);
  nodes_.reserve(2 * order_.size() / kLeafSize + 2);
  if (!order_.empty()) build(0, int(order_.size()));
}

int WindingNumber::build(int begin, int end) {
  const int index = int(nodes_.size());
  nodes_.emplace_back();
  Node node;
  double area = 0;
  glm::dvec3 lo(INFINITY), hi(-INFINITY);
  for (int i = begin; i < end; ++i) {
    const auto& t = mesh_.triangles[std::size_t(order_[std::size_t(i)])];
    const glm::dvec3 &a = mesh_.points[t[0]], &b = mesh_.points[t[1]], &c = mesh_.points[t[2]];
    const glm::dvec3 n = 0.5 * glm::cross(b - a, c - a);
    const double s = glm::length(n);
    node.normal += n;
    node.centre += s * (a + b + c) / 3.0;
    area += s;
    const glm::dvec3 m = (a + b + c) / 3.0;
    lo = glm::min(lo, m), hi = glm::max(hi, m);
  }
  // Degenerate clusters (zero area) contribute nothing; any centre inside them will do.
  if (area > 0) node.centre /= area;
  else node.centre = mesh_.points[mesh_.triangles[std::size_t(order_[std::size_t(begin)])][0]];
  for (int i = begin; i < end; ++i)
    for (std::uint32_t v : mesh_.triangles[std::size_t(order_[std::size_t(i)])])
      node.radius = std::max(node.radius, glm::length(mesh_.points[v] - node.centre));
  if (end - begin <= kLeafSize) {
    node.first = begin, node.count = end - begin;
  } else {
    // Median split of the triangle centroids along the widest axis.
    const glm::dvec3 extent = hi - lo;
    const int axis = extent.x >= extent.y && extent.x >= extent.z ? 0 : (extent.y >= extent.z ? 1 : 2);
    const int mid = (begin + end) / 2;
    auto centroid = [&](int tri) {
      const auto& t = mesh_.triangles[std::size_t(tri)];
      return mesh_.points[t[0]][axis] + mesh_.points[t[1]][axis] + mesh_.points[t[2]][axis];
    };
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](int a, int b) { return centroid(a) < centroid(b); });
    node.left = build(begin, mid);
    node.right = build(mid, end);
  }
  nodes_[std::size_t(index)] = node;
  return index;
}

double WindingNumber::solid_angle(int triangle, const glm::dvec3& q) const {
  const auto& t = mesh_.triangles[std::size_t(triangle)];
  const glm::dvec3 a = mesh_.points[t[0]] - q, b = mesh_.points[t[1]] - q, c = mesh_.points[t[2]] - q;
  const double la = glm::length(a), lb = glm::length(b), lc = glm::length(c);
  const double numerator = glm::dot(a, glm::cross(b, c));
  const double denominator = la * lb * lc + glm::dot(a, b) * lc + glm::dot(b, c) * la + glm::dot(c, a) * lb;
  return 2.0 * std::atan2(numerator, denominator);
}

double WindingNumber::operator()(const glm::dvec3& q) const {
  if (nodes_.empty()) return 0;
  double sum = 0;
  int stack[128];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& node = nodes_[std::size_t(stack[--top])];
    const glm::dvec3 d = node.centre - q;
    const double r2 = glm::dot(d, d);
    if (r2 > accuracy_ * accuracy_ * node.radius * node.radius) {
      sum += glm::dot(node.normal, d) / (r2 * std::sqrt(r2));  // a dipole's solid angle
    } else if (node.left < 0) {
      for (int i = node.first; i < node.first + node.count; ++i) sum += solid_angle(order_[std::size_t(i)], q);
    } else {
      stack[top++] = node.left;
      stack[top++] = node.right;
    }
  }
  return sum / kFourPi;
}

double WindingNumber::exact(const glm::dvec3& q) const {
  double sum = 0;
  for (std::size_t i = 0; i < mesh_.triangles.size(); ++i) sum += solid_angle(int(i), q);
  return sum / kFourPi;
}

}  // namespace barcast
