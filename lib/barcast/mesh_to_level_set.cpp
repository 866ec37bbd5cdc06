#include "mesh_to_level_set.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include <glm/common.hpp>
#include <glm/geometric.hpp>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetUtil.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tree/LeafManager.h>
#include <tbb/parallel_for.h>

#include "error.h"
#include "winding_number.h"

namespace barcast {

namespace {
constexpr double kSignAccuracy = 1.5;
}  // namespace

const char* to_string(MeshSign sign) {
  switch (sign) {
    case MeshSign::flood_fill: return "flood";
    case MeshSign::winding_number: return "winding";
    default: return "auto";
  }
}

openvdb::FloatGrid::Ptr mesh_to_level_set(const TriangleMesh& mesh, const MeshReport& report,
                                          const MeshToLevelSetOptions& options, MeshConversion* conversion) {
  openvdb::initialize();
  const auto t0 = std::chrono::steady_clock::now();
  if (mesh.triangles.empty()) throw Error("mesh to level set: the mesh has no triangles");
  glm::dvec3 lo(INFINITY), hi(-INFINITY);
  for (const glm::dvec3& p : mesh.points) lo = glm::min(lo, p), hi = glm::max(hi, p);
  const double longest = std::max({hi.x - lo.x, hi.y - lo.y, hi.z - lo.z});
  double voxel = options.voxel_size;
  if (voxel <= 0) {
    if (options.dim < 1) throw Error("mesh to level set: give a voxel size or a dim of at least 1");
    if (!(longest > 0)) throw Error("mesh to level set: the mesh is a single point; give a voxel size");
    voxel = longest / options.dim;
  }
  if (!std::isfinite(voxel) || voxel <= 0) throw Error("mesh to level set: voxel size must be a positive number");
  if (!(options.half_width >= 1)) throw Error("mesh to level set: band half width must be at least 1 voxel");
  const double cells = longest / voxel + 2 * options.half_width;
  if (cells > 65536)
    throw Error("mesh to level set: voxel size " + std::to_string(voxel) + " makes " + std::to_string(std::llround(cells)) +
                " voxels across the mesh (at most 65536)");

  auto xform = openvdb::math::Transform::createLinearTransform(voxel);
  std::vector<openvdb::Vec3s> points;
  points.reserve(mesh.points.size());
  // World-space positions: OpenVDB's mesh converters apply the transform themselves.
  for (const glm::dvec3& p : mesh.points) points.emplace_back(float(p.x), float(p.y), float(p.z));
  std::vector<openvdb::Vec3I> triangles;
  triangles.reserve(mesh.triangles.size());
  for (const auto& t : mesh.triangles) triangles.emplace_back(t[0], t[1], t[2]);
  const std::vector<openvdb::Vec4I> quads;

  MeshSign sign = options.sign;
  if (sign == MeshSign::automatic) sign = report.closed() ? MeshSign::flood_fill : MeshSign::winding_number;
  const float band = float(options.half_width);
  openvdb::FloatGrid::Ptr grid;
  bool renormalize = false, self_intersecting = false;
  if (sign == MeshSign::flood_fill) {
    if (options.renormalize == Renormalize::automatic) {
      // An open or non-manifold mesh forced through the flood fill is renormalized unasked.
      self_intersecting = report.closed() && self_intersects(mesh);
      renormalize = !report.closed() || self_intersecting;
    } else {
      renormalize = options.renormalize == Renormalize::on;
    }
    // meshToVolume (which meshToLevelSet calls after this same mapping) takes index-space points.
    std::vector<openvdb::Vec3s> index_points(points.size());
    for (size_t i = 0; i < points.size(); ++i) index_points[i] = openvdb::Vec3s(xform->worldToIndex(points[i]));
    const openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec3I> adapter(index_points, triangles);
    grid = openvdb::tools::meshToVolume<openvdb::FloatGrid>(adapter, *xform, band, band,
                                                            renormalize ? 0 : openvdb::tools::DISABLE_RENORMALIZATION);
  } else {
    grid = openvdb::tools::meshToUnsignedDistanceField<openvdb::FloatGrid>(*xform, points, triangles, quads, band);
    // Only the side of 1/2 matters, so the dipoles may be coarser than WindingNumber's default: at
    // accuracy 1.5 the fast sum errs by at most 0.10-0.11 on the bunny, the soccer ball and a CAD link
    // (3000 random points each, against the exact sum; 0.05-0.06 at 2), far from deciding a sign
    // except where w itself is within 0.11 of 1/2 (in the openings of open meshes), and the
    // conversions are 1.6x to 2x faster with the same voxels.
    const WindingNumber winding(mesh, kSignAccuracy);
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(grid->tree());
    leaves.foreach([&](openvdb::FloatTree::LeafNodeType& leaf, size_t) {
      for (auto it = leaf.beginValueOn(); it; ++it) {
        const openvdb::Vec3d p = xform->indexToWorld(it.getCoord());
        if (winding(glm::dvec3(p.x(), p.y(), p.z())) >= 0.5) it.setValue(-it.getValue());
      }
    });
    openvdb::tools::signedFloodFill(grid->tree());
  }
  grid->setName(options.name);
  grid->setGridClass(openvdb::GRID_LEVEL_SET);
  if (conversion) {
    conversion->voxel_size = voxel;
    conversion->sign = sign;
    conversion->renormalized = renormalize;
    conversion->self_intersecting = self_intersecting;
    conversion->active_voxels = grid->activeVoxelCount();
    conversion->memory_bytes = grid->memUsage();
    conversion->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  return grid;
}

openvdb::FloatGrid::Ptr level_set_to_fog(const openvdb::FloatGrid& level_set) {
  openvdb::FloatGrid::Ptr fog = level_set.deepCopy();
  openvdb::tools::sdfToFogVolume(*fog);
  fog->setName("density");
  return fog;
}

SurfaceError surface_error(const TriangleMesh& mesh, const openvdb::FloatGrid& level_set, int samples) {
  SurfaceError e;
  if (mesh.triangles.empty() || samples < 1) return e;
  // Cumulative areas, to pick triangles in proportion to their area.
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& t = mesh.triangles[i];
    total += 0.5 * glm::length(glm::cross(mesh.points[t[1]] - mesh.points[t[0]], mesh.points[t[2]] - mesh.points[t[0]]));
    cumulative[i] = total;
  }
  if (!(total > 0)) return e;
  // A fixed generator and a hand-made uniform: the same samples on every standard library.
  std::mt19937_64 rng(20261212);
  auto uniform = [&] { return double(rng() >> 11) * 0x1.0p-53; };
  const double voxel = level_set.voxelSize()[0];
  const float background = level_set.background();
  openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(level_set);
  std::vector<double> d;
  d.reserve(std::size_t(samples));
  for (int s = 0; s < samples; ++s) {
    const std::size_t i = std::size_t(std::upper_bound(cumulative.begin(), cumulative.end(), uniform() * total) - cumulative.begin());
    const auto& t = mesh.triangles[std::min(i, mesh.triangles.size() - 1)];
    double u = uniform(), v = uniform();
    if (u + v > 1) u = 1 - u, v = 1 - v;
    const glm::dvec3 p = mesh.points[t[0]] + u * (mesh.points[t[1]] - mesh.points[t[0]]) + v * (mesh.points[t[2]] - mesh.points[t[0]]);
    const float phi = sampler.wsSample(openvdb::Vec3d(p.x, p.y, p.z));
    ++e.samples;
    if (std::abs(phi) >= background * (1 - 1e-6f)) {
      ++e.outside_band;
      continue;
    }
    d.push_back(std::abs(phi) / voxel);
  }
  if (d.empty()) return e;
  double sum = 0, sum2 = 0;
  for (double x : d) sum += x, sum2 += x * x;
  e.mean = sum / double(d.size());
  e.rms = std::sqrt(sum2 / double(d.size()));
  std::sort(d.begin(), d.end());
  e.max = d.back();
  e.p99 = d[std::min(d.size() - 1, std::size_t(0.99 * double(d.size())))];
  return e;
}

}  // namespace barcast
