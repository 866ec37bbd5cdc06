/// The `barcast` command: thin front end over the library (render a scene, report stats).
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <new>
#include <sstream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "barcast/camera.h"
#include "barcast/error.h"
#include "barcast/image_output.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"

namespace {

using barcast::Error;

/// Writes `text` to `path` through a temporary file renamed on success.
void write_text_atomically(const std::string& path, const std::string& text) {
  std::filesystem::path p(path);
  std::filesystem::path tmp = p.parent_path() / ("." + p.filename().string() + ".tmp-" + std::to_string(getpid()));
  {
    std::ofstream out(tmp);
    out << text;
    out.close();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error(path + ": cannot write file");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, p, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error(path + ": cannot write file (" + ec.message() + ")");
  }
}

/// A one-line progress bar on stderr, shown only for renders that last.
class ProgressBar {
 public:
  explicit ProgressBar(bool enabled) : enabled_(enabled), start_(std::chrono::steady_clock::now()) {}
  void update(double f) {
    if (!enabled_) return;
    auto now = std::chrono::steady_clock::now();
    double elapsed = std::chrono::duration<double>(now - start_).count();
    if (elapsed < 0.5) return;
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (!lock || elapsed - last_ < 0.1) return;
    last_ = elapsed;
    shown_ = true;
    int w = 40, n = int(f * w);
    std::fprintf(stderr, "\r[%s%s] %3d%%  %.1fs", std::string(size_t(n), '=').c_str(),
                 std::string(size_t(w - n), ' ').c_str(), int(f * 100), elapsed);
    std::fflush(stderr);
  }
  void finish() {
    if (shown_) std::fprintf(stderr, "\r%60s\r", "");
  }

 private:
  bool enabled_;
  std::chrono::steady_clock::time_point start_;
  std::mutex mutex_;
  double last_ = 0;
  bool shown_ = false;
};

struct RenderArgs {
  std::string scene, output, res, stats, ocio, display, view, aovs;
  int threads = 0;
  double tolerance = -1;
  bool quiet = false;
};

/// --aovs: a comma-separated subset of rgba,z,n,p,id; empty means all for EXR, rgba otherwise.
barcast::Aovs parse_aovs(const std::string& list, const std::string& output) {
  std::string ext = std::filesystem::path(output).extension().string();
  for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  barcast::Aovs a;
  if (list.empty()) {
    if (ext != ".exr") a.depth = a.normal = a.position = a.id = false;
    return a;
  }
  a = barcast::Aovs{false, false, false, false, false};
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');) {
    if (item == "rgba") a.colour = true;
    else if (item == "z") a.depth = true;
    else if (item == "n") a.normal = true;
    else if (item == "p") a.position = true;
    else if (item == "id") a.id = true;
    else throw Error("--aovs " + list + ": unknown AOV \"" + item + "\" (expected a comma-separated list of rgba, z, n, p, id)");
  }
  if (ext != ".exr" && (!a.colour || a.depth || a.normal || a.position || a.id))
    throw Error("--aovs " + list + ": " + output + " is a display image, which holds rgba only; write .exr for other AOVs");
  return a;
}

