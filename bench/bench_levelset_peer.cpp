// bench_levelset_peer: OpenVDB's LevelSetRayIntersector (what vdb_render uses) on the benchmark
// level set, timed, and its depth errors against the exact first crossing of the trilinear
// interpolant (barcast::reference). Not part of the test suite.
//
//   bench_levelset_peer [--out FILE.vdb] [--voxels 512] [--res 1024] [--runs 5] [--threads 2]
#include <CLI/CLI.hpp>

#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <openvdb/tools/LevelSetSphere.h>

#include <glm/geometric.hpp>

#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <numbers>
#include <vector>

#include "bench_common.h"
#include "levelset_peer.h"
#include "levelset_reference.h"

namespace ref = barcast::reference;
using barcast::bench::seconds_since;

namespace {

/// Perspective rays, pixel centres, row-major from the top-left, looking at the centre of the grid's
/// world bounding box from `view_dir` (from the object towards the eye), at the distance where the
/// object (its active voxels <= 0) fits the vertical and horizontal field of view with a 5% margin.
std::vector<ref::Ray> camera_rays(const openvdb::FloatGrid& grid, int res, double fov_deg, glm::dvec3 view_dir,
                                  glm::dvec3* eye_out) {
  const openvdb::CoordBBox ib = grid.evalActiveVoxelBoundingBox();
  glm::dvec3 lo(1e300), hi(-1e300);
  for (int c = 0; c < 8; ++c) {
    const openvdb::Vec3d p((c & 1) ? ib.max().x() + 0.5 : ib.min().x() - 0.5,
                           (c & 2) ? ib.max().y() + 0.5 : ib.min().y() - 0.5,
                           (c & 4) ? ib.max().z() + 0.5 : ib.min().z() - 0.5);
    const openvdb::Vec3d w = grid.indexToWorld(p);
    lo = glm::min(lo, glm::dvec3(w.x(), w.y(), w.z()));
    hi = glm::max(hi, glm::dvec3(w.x(), w.y(), w.z()));
  }
  const glm::dvec3 centre = 0.5 * (lo + hi);
  const glm::dvec3 back = glm::normalize(view_dir);  // camera looks along -back
  const glm::dvec3 right = glm::normalize(glm::cross(glm::dvec3(0, 0, 1), back));
  const glm::dvec3 up = glm::cross(back, right);
  const double tan_half = std::tan(0.5 * fov_deg * std::numbers::pi / 180);
  // Frame the object itself: every active voxel on or inside the surface must project inside the
  // view, with a 5% margin (the bounding box's corners would leave most of the frame empty).
  double dist = 0;
  for (auto it = grid.cbeginValueOn(); it; ++it) {
    if (*it > 0) continue;
    const openvdb::Vec3d w = grid.indexToWorld(it.getCoord());
    const glm::dvec3 r = glm::dvec3(w.x(), w.y(), w.z()) - centre;
    const double zc = glm::dot(r, back);  // towards the eye
    dist = std::max({dist, std::abs(glm::dot(r, right)) * 1.05 / tan_half + zc,
                     std::abs(glm::dot(r, up)) * 1.05 / tan_half + zc});
  }
  const glm::dvec3 eye = centre + dist * back;
  *eye_out = eye;
  std::vector<ref::Ray> rays;
  rays.reserve(size_t(res) * size_t(res));
  for (int y = 0; y < res; ++y)
    for (int x = 0; x < res; ++x) {
      const double sx = (2 * (x + 0.5) / res - 1) * tan_half;
      const double sy = (1 - 2 * (y + 0.5) / res) * tan_half;
      rays.push_back({eye, glm::normalize(-back + sx * right + sy * up)});
    }
  return rays;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"OpenVDB LevelSetRayIntersector on the benchmark level set: time and exact depth errors"};
  std::string out, image;
  bool sphere = false;
  int verify = 20;
  int voxels = 512, res = 1024, runs = 5, threads = 2;
  double fov = 40;
  app.add_option("--out", out, "write the benchmark level set to this .vdb file");
  app.add_option("--voxels", voxels, "voxels across the level set (default 512)")->check(CLI::Range(16, 8192));
  app.add_option("--res", res, "image width and height (default 1024)")->check(CLI::Range(1, 16384));
  app.add_option("--runs", runs, "timed runs of the peer (default 5)")->check(CLI::Range(1, 1000));
  app.add_option("--threads", threads, "threads (default 2)")->check(CLI::Range(1, 1024));
  app.add_option("--image", image, "write the reference hits, shaded by the interpolant's normal, as a PGM");
  app.add_flag("--sphere", sphere, "calibration: a level-set sphere of the same width instead of the knot");
  app.add_option("--verify", verify, "check the reference by a dense BoxSampler scan on this many worst pixels (default 20)");
  app.add_option("--fov", fov, "vertical and horizontal field of view in degrees (default 40)")->check(CLI::Range(1.0, 170.0));
  CLI11_PARSE(app, argc, argv);
  openvdb::initialize();

