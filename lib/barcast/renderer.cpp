#include "renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <oneapi/tbb/enumerable_thread_specific.h>
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/info.h>
#include <oneapi/tbb/task_group.h>

#include "shading.h"
#include "work_scene.h"

namespace barcast {

namespace {

struct Counters {
  uint64_t hit_pixels = 0, bar_tests = 0, depth_steps = 0, point_evals = 0, bars_culled = 0;
  uint64_t tape_instructions = 0, tape_bars = 0, unreachable = 0;
};

// Bars at least this wide split into parallel tasks; smaller ones recurse serially in one task.
constexpr int kParallelSize = 64;
constexpr int kMaxDepth = 32;

class BarCaster {
 public:
  BarCaster(const Scene& s, const View& v, const WorkScene& ws, double tol, FrameBuffer& fb,
            tbb::enumerable_thread_specific<Counters>& counters, const std::function<void(double)>& progress)
      : scene_(s), view_(v), ws_(ws), tol_(tol), fb_(fb), counters_(counters), progress_(progress) {}

  void run() {
    int size = 1;
    while (size < std::max(view_.width(), view_.height())) size *= 2;
    bar(0, 0, size, -1.0, ws_.tape(), 0);
  }

 private:
  struct ThreadScratch {
    TapeRanges ranges;
    PixelProgram pixel;
    Tape pool[kMaxDepth];
  };

  void decided(int x0, int y0, int size) {
    if (!progress_ || size < 16) return;
    int w = std::min(x0 + size, view_.width()) - x0, h = std::min(y0 + size, view_.height()) - y0;
    uint64_t done = done_.fetch_add(uint64_t(w) * h) + uint64_t(w) * h;
    progress_(double(done) / (double(view_.width()) * view_.height()));
  }

  void bar(int x0, int y0, int size, double z0, const Tape& tape, int depth) {
    const int x1 = std::min(x0 + size, view_.width()), y1 = std::min(y0 + size, view_.height());
    if (x0 >= x1 || y0 >= y1) return;
    Counters& c = counters_.local();
    ThreadScratch& scratch = scratch_.local();
    if (size == 1) {
      pixel(x0, y0, z0, tape, c, scratch);
      return;
    }
    // Footprint: the hull of the pixel centres, which is all the rays this bar stands for.
    Box3 box;
    box.lo[0] = view_.pixel_x(x0), box.hi[0] = view_.pixel_x(x1 - 1);
    box.lo[1] = view_.pixel_y(y1 - 1), box.hi[1] = view_.pixel_y(y0);
    box.lo[2] = z0, box.hi[2] = 1;
    ws_.bound(tape, box, scratch.ranges);
    ++c.bar_tests, ++c.tape_bars, c.tape_instructions += tape.code.size();
    if (scratch.ranges.slot.back().negative()) {
      ++c.bars_culled;
      decided(x0, y0, size);
      return;
    }
    // Decisions over the whole column hold for every sub-bar: prune the tape once here.
    Tape local;
    Tape& pruned = size >= kParallelSize ? local : scratch.pool[depth];
    const Tape& t = simplify(tape, scratch.ranges, pruned) ? pruned : tape;
    double z = front(box, z0, t, c, scratch);
    if (z >= 1) {
      ++c.bars_culled;
      decided(x0, y0, size);
      return;
    }
    const int h = size / 2;
    if (size >= kParallelSize) {
      tbb::task_group g;
      g.run([&] { bar(x0, y0, h, z, t, depth + 1); });
      g.run([&] { bar(x0 + h, y0, h, z, t, depth + 1); });
      g.run([&] { bar(x0, y0 + h, h, z, t, depth + 1); });
      bar(x0 + h, y0 + h, h, z, t, depth + 1);
      g.wait();
    } else {
      bar(x0, y0, h, z, t, depth + 1);
      bar(x0 + h, y0, h, z, t, depth + 1);
      bar(x0, y0 + h, h, z, t, depth + 1);
      bar(x0 + h, y0 + h, h, z, t, depth + 1);
      if (size == 16) decided(x0, y0, size);
    }
  }

