/// The `barcast` command: thin front end over the library (render a scene, report stats).
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <new>
#include <sstream>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "barcast/atomic_file.h"
#include "barcast/camera.h"
#include "barcast/error.h"
#include "barcast/expression_scene.h"
#include "barcast/file_name.h"
#include "barcast/image_output.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "barcast/vdb_file.h"
#include "barcast/vdb_scene.h"
#include "commands.h"

namespace {

using barcast::Error;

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
  std::string scene, output, positional_output, res, stats, ocio, display, view, aovs;
  int threads = 0;
  double tolerance = -1;
  bool quiet = false;
  // vdb_render's options, for .vdb inputs (strings are parsed like vdb_render's "X,Y,Z").
  std::string camera, translate, rotate, lookat, up, name;
  double fov = 0, focal = 0, aperture = 0, frame = 0, near = 0, far = 0, isovalue = 0;
  // Fog volumes (level sets ignore them, as in vdb_render).
  std::string absorb, scatter, light;
  double step = 0, shadow_step = 0, cutoff = -1, gain = -1;
  bool volume_options() const {
    return !absorb.empty() || !scatter.empty() || !light.empty() || step > 0 || shadow_step > 0 || cutoff >= 0 || gain >= 0;
  }
};

/// vdb_render's single-dash long options, spelled the CLI11 way (and its short -t, -r, -cpus).
void translate_vdb_render_options(std::vector<std::string>& args) {
  static const char* kLong[] = {"res",    "translate", "rotate",   "lookat", "up",     "fov",      "focal",
                                "aperture", "near",    "far",      "name",   "isovalue", "camera", "frame",
                                "absorb", "scatter",   "step",     "shadowstep", "cutoff", "gain", "light"};
  for (std::string& a : args) {
    if (a == "-t") a = "--translate";
    else if (a == "-r") a = "--rotate";
    else if (a == "-cpus") a = "--threads";
    else
      for (const char* k : kLong)
        if (a == std::string("-") + k) a = std::string("--") + k;
  }
}

/// A comma-separated list of numbers, as vdb_render writes vectors; empty when any item is not a number.
std::vector<double> parse_numbers(const std::string& s) {
  std::vector<double> v;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) {
    try {
      size_t used = 0;
      v.push_back(std::stod(item, &used));
      if (used != item.size()) return {};
    } catch (const std::exception&) {
      return {};
    }
  }
  return v;
}

/// "X,Y,Z" as vdb_render reads it: one number sets all three.
glm::dvec3 parse_vec3(const std::string& option, const std::string& s) {
  const std::vector<double> v = parse_numbers(s);
  if (v.size() == 1) return glm::dvec3(v[0]);
  if (v.size() != 3) throw Error("--" + option + " " + s + ": expected X,Y,Z");
  return {v[0], v[1], v[2]};
}

/// vdb_render's -light X,Y,Z[,R,G,B]: the direction towards the light and optionally its colour.
void parse_light(const std::string& s, glm::dvec3& dir, glm::dvec3& colour) {
  const std::vector<double> v = parse_numbers(s);
  if (v.size() != 3 && v.size() != 6) throw Error("--light " + s + ": expected X,Y,Z[,R,G,B]");
  dir = {v[0], v[1], v[2]};
  if (v.size() == 6) colour = {v[3], v[4], v[5]};
}

/// The process's peak resident memory so far (loading, rendering and the frame), in MB.
double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

using barcast::lower_extension;

bool is_vdb(const std::string& path) { return lower_extension(path) == ".vdb"; }

/// WIDTHxHEIGHT (vdb_render also takes WIDTH,HEIGHT).
void parse_res(const std::string& res, int& width, int& height) {
  int w = 0, h = 0;
  char x = 0;
  std::istringstream in(res);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X' && x != ',') || w < 1 || h < 1 || w > (1 << 15) || h > (1 << 15) ||
      !in.eof())
    throw Error("--res " + res + ": expected WIDTHxHEIGHT, e.g. 1920x1080");
  width = w, height = h;
}