  auto t = std::chrono::steady_clock::now();
  const openvdb::FloatGrid::Ptr grid =
      sphere ? openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(1.0f, openvdb::Vec3f(0), 2.0f / float(voxels), 3.0f)
             : barcast::peer::make_benchmark_levelset(voxels);
  const double build_s = seconds_since(t);
  const double voxel = grid->voxelSize()[0];
  const openvdb::CoordBBox ib = grid->evalActiveVoxelBoundingBox();
  std::printf("level set: %s, %d voxels across, voxel %.6g, %llu active voxels, %llu leaves, index bbox %s, "
              "built in %.2f s\n",
              grid->getName().c_str(), voxels, voxel, (unsigned long long)grid->activeVoxelCount(),
              (unsigned long long)grid->tree().leafCount(), (std::to_string(ib.min().x()) + "," +
              std::to_string(ib.min().y()) + "," + std::to_string(ib.min().z()) + " .. " +
              std::to_string(ib.max().x()) + "," + std::to_string(ib.max().y()) + "," +
              std::to_string(ib.max().z())).c_str(), build_s);
  if (!out.empty()) {
    openvdb::io::File file(out);
    file.write({grid});
    file.close();
    std::printf("wrote %s\n", out.c_str());
  }

  glm::dvec3 eye;
  const std::vector<ref::Ray> rays = camera_rays(*grid, res, fov, glm::dvec3(0.35, -0.55, 0.75), &eye);
  std::printf("camera: %dx%d, fov %.1f deg, eye (%.4g, %.4g, %.4g) looking at the bbox centre; %d threads\n", res,
              res, fov, eye.x, eye.y, eye.z, threads);

  std::vector<double> times, peer;
  for (int r = 0; r < runs + 1; ++r) {  // one warm-up
    t = std::chrono::steady_clock::now();
    std::vector<double> z = barcast::peer::openvdb_intersector_distances(*grid, rays, 0.0, threads);
    const double s = seconds_since(t);
    if (r > 0) times.push_back(s);
    if (r == 0) peer = std::move(z);
  }
  std::vector<double> sorted = times;
  std::sort(sorted.begin(), sorted.end());
  std::printf("openvdb LevelSetRayIntersector: median %.4f s (min %.4f, max %.4f) over %d runs\n",
              sorted[sorted.size() / 2], sorted.front(), sorted.back(), runs);

  // The reference in the same number of threads.
  tbb::task_arena arena(threads);
  std::vector<double> exact;
  t = std::chrono::steady_clock::now();
  arena.execute([&] { exact = ref::first_crossings(*grid, rays, 0.0); });
  const double ref_s = seconds_since(t);
  t = std::chrono::steady_clock::now();
  { const ref::LevelSetReference prepared(*grid); }
  const double prep_s = seconds_since(t);
  size_t hits = 0;
  for (double z : exact) hits += std::isfinite(z) ? 1 : 0;
  std::printf("reference (exact first crossing of the trilinear interpolant): %.3f s for %zu rays (of which %.3f s "
              "preparing the grid), %zu hits (%.1f%%)\n",
              ref_s, rays.size(), prep_s, hits, 100.0 * double(hits) / double(rays.size()));

  const ref::DepthErrors e = ref::depth_errors(peer, exact, voxel);
  std::printf("openvdb depth error in voxels: mean %.3g, p99 %.3g, max %.3g over %zu pixels; missed %zu, extra %zu\n",
              e.mean, e.p99, e.max, e.compared, e.missed, e.extra);
  std::printf("  error histogram (voxels):");
  {
    const double edges[] = {1e-3, 1e-2, 0.1, 1, 10};
    size_t counts[6] = {};
    for (size_t i = 0; i < rays.size(); ++i)
      if (std::isfinite(peer[i]) && std::isfinite(exact[i])) {
        const double err = std::abs(peer[i] - exact[i]) / voxel;
        int b = 0;
        while (b < 5 && err >= edges[b]) ++b;
        ++counts[b];
      }
    std::printf(" <1e-3: %zu, <1e-2: %zu, <0.1: %zu, <1: %zu, <10: %zu, >=10: %zu\n", counts[0], counts[1], counts[2],
                counts[3], counts[4], counts[5]);
  }

