#include "volume_render.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/vector_relational.hpp>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/task_group.h>

#include "error.h"

namespace barcast {

namespace {

constexpr int kMaxVolumes = 64;     // one bit each in a bar's mask of volumes it may see
constexpr int kParallelSize = 64;   // bars at least this wide split into parallel tasks
constexpr int kPixelBlock = 4;      // bars this small integrate their pixels without more tests
constexpr int kSlabs = 8;           // depth slabs per bar test

/// Where pixel (i, j)'s light samples sit within their sub-steps: the R2 low-discrepancy sequence
/// over the image, so neighbouring pixels sample at well spread offsets (noise, not bands), the
/// same for any thread count.
double jitter(int i, int j) {
  const double v = 0.5 + 0.7548776662466927 * i + 0.5698402909980532 * j;
  return v - std::floor(v);
}

class VolumePass {
 public:
  VolumePass(const View& view, const std::vector<std::unique_ptr<VolumeIntegrator>>& volumes, FrameBuffer& fb)
      : view_(view), volumes_(volumes), fb_(fb) {}

  void run(VolumeStats& stats) {
    int size = 1;
    while (size < std::max(view_.width(), view_.height())) size *= 2;
    const uint64_t all = volumes_.size() >= 64 ? ~uint64_t(0) : (uint64_t(1) << volumes_.size()) - 1;
    bar(0, 0, size, all);
    for (const Local& l : local_) {
      stats.bar_tests += l.bar_tests, stats.bars_culled += l.bars_culled, stats.pixels += l.pixels;
      stats.counters.cells += l.c.cells, stats.counters.substeps += l.c.substeps;
      stats.counters.shadow_marches += l.c.shadow_marches;
    }
  }

 private:
  struct Local {
    uint64_t bar_tests = 0, bars_culled = 0, pixels = 0;
    VolumeCounters c;
    std::vector<std::unique_ptr<VolumeIntegrator::Scratch>> scratch;
  };

  Local& local() {
    Local& l = local_.local();
    if (l.scratch.empty())
      for (const auto& v : volumes_) l.scratch.push_back(v->scratch());
    return l;
  }

  void bar(int x0, int y0, int size, uint64_t mask) {
    const int x1 = std::min(x0 + size, view_.width()), y1 = std::min(y0 + size, view_.height());
    if (x0 >= x1 || y0 >= y1) return;
    Local& l = local();
    // The bar's frustum piece (the hull of its pixel rays, near to far plane), in depth slabs: each
    // slab's 8 corners bound it, being the vertices of its image under the projective map, and a
    // long thin pyramid's box would hold much more than the pyramid.
    // The 4 corner rays at each slab boundary, once: neighbouring slabs share a boundary.
    glm::dvec3 plane[kSlabs + 1][4];
    for (int p = 0; p <= kSlabs; ++p)
      for (int k = 0; k < 4; ++k)
        plane[p][k] = view_.to_world(view_.pixel_x(k & 1 ? x1 - 1 : x0), view_.pixel_y(k & 2 ? y1 - 1 : y0), -1 + 2.0 * p / kSlabs);
    uint64_t seen = 0;
    for (int slab = 0; slab < kSlabs; ++slab) {
      glm::dvec3 corner[8];
      for (int k = 0; k < 8; ++k) corner[k] = plane[slab + (k >> 2)][k & 3];
      for (size_t v = 0; v < volumes_.size(); ++v) {
        if (!(mask >> v & 1) || (seen >> v & 1)) continue;
        ++l.bar_tests;
        const glm::dmat4& w2i = volumes_[v]->world_to_index();
        glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-lo);
        for (const glm::dvec3& c : corner) {
          const glm::dvec3 p(w2i * glm::dvec4(c, 1));
          lo = glm::min(lo, p), hi = glm::max(hi, p);
        }
        // Only the part inside the box of the voxels that reach the cutoff can hold fog.
        const glm::dvec3 &box_lo = volumes_[v]->box_lo(), &box_hi = volumes_[v]->box_hi();
        if (glm::any(glm::lessThan(hi, box_lo)) || glm::any(glm::greaterThan(lo, box_hi))) continue;
        lo = glm::max(lo, box_lo), hi = glm::min(hi, box_hi);
        if (!volumes_[v]->volume().density->bounds().range(voxels_read(lo, hi), true).negative()) seen |= uint64_t(1) << v;
      }
    }
    if (!seen) {
      ++l.bars_culled;
      return;
    }
    if (size <= kPixelBlock) {
      for (int j = y0; j < y1; ++j)
        for (int i = x0; i < x1; ++i) pixel(i, j, seen, l);
      return;
    }
    const int h = size / 2;
    if (size >= kParallelSize) {
      tbb::task_group g;
      g.run([=, this] { bar(x0, y0, h, seen); });
      g.run([=, this] { bar(x0 + h, y0, h, seen); });
      g.run([=, this] { bar(x0, y0 + h, h, seen); });
      bar(x0 + h, y0 + h, h, seen);
      g.wait();
    } else {
      bar(x0, y0, h, seen);
      bar(x0 + h, y0, h, seen);
      bar(x0, y0 + h, h, seen);
      bar(x0 + h, y0 + h, h, seen);
    }
  }

