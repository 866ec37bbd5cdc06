// bench_expr: issue 3's benchmark of expression objects. See bench/README.md ("Expression objects").
//
// (a) data/scenes/gyroid_sphere.json at 1024x1024, tolerance 2/1024: median render time (Z and N
//     only, and fully shaded) and the depth error against a dense reference: every pixel's ray
//     marched with expr::eval (the scene's own tape) at `--steps` points over the view depth, the
//     first sign change bisected (tests/exact/expression_reference.h, shared with the test suite's
//     tests/test_render_expr.cpp). The reference is cached in the work folder, keyed by resolution
//     and step count. "graze" rays pass within two steps of a tangency before their first inside
//     sample, "sliver" rays have a first inside run of one sample; there the answer depends on the
//     resolution of either search and the pixel is counted apart, not compared.
// (b) the 1000 spheres of data/scenes/spheres1000.json as one formula (max of r - sqrt(...), positive
//     inside) against the same scene of 1000 sphere objects: medians, ratio, mean tape length per
//     bar size for the formula, and the largest Z difference between the two.
// (c) the evaluators alone on the gyroid's tape: eval_batch per point and eval_interval (with the
//     min/max choices the renderer records) per box, the fastest of several passes.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "barcast/atomic_file.h"
#include "barcast/camera.h"
#include "barcast/expr_eval.h"
#include "barcast/expr_parse.h"
#include "barcast/expr_tape.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "bench_common.h"
#include "expression_reference.h"

using barcast::bench::loadavg;
using barcast::bench::median;
using barcast::bench::now_seconds;
using barcast::bench::read_json;
using barcast::bench::tape_lengths_json;
using barcast::reference::DenseReference;
using barcast::reference::RefPixel;
using nlohmann::json;
namespace ex = barcast::expr;