  /// First depth z >= z0 such that the slab [z, z + dz] of the bar may hold the surface, where dz is
  /// about the bar's own world width; 1 if none. Gallops (doubling steps) through empty space, then
  /// halves back down, so a surface near z0 (the usual case: the parent found it) costs a few tests.
  double front(Box3 box, double z, const Tape& t, Counters& c, ThreadScratch& s) const {
    double xc = 0.5 * (box.lo[0] + box.hi[0]), yc = 0.5 * (box.lo[1] + box.hi[1]);
    double width = glm::length(view_.to_world(box.hi[0], yc, z) - view_.to_world(box.lo[0], yc, z));
    double dz = std::max(width, tol_) / view_.distance_per_z(xc, yc, z);
    double step = dz;
    bool shrinking = false;
    while (z < 1) {
      box.lo[2] = z, box.hi[2] = std::min(1.0, z + step);
      ws_.bound(t, box, s.ranges);
      ++c.bar_tests, ++c.tape_bars, c.tape_instructions += t.code.size();
      if (s.ranges.slot.back().negative()) {
        z = box.hi[2];
        if (!shrinking) step *= 2;
        continue;
      }
      if (step <= dz) return z;
      step *= 0.5;
      shrinking = true;
    }
    return 1;
  }

  void pixel(int i, int j, double z0, const Tape& tape, Counters& c, ThreadScratch& s) {
    const double x = view_.pixel_x(i), y = view_.pixel_y(j);
    PixelProgram& p = s.pixel;
    ws_.restrict_to_ray(tape, x, y, p);
    ++c.depth_steps;
    if (p.bound(z0, 1).negative()) return;
    double z = z0;
    double step = tol_ / view_.distance_per_z(x, y, z);
    bool shrinking = false;
    while (z < 1) {
      double zb = std::min(1.0, z + step);
      if (zb <= z) {  // the tolerance is below the depth resolution of M here
        ++c.unreachable;
        zb = std::min(1.0, std::nextafter(z, 2.0) + std::fabs(z) * 0x1p-40);
      }
      Interval r = p.bound(z, zb);
      ++c.depth_steps;
      if (r.negative()) {
        z = zb;
        if (!shrinking) step *= 2;
        continue;
      }
      if (view_.distance(x, y, zb) - view_.distance(x, y, z) > tol_ && zb - z > std::fabs(z) * 0x1p-40) {
        step = 0.5 * (zb - z);
        shrinking = true;
        continue;
      }
      // A slab no thicker than the tolerance that may hold the first point inside.
      if (r.nonnegative()) return hit(i, j, x, y, z, p, c);
      double fb = p.value(zb);
      ++c.point_evals;
      if (fb >= 0) return hit(i, j, x, y, refine(p, z, zb, fb, c), p, c);
      double zi;
      if (thin_feature(p, z, zb, 6, zi, c)) return hit(i, j, x, y, zi, p, c);
      z = zb;
      shrinking = false;
      step = tol_ / view_.distance_per_z(x, y, z);
    }
  }

  /// Root of the 1-D program in [za, zb], where value(za) < 0 <= value(zb) = fb: false position.
  double refine(const PixelProgram& p, double za, double zb, double fb, Counters& c) const {
    double fa = p.value(za);
    ++c.point_evals;
    for (int k = 0; k < 2; ++k) {
      if (!(fa < 0)) return za;
      double zr = za - fa * (zb - za) / (fb - fa);
      if (!(zr > za && zr < zb)) zr = 0.5 * (za + zb);
      if (k == 1) return zr;
      double fr = p.value(zr);
      ++c.point_evals;
      if (fr >= 0) {
        zb = zr, fb = fr;
      } else {
        za = zr, fa = fr;
      }
    }
    return za;
  }

