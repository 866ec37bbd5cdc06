#include "expression_density.h"

#include <cmath>
#include <vector>

#include <tbb/parallel_for.h>

#include "error.h"
#include "expr_eval.h"

namespace barcast {

openvdb::FloatGrid::Ptr sample_density(const expr::Tape& f, const DensitySampling& s, const std::string& name) {
  openvdb::initialize();
  const glm::dvec3 size = s.hi - s.lo;
  if (!(size.x > 0 && size.y > 0 && size.z > 0)) throw Error(name + ": the density box is empty");
  if (s.voxels < 2 || s.voxels > 4096) throw Error(name + ": voxels must be in [2, 4096]");
  const double voxel = std::max({size.x, size.y, size.z}) / s.voxels;
  // Voxel centres (i + 0.5) * voxel from the box's corner: index space starts at the corner.
  auto xform = openvdb::math::Transform::createLinearTransform(voxel);
  xform->postTranslate(openvdb::Vec3d(s.lo.x + 0.5 * voxel, s.lo.y + 0.5 * voxel, s.lo.z + 0.5 * voxel));
  const glm::ivec3 n(int(std::ceil(size.x / voxel)), int(std::ceil(size.y / voxel)), int(std::ceil(size.z / voxel)));
  using Leaf = openvdb::FloatTree::LeafNodeType;
  constexpr int B = int(Leaf::DIM);
  const glm::ivec3 blocks = (n + (B - 1)) / B;
  const size_t count = size_t(blocks.x) * size_t(blocks.y) * size_t(blocks.z);
  std::vector<std::unique_ptr<Leaf>> leaves(count);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count), [&](const tbb::blocked_range<size_t>& r) {
    std::vector<Interval> iv;
    std::vector<double> scratch, x(B * B * B), y(B * B * B), z(B * B * B), out(B * B * B);
    for (size_t b = r.begin(); b != r.end(); ++b) {
      const glm::ivec3 o(int(b % size_t(blocks.x)) * B, int(b / size_t(blocks.x) % size_t(blocks.y)) * B,
                         int(b / (size_t(blocks.x) * size_t(blocks.y))) * B);
      // The block's world box (voxel centres), bounded: no density anywhere means no leaf.
      auto centre = [&](int i, double lo) { return lo + (i + 0.5) * voxel; };
      const Interval bx(centre(o.x, s.lo.x), centre(o.x + B - 1, s.lo.x)), by(centre(o.y, s.lo.y), centre(o.y + B - 1, s.lo.y)),
          bz(centre(o.z, s.lo.z), centre(o.z + B - 1, s.lo.z));
      const Interval bound = expr::eval_interval(f, bx, by, bz, iv);
      if (bound.hi <= 0) continue;  // NaN bounds ({NaN, NaN}) fail this test and are sampled
      int k = 0;
      for (int i = 0; i < B; ++i)
        for (int j = 0; j < B; ++j)
          for (int l = 0; l < B; ++l, ++k)  // OpenVDB's leaf order: x slowest, z fastest
            x[size_t(k)] = centre(o.x + i, s.lo.x), y[size_t(k)] = centre(o.y + j, s.lo.y), z[size_t(k)] = centre(o.z + l, s.lo.z);
      expr::eval_batch(f, x.data(), y.data(), z.data(), x.size(), out.data(), scratch);
      auto leaf = std::make_unique<Leaf>(openvdb::Coord(o.x, o.y, o.z), 0.0f, false);
      bool any = false;
      k = 0;
      for (int i = 0; i < B; ++i)
        for (int j = 0; j < B; ++j)
          for (int l = 0; l < B; ++l, ++k) {
            const double d = out[size_t(k)];
            if (!(d > 0) || o.x + i >= n.x || o.y + j >= n.y || o.z + l >= n.z) continue;
            leaf->setValueOn(openvdb::Index(k), float(d));
            any = true;
          }
      if (any) leaves[b] = std::move(leaf);
    }
  });
  openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
  grid->setTransform(xform);
  grid->setName(name);
  grid->setGridClass(openvdb::GRID_FOG_VOLUME);
  for (auto& leaf : leaves)
    if (leaf) grid->tree().addLeaf(leaf.release());
  return grid;
}

}  // namespace barcast