namespace {

// ------------------------------------------------------------------------------------ timing ---

struct Timing {
  std::vector<double> ms;
  std::vector<double> depth;   ///< of the last run, with double_depth
  barcast::RenderStats stats;  ///< of the last timed run
  double median = 0, min = 0, max = 0;
};

/// One warm-up render, then up to `runs` timed ones into one reused frame buffer; stops early (at
/// least one timed run, no warm-up) once `budget_s` seconds have gone, for renders that take minutes.
Timing time_render(const barcast::Scene& scene, int threads, int runs, barcast::Aovs aovs, double budget_s,
                   bool double_depth = false, bool lower_expressions = true) {
  barcast::RenderOptions opt;
  opt.threads = threads;
  opt.lower_expressions = lower_expressions;
  opt.aovs = aovs;
  opt.double_depth = double_depth;
  Timing t;
  barcast::FrameBuffer fb;
  const double start = now_seconds();
  barcast::render(scene, opt, fb, &t.stats);
  const bool slow = t.stats.render_seconds > budget_s / 2;
  if (slow) t.ms.push_back(t.stats.render_seconds * 1e3);  // the warm-up is the only run
  for (int r = 0; r < runs && !slow && (r == 0 || now_seconds() - start < budget_s); ++r) {
    barcast::render(scene, opt, fb, &t.stats);
    t.ms.push_back(t.stats.render_seconds * 1e3);
  }
  if (double_depth) t.depth.assign(fb.depth.begin(), fb.depth.end());
  t.median = median(t.ms);
  t.min = *std::min_element(t.ms.begin(), t.ms.end());
  t.max = *std::max_element(t.ms.begin(), t.ms.end());
  return t;
}

json to_json(const barcast::RenderStats& s) {
  return {{"render_seconds", s.render_seconds}, {"pixels", s.pixels}, {"hit_pixels", s.hit_pixels},
          {"bar_tests", s.bar_tests}, {"depth_steps", s.depth_steps}, {"point_evals", s.point_evals},
          {"bars_culled", s.bars_culled}, {"tape_instructions", s.tape_instructions},
          {"mean_tape_length", s.mean_tape_length()}, {"unreachable_tolerance", s.unreachable_tolerance},
          {"threads", s.threads}, {"tolerance", s.tolerance},
          {"tape_length_by_bar_size", tape_lengths_json(s.tape_length_by_bar_size)}};
}

json to_json(const Timing& t) {
  return {{"median_ms", t.median}, {"min_ms", t.min}, {"max_ms", t.max}, {"times_ms", t.ms}, {"stats", to_json(t.stats)}};
}

std::vector<double> render_depth(const barcast::Scene& scene, int threads) {
  barcast::RenderOptions opt;
  opt.threads = threads;
  opt.double_depth = true;
  opt.aovs.colour = opt.aovs.position = opt.aovs.id = false;
  const barcast::FrameBuffer fb = barcast::render(scene, opt);
  return std::vector<double>(fb.depth.begin(), fb.depth.end());
}

// ------------------------------------------------------------------------- dense reference ---

/// The reference for every pixel, from `cache` when it holds one for this scene and resolution.
std::vector<RefPixel> dense_reference(const barcast::Scene& scene, const ex::Tape& tape, const std::string& formula,
                                      int steps, const std::string& cache, double& seconds, bool& cached) {
  const int w = scene.width, h = scene.height;
  const size_t n = size_t(w) * size_t(h);
  const std::string key = "barcast-gyroid-reference v1 " + std::to_string(w) + "x" + std::to_string(h) + " steps " +
                          std::to_string(steps) + " " + std::to_string(std::hash<std::string>{}(formula));
  std::vector<RefPixel> px(n);
  {
    std::ifstream in(cache, std::ios::binary);
    std::string line;
    if (in && std::getline(in, line) && line == key) {
      std::vector<uint8_t> kinds(n);
      std::vector<double> zs(n);
      in.read(reinterpret_cast<char*>(kinds.data()), std::streamsize(n));
      in.read(reinterpret_cast<char*>(zs.data()), std::streamsize(n * sizeof(double)));
      if (in) {
        for (size_t k = 0; k < n; ++k) px[k].kind = RefPixel::Kind(kinds[k]), px[k].z = zs[k];
        cached = true;
        seconds = 0;
        return px;
      }
    }
  }
  cached = false;
  const double t0 = now_seconds();
  // |grad f| <= 50 and the bounding ball of radius 0.9, as in tests/test_render_expr.cpp.
  px = DenseReference{tape, 50, steps, 0.9}.pixels(barcast::View(scene.camera, w, h));
  seconds = now_seconds() - t0;
  std::ofstream out(cache, std::ios::binary);
  out << key << "\n";
  std::vector<uint8_t> kinds(n);
  std::vector<double> zs(n);
  for (size_t k = 0; k < n; ++k) kinds[k] = px[k].kind, zs[k] = px[k].z;
  out.write(reinterpret_cast<const char*>(kinds.data()), std::streamsize(n));
  out.write(reinterpret_cast<const char*>(zs.data()), std::streamsize(n * sizeof(double)));
  return px;
}

struct ErrorReport {
  uint64_t compared = 0, ref_hits = 0, ref_misses = 0, grazes = 0, slivers = 0, missed = 0, extra = 0, beyond = 0;
  double mean = 0, p99 = 0, max = 0;
};

ErrorReport measure(const std::vector<double>& depth, const std::vector<RefPixel>& ref, double tol, double step) {
  ErrorReport e;
  std::vector<double> errs;
  for (size_t k = 0; k < ref.size(); ++k) {
    const RefPixel& p = ref[k];
    if (p.kind == RefPixel::Graze) { ++e.grazes; continue; }
    if (p.kind == RefPixel::Sliver) { ++e.slivers; continue; }
    const bool rh = std::isfinite(depth[k]);
    (p.kind == RefPixel::Hit ? e.ref_hits : e.ref_misses) += 1;
    if (p.kind == RefPixel::Hit && !rh) { ++e.missed; continue; }
    if (p.kind == RefPixel::Miss && rh) { ++e.extra; continue; }
    if (!rh) continue;
    double err = std::fabs(depth[k] - p.z);
    errs.push_back(err);
    e.beyond += err > tol + step;
  }
  e.compared = errs.size();
  if (!errs.empty()) {
    double sum = 0;
    for (double v : errs) sum += v;
    e.mean = sum / double(errs.size());
    std::sort(errs.begin(), errs.end());
    e.p99 = errs[std::min(errs.size() - 1, size_t(0.99 * double(errs.size())))];
    e.max = errs.back();
  }
  return e;
}

json to_json(const ErrorReport& e) {
  return {{"compared", e.compared}, {"reference_hits", e.ref_hits}, {"reference_misses", e.ref_misses},
          {"excluded_grazes", e.grazes}, {"excluded_slivers", e.slivers}, {"missed", e.missed}, {"extra", e.extra},
          {"beyond_tolerance_plus_step", e.beyond}, {"mean", e.mean}, {"p99", e.p99}, {"max", e.max}};
}

// ------------------------------------------------------------------------------- 1000 spheres ---

struct Sphere {
  double c[3], r;
};

std::vector<Sphere> spheres_of(const json& doc) {
  std::vector<Sphere> out;
  std::function<void(const json&)> walk = [&](const json& o) {
    const std::string type = o.at("type");
    if (o.contains("transform")) throw std::runtime_error("spheres1000.json: transforms are not supported here");
    if (type == "union" || type == "group") {
      for (const auto& c : o.at("children")) walk(c);
    } else if (type == "sphere") {
      Sphere s{{0, 0, 0}, o.at("radius").get<double>()};
      if (o.contains("center"))
        for (int a = 0; a < 3; ++a) s.c[a] = o["center"][size_t(a)].get<double>();
      out.push_back(s);
    } else {
      throw std::runtime_error("spheres1000.json: expected a union of spheres, got " + type);
    }
  };
  for (const auto& o : doc.at("objects")) walk(o);
  return out;
}

/// max(r - sqrt((x-a)^2+(y-b)^2+(z-c)^2), ...): the union, positive inside, numbers as %.17g.
std::string spheres_formula(const std::vector<Sphere>& spheres) {
  std::string f = "max(";
  const char* v = "xyz";
  for (size_t k = 0; k < spheres.size(); ++k) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%s%.17g - sqrt(", k ? ", " : "", spheres[k].r);
    f += buf;
    for (int a = 0; a < 3; ++a) {
      double c = spheres[k].c[a];
      std::snprintf(buf, sizeof buf, "%s(%c%c%.17g)^2", a ? "+" : "", v[a], c < 0 ? '+' : '-', std::fabs(c));
      f += buf;
    }
    f += ")";
  }
  return f + ")";
}

}  // namespace