barcast::Scene load_input(const RenderArgs& a) {
  if (!is_vdb(a.scene)) {
    for (const auto& [given, option] : {std::pair{!a.camera.empty(), "camera"}, {!a.translate.empty(), "translate"},
                                        {!a.rotate.empty(), "rotate"}, {!a.lookat.empty(), "lookat"}, {!a.up.empty(), "up"},
                                        {!a.name.empty(), "name"}, {a.fov > 0, "fov"}, {a.focal > 0, "focal"},
                                        {a.aperture > 0, "aperture"}, {a.frame > 0, "frame"}, {a.near > 0, "near"},
                                        {a.far > 0, "far"}, {a.isovalue != 0, "isovalue"},
                                        {a.volume_options(), "absorb, --scatter, --light, --step, --shadowstep, --cutoff and --gain"}})
      if (given)
        throw Error(std::string("--") + option +
                    ": only for .vdb inputs (a JSON scene sets its own camera and objects; a .vm model is framed as [-1,1]^3)");
    barcast::Scene scene = lower_extension(a.scene) == ".vm" ? barcast::expression_file_scene(a.scene) : barcast::load_scene(a.scene);
    if (!a.res.empty()) parse_res(a.res, scene.width, scene.height);
    return scene;
  }
  barcast::VdbRenderOptions o;
  if (!a.res.empty()) parse_res(a.res, o.width, o.height);
  if (!a.camera.empty()) o.camera = a.camera;
  if (!a.translate.empty()) o.translate = parse_vec3("translate", a.translate);
  if (!a.rotate.empty()) o.rotate = parse_vec3("rotate", a.rotate), o.has_rotate = true;
  if (!a.lookat.empty()) o.lookat = parse_vec3("lookat", a.lookat), o.has_lookat = true;
  if (!a.up.empty()) o.up = parse_vec3("up", a.up);
  if (a.fov > 0 && a.focal > 0) throw Error("specify --fov or --focal, but not both");
  if (a.fov > 0) o.fov = a.fov;
  if (a.focal > 0) o.focal = a.focal;
  if (a.aperture > 0) o.aperture = a.aperture;
  if (a.frame > 0) o.frame = a.frame;
  if (a.near > 0) o.near = a.near;
  if (a.far > 0) o.far = a.far;
  o.name = a.name;
  o.isovalue = a.isovalue;
  if (!a.absorb.empty()) o.absorb = parse_vec3("absorb", a.absorb);
  if (!a.scatter.empty()) o.scatter = parse_vec3("scatter", a.scatter);
  if (!a.light.empty()) parse_light(a.light, o.light_dir, o.light_color);
  if (a.step > 0) o.step = a.step;
  if (a.shadow_step > 0) o.shadow_step = a.shadow_step;
  if (a.cutoff >= 0) o.cutoff = a.cutoff;
  if (a.gain >= 0) o.gain = a.gain;
  barcast::Scene scene = barcast::scene_from_vdb(a.scene, o);
  if (!scene.volumes.empty() && o.gain != 0 && !a.quiet)
    std::cerr << "barcast: note: shadows in fog are physical; vdb_render's -gain " << o.gain
              << " (weaker extinction along shadow rays) is not applied\n";
  return scene;
}

