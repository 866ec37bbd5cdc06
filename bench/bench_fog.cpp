// bench_fog: barcast's fog volumes against OpenVDB's vdb_render (run as a process, its own timer) on
// the same .vdb file, camera and light, in one run; every image against barcast's own converged
// reference (16 times finer steps and a 4 times finer shadow lattice, itself checked against a
// half-way refinement). Not part of the tests.
//
//   bench_fog [--vdb FILE.vdb] [--res 512] [--runs 5] [--threads 2] [--translate X,Y,Z --lookat X,Y,Z] [--json FILE]
//
// Without --vdb it makes a fog volume from the benchmark torus knot (bench/levelset_peer.h).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <OpenImageIO/imagebuf.h>
#include <nlohmann/json.hpp>
#include <openvdb/tools/LevelSetUtil.h>

#include "barcast/image_output.h"
#include "barcast/renderer.h"
#include "barcast/vdb_scene.h"
#include "bench_common.h"
#include "levelset_peer.h"

using barcast::bench::peak_rss_mb;
using barcast::bench::upper_median;

namespace {

/// Colour channels as RGB triples, from a frame buffer or an EXR.
std::vector<float> rgb(const barcast::FrameBuffer& fb) {
  std::vector<float> out;
  for (size_t k = 0; k < fb.r.size(); ++k) out.insert(out.end(), {fb.r[k], fb.g[k], fb.b[k]});
  return out;
}
std::vector<float> rgb(const std::string& exr, int w, int h) {
  OIIO::ImageBuf img(exr);
  std::vector<float> out(size_t(w) * h * 3);
  if (!img.read(0, 0, true, OIIO::TypeDesc::FLOAT) || img.spec().width != w || img.spec().height != h)
    throw std::runtime_error(exr + ": cannot read a " + std::to_string(w) + "x" + std::to_string(h) + " image");
  img.get_pixels(OIIO::ROI(0, w, 0, h, 0, 1, 0, 3), OIIO::TypeDesc::FLOAT, out.data());
  return out;
}
double rmse(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t k = 0; k < a.size(); ++k) s += (double(a[k]) - b[k]) * (double(a[k]) - b[k]);
  return std::sqrt(s / double(a.size()));
}
double mean(const std::vector<float>& a) {
  double s = 0;
  for (float v : a) s += v;
  return s / double(a.size());
}
std::string vec(const glm::dvec3& v) {
  char b[128];
  std::snprintf(b, sizeof b, "%.6g,%.6g,%.6g", v.x, v.y, v.z);
  return b;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast fog against vdb_render on one .vdb fog volume: median times and RMSE against a converged image"};
  std::string vdb, json_out, translate, lookat, vdb_render = "vdb_render", work = "bench/results/fog";
  int res = 512, runs = 5, threads = 2;
  app.add_option("--vdb", vdb, "fog volume (default: a fog made from the benchmark torus knot)");
  app.add_option("--res", res, "image width and height")->check(CLI::Range(16, 8192));
  app.add_option("--runs", runs, "timed runs of each (the median is reported)")->check(CLI::Range(1, 100));
  app.add_option("--threads", threads, "threads for both")->check(CLI::Range(1, 256));
  app.add_option("--translate", translate, "camera position X,Y,Z (default: in front of the grid along +z)");
  app.add_option("--lookat", lookat, "camera target X,Y,Z (default: the grid's centre)");
  app.add_option("--vdb-render", vdb_render, "the vdb_render to compare with");
  app.add_option("--work", work, "folder for the images");
  app.add_option("--json", json_out, "also write the results as JSON");
  bool barcast_only = false;
  app.add_flag("--barcast-only", barcast_only, "time barcast's default render only (for tuning)");
  barcast::VolumeQuality quality;
  app.add_option("--max-optical-step", quality.max_optical_step, "barcast's sub-step optical depth (default: the renderer's)");
  CLI11_PARSE(app, argc, argv);
  openvdb::initialize();
  std::filesystem::create_directories(work);

  std::string source = vdb;
  if (vdb.empty()) {
    openvdb::FloatGrid::Ptr g = barcast::peer::make_benchmark_levelset(256);
    openvdb::tools::sdfToFogVolume(*g);
    g->setName("density");
    vdb = work + "/knot_fog.vdb";
    openvdb::io::File(vdb).write({g});
    source = "torus knot level set (256 voxels) through tools::sdfToFogVolume";
  }
  // Framing: vdb_render's command line, computed once and given to both.
  barcast::Volume probe = barcast::load_fog_volume(vdb, "", 0.005);
  const openvdb::FloatGrid& grid = probe.density->grid();
  const openvdb::CoordBBox ib = grid.evalActiveVoxelBoundingBox();
  const openvdb::Vec3d lo = grid.indexToWorld(ib.min()), hi = grid.indexToWorld(ib.max()), c = (lo + hi) * 0.5;
  const double extent = (hi - lo).length();
  if (lookat.empty()) lookat = vec({c.x(), c.y(), c.z()});
  if (translate.empty()) translate = vec({c.x(), c.y(), c.z() + 1.5 * extent});
  auto parse = [](const std::string& s) {
    glm::dvec3 v;
    if (std::sscanf(s.c_str(), "%lf,%lf,%lf", &v.x, &v.y, &v.z) != 3) throw std::runtime_error(s + ": expected X,Y,Z");
    return v;
  };
  barcast::VdbRenderOptions o;
  o.width = o.height = res;
  o.translate = parse(translate), o.lookat = parse(lookat), o.has_lookat = true;
  const barcast::Scene scene = barcast::scene_from_vdb(vdb, o);
  const double grid_mb = double(grid.memUsage()) / 1e6;
  const double bounds_mb = double(scene.volumes[0].density->bounds().memory_bytes()) / 1e6;

  // barcast at its defaults (and with the jittered one-point source, for comparison).
  auto time_barcast = [&](const barcast::Scene& s, const barcast::VolumeQuality& q, barcast::RenderStats& st) {
    barcast::RenderOptions opt;
    opt.threads = threads;
    opt.aovs = barcast::Aovs{true, false, false, false, false};
    opt.volume_quality = q;
    std::vector<double> t;
    barcast::FrameBuffer fb;
    for (int r = 0; r < runs; ++r) {
      barcast::render(s, opt, fb, &st);
      t.push_back(st.render_seconds);
    }
    return std::pair{upper_median(t), rgb(fb)};
  };
  barcast::RenderStats st, st_jitter;
  const double rss_before = peak_rss_mb();
  auto [t_ours, img_ours] = time_barcast(scene, quality, st);
  const double rss_ours = peak_rss_mb();
  if (barcast_only) {
    std::printf("barcast (defaults) %.4f s\n", t_ours);
    return 0;
  }
  barcast::VolumeQuality jitter = quality;
  jitter.jittered_source = true;
  auto [t_jitter, img_jitter] = time_barcast(scene, jitter, st_jitter);

  // vdb_render at its defaults, and with -gain 0 (physical shadows, barcast's model).
  auto run_peer = [&](const std::string& extra, const std::string& name) {
    const std::string out = work + "/" + name + ".exr";
    const std::string cmd = vdb_render + " '" + vdb + "' '" + out + "' -res " + std::to_string(res) + "x" + std::to_string(res) +
                            " -translate " + translate + " -lookat " + lookat + " -cpus " + std::to_string(threads) + " -v " + extra;
    std::vector<double> t;
    for (int r = 0; r < runs; ++r) {
      FILE* p = popen(cmd.c_str(), "r");
      if (!p) throw std::runtime_error("cannot run " + cmd);
      char line[512];
      double sec = -1;
      bool tracing = false;  // its timer for the ray tracing, not for reading or writing files
      while (std::fgets(line, sizeof line, p)) {
        const char* at = std::strstr(line, "completed in ");
        if (tracing && at) sec = std::atof(at + 13);
        tracing = std::strstr(line, "ray-tracing") != nullptr;
      }
      if (pclose(p) != 0 || sec < 0) throw std::runtime_error("failed: " + cmd);
      t.push_back(sec);
    }
    return std::pair{upper_median(t), rgb(out, res, res)};
  };
  auto [t_peer, img_peer] = run_peer("", "vdb_render_defaults");
  auto [t_peer0, img_peer0] = run_peer("-gain 0", "vdb_render_gain0");
  // vdb_render refined until its error approaches barcast's: the speed at equal error.
  auto [t_peer_fine, img_peer_fine] = run_peer("-gain 0 -step 0.125 -shadowstep 0.25", "vdb_render_fine");

  // The converged reference, and a half-way refinement that shows it has converged.
  auto reference = [&](double refine) {
    barcast::Scene s = scene;
    s.volumes[0].shadow_step = 1.0 / refine;
    barcast::RenderOptions opt;
    opt.threads = threads;
    opt.aovs = barcast::Aovs{true, false, false, false, false};
    opt.volume_quality.step_scale = 1.0 / (4 * refine);
    opt.volume_quality.max_optical_step = 0.08 / refine;
    return rgb(barcast::render(s, opt));
  };
  const std::vector<float> ref = reference(4), half = reference(2);
  const double ref_mean = mean(ref);

  std::printf("fog: %s\n  %s, %llu active voxels, grid %.1f MB, barcast bounds %.1f MB, shadow cache %.1f MB (filled lazily)\n",
              source.c_str(), vdb.c_str(), (unsigned long long)grid.activeVoxelCount(), grid_mb, bounds_mb,
              double(st.volumes.cache_bytes) / 1e6);
  std::printf("%dx%d, camera %s looking at %s, %d threads, median of %d runs; RMSE of RGB against barcast's converged image (mean %.4f; "
              "its own distance to the half-way refinement %.5f)\n",
              res, res, translate.c_str(), lookat.c_str(), threads, runs, ref_mean, rmse(half, ref));
  std::printf("%-44s %10s %10s %10s\n", "", "median s", "RMSE", "RMSE/mean");
  auto row = [&](const char* name, double sec, const std::vector<float>& img) {
    std::printf("%-44s %10.4f %10.5f %10.3f\n", name, sec, rmse(img, ref), rmse(img, ref) / ref_mean);
  };
  row("barcast (defaults)", t_ours, img_ours);
  row("barcast (jittered one-point source)", t_jitter, img_jitter);
  row("vdb_render (defaults: -gain 0.2)", t_peer, img_peer);
  row("vdb_render -gain 0 (barcast's shadow model)", t_peer0, img_peer0);
  row("vdb_render -gain 0 -step 0.125 -shadowstep 0.25", t_peer_fine, img_peer_fine);
  std::printf("speed-up over vdb_render defaults: %.2fx; bars culled %llu of %llu tests; peak RSS %.0f MB (%.0f MB before the renders)\n",
              t_peer / t_ours, (unsigned long long)st.volumes.bars_culled, (unsigned long long)st.volumes.bar_tests, rss_ours,
              rss_before);
  if (!json_out.empty()) {
    nlohmann::json j = {{"source", source}, {"vdb", vdb}, {"res", res}, {"threads", threads}, {"runs", runs},
                        {"translate", translate}, {"lookat", lookat},
                        {"grid_mb", grid_mb}, {"bounds_mb", bounds_mb}, {"shadow_cache_mb", double(st.volumes.cache_bytes) / 1e6},
                        {"reference_mean", ref_mean}, {"reference_vs_half_rmse", rmse(half, ref)},
                        {"barcast_s", t_ours}, {"barcast_rmse", rmse(img_ours, ref)},
                        {"barcast_jittered_s", t_jitter}, {"barcast_jittered_rmse", rmse(img_jitter, ref)},
                        {"vdb_render_s", t_peer}, {"vdb_render_rmse", rmse(img_peer, ref)},
                        {"vdb_render_gain0_s", t_peer0}, {"vdb_render_gain0_rmse", rmse(img_peer0, ref)},
                        {"vdb_render_fine_s", t_peer_fine}, {"vdb_render_fine_rmse", rmse(img_peer_fine, ref)},
                        {"peak_rss_mb", rss_ours}, {"rss_before_renders_mb", rss_before},
                        {"bar_tests", st.volumes.bar_tests}, {"bars_culled", st.volumes.bars_culled}};
    std::ofstream(json_out) << j.dump(2) << "\n";
  }
}