  // The reference checked where it matters most: the pixels with the largest disagreement, by a dense
  // scan of OpenVDB's float BoxSampler (1/1000 voxel steps) from the ray start to past both answers.
  if (verify > 0) {
    std::vector<size_t> order(rays.size());
    std::iota(order.begin(), order.end(), size_t(0));
    auto badness = [&](size_t i) {
      const bool ph = std::isfinite(peer[i]), rh = std::isfinite(exact[i]);
      if (ph != rh) return 1e300;
      return ph ? std::abs(peer[i] - exact[i]) : 0.0;
    };
    const size_t n = std::min(order.size(), size_t(verify));
    std::partial_sort(order.begin(), order.begin() + std::ptrdiff_t(n), order.end(),
                      [&](size_t a, size_t b) { return badness(a) > badness(b) || (badness(a) == badness(b) && a < b); });
    openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> sampler(*grid);
    size_t confirmed = 0, dips = 0;
    for (size_t m = 0; m < n; ++m) {
      const size_t i = order[m];
      const ref::Ray& r = rays[i];
      const double t_end = std::min(1e3, std::max(std::isfinite(peer[i]) ? peer[i] : 0.0,
                                                  std::isfinite(exact[i]) ? exact[i] : 0.0) + 4 * voxel);
      // Start close to the first answer (the grid's bbox entry is far before); the scan from there on.
      const double t_start = std::max(0.0, std::min(std::isfinite(exact[i]) ? exact[i] : t_end,
                                                    std::isfinite(peer[i]) ? peer[i] : t_end) - 200 * voxel);
      const double step = voxel / 1000;
      double t_scan = std::numeric_limits<double>::infinity();
      for (double t = t_start; t <= t_end; t += step) {
        const glm::dvec3 p = r.origin + t * r.direction;
        if (sampler.wsSample(openvdb::Vec3d(p.x, p.y, p.z)) <= 0) {
          t_scan = t;
          break;
        }
      }
      const bool agree = std::isfinite(t_scan) == std::isfinite(exact[i]) &&
                         (!std::isfinite(t_scan) || std::abs(t_scan - exact[i]) <= 2 * step);
      // A dip thinner than the scan step: the reference's t must be a crossing of the float sampler.
      bool dip = false;
      if (!agree && std::isfinite(exact[i]) && (!std::isfinite(t_scan) || exact[i] < t_scan)) {
        const glm::dvec3 p = r.origin + (exact[i] + 1e-7) * r.direction;
        const glm::dvec3 q = r.origin + (exact[i] - 1e-7) * r.direction;
        dip = sampler.wsSample(openvdb::Vec3d(p.x, p.y, p.z)) <= 0 && sampler.wsSample(openvdb::Vec3d(q.x, q.y, q.z)) > 0;
      }
      confirmed += agree ? 1 : 0;
      dips += dip ? 1 : 0;
      if (m < 5 || (!agree && !dip))
        std::printf("  pixel (%zu, %zu): openvdb %.9g, reference %.9g, dense scan %.9g -> %s\n", i % size_t(res),
                    i / size_t(res), peer[i], exact[i], t_scan,
                    agree ? "reference confirmed" : (dip ? "reference confirmed (dip thinner than the scan step)"
                                                         : "DISAGREES"));
    }
    std::printf("reference check on the %zu worst pixels: %zu confirmed by the scan, %zu thin dips confirmed, %zu disagree\n",
                n, confirmed, dips, n - confirmed - dips);
  }

  if (!image.empty()) {
    std::ofstream f(image, std::ios::binary);
    f << "P5\n" << res << " " << res << "\n255\n";
    const ref::LevelSetReference lsr(*grid);
    for (size_t i = 0; i < rays.size(); ++i) {
      unsigned char g = 0;
      if (std::isfinite(exact[i])) {
        const glm::dvec3 n = glm::normalize(lsr.gradient_at(rays[i].origin + exact[i] * rays[i].direction));
        const double lambert = std::max(0.0, -glm::dot(n, rays[i].direction));
        g = (unsigned char)std::lround(40 + 215 * lambert);
      }
      f.put(char(g));
    }
    std::printf("wrote %s\n", image.c_str());
  }

  std::printf("design-notes anchor (scanned mesh, 512 voxels, 1024x1024, 2 threads): 0.42 s; mean 3.5e-4, "
              "p99 3.9e-3, max 0.096 voxel; no missed pixels\n");
  return 0;
}