/// --aovs: a comma-separated subset of rgba,z,n,p,id; empty means all for EXR, rgba otherwise.
barcast::Aovs parse_aovs(const std::string& list, const std::string& output) {
  const std::string ext = lower_extension(output);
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

int run_render(RenderArgs a) {
  auto t0 = std::chrono::steady_clock::now();
  if (!a.output.empty() && !a.positional_output.empty())
    throw Error("two outputs given (" + a.output + " and " + a.positional_output + "); give one");
  if (a.output.empty()) a.output = a.positional_output;
  if (a.output.empty()) throw Error("no output image given (-o OUT, or as the second argument like vdb_render)");
  barcast::check_image_path(a.output);
  const barcast::Aovs aovs = parse_aovs(a.aovs, a.output);  // a bad list is refused before loading
  barcast::Scene scene = load_input(a);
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
              << " pixels could not be certified within the tolerance " << st.tolerance
              << ": the view's depth resolution there is coarser (raise near or lower far), or rounding decides"
                 " where rays graze a surface (a coarser tolerance)\n";
  if (!a.stats.empty()) {
    nlohmann::json tape_lengths = nlohmann::json::object();
    for (auto [size, length] : st.tape_length_by_bar_size) tape_lengths[std::to_string(size)] = length;
    nlohmann::json tests_by_size = nlohmann::json::object();
    for (auto [size, tests] : st.bar_tests_by_bar_size) tests_by_size[std::to_string(size)] = tests;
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
                        {"bar_tests_by_bar_size", tests_by_size},
                        {"grid_bar_tests", st.grid_bar_tests},
                        {"grid_bar_tests_decided_above_leaf_level",
                         st.grid_bar_tests ? double(st.grid_bar_tests_above_leaf) / double(st.grid_bar_tests) : 0.0},
                        {"height_bar_tests", st.height_bar_tests},
                        {"height_bar_tests_decided_above_cell_level",
                         st.height_bar_tests ? double(st.height_bar_tests_above_cells) / double(st.height_bar_tests) : 0.0},
                        {"threads", st.threads},
                        {"peak_rss_mb", peak_rss_mb()}};
    if (!scene.volumes.empty()) {
      const barcast::VolumeStats& v = st.volumes;
      j["fog"] = {{"bar_tests", v.bar_tests},
                  {"bars_culled", v.bars_culled},
                  {"pixels_integrated", v.pixels},
                  {"cells", v.counters.cells},
                  {"substeps", v.counters.substeps},
                  {"shadow_marches", v.counters.shadow_marches},
                  {"setup_seconds", v.setup_seconds},
                  {"shadow_cache_bytes", v.cache_bytes}};
    }
    if (!scene.textures.empty()) {
      const barcast::TextureStats& t = st.textures;
      j["textures"] = {{"image_lookups", t.lookups},
                       {"bytes_read", t.bytes_read},
                       {"cache_memory_bytes", t.cache_memory},
                       {"tiles", t.tiles},
                       {"files", t.files}};
    }
    barcast::write_text_atomically(a.stats, j.dump(2) + "\n");
  }
  if (!a.quiet)
    std::cerr << "barcast: " << a.output << ": " << scene.width << "x" << scene.height << ", " << st.hit_pixels
              << " pixels hit, " << st.render_seconds << " s\n";
  return 0;
}

