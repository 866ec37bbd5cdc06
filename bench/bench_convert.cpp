// bench_convert: `barcast convert mesh` against `vdb_tool -mesh2ls` (Debian libopenvdb-tools) on the
// same meshes at the same explicit voxel size, and `barcast batch` throughput on a 100-frame level-set
// sequence. Every command runs as a child process (fork/exec, wait4): wall time and the child's peak
// RSS (ru_maxrss), so both tools pay the same process start, mesh reading and file writing. The
// surface error of both outputs is measured afterwards by one function (barcast::surface_error, the
// same 100,000 area-uniform mesh samples). Not part of the tests.
//
//   bench_convert --barcast build/bin/barcast --meshes DIR/pybullet_data [--runs 5] [--batch-runs 3]
//                 [--dim 256] [--frames 100] [--work DIR] [--json FILE] [--no-batch] [--no-convert]
#include <fcntl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <openvdb/io/File.h>
#include <openvdb/openvdb.h>
#include <glm/common.hpp>
#include <openvdb/tools/LevelSetSphere.h>

#include "barcast/mesh_soup.h"
#include "barcast/mesh_to_level_set.h"
#include "bench_common.h"

namespace fs = std::filesystem;
using barcast::bench::max_rss_mb;
using barcast::bench::median;

namespace {

struct ProcessRun {
  double seconds = 0;  ///< wall time from fork to the child's exit
  double rss_mb = 0;   ///< the child's peak resident set (ru_maxrss, its reaped descendants included)
};

/// Runs argv as a child process (stdout to /dev/null, stderr to `log`); throws if it fails.
ProcessRun run_process(const std::vector<std::string>& argv, const std::string& log) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("fork failed");
  if (pid == 0) {
    const int out = open("/dev/null", O_WRONLY), err = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (out >= 0) dup2(out, 1);
    if (err >= 0) dup2(err, 2);
    execvp(args[0], args.data());
    _exit(127);
  }
  int status = 0;
  rusage ru{};
  if (wait4(pid, &status, 0, &ru) != pid) throw std::runtime_error("wait4 failed");
  ProcessRun r;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.rss_mb = max_rss_mb(ru);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::string cmd;
    for (const std::string& a : argv) cmd += a + " ";
    std::ifstream in(log);
    std::stringstream s;
    s << in.rdbuf();
    throw std::runtime_error("failed (status " + std::to_string(status) + "): " + cmd + "\n" + s.str());
  }
  return r;
}

struct Timed {
  double seconds = 0, min_seconds = 0, max_seconds = 0, rss_mb = 0;
};
Timed run_median(const std::vector<std::string>& argv, int runs, const std::string& log,
                 const std::function<void()>& before = {}) {
  std::vector<double> t, m;
  for (int r = 0; r < runs; ++r) {
    if (before) before();
    const ProcessRun p = run_process(argv, log);
    t.push_back(p.seconds), m.push_back(p.rss_mb);
  }
  return {median(t), *std::min_element(t.begin(), t.end()), *std::max_element(t.begin(), t.end()), median(m)};
}

