// bench_levelset: barcast against OpenVDB's LevelSetRayIntersector (what vdb_render uses) on the
// same level set, the same rays and the same machine, in one run; both against the exact first
// crossing of the trilinear interpolant (tests/exact/levelset_reference). Not part of the tests.
//
//   bench_levelset [--voxels 512] [--res 1024] [--runs 7] [--threads 2] [--json FILE]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <nlohmann/json.hpp>

#include "barcast/renderer.h"
#include "bench_common.h"
#include "levelset_peer.h"
#include "levelset_reference.h"

using barcast::bench::seconds_since;
using barcast::bench::upper_median;

namespace {

nlohmann::json errors_json(const barcast::reference::DepthErrors& e) {
  return {{"compared", e.compared}, {"missed", e.missed}, {"extra", e.extra},
          {"mean_voxels", e.mean},  {"p99_voxels", e.p99},   {"max_voxels", e.max}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast vs OpenVDB's LevelSetRayIntersector on one level set: median times and exact depth errors"};
  int voxels = 512, res = 1024, runs = 7, threads = 2;
  std::string json_out;
  app.add_option("--voxels", voxels, "voxels across the level set")->check(CLI::Range(16, 4096));
  app.add_option("--res", res, "image width and height")->check(CLI::Range(16, 8192));
  app.add_option("--runs", runs, "timed runs of each (the median is reported)")->check(CLI::Range(1, 100));
  app.add_option("--threads", threads, "threads for both")->check(CLI::Range(1, 256));
  app.add_option("--json", json_out, "also write the results as JSON");
  CLI11_PARSE(app, argc, argv);
  openvdb::initialize();

  const openvdb::FloatGrid::Ptr grid = barcast::peer::make_benchmark_levelset(voxels);
  const double voxel = grid->voxelSize()[0];
  auto t = std::chrono::steady_clock::now();
  auto object = std::make_shared<const barcast::GridObject>(grid, barcast::GridObject::Kind::LevelSet, 0.0, "bench");
  const double bounds_s = seconds_since(t);

  // A perspective view of the whole object from an oblique direction.
  const openvdb::CoordBBox ib = grid->evalActiveVoxelBoundingBox();
  const openvdb::Vec3d lo = grid->indexToWorld(ib.min()), hi = grid->indexToWorld(ib.max());
  const glm::dvec3 centre(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), 0.5 * (lo.z() + hi.z()));
  const double radius = 0.5 * glm::length(glm::dvec3(hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z()));
  barcast::Scene s;
  s.width = s.height = res;
  s.camera.type = barcast::Camera::Type::Perspective;
  s.camera.fov_y = 40;
  const double dist = 0.8 * radius / std::sin(glm::radians(20.0));
  s.camera.position = centre + dist * glm::normalize(glm::dvec3(0.35, -0.55, 0.75));
  s.camera.look_at = centre;
  s.camera.up = {0, 0, 1};
  s.camera.near = dist - radius * 1.01, s.camera.far = dist + radius * 1.01;
  s.tolerance = 1e-3 * voxel;
  s.materials.push_back(barcast::Material{"default"});
  s.lights.push_back(barcast::Light{});
  barcast::Node n;
  n.kind = barcast::NodeKind::Grid;
  n.grid = object;
  n.id = 1;
  n.material = 0;
  s.root.children.push_back(n);

  barcast::View view(s.camera, res, res);
  std::vector<barcast::reference::Ray> rays;
  rays.reserve(size_t(res) * res);
  for (int j = 0; j < res; ++j)
    for (int i = 0; i < res; ++i) {
      glm::dvec3 o, d;
      view.pixel_ray(i, j, o, d);
      rays.push_back({s.camera.position, d});  // from the eye: the distance barcast writes as Z
    }

  auto time_barcast = [&](barcast::Aovs aovs, std::vector<double>* depth, barcast::RenderStats* stats) {
    barcast::RenderOptions opt;
    opt.threads = threads;
    opt.aovs = aovs;
    opt.double_depth = depth != nullptr;
    barcast::FrameBuffer fb;
    std::vector<double> times;
    for (int r = 0; r < runs + 1; ++r) {  // the first run warms up
      barcast::RenderStats st;
      barcast::render(s, opt, fb, &st);
      if (r > 0) times.push_back(st.render_seconds);
      if (stats) *stats = st;
    }
    if (depth) depth->assign(fb.depth.begin(), fb.depth.end());
    return upper_median(times);
  };
  std::vector<double> ours;
  barcast::RenderStats stats;
  const double full_s = time_barcast(barcast::Aovs{}, &ours, &stats);
  barcast::Aovs zn{false, true, true, false, false};
  const double zn_s = time_barcast(zn, nullptr, nullptr);

  std::vector<double> peer, times;
  for (int r = 0; r < runs + 1; ++r) {
    t = std::chrono::steady_clock::now();
    std::vector<double> z = barcast::peer::openvdb_intersector_distances(*grid, rays, 0.0, threads);
    if (r > 0) times.push_back(seconds_since(t));
    peer = std::move(z);
  }
  const double peer_s = upper_median(times);
  const std::vector<double> exact = barcast::reference::first_crossings(*grid, rays, 0.0);
  const auto e_ours = barcast::reference::depth_errors(ours, exact, voxel);
  const auto e_peer = barcast::reference::depth_errors(peer, exact, voxel);

  const double grid_mb = double(grid->memUsage()) / 1e6, bounds_mb = double(object->bounds().memory_bytes()) / 1e6;
  const double above = stats.grid_bar_tests ? double(stats.grid_bar_tests_above_leaf) / double(stats.grid_bar_tests) : 0;
  std::printf("level set: %d voxels across (voxel %.4g), %llu active voxels, grid %.1f MB, barcast bounds %.1f MB "
              "(%.2fx the grid with it), built in %.3f s\n",
              voxels, voxel, (unsigned long long)grid->activeVoxelCount(), grid_mb, bounds_mb,
              (grid_mb + bounds_mb) / grid_mb, bounds_s);
  std::printf("%dx%d perspective, %d threads, median of %d runs; depth errors in voxels against the exact crossing\n",
              res, res, threads, runs);
  std::printf("%-34s %10s %10s %10s %10s %7s %7s\n", "", "median s", "mean", "p99", "max", "missed", "extra");
  auto row = [](const char* name, double sec, const barcast::reference::DepthErrors& e) {
    std::printf("%-34s %10.4f %10.2e %10.2e %10.2e %7zu %7zu\n", name, sec, e.mean, e.p99, e.max, e.missed, e.extra);
  };
  row("barcast (all AOVs, shaded)", full_s, e_ours);
  row("barcast (Z and N only)", zn_s, e_ours);
  row("OpenVDB LevelSetRayIntersector", peer_s, e_peer);
  std::printf("speed-up: %.1fx (shaded), %.1fx (Z+N); bar tests on the grid: %llu, decided above leaf level: %.0f%%\n",
              peer_s / full_s, peer_s / zn_s, (unsigned long long)stats.grid_bar_tests, 100 * above);
  if (!json_out.empty()) {
    nlohmann::json j = {{"voxels", voxels}, {"res", res}, {"threads", threads}, {"runs", runs},
                        {"grid_mb", grid_mb}, {"bounds_mb", bounds_mb}, {"bounds_seconds", bounds_s},
                        {"barcast_seconds", full_s}, {"barcast_zn_seconds", zn_s}, {"openvdb_seconds", peer_s},
                        {"barcast_errors", errors_json(e_ours)}, {"openvdb_errors", errors_json(e_peer)},
                        {"grid_bar_tests", stats.grid_bar_tests}, {"decided_above_leaf", above}};
    std::ofstream(json_out) << j.dump(2) << "\n";
  }
  return 0;
}