/// `barcast info`: the grids of a .vdb file, from its metadata alone.
int run_info(const std::string& path, bool json) {
  const std::vector<barcast::VdbGridInfo> grids = barcast::read_vdb_info(path);
  if (json)
    std::cout << nlohmann::json{{"file", path}, {"grids", barcast::info_json(grids)}}.dump(2) << "\n";
  else
    std::cout << barcast::format_info(path, grids);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast: recursive multi-level ray casting of freeform surfaces, CSG and OpenVDB volumes"};
  app.require_subcommand(1);
  RenderArgs ra;
  CLI::App* render = app.add_subcommand("render", "Render a JSON scene or a .vdb file to an image (.exr AOVs or display-referred .png/.tif/.jpg)");
  render->add_option("scene", ra.scene, "Scene file (.json, see docs/scene-format.md), a .vdb file (a level set as a surface, other float grids as fog, framed as vdb_render does) or a fidget .vm model (negative inside, an orthographic view of [-1,1]^3 at 1024x1024)")->required();
  render->add_option("output", ra.positional_output, "Output image, as vdb_render takes it (or -o)");
  render->add_option("-o,--output", ra.output, "Output image: .exr (R,G,B,A,Z,N,P,id float channels) or .png/.tif/.jpg");
  render->add_option("--res", ra.res, "Image size WIDTHxHEIGHT (default: the scene's; 1920x1080 for .vdb)");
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
  // vdb_render's options (single-dash spellings work too: -res, -translate, -lookat, ...).
  const std::string vdb = ".vdb input (vdb_render's meaning)";
  render->add_option("--camera", ra.camera, "Camera type, persp[ective] or ortho[graphic] (default: perspective); " + vdb)->group("vdb_render options");
  render->add_option("-t,--translate", ra.translate, "Camera position X,Y,Z (default: 0,0,0); " + vdb)->group("vdb_render options");
  render->add_option("-r,--rotate", ra.rotate, "Camera rotation in degrees about X, then Y, then Z; " + vdb)->group("vdb_render options");
  render->add_option("--lookat", ra.lookat, "Point the camera at X,Y,Z (default: the centre of the grid's active voxels); " + vdb)->group("vdb_render options");
  render->add_option("--up", ra.up, "Up vector with --lookat (default: 0,1,0); " + vdb)->group("vdb_render options");
  render->add_option("--fov", ra.fov, "Horizontal field of view in degrees (default: from focal and aperture, 44.8); " + vdb)->group("vdb_render options")->check(CLI::Range(0.001, 179.0));
  render->add_option("--focal", ra.focal, "Focal length in mm (default: 50); " + vdb)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--aperture", ra.aperture, "Horizontal aperture in mm (default: 41.2152); " + vdb)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--frame", ra.frame, "Orthographic frame width in world units (default: 1); " + vdb)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--near", ra.near, "Near plane depth (default: 0.001); " + vdb)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--far", ra.far, "Far plane depth (default: none; the grid's bounds limit it); " + vdb)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--name", ra.name, "Grid to render (default: the first float grid); " + vdb)->group("vdb_render options");
  render->add_option("--isovalue", ra.isovalue, "Level-set isovalue in world units (default: 0); " + vdb)->group("vdb_render options");
  const std::string fog = "; fog volumes (level sets ignore it, as in vdb_render)";
  render->add_option("--absorb", ra.absorb, "Absorption coefficients R,G,B per voxel (default: 0.1)" + fog)->group("vdb_render options");
  render->add_option("--scatter", ra.scatter, "Scattering coefficients R,G,B per voxel (default: 1.5)" + fog)->group("vdb_render options");
  render->add_option("--light", ra.light, "Direction towards the light X,Y,Z and optionally its colour ,R,G,B (default: 0.3,0.3,0,0.7,0.7,0.7)" + fog)->group("vdb_render options");
  render->add_option("--step", ra.step, "Longest step between light samples along a ray, in voxels (default: 1; the optical depth is integrated exactly per cell)" + fog)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--shadowstep", ra.shadow_step, "Spacing of the shadow cache's lattice in voxels (default: 1; vdb_render's shadow-ray step defaults to 3)" + fog)->group("vdb_render options")->check(CLI::PositiveNumber);
  render->add_option("--cutoff", ra.cutoff, "Density below which cells are empty, and transmittance (|T|^2) at which rays stop (default: 0.005)" + fog)->group("vdb_render options")->check(CLI::NonNegativeNumber);
  render->add_option("--gain", ra.gain, "Accepted for vdb_render command lines; barcast's shadows are physical (gain 0)" + fog)->group("vdb_render options")->check(CLI::NonNegativeNumber);
  // barcast info FILE.vdb [--json]
  std::string info_file;
  bool info_as_json = false;
  CLI::App* info = app.add_subcommand("info", "Describe the grids of a .vdb file from its metadata (no voxels are read)");
  info->add_option("file", info_file, "The .vdb file")->required();
  info->add_flag("--json", info_as_json, "Print JSON ({\"file\", \"grids\": [...]}) instead of a table");
  barcast::cli::add_convert_command(app);
  barcast::cli::add_batch_command(app, argv[0]);
  barcast::cli::add_texture_command(app);
  std::vector<std::string> args(argv + 1, argv + argc);
  translate_vdb_render_options(args);
  std::reverse(args.begin(), args.end());  // CLI11 takes a vector in reverse order
  try {
    app.parse(args);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    if (*info) return run_info(info_file, info_as_json);
    if (*render) return run_render(ra);
    if (barcast::cli::convert_command_given()) return barcast::cli::run_convert_command();
    if (barcast::cli::batch_command_given()) return barcast::cli::run_batch_command();
    if (barcast::cli::texture_command_given()) return barcast::cli::run_texture_command();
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