openvdb::FloatGrid::Ptr first_float_grid(const std::string& path) {
  openvdb::io::File f(path);
  f.open();
  openvdb::GridPtrVecPtr grids = f.getGrids();
  f.close();
  for (const openvdb::GridBase::Ptr& g : *grids)
    if (auto fg = openvdb::gridPtrCast<openvdb::FloatGrid>(g)) return fg;
  throw std::runtime_error(path + ": no float grid");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast convert mesh against vdb_tool -mesh2ls (time, peak RSS, surface error), and barcast batch throughput"};
  std::string barcast = "barcast", vdb_tool = "vdb_tool", vdb_render = "vdb_render", meshes_dir, work = "build/bench-convert", json_out;
  std::vector<std::string> meshes = {"bunny.obj", "franka_panda/meshes/visual/link1.obj", "differential/diff_ring.stl",
                                     "soccerball.obj"};
  int runs = 5, winding_runs = 3, batch_runs = 3, dim = 256, frames = 100, samples = 100000;
  bool no_batch = false, no_convert = false;
  app.add_option("--barcast", barcast, "the barcast executable");
  app.add_option("--vdb-tool", vdb_tool, "the vdb_tool to compare with");
  app.add_option("--vdb-render", vdb_render, "the vdb_render of the batch comparison");
  app.add_option("--meshes", meshes_dir, "folder of the meshes (tests/fetch_scanned_meshes.sh DIR makes DIR/pybullet_data)");
  app.add_option("--mesh", meshes, "meshes, relative to --meshes (default: bunny, link1, diff_ring, soccerball)");
  app.add_option("--runs", runs, "timed runs of each conversion (the median is reported)")->check(CLI::Range(1, 100));
  app.add_option("--winding-runs", winding_runs, "timed runs of barcast --sign winding (slow on big meshes)")
      ->check(CLI::Range(1, 100));
  app.add_option("--batch-runs", batch_runs, "timed runs of each batch")->check(CLI::Range(1, 100));
  app.add_option("--dim", dim, "voxels across the longest side of each mesh's box")->check(CLI::Range(8, 4096));
  app.add_option("--frames", frames, "frames of the batch sequence")->check(CLI::Range(1, 10000));
  app.add_option("--error-samples", samples, "mesh samples of the surface error")->check(CLI::Range(1, 10000000));
  app.add_option("--work", work, "folder for the outputs");
  app.add_option("--json", json_out, "also write the results as JSON");
  app.add_flag("--no-batch", no_batch, "skip the batch throughput");
  app.add_flag("--no-convert", no_convert, "skip the mesh conversions");
  CLI11_PARSE(app, argc, argv);
  openvdb::initialize();
  fs::create_directories(work);
  const std::string log = work + "/stderr.txt";
  nlohmann::json j = {{"runs", runs}, {"winding_runs", winding_runs}, {"batch_runs", batch_runs}, {"dim", dim}, {"error_samples", samples}};

  // ---- 1. Mesh conversions.
  if (!no_convert) {
    if (meshes_dir.empty()) throw std::runtime_error("--meshes is required (or --no-convert)");
    std::printf("mesh to level set at %d voxels across the longest side of the mesh's box, half width 3; median of %d runs "
                "(%d with --sign winding); surface error over %d mesh samples (voxels)\n",
                dim, runs, winding_runs, samples);
    std::printf("%-12s %-30s %9s %9s %9s %12s %8s %8s %8s %8s %7s\n", "mesh", "tool", "median s", "min s", "peak MB",
                "active vox", "mean", "rms", "p99", "max", "outside");
    nlohmann::json rows = nlohmann::json::array();
    for (const std::string& rel : meshes) {
      const std::string path = meshes_dir + "/" + rel;
      if (!fs::exists(path)) {
        std::printf("%-12s missing (%s), skipped\n", fs::path(rel).stem().c_str(), path.c_str());
        continue;
      }
      const std::string stem = fs::path(rel).stem().string();
      barcast::MeshReport report;
      const barcast::TriangleMesh mesh = barcast::read_mesh(path, &report);
      glm::dvec3 lo(1e300), hi(-1e300);
      for (const glm::dvec3& p : mesh.points) lo = glm::min(lo, p), hi = glm::max(hi, p);
      const glm::dvec3 ext = hi - lo;
      const double voxel = std::max({ext.x, ext.y, ext.z}) / dim;
      char vs[64];
      std::snprintf(vs, sizeof vs, "%.17g", voxel);
      const std::string ours = work + "/" + stem + "_barcast.vdb", winding = work + "/" + stem + "_barcast_winding.vdb",
                        peer = work + "/" + stem + "_vdb_tool.vdb";
      // Each tool starts without its output file (an existing output would be overwritten, but the
      // first run would then differ from the others).
      auto remove = [](const std::string& p) { return [p] { fs::remove(p); }; };
      struct Row {
        std::string tool, file;
        std::vector<std::string> argv;
        int runs;
      };
      std::vector<Row> tools = {
          {"barcast convert mesh", ours, {barcast, "convert", "mesh", path, ours, "--voxel-size", vs, "--error-samples", "0", "-q"}, runs},
          {"barcast convert mesh --sign winding", winding,
           {barcast, "convert", "mesh", path, winding, "--voxel-size", vs, "--sign", "winding", "--error-samples", "0", "-q"}, winding_runs},
          {"vdb_tool -mesh2ls", peer,
           {vdb_tool, "-read", path, "-mesh2ls", std::string("voxel=") + vs, "width=3", "-write", peer}, runs},
      };
      nlohmann::json mj = {{"mesh", rel},
                           {"points", mesh.points.size()},
                           {"triangles", mesh.triangles.size()},
                           {"closed", report.closed()},
                           {"holes", report.holes},
                           {"border_edges", report.border_edges},
                           {"non_manifold_edges", report.non_manifold_edges},
                           {"auto_sign", report.closed() ? "flood" : "winding"},
                           {"voxel_size", voxel},
                           {"box_min", {lo.x, lo.y, lo.z}},
                           {"box_max", {hi.x, hi.y, hi.z}},
                           {"tools", nlohmann::json::array()}};
      std::printf("%s: %zu points, %zu triangles, %s (barcast's auto sign: %s), voxel %.6g\n", rel.c_str(), mesh.points.size(),
                  mesh.triangles.size(),
                  report.closed() ? "closed"
                                  : ("open: " + std::to_string(report.holes) + " holes, " + std::to_string(report.non_manifold_edges) +
                                     " non-manifold edges")
                                        .c_str(),
                  report.closed() ? "flood fill" : "winding number", voxel);
      for (const Row& t : tools) {
        Timed tm;
        try {
          tm = run_median(t.argv, t.runs, log, remove(t.file));
        } catch (const std::exception& e) {
          std::printf("%-12s %-30s failed: %s\n", stem.c_str(), t.tool.c_str(), e.what());
          mj["tools"].push_back({{"tool", t.tool}, {"failed", e.what()}});
          continue;
        }
        const openvdb::FloatGrid::Ptr g = first_float_grid(t.file);
        const barcast::SurfaceError err = barcast::surface_error(mesh, *g, samples);
        const auto active = g->activeVoxelCount();
        std::printf("%-12s %-30s %9.3f %9.3f %9.1f %12llu %8.4f %8.4f %8.4f %8.4f %7llu\n", stem.c_str(), t.tool.c_str(), tm.seconds,
                    tm.min_seconds, tm.rss_mb, (unsigned long long)active, err.mean, err.rms, err.p99, err.max,
                    (unsigned long long)err.outside_band);
        mj["tools"].push_back({{"tool", t.tool},
                               {"argv", t.argv},
                               {"runs", t.runs},
                               {"median_s", tm.seconds},
                               {"min_s", tm.min_seconds},
                               {"max_s", tm.max_seconds},
                               {"peak_rss_mb", tm.rss_mb},
                               {"grid", g->getName()},
                               {"active_voxels", active},
                               {"memory_bytes", g->memUsage()},
                               {"surface_error_voxels",
                                {{"samples", err.samples},
                                 {"outside_band", err.outside_band},
                                 {"mean", err.mean},
                                 {"rms", err.rms},
                                 {"p99", err.p99},
                                 {"max", err.max}}}});
      }
      rows.push_back(mj);
    }
    j["convert"] = rows;
  }

  // ---- 2. Batch throughput on a level-set sequence: spheres whose radius grows over the frames.
  if (!no_batch) {
    const std::string seq = work + "/seq";
    fs::create_directories(seq);
    const double voxel = 0.02;
    auto frame_path = [&](int f) {
      char b[32];
      std::snprintf(b, sizeof b, "/seq.%04d.vdb", f);
      return seq + b;
    };
    std::uint64_t seq_bytes = 0;
    for (int f = 1; f <= frames; ++f) {
      const float radius = float(0.6 + 0.4 * (f - 1) / std::max(1, frames - 1));
      openvdb::FloatGrid::Ptr g = openvdb::tools::createLevelSetSphere<openvdb::FloatGrid>(radius, openvdb::Vec3f(0), float(voxel), 3.0f);
      g->setName("surface");
      if (!fs::exists(frame_path(f))) openvdb::io::File(frame_path(f)).write({g});
      seq_bytes += fs::file_size(frame_path(f));
    }
    const std::string render_args = "--res 320x240 --translate 0,0,3";
    const std::string frame_range = "1-" + std::to_string(frames);
    std::printf("\nbatch: %d frames of a level-set sphere (radius 0.6 to 1.0, voxel %.2f, %.1f MB of .vdb in all), rendered "
                "at 320x240 (%s); median of %d runs, each into a fresh folder with --force\n",
                frames, voxel, double(seq_bytes) / 1e6, render_args.c_str(), batch_runs);
    std::printf("%-44s %9s %9s %9s %12s %14s\n", "", "median s", "min s", "peak MB", "frames/min", "s per frame");
    nlohmann::json bj = {{"frames", frames},     {"voxel_size", voxel},     {"sequence_bytes", seq_bytes},
                         {"render_args", render_args}, {"runs", batch_runs}, {"rows", nlohmann::json::array()}};
    auto row = [&](const std::string& name, const Timed& t, int n, const std::vector<std::string>& cmd) {
      std::printf("%-44s %9.3f %9.3f %9.1f %12.1f %14.4f\n", name.c_str(), t.seconds, t.min_seconds, t.rss_mb, 60.0 * n / t.seconds,
                  t.seconds / n);
      bj["rows"].push_back({{"name", name},
                            {"frames", n},
                            {"median_s", t.seconds},
                            {"min_s", t.min_seconds},
                            {"max_s", t.max_seconds},
                            {"peak_rss_mb", t.rss_mb},
                            {"frames_per_minute", 60.0 * n / t.seconds},
                            {"seconds_per_frame", t.seconds / n},
                            {"argv", cmd}});
    };
    // One frame by one barcast process: process start, loading and rendering, what a batch task costs
    // at the least.
    const std::string one_out = work + "/one_frame.png";
    const std::vector<std::string> one = {barcast, "render", frame_path((frames + 1) / 2), "-o", one_out, "--res", "320x240",
                                          "--translate", "0,0,3", "-q"};
    const Timed single = run_median(one, std::max(5, batch_runs), log);
    row("one barcast render (mid-sequence frame)", single, 1, one);
    const std::vector<std::string> one_peer = {vdb_render, frame_path((frames + 1) / 2), work + "/one_frame_vdb_render.png", "-res",
                                               "320x240", "-translate", "0,0,3"};
    row("one vdb_render (the same frame)", run_median(one_peer, std::max(5, batch_runs), log), 1, one_peer);
    // The fixed cost of a barcast process: start, parse the command line, exit.
    const std::vector<std::string> help = {barcast, "--help"};
    row("barcast --help (process start and exit)", run_median(help, std::max(5, batch_runs), log), 1, help);
    for (int jobs : {1, 2}) {
      std::vector<double> t, m;
      std::vector<std::string> cmd;
      for (int r = 0; r < batch_runs; ++r) {
        const std::string out = work + "/batch_j" + std::to_string(jobs) + "_run" + std::to_string(r);
        fs::remove_all(out);
        cmd = {barcast, "batch", "--step", "render", "--input", seq + "/seq.####.vdb", "--output", out + "/seq.####.png",
               "--frames", frame_range, "--args", render_args, "--jobs", std::to_string(jobs), "--force", "-q",
               "--report", work + "/batch_j" + std::to_string(jobs) + ".json"};
        const ProcessRun p = run_process(cmd, log);
        size_t made = 0;
        for (const auto& e : fs::directory_iterator(out)) made += e.path().extension() == ".png";
        if (made != size_t(frames)) throw std::runtime_error(out + ": " + std::to_string(made) + " images, expected " + std::to_string(frames));
        t.push_back(p.seconds), m.push_back(p.rss_mb);
        if (r + 1 < batch_runs) fs::remove_all(out);
      }
      row("barcast batch --jobs " + std::to_string(jobs), {median(t), *std::min_element(t.begin(), t.end()),
                                                            *std::max_element(t.begin(), t.end()), median(m)},
          frames, cmd);
    }
    // The peer's per-frame command over the same frames, one process after another (what a shell loop
    // does; vdb_render has no batch mode).
    {
      std::vector<double> t;
      std::vector<std::string> cmd;
      double rss = 0;
      for (int r = 0; r < batch_runs; ++r) {
        const std::string out = work + "/loop_vdb_render";
        fs::remove_all(out);
        fs::create_directories(out);
        const auto t0 = std::chrono::steady_clock::now();
        for (int f = 1; f <= frames; ++f) {
          char name[32];
          std::snprintf(name, sizeof name, "/seq.%04d.png", f);
          cmd = {vdb_render, frame_path(f), out + name, "-res", "320x240", "-translate", "0,0,3"};
          rss = std::max(rss, run_process(cmd, log).rss_mb);
        }
        t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      }
      row("vdb_render per frame, one after another",
          {median(t), *std::min_element(t.begin(), t.end()), *std::max_element(t.begin(), t.end()), rss}, frames, cmd);
    }
    j["batch"] = bj;
  }

  if (!json_out.empty()) std::ofstream(json_out) << j.dump(2) << "\n";
}
