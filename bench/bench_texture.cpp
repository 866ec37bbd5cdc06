// bench_texture: what texturing costs and how accurate each filter mode is. Not part of the tests.
//
//   bench_texture [--scene data/scenes/textures.json] [--runs 7] [--threads 2] [--work DIR] [--samples 32]
//                 [--json FILE] [--no-filters]
//
// (a) The textured showcase scene timed as it is and with every material's texture bindings cleared
//     (same geometry, same lights; the target is a ratio <= 1.5), alternating the two so load
//     drifts hit both, median of --runs renders after a warm-up each; OpenImageIO's cache
//     statistics of one textured frame (every render makes its own texture system, so these are
//     per frame).
// (b) The filter-mode error table of tests/test_texture_filter.cpp (tests/texture_filter_check.h):
//     a checkerboard plane at grazing angles, RMSE / blur / aliasing per filter and angle band
//     against a stratified supersampled box-filter reference.
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "barcast/atomic_file.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "bench_common.h"
#include "texture_filter_check.h"

using barcast::bench::loadavg;
using barcast::bench::median;
using nlohmann::json;

namespace {

/// The scene without textures: every material's bindings cleared, and the texture list emptied so
/// no texture system is even made (nothing else refers to it once no material does).
barcast::Scene untextured(barcast::Scene s) {
  for (barcast::Material& m : s.materials) m.textures = {};
  s.textures.clear();
  return s;
}

json stats_json(const barcast::TextureStats& t) {
  return {{"lookups", t.lookups}, {"bytes_read", t.bytes_read}, {"cache_memory", t.cache_memory},
          {"tiles", t.tiles},     {"files", t.files}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_texture: the cost of texturing the showcase scene, and each filter mode's error at grazing angles"};
  std::string scene_path = "data/scenes/textures.json", work = ".", json_path;
  int threads = 2, runs = 7, samples = 32;
  bool no_filters = false;
  app.add_option("--scene", scene_path, "the textured scene (default data/scenes/textures.json)");
  app.add_option("--runs", runs, "timed renders of each variant after one warm-up (default 7)");
  app.add_option("--threads", threads, "render threads (default 2)");
  app.add_option("--work", work, "folder for the checker texture of the filter table (default .)");
  app.add_option("--samples", samples, "reference samples per pixel axis (default 32)");
  app.add_option("--json", json_path, "write every figure as JSON");
  app.add_flag("--no-filters", no_filters, "skip the filter-mode table");
  CLI11_PARSE(app, argc, argv);

  try {
    json out;
    out["machine"] = {{"hardware_threads", std::thread::hardware_concurrency()}, {"loadavg_before", loadavg()}};
    out["settings"] = {{"scene", scene_path}, {"threads", threads}, {"runs", runs}, {"reference_samples", samples}};
    std::printf("bench_texture: %d threads, median of %d runs after one warm-up; load average %s\n", threads, runs,
                loadavg().c_str());

    // ---- (a) cost of texturing ----
    const barcast::Scene textured = barcast::load_scene(scene_path), plain = untextured(textured);
    barcast::RenderOptions opt;
    opt.threads = threads;
    barcast::FrameBuffer fb;
    barcast::RenderStats st, textured_stats;
    std::vector<double> with_s, without_s;
    barcast::render(textured, opt, fb, &st);  // warm-ups: page cache, allocator
    barcast::render(plain, opt, fb, &st);
    for (int r = 0; r < runs; ++r) {
      barcast::render(textured, opt, fb, &textured_stats);
      with_s.push_back(textured_stats.render_seconds);
      barcast::render(plain, opt, fb, &st);
      without_s.push_back(st.render_seconds);
    }
    const double with = median(with_s), without = median(without_s), ratio = with / without;
    const barcast::TextureStats& ts = textured_stats.textures;
    std::printf("\n(a) %s, %dx%d, %zu textures\n", scene_path.c_str(), textured.width, textured.height,
                textured.textures.size());
    std::printf("  | | median s | min s | max s |\n  |---|---:|---:|---:|\n");
    std::printf("  | with textures | %.4f | %.4f | %.4f |\n", with, *std::min_element(with_s.begin(), with_s.end()),
                *std::max_element(with_s.begin(), with_s.end()));
    std::printf("  | bindings cleared | %.4f | %.4f | %.4f |\n", without,
                *std::min_element(without_s.begin(), without_s.end()), *std::max_element(without_s.begin(), without_s.end()));
    std::printf("  ratio %.3f (target <= 1.5): %s\n", ratio, ratio <= 1.5 ? "met" : "NOT met");
    std::printf("  per textured frame: %llu lookups (%.2f per hit px), %.2f MB read, %.2f MB cache memory, %llu tiles, "
                "%llu files\n",
                (unsigned long long)ts.lookups, textured_stats.hit_pixels ? double(ts.lookups) / double(textured_stats.hit_pixels) : 0.0,
                double(ts.bytes_read) / 1e6, double(ts.cache_memory) / 1e6, (unsigned long long)ts.tiles,
                (unsigned long long)ts.files);
    out["cost"] = {{"scene", scene_path},
                   {"width", textured.width},
                   {"height", textured.height},
                   {"textures", textured.textures.size()},
                   {"with_textures_s", with_s},
                   {"without_textures_s", without_s},
                   {"median_with_s", with},
                   {"median_without_s", without},
                   {"ratio", ratio},
                   {"target_ratio", 1.5},
                   {"hit_pixels", textured_stats.hit_pixels},
                   {"texture_stats_per_frame", stats_json(ts)}};

    // ---- (b) filter modes at grazing angles ----
    if (!no_filters) {
      std::filesystem::create_directories(work);
      const double t0 = barcast::bench::now_seconds();
      const barcast::texcheck::FilterTable t =
          barcast::texcheck::filter_table(work + "/bench_texture_checker.exr", samples, {}, {}, threads);
      std::printf("\n(b) checkerboard plane, 1024^2 float checker of 16^2 squares, 320x240, view angles 59-88.5 deg; "
                  "reference %dx%d jittered samples per pixel (box filter); %.1f s\n",
                  samples, samples, barcast::bench::now_seconds() - t0);
      std::printf("%s", barcast::texcheck::format_table(t).c_str());
      out["filters"] = barcast::texcheck::table_json(t);
    }

    out["machine"]["loadavg_after"] = loadavg();
    if (!json_path.empty()) barcast::write_text_atomically(json_path, out.dump(2) + "\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_texture: %s\n", e.what());
    return 1;
  }
  return 0;
}