  void pixel(int i, int j, uint64_t mask, Local& l) {
    const size_t k = fb_.index(i, j);
    const double x = view_.pixel_x(i), y = view_.pixel_y(j);
    const glm::dvec3 a = view_.to_world(x, y, -1);
    const double z = fb_.z[k];
    const glm::dvec3 b = std::isfinite(z) ? view_.to_world(x, y, view_.z_at_distance(x, y, z)) : view_.to_world(x, y, 1);
    // Volumes front to back by where the ray enters their bounding boxes.
    struct Entry {
      double t;
      size_t v;
    };
    Entry order[kMaxVolumes];
    int n = 0;
    for (size_t v = 0; v < volumes_.size(); ++v) {
      if (!(mask >> v & 1)) continue;
      const glm::dmat4& w2i = volumes_[v]->world_to_index();
      const glm::dvec3 ia(w2i * glm::dvec4(a, 1)), d = glm::dvec3(w2i * glm::dvec4(b, 1)) - ia;
      double t0 = 0, t1 = 1;
      if (volumes_[v]->clip_to_box(ia, d, t0, t1)) order[n++] = {t0, v};
    }
    if (n == 0) return;
    std::sort(order, order + n, [](const Entry& p, const Entry& q) { return p.t < q.t || (p.t == q.t && p.v < q.v); });
    ++l.pixels;
    glm::dvec3 radiance(0), transmittance(1);
    const double u = jitter(i, j);
    for (int e = 0; e < n; ++e) {
      const VolumeSample s = volumes_[order[e].v]->integrate(a, b, u, *l.scratch[order[e].v], l.c);
      radiance += transmittance * s.radiance;
      transmittance *= s.transmittance;
    }
    if (!fb_.r.empty()) {
      fb_.r[k] = float(radiance.r + transmittance.r * fb_.r[k]);
      fb_.g[k] = float(radiance.g + transmittance.g * fb_.g[k]);
      fb_.b[k] = float(radiance.b + transmittance.b * fb_.b[k]);
      const double t = (transmittance.r + transmittance.g + transmittance.b) / 3;
      fb_.a[k] = float(1 - t * (1 - fb_.a[k]));
    }
  }

  const View& view_;
  const std::vector<std::unique_ptr<VolumeIntegrator>>& volumes_;
  FrameBuffer& fb_;
  tbb::enumerable_thread_specific<Local> local_;
};

}  // namespace

FogFrame::FogFrame(const Scene& scene, const VolumeQuality& q) {
  if (scene.volumes.size() > size_t(kMaxVolumes)) throw Error("at most 64 fog volumes per scene");
  auto t0 = std::chrono::steady_clock::now();
  volumes_.resize(scene.volumes.size());
  tbb::task_group g;
  for (size_t v = 0; v < volumes_.size(); ++v)
    g.run([&, v] { volumes_[v] = std::make_unique<VolumeIntegrator>(scene.volumes[v], scene.lights, q); });
  g.wait();
  setup_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::unique_ptr<FogFrame::Scratch> FogFrame::scratch() const {
  auto s = std::make_unique<Scratch>();
  for (const auto& v : volumes_) s->volume.push_back(v->scratch());
  return s;
}

glm::dvec3 FogFrame::transmittance_to_light(size_t k, const glm::dvec3& p, Scratch& s) const {
  glm::dvec3 t(1);
  for (size_t v = 0; v < volumes_.size(); ++v) t *= volumes_[v]->transmittance_to_light(k, p, *s.volume[v], s.counters);
  return t;
}

void FogFrame::composite(const View& view, FrameBuffer& fb, VolumeStats& stats) const {
  stats.setup_seconds = setup_seconds_;
  if (volumes_.empty() || fb.r.empty()) return;
  VolumePass(view, volumes_, fb).run(stats);
  for (const auto& v : volumes_) stats.cache_bytes += v->cache_bytes();  // filled lazily by the passes
}

}  // namespace barcast