// -------------------------------------------------------------------------------- evaluators ---

struct EvaluatorTiming {
  double batch_ns_per_point = 0, interval_ns_per_box = 0;
};

/// The fastest of `passes` passes of each evaluator over fixed inputs: 65,536 points spread over
/// [-1,1]^3 for eval_batch, and 100,000 boxes of a pixel column's size (0.01 wide) along x for
/// eval_interval with choices.
EvaluatorTiming time_evaluators(const ex::Tape& t, int passes) {
  const size_t n = 1 << 16;
  std::vector<double> x(n), y(n), z(n), out(n), scratch;
  for (size_t i = 0; i < n; ++i) {
    // A fixed low-discrepancy spread (no RNG state to keep in step between builds).
    x[i] = std::fmod(double(i) * 0.7548776662466927, 1.0) * 2 - 1;
    y[i] = std::fmod(double(i) * 0.5698402909980532, 1.0) * 2 - 1;
    z[i] = double(i) / double(n) * 2 - 1;
  }
  std::vector<barcast::Interval> is;
  std::vector<uint8_t> choices;
  const int boxes = 100000;
  EvaluatorTiming best{1e300, 1e300};
  double sink = 0;
  for (int p = 0; p < passes; ++p) {
    double t0 = now_seconds();
    ex::eval_batch(t, x.data(), y.data(), z.data(), n, out.data(), scratch);
    best.batch_ns_per_point = std::min(best.batch_ns_per_point, (now_seconds() - t0) * 1e9 / double(n));
    sink += out[n / 2];
    t0 = now_seconds();
    for (int k = 0; k < boxes; ++k) {
      const double c = -1 + 2.0 * k / boxes;
      sink += ex::eval_interval(t, {c, c + 0.01}, {0.3, 0.31}, {-0.2, -0.19}, is, &choices).hi;
    }
    best.interval_ns_per_box = std::min(best.interval_ns_per_box, (now_seconds() - t0) * 1e9 / boxes);
  }
  if (!std::isfinite(sink)) std::fprintf(stderr, "bench_expr: the evaluators returned a non-finite sum\n");
  return best;
}