  /// A feature thinner than the tolerance inside [za, zb], whose end points are both outside: search
  /// it front first by bisection with bounds, accepting the first point found inside.
  bool thin_feature(const PixelProgram& p, double za, double zb, int levels, double& zi, Counters& c) const {
    double zm = 0.5 * (za + zb);
    if (!(zm > za && zm < zb)) return false;
    double halves[2][2] = {{za, zm}, {zm, zb}};
    for (auto& h : halves) {
      Interval r = p.bound(h[0], h[1]);
      ++c.depth_steps;
      if (r.negative()) continue;
      double fm = p.value(h[1]);
      ++c.point_evals;
      if (fm >= 0 && h[1] < zb) {
        zi = refine(p, h[0], h[1], fm, c);
        return true;
      }
      if (levels > 0 && thin_feature(p, h[0], h[1], levels - 1, zi, c)) return true;
    }
    return false;
  }

  void hit(int i, int j, double x, double y, double z, const PixelProgram& p, Counters& c) {
    ++c.hit_pixels;
    glm::dvec3 pw = view_.to_world(x, y, z);
    WorkScene::PointSample sample = ws_.sample_world(p.tape(), pw);
    int leaf = sample.leaf >= 0 ? sample.leaf : 0;
    const Leaf& l = ws_.leaf(leaf);
    const Material& m = scene_.materials[size_t(l.material)];
    glm::dvec3 to_eye = view_.perspective()
                            ? glm::normalize(view_.camera().position - pw)
                            : glm::normalize(view_.camera().position - view_.camera().look_at);
    double gl = glm::length(sample.gradient);
    glm::dvec3 n = gl > 0 ? -sample.gradient / gl : to_eye;
    glm::dvec3 facing = glm::dot(n, to_eye) < 0 ? -n : n;
    glm::dvec3 col = shade_phong(scene_, m, pw, facing, to_eye);
    size_t k = fb_.index(i, j);
    double a = m.opacity;
    fb_.r[k] = float(col.r * a), fb_.g[k] = float(col.g * a), fb_.b[k] = float(col.b * a), fb_.a[k] = float(a);
    fb_.z[k] = float(view_.distance(x, y, z));
    fb_.nx[k] = float(n.x), fb_.ny[k] = float(n.y), fb_.nz[k] = float(n.z);
    fb_.px[k] = float(pw.x), fb_.py[k] = float(pw.y), fb_.pz[k] = float(pw.z);
    fb_.id[k] = float(l.id);
  }

  const Scene& scene_;
  const View& view_;
  const WorkScene& ws_;
  const double tol_;
  FrameBuffer& fb_;
  tbb::enumerable_thread_specific<Counters>& counters_;
  mutable tbb::enumerable_thread_specific<ThreadScratch> scratch_;
  const std::function<void(double)>& progress_;
  std::atomic<uint64_t> done_{0};
};

}  // namespace

FrameBuffer render(const Scene& scene, const RenderOptions& opt, RenderStats* stats) {
  auto t0 = std::chrono::steady_clock::now();
  int threads = opt.threads > 0 ? opt.threads : tbb::info::default_concurrency();
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
  double tol = opt.tolerance > 0 ? opt.tolerance : scene.tolerance;
  View view(scene.camera, scene.width, scene.height);
  WorkScene ws(scene.root, view);
  FrameBuffer fb;
  fb.resize(scene.width, scene.height);
  tbb::enumerable_thread_specific<Counters> counters;
  BarCaster(scene, view, ws, tol, fb, counters, opt.progress).run();
  auto t1 = std::chrono::steady_clock::now();
  if (stats) {
    RenderStats s;
    s.render_seconds = std::chrono::duration<double>(t1 - t0).count();
    s.pixels = uint64_t(scene.width) * scene.height;
    for (const Counters& c : counters) {
      s.hit_pixels += c.hit_pixels, s.bar_tests += c.bar_tests, s.depth_steps += c.depth_steps;
      s.point_evals += c.point_evals, s.bars_culled += c.bars_culled;
      s.tape_instructions += c.tape_instructions, s.tape_bars += c.tape_bars, s.unreachable_tolerance += c.unreachable;
    }
    s.threads = threads;
    s.tolerance = tol;
    *stats = s;
  }
  return fb;
}

}  // namespace barcast