int run_render(const RenderArgs& a) {
  auto t0 = std::chrono::steady_clock::now();
  barcast::check_image_path(a.output);
  const barcast::Aovs aovs = parse_aovs(a.aovs, a.output);  // a bad list is refused before loading
  barcast::Scene scene = barcast::load_scene(a.scene);
  if (!a.res.empty()) {
    int w = 0, h = 0;
    char x = 0;
    std::istringstream in(a.res);
    if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || w < 1 || h < 1 || w > (1 << 15) || h > (1 << 15) || !in.eof())
      throw Error("--res " + a.res + ": expected WIDTHxHEIGHT, e.g. 1920x1080");
    scene.width = w, scene.height = h;
  }
  barcast::ImageWriteOptions io;
  io.ocio_config = a.ocio, io.display = a.display, io.view = a.view;
  for (int c = 0; c < 3; ++c) io.background[c] = float(scene.background[c]);
  io.set_camera(barcast::View(scene.camera, scene.width, scene.height));
  double load_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  ProgressBar bar(!a.quiet && isatty(2));
  barcast::RenderOptions opt;
  opt.aovs = aovs;
  opt.threads = a.threads;
  opt.tolerance = a.tolerance;
  opt.progress = [&](double f) { bar.update(f); };
  barcast::RenderStats st;
  barcast::FrameBuffer fb = barcast::render(scene, opt, &st);
  bar.finish();
  barcast::write_image(fb, a.output, io);
  if (st.unreachable_tolerance && !a.quiet)
    std::cerr << "barcast: warning: " << st.unreachable_tolerance
              << " pixels could not reach the tolerance " << st.tolerance
              << ": the depth resolution of the view there is coarser (raise near or lower far)\n";
  if (!a.stats.empty()) {
    nlohmann::json tape_lengths = nlohmann::json::object();
    for (auto [size, length] : st.tape_length_by_bar_size) tape_lengths[std::to_string(size)] = length;
    nlohmann::json j = {{"scene", a.scene},
                        {"output", a.output},
                        {"width", scene.width},
                        {"height", scene.height},
                        {"tolerance", st.tolerance},
                        {"render_seconds", st.render_seconds},
                        {"load_seconds", load_seconds},
                        {"pixels", st.pixels},
                        {"hit_pixels", st.hit_pixels},
                        {"bar_tests", st.bar_tests},
                        {"depth_steps", st.depth_steps},
                        {"point_evals", st.point_evals},
                        {"bars_culled", st.bars_culled},
                        {"mean_tape_length", st.mean_tape_length()},
                        {"unreachable_tolerance_pixels", st.unreachable_tolerance},
                        {"mean_tape_length_by_bar_size", tape_lengths},
                        {"threads", st.threads}};
    write_text_atomically(a.stats, j.dump(2) + "\n");
  }
  if (!a.quiet)
    std::cerr << "barcast: " << a.output << ": " << scene.width << "x" << scene.height << ", " << st.hit_pixels
              << " pixels hit, " << st.render_seconds << " s\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast: recursive multi-level ray casting of freeform surfaces, CSG and OpenVDB volumes"};
  app.require_subcommand(1);
  RenderArgs ra;
  CLI::App* render = app.add_subcommand("render", "Render a JSON scene to an image (.exr AOVs or display-referred .png/.tif/.jpg)");
  render->add_option("scene", ra.scene, "Scene file (.json, see docs/scene-format.md)")->required();
  render->add_option("-o,--output", ra.output, "Output image: .exr (R,G,B,A,Z,N,P,id float channels) or .png/.tif/.jpg")->required();
  render->add_option("--res", ra.res, "Image size WIDTHxHEIGHT (default: the scene's)");
  render->add_option("--threads", ra.threads, "Worker threads (default: all cores); the image does not depend on it")
      ->check(CLI::NonNegativeNumber);
  render->add_option("--tolerance", ra.tolerance, "Depth tolerance along the ray in world units (default: the scene's)")
      ->check(CLI::PositiveNumber);
  render->add_option("--stats", ra.stats, "Write render statistics as JSON to this file");
  render->add_option("--aovs", ra.aovs,
                     "AOVs to render, comma-separated from rgba,z,n,p,id (default: all for .exr, rgba otherwise); "
                     "without rgba no shading is done");
  render->add_option("--ocio", ra.ocio, "OpenColorIO config for display outputs (default: $OCIO, else barcast's own)");
  render->add_option("--display", ra.display, "OCIO display (default: the config's default)");
  render->add_option("--view", ra.view, "OCIO view (default: the display's default)");
  render->add_flag("-q,--quiet", ra.quiet, "No progress bar or summary on stderr");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (*render) return run_render(ra);
  } catch (const Error& e) {
    std::cerr << "barcast: error: " << e.what() << "\n";
    return 2;
  } catch (const std::bad_alloc&) {
    std::cerr << "barcast: error: out of memory (a 1024x1024 frame needs 48 MB; try a smaller --res)\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "barcast: internal error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