int main(int argc, char** argv) {
  CLI::App app{"bench_expr: expression objects (issue 3): the gyroid-in-sphere against a dense reference, and 1000 spheres "
               "as one formula against 1000 sphere objects"};
  std::string data = BARCAST_SOURCE_DATA_DIR, work = ".", json_path;
  int threads = 2, runs = 7, res = 1024, steps = 20000;
  double budget = 120;
  bool no_spheres = false, no_gyroid = false;
  app.add_option("--data", data, "data folder (default: the source tree's data/)");
  app.add_option("--work", work, "folder for the cached dense reference (default: .)");
  app.add_option("--threads", threads, "render threads (default 2)");
  app.add_option("--runs", runs, "timed renders after one warm-up (default 7)");
  app.add_option("--res", res, "image width and height (default 1024)");
  app.add_option("--steps", steps, "reference march steps over the view depth (default 20000)");
  app.add_option("--budget", budget,
                 "seconds of timed renders per configuration; a render slower than half of it is timed once (default 120)");
  app.add_flag("--no-spheres", no_spheres, "skip the 1000-sphere comparison");
  app.add_flag("--no-gyroid", no_gyroid, "skip the gyroid");
  app.add_option("--json", json_path, "write every figure as JSON");
  CLI11_PARSE(app, argc, argv);

  try {
    const double t_begin = now_seconds();
    json out;
    out["machine"] = {{"hardware_threads", std::thread::hardware_concurrency()}, {"loadavg_before", loadavg()}};
    out["settings"] = {{"threads", threads}, {"runs", runs}, {"resolution", res}, {"reference_steps", steps}};
    std::printf("bench_expr: %dx%d, %d threads, median of up to %d runs after one warm-up; load average %s\n", res, res,
                threads, runs, loadavg().c_str());
    barcast::Aovs zn;
    zn.colour = zn.position = zn.id = false;

    if (!no_gyroid) {
      // ---- (a) gyroid in sphere ----
      const std::string path = data + "/scenes/gyroid_sphere.json";
      json doc = read_json(path);
      doc["image"] = {{"width", res}, {"height", res}};
      barcast::Scene scene = barcast::parse_scene(doc, path);
      const double tol = scene.tolerance;
      const std::string formula = doc["objects"][0]["formula"];
      ex::Tape tape = ex::negated(ex::parse(formula, {}, "gyroid"));
      Timing t_zn = time_render(scene, threads, runs, zn, budget);
      Timing t_full = time_render(scene, threads, runs, {}, budget);
      double ref_seconds = 0;
      bool cached = false;
      const std::string cache = work + "/gyroid_reference_" + std::to_string(res) + "x" + std::to_string(res) + "_" +
                                std::to_string(steps) + ".bin";
      std::vector<RefPixel> ref = dense_reference(scene, tape, formula, steps, cache, ref_seconds, cached);
      const double step = 2.0 / steps;
      ErrorReport e = measure(render_depth(scene, threads), ref, tol, step);

      const auto& s = t_zn.stats;
      const double px = double(s.pixels);
      std::printf("\n(a) gyroid_sphere.json, %dx%d, tolerance %.6g (tape of %zu instructions)\n", res, res, tol, tape.size());
      std::printf("  | | median ms | min ms | max ms | runs |\n  |---|---:|---:|---:|---:|\n");
      std::printf("  | barcast, Z and N only | %.1f | %.1f | %.1f | %zu |\n", t_zn.median, t_zn.min, t_zn.max, t_zn.ms.size());
      std::printf("  | barcast, all AOVs shaded | %.1f | %.1f | %.1f | %zu |\n", t_full.median, t_full.min, t_full.max,
                  t_full.ms.size());
      std::printf("  | libfive (quoted from the issue, not run here) | 174.5 | | | |\n");
      std::printf("  | fidget 0.5.1 VM (quoted from the issue, not run here) | 354 | | | |\n");
      std::printf("  | target (issue 3) | <= 40 | | | |\n");
      std::printf("  Z and N run: %llu hit px; bar tests %llu (%.3f/px), depth steps %llu (%.2f/px), point evals %llu "
                  "(%.2f/px), bars culled %llu, mean tape length %.1f\n",
                  (unsigned long long)s.hit_pixels, (unsigned long long)s.bar_tests, s.bar_tests / px,
                  (unsigned long long)s.depth_steps, s.depth_steps / px, (unsigned long long)s.point_evals,
                  s.point_evals / px, (unsigned long long)s.bars_culled, s.mean_tape_length());
      std::printf("  mean tape length by bar size:");
      for (auto [size, len] : s.tape_length_by_bar_size) std::printf(" %d:%.1f", size, len);
      std::printf("\n  depth error against the dense reference (%d steps of %.3g over the view depth, bisected; %s):\n", steps,
                  step, cached ? ("cached in " + cache).c_str() : ("computed in " + std::to_string(ref_seconds) + " s").c_str());
      std::printf("    compared %llu hit px: mean %.3g, p99 %.3g, max %.3g; beyond tol + step %llu; missed %llu, extra %llu; "
                  "excluded: %llu grazes, %llu slivers (reference: %llu hits, %llu misses)\n",
                  (unsigned long long)e.compared, e.mean, e.p99, e.max, (unsigned long long)e.beyond,
                  (unsigned long long)e.missed, (unsigned long long)e.extra, (unsigned long long)e.grazes,
                  (unsigned long long)e.slivers, (unsigned long long)e.ref_hits, (unsigned long long)e.ref_misses);
      std::printf("  target <= 40 ms: %s (%.1fx the target; libfive's 174.5 ms is %.1fx faster)\n",
                  t_zn.median <= 40 ? "met" : "NOT met", t_zn.median / 40, t_zn.median / 174.5);
      out["gyroid"] = {{"scene", path}, {"tolerance", tol}, {"tape_instructions", tape.size()},
                       {"z_and_n", to_json(t_zn)}, {"shaded", to_json(t_full)},
                       {"reference", {{"steps", steps}, {"step", step}, {"cache", cache}, {"cached", cached},
                                      {"seconds", ref_seconds}}},
                       {"depth_error", to_json(e)},
                       {"quoted", {{"libfive_ms", 174.5}, {"fidget_0_5_1_vm_ms", 354}, {"target_ms", 40}}}};
    }

    if (!no_spheres) {
      // ---- (b) 1000 spheres: one formula vs sphere objects ----
      const std::string path = data + "/scenes/spheres1000.json";
      json doc = read_json(path);
      doc["image"] = {{"width", res}, {"height", res}};
      std::vector<Sphere> spheres = spheres_of(doc);
      const std::string formula = spheres_formula(spheres);
      json edoc = doc;
      edoc["objects"] = json::array({{{"type", "expression"}, {"formula", formula}}});
      barcast::Scene objects = barcast::parse_scene(doc, path);
      const double l0 = now_seconds();
      barcast::Scene expression = barcast::parse_scene(edoc, "spheres1000 as one formula");
      const double parse_s = now_seconds() - l0;
      const size_t tape_len = ex::parse(formula, {}, "spheres").size();
      // These timed renders also write the double-precision depth (one more channel), compared below:
      // the formula's render takes minutes, so it is not repeated for the depth.
      // The formula twice: as the renderer takes it (lowered to a union of 1000 quadrics when the
      // scene is loaded, expr_lower.h) and through the expression evaluators with tape pruning alone.
      Timing to = time_render(objects, threads, runs, {}, budget, true);
      Timing te = time_render(expression, threads, runs, {}, budget, true);
      Timing tp = time_render(expression, threads, runs, {}, budget, true, /*lower_expressions=*/false);
      struct ZDiff {
        double max = 0;
        uint64_t mask = 0, both = 0;
      };
      auto z_diff = [&](const std::vector<double>& ze) {
        ZDiff d;
        for (size_t k = 0; k < to.depth.size(); ++k) {
          bool ho = std::isfinite(to.depth[k]), he = std::isfinite(ze[k]);
          if (ho != he) { ++d.mask; continue; }
          if (ho) ++d.both, d.max = std::max(d.max, std::fabs(to.depth[k] - ze[k]));
        }
        return d;
      };
      const ZDiff de = z_diff(te.depth), dp = z_diff(tp.depth);
      const double ratio = te.median / to.median, ratio_pruned = tp.median / to.median;
      std::printf("\n(b) spheres1000.json's %zu spheres, %dx%d, all AOVs shaded: one formula (%zu characters, tape of %zu "
                  "instructions, parsed and lowered in %.3f s) against %zu sphere objects\n",
                  spheres.size(), res, res, formula.size(), tape_len, parse_s, spheres.size());
      std::printf("  | | median ms | min ms | runs | bar tests/px | depth steps/px | point evals/px | mean tape length |\n"
                  "  |---|---:|---:|---:|---:|---:|---:|---:|\n");
      for (const auto* t : {&to, &te, &tp}) {
        const auto& s = t->stats;
        const double px = double(s.pixels);
        std::printf("  | %s | %.1f | %.1f | %zu | %.3f | %.2f | %.2f | %.1f |\n",
                    t == &to ? "sphere objects" : t == &te ? "one formula (lowered)" : "one formula, tape pruning only",
                    t->median, t->min, t->ms.size(), s.bar_tests / px, s.depth_steps / px, s.point_evals / px,
                    s.mean_tape_length());
      }
      std::printf("  formula / objects: %.2fx (target <= 2x: %s); with tape pruning only (lowering off): %.1fx\n", ratio,
                  ratio <= 2 ? "met" : "NOT met", ratio_pruned);
      std::printf("  formula's mean tape length by bar size, lowered:");
      for (auto [size, len] : te.stats.tape_length_by_bar_size) std::printf(" %d:%.1f", size, len);
      std::printf("\n  pruning only:");
      for (auto [size, len] : tp.stats.tape_length_by_bar_size) std::printf(" %d:%.1f", size, len);
      std::printf("\n  objects':");
      for (auto [size, len] : to.stats.tape_length_by_bar_size) std::printf(" %d:%.1f", size, len);
      std::printf("\n  Z against the objects' (tolerance %.3g): lowered %llu px hit by both, max |dZ| %.3g, %llu px hit by one "
                  "only; pruning only %llu, %.3g, %llu\n",
                  objects.tolerance, (unsigned long long)de.both, de.max, (unsigned long long)de.mask,
                  (unsigned long long)dp.both, dp.max, (unsigned long long)dp.mask);
      out["spheres1000"] = {{"spheres", spheres.size()}, {"formula_characters", formula.size()},
                            {"formula_tape_instructions", tape_len}, {"parse_seconds", parse_s},
                            {"objects", to_json(to)}, {"formula", to_json(te)}, {"formula_pruning_only", to_json(tp)},
                            {"ratio", ratio}, {"ratio_pruning_only", ratio_pruned},
                            {"max_z_difference", de.max}, {"pixels_hit_by_one_only", de.mask},
                            {"max_z_difference_pruning_only", dp.max}, {"pixels_hit_by_one_only_pruning_only", dp.mask},
                            {"target_ratio", 2}};
    }

    {
      // ---- (c) the evaluators alone ----
      const std::string path = data + "/scenes/gyroid_sphere.json";
      const ex::Tape tape = ex::parse(read_json(path)["objects"][0]["formula"].get<std::string>(), {}, "gyroid");
      const EvaluatorTiming e = time_evaluators(tape, 15);
      std::printf("\n(c) evaluators on the gyroid's tape (%zu instructions), one thread, fastest of 15 passes: eval_batch "
                  "%.1f ns a point (%.2f ns an instruction), eval_interval with choices %.0f ns a box (%.1f ns an "
                  "instruction)\n",
                  tape.size(), e.batch_ns_per_point, e.batch_ns_per_point / double(tape.size()), e.interval_ns_per_box,
                  e.interval_ns_per_box / double(tape.size()));
      out["evaluators"] = {{"tape_instructions", tape.size()}, {"batch_ns_per_point", e.batch_ns_per_point},
                           {"interval_ns_per_box", e.interval_ns_per_box}};
    }

    out["machine"]["loadavg_after"] = loadavg();
    out["wall_seconds"] = now_seconds() - t_begin;
    std::printf("\nload average after: %s; bench wall time %.1f s\n", loadavg().c_str(), now_seconds() - t_begin);
    if (!json_path.empty()) barcast::write_text_atomically(json_path, out.dump(1) + "\n");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_expr: %s\n", e.what());
    return 1;
  }
  return 0;
}
