// OpenVDB's LevelSetRayIntersector as a peer, and the benchmark level set; see the header.
#include "levelset_peer.h"

#include <openvdb/math/Ray.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/RayIntersector.h>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace barcast::peer {

std::vector<double> openvdb_intersector_distances(const openvdb::FloatGrid& grid,
                                                  const std::vector<barcast::reference::Ray>& rays,
                                                  double isovalue, int threads) {
  using Intersector = openvdb::tools::LevelSetRayIntersector<openvdb::FloatGrid>;
  using RayT = Intersector::RayType;
  using Vec3T = Intersector::Vec3Type;
  const Intersector prototype(grid, static_cast<float>(isovalue));
  std::vector<double> out(rays.size(), std::numeric_limits<double>::infinity());
  constexpr size_t kChunk = 1024;  // one pixel row of a 1024-wide image
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<size_t>(0, rays.size(), kChunk), [&](const tbb::blocked_range<size_t>& r) {
      Intersector inter(prototype);  // each task its own copy: the intersector holds an accessor
      for (size_t i = r.begin(); i != r.end(); ++i) {
        const auto& o = rays[i].origin;
        const auto& d = rays[i].direction;
        const Vec3T eye(o.x, o.y, o.z);
        const RayT ray(eye, Vec3T(d.x, d.y, d.z));
        Vec3T xyz;
        if (inter.intersectsWS(ray, xyz)) out[i] = (xyz - eye).length();
      }
    });
  });
  return out;
}

namespace {

using V3 = openvdb::Vec3d;

// (3,2) torus knot on the torus of radii 2 (around the z axis) and 1 (around the tube).
V3 knot(double u) {
  const double r = 2 + std::cos(2 * u);
  return {r * std::cos(3 * u), r * std::sin(3 * u), std::sin(2 * u)};
}
V3 knot_tangent(double u) {
  const double r = 2 + std::cos(2 * u), dr = -2 * std::sin(2 * u);
  const V3 t(dr * std::cos(3 * u) - 3 * r * std::sin(3 * u), dr * std::sin(3 * u) + 3 * r * std::cos(3 * u),
             2 * std::cos(2 * u));
  return t.unit();
}
// Tube radius along the knot: five swellings and pinches, 0.16 .. 0.56 (the strands are 1.68
// apart at least and the knot's radius of curvature is 1.58 at least, so the tube never overlaps).
double tube_radius(double u) { return 0.36 + 0.20 * std::sin(5 * u); }

V3 rotate_about(const V3& v, const V3& axis, double angle) {  // Rodrigues, axis unit length
  const double c = std::cos(angle), s = std::sin(angle);
  return v * c + axis.cross(v) * s + axis * (axis.dot(v) * (1 - c));
}

}  // namespace

openvdb::FloatGrid::Ptr make_benchmark_levelset(int voxels_across) {
  if (voxels_across < 16) throw std::invalid_argument("make_benchmark_levelset: voxels_across < 16");
  openvdb::initialize();
  const int nu = 4 * voxels_across;                 // rings along the knot (about 1.4 voxels apart)
  const int nv = std::max(16, voxels_across / 4);   // vertices per ring (at most ~2 voxels apart)
  constexpr double kTwoPi = 2 * std::numbers::pi;

  // A rotation-minimising frame along the closed curve (double reflection), then the twist it
  // accumulates over one loop spread evenly so the frame closes up.
  std::vector<V3> centre(size_t(nu) + 1), tangent(size_t(nu) + 1), normal(size_t(nu) + 1);
  for (int i = 0; i <= nu; ++i) {
    const double u = kTwoPi * (i % nu) / nu;
    centre[size_t(i)] = knot(u);
    tangent[size_t(i)] = knot_tangent(u);
  }
  normal[0] = tangent[0].cross(V3(0, 0, 1)).unit();
  for (size_t i = 0; i < size_t(nu); ++i) {
    const V3 v1 = centre[i + 1] - centre[i];
    const double c1 = v1.dot(v1);
    const V3 rl = normal[i] - v1 * (2 / c1 * v1.dot(normal[i]));
    const V3 tl = tangent[i] - v1 * (2 / c1 * v1.dot(tangent[i]));
    const V3 v2 = tangent[i + 1] - tl;
    const double c2 = v2.dot(v2);
    V3 r = c2 > 0 ? rl - v2 * (2 / c2 * v2.dot(rl)) : rl;
    r = (r - tangent[i + 1] * tangent[i + 1].dot(r)).unit();
    normal[i + 1] = r;
  }
  const double twist = std::atan2(normal[0].cross(normal[size_t(nu)]).dot(tangent[0]), normal[0].dot(normal[size_t(nu)]));

  std::vector<openvdb::Vec3s> points;
  points.reserve(size_t(nu) * size_t(nv));
  for (int i = 0; i < nu; ++i) {
    const double u = kTwoPi * i / nu;
    const V3& t = tangent[size_t(i)];
    const V3 n = rotate_about(normal[size_t(i)], t, -twist * i / nu);
    const V3 b = t.cross(n);
    for (int j = 0; j < nv; ++j) {
      const double w = kTwoPi * j / nv;
      // Six helical flutes, 12% of the radius.
      const double rho = tube_radius(u) * (1 + 0.12 * std::sin(6 * w + 10 * u));
      const V3 p = centre[size_t(i)] + (n * std::cos(w) + b * std::sin(w)) * rho;
      points.emplace_back(float(p.x()), float(p.y()), float(p.z()));
    }
  }
  std::vector<openvdb::Vec3I> triangles;
  triangles.reserve(size_t(nu) * size_t(nv) * 2);
  auto vid = [&](int i, int j) { return openvdb::Index32(((i % nu) * nv) + (j % nv)); };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      triangles.emplace_back(vid(i, j), vid(i + 1, j), vid(i + 1, j + 1));
      triangles.emplace_back(vid(i, j), vid(i + 1, j + 1), vid(i, j + 1));
    }

  openvdb::Vec3s lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
  for (const auto& p : points) {
    lo = openvdb::math::minComponent(lo, p);
    hi = openvdb::math::maxComponent(hi, p);
  }
  const openvdb::Vec3s ext = hi - lo;
  const double voxel = double(std::max({ext.x(), ext.y(), ext.z()})) / voxels_across;
  const auto xform = openvdb::math::Transform::createLinearTransform(voxel);
  auto grid = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*xform, points, triangles, 3.0f);
  grid->setName("ls_bench");
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  return grid;
}

}  // namespace barcast::peer
