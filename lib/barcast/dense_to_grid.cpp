#include "dense_to_grid.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <new>
#include <sstream>
#include <vector>

#include <openvdb/tools/Dense.h>
#include <openvdb/tools/MeshToVolume.h>
#include <openvdb/tools/Prune.h>
#include <openvdb/tools/SignedFloodFill.h>
#include <openvdb/tools/VolumeToMesh.h>
#include <openvdb/tree/LeafManager.h>

#include "error.h"

namespace barcast {
namespace {

void init_openvdb() {
  static std::once_flag once;
  std::call_once(once, [] { openvdb::initialize(); });
}

std::string number(double x) {
  std::ostringstream os;
  os.precision(9);
  os << x;
  return os.str();
}

std::string label(const DenseVolume& v) { return v.source.empty() ? std::string("dense volume") : v.source; }

/// The checks shared by both conversions; returns the world voxel size along x, y, z.
glm::dvec3 check_volume(const DenseVolume& v, const DenseToGridOptions& o) {
  const std::string l = label(v);
  for (int a = 0; a < 3; ++a)
    if (v.dims[a] < 1 || v.dims[a] > (1 << 30))
      throw Error(l + ": dims " + std::to_string(v.dims.x) + "x" + std::to_string(v.dims.y) + "x" + std::to_string(v.dims.z) +
                  " are not a volume");
  const std::uint64_t count = std::uint64_t(v.dims.x) * std::uint64_t(v.dims.y) * std::uint64_t(v.dims.z);
  if (v.values.size() != count)
    throw Error(l + ": " + std::to_string(v.values.size()) + " values, dims need " + std::to_string(count));
  if (!std::isfinite(o.scale) || !std::isfinite(o.offset))
    throw Error(l + ": scale " + number(o.scale) + " and offset " + number(o.offset) + " must be finite");
  if (!std::isfinite(o.background)) throw Error(l + ": background " + number(o.background) + " must be finite");
  if (!std::isfinite(o.tolerance) || o.tolerance < 0)
    throw Error(l + ": tolerance " + number(o.tolerance) + " must be a non-negative number");
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(v.origin[a])) throw Error(l + ": origin is not finite");
  if (o.voxel_size) {
    if (!std::isfinite(*o.voxel_size) || *o.voxel_size <= 0)
      throw Error(l + ": voxel size " + number(*o.voxel_size) + " must be a positive number");
    return glm::dvec3(*o.voxel_size);
  }
  for (int a = 0; a < 3; ++a)
    if (!std::isfinite(v.spacing[a]) || v.spacing[a] <= 0)
      throw Error(l + ": spacing " + number(v.spacing[a]) + " along " + "xyz"[a] + " must be a positive number");
  return v.spacing;
}

bool uniform(const glm::dvec3& s) {
  const double m = std::max({s.x, s.y, s.z});
  return std::abs(s.x - s.y) <= 1e-9 * m && std::abs(s.x - s.z) <= 1e-9 * m;
}

openvdb::math::Transform::Ptr make_transform(const glm::dvec3& spacing, const glm::dvec3& origin) {
  const openvdb::Vec3d o(origin.x, origin.y, origin.z);
  if (uniform(spacing)) {
    auto t = openvdb::math::Transform::createLinearTransform(spacing.x);
    t->postTranslate(o);
    return t;
  }
  openvdb::math::MapBase::Ptr map(new openvdb::math::ScaleTranslateMap(openvdb::Vec3d(spacing.x, spacing.y, spacing.z), o));
  return openvdb::math::Transform::Ptr(new openvdb::math::Transform(map));
}

/// value' of voxel i, checked finite (an Error naming the voxel otherwise).
inline float transformed(const DenseVolume& v, const DenseToGridOptions& o, std::size_t i) {
  const float in = v.values[i];
  const float out = static_cast<float>(double(in) * o.scale + o.offset);
  if (!std::isfinite(out)) {
    const std::size_t nx = std::size_t(v.dims.x), ny = std::size_t(v.dims.y);
    std::string where = label(v) + ": voxel (" + std::to_string(i % nx) + ", " + std::to_string((i / nx) % ny) + ", " +
                        std::to_string(i / (nx * ny)) + ")";
    if (!std::isfinite(in)) throw Error(where + ": value " + number(in) + " is not finite");
    throw Error(where + ": value " + number(in) + " * scale " + number(o.scale) + " + offset " + number(o.offset) +
                " is not finite as a float");
  }
  return out;
}

/// Copies stored(value') of every voxel into `tree` (whose background is the one to compare
/// with), 8 z slices at a time (one leaf deep), through tools::copyFromDense.
template <class Stored>
void copy_slabs(const DenseVolume& v, const DenseToGridOptions& o, float tolerance, openvdb::FloatTree& tree, Stored stored) {
  using Leaf = openvdb::FloatTree::LeafNodeType;
  const std::size_t nx = std::size_t(v.dims.x), ny = std::size_t(v.dims.y), nz = std::size_t(v.dims.z);
  const std::size_t depth = Leaf::DIM;
  std::vector<float> slab(nx * ny * depth);
  for (std::size_t z0 = 0; z0 < nz; z0 += depth) {
    const std::size_t z1 = std::min(nz, z0 + depth);
    const std::size_t base = nx * ny * z0, n = nx * ny * (z1 - z0);
    for (std::size_t i = 0; i < n; ++i) slab[i] = stored(transformed(v, o, base + i));
    const openvdb::CoordBBox box(openvdb::Coord(0, 0, int(z0)), openvdb::Coord(int(nx) - 1, int(ny) - 1, int(z1) - 1));
    openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(box, slab.data());
    openvdb::tools::copyFromDense(dense, tree, tolerance);
  }
}

void fill_report(ConversionReport* report, const DenseVolume& v, const openvdb::FloatGrid& grid,
                 std::chrono::steady_clock::time_point start) {
  if (!report) return;
  report->dense_bytes = std::uint64_t(v.values.size()) * sizeof(float);
  report->source_bytes = v.source_bytes;
  report->grid_bytes = grid.memUsage();
  report->active_voxels = grid.tree().activeVoxelCount();
  report->leaf_nodes = grid.tree().leafCount();
  report->tiles = grid.tree().activeTileCount();
  report->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

/// OpenVDB's exceptions and allocation failures as barcast::Error.
template <class F>
auto guarded(const DenseVolume& v, const char* what, F f) {
  try {
    return f();
  } catch (const Error&) {
    throw;
  } catch (const openvdb::Exception& e) {
    throw Error(label(v) + ": " + what + " (OpenVDB: " + e.what() + ")");
  } catch (const std::bad_alloc&) {
    throw Error(label(v) + ": " + what + " (out of memory)");
  }
}

}  // namespace

openvdb::FloatGrid::Ptr dense_to_fog(const DenseVolume& v, const DenseToGridOptions& o, ConversionReport* report) {
  init_openvdb();
  const auto start = std::chrono::steady_clock::now();
  const glm::dvec3 spacing = check_volume(v, o);
  return guarded(v, "converting to a fog volume", [&] {
    auto grid = openvdb::FloatGrid::create(o.background);
    grid->setTransform(make_transform(spacing, v.origin));
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setName(o.name.empty() ? "density" : o.name);
    copy_slabs(v, o, o.tolerance, grid->tree(), [](float x) { return x; });
    openvdb::tools::prune(grid->tree(), o.tolerance);
    fill_report(report, v, *grid, start);
    return grid;
  });
}

openvdb::FloatGrid::Ptr dense_to_level_set(const DenseVolume& v, double iso, float half_width, const DenseToGridOptions& o,
                                           ConversionReport* report) {
  init_openvdb();
  const auto start = std::chrono::steady_clock::now();
  const glm::dvec3 spacing = check_volume(v, o);
  const std::string l = label(v);
  if (!std::isfinite(iso)) throw Error(l + ": iso value " + number(iso) + " must be finite");
  if (!std::isfinite(half_width) || half_width < 1)
    throw Error(l + ": narrow band half width " + number(half_width) + " must be at least 1 voxel");
  if (!uniform(spacing))
    throw Error(l + ": spacing " + number(spacing.x) + " x " + number(spacing.y) + " x " + number(spacing.z) +
                " is not uniform: a level set needs cubic voxels (give a voxel size to override it)");

  // The range of value', every value checked.
  float lo = std::numeric_limits<float>::max(), hi = -lo;
  std::uint64_t inside = 0;
  for (std::size_t i = 0; i < v.values.size(); ++i) {
    const float x = transformed(v, o, i);
    lo = std::min(lo, x);
    hi = std::max(hi, x);
    if (double(x) > iso) ++inside;
  }
  if (inside == 0)
    throw Error(l + ": no voxel is inside the iso surface (value > " + number(iso) + "): values range from " + number(lo) +
                " to " + number(hi));

  return guarded(v, "converting to a level set", [&] {
    // f = iso - value': negative inside, as a level set. Beyond the box is outside: the
    // background f_out > 0 (the volume's own smallest f when it has outside voxels, so that they
    // are inactive and the intermediate grid stays sparse).
    const float f_out = double(lo) < iso ? float(iso - double(lo)) : std::max(float(double(hi) - iso), 1e-6f);
    auto field = openvdb::FloatGrid::create(f_out);
    field->setTransform(make_transform(spacing, v.origin));
    copy_slabs(v, o, 0.0f, field->tree(), [iso](float x) { return float(iso - double(x)); });

    // levelSetRebuild's two steps: VolumeToMesh, then meshToVolume from the mesh, but unsigned
    // (its sign classification floods from outside and drops the surfaces of cavities as
    // "self-intersections"); the band's signs come from the dense values below.
    std::vector<openvdb::Vec3s> points;
    std::vector<openvdb::Vec4I> quads;
    openvdb::tools::volumeToMesh(*field, points, quads, 0.0);
    const openvdb::math::Transform::Ptr xform = field->transform().copy();
    field.reset();
    for (openvdb::Vec3s& p : points) p = openvdb::Vec3s(xform->worldToIndex(p));
    openvdb::tools::QuadAndTriangleDataAdapter<openvdb::Vec3s, openvdb::Vec4I> mesh(points, quads);
    openvdb::FloatGrid::Ptr grid = openvdb::tools::meshToVolume<openvdb::FloatGrid>(
        mesh, *xform, half_width, half_width, openvdb::tools::UNSIGNED_DISTANCE_FIELD);
    points.clear();
    quads.clear();

    // The sign of every band voxel from the data: value' > iso is inside (negative).
    const int nx = v.dims.x, ny = v.dims.y, nz = v.dims.z;
    openvdb::tree::LeafManager<openvdb::FloatTree> leaves(grid->tree());
    leaves.foreach([&](openvdb::FloatTree::LeafNodeType& leaf, std::size_t) {
      for (auto it = leaf.beginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        bool in = false;
        if (c.x() >= 0 && c.y() >= 0 && c.z() >= 0 && c.x() < nx && c.y() < ny && c.z() < nz) {
          const std::size_t i = std::size_t(c.x()) + std::size_t(nx) * (std::size_t(c.y()) + std::size_t(ny) * std::size_t(c.z()));
          in = double(transformed(v, o, i)) > iso;
        }
        const float d = std::abs(*it);
        it.setValue(in ? -d : d);
      }
    });
    openvdb::tools::signedFloodFill(grid->tree());
    openvdb::tools::pruneLevelSet(grid->tree());
    grid->setGridClass(openvdb::GRID_LEVEL_SET);
    grid->setName(o.name.empty() ? "surface" : o.name);
    fill_report(report, v, *grid, start);
    return grid;
  });
}

}  // namespace barcast
