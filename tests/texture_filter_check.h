// The texture filtering accuracy check that tests/test_texture_filter.cpp asserts on and
// bench/bench_texture.cpp reports: a checkerboard plane seen at grazing angles, rendered with each
// filter mode, against an analytic, converged box-filtered reference.
//
// Header-only (inline functions) so that the test and the bench build the same code without another
// library target; needs barcast, OpenImageIO, TBB and nlohmann_json.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/geometric.hpp>
#include <glm/trigonometric.hpp>
#include <nlohmann/json.hpp>
#include <OpenImageIO/imageio.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "barcast/camera.h"
#include "barcast/mapping.h"
#include "barcast/renderer.h"
#include "barcast/scene.h"
#include "barcast/scene_json.h"

namespace barcast::texcheck {

/// The checker image: `size` x `size` float texels, `squares` x `squares` squares of 0 and 1.
/// Float (not 8-bit) so no transfer function or quantisation stands between the texel and the
/// reference; large squares (64 texels) so bilinear magnification blurs an edge over 1/64 of a
/// square only, which is negligible against what minification does.
struct Checker {
  int size = 1024, squares = 16;

  /// Texel (column i, row j) as the image stores it: row 0 is the image's top.
  float texel(int i, int j) const {
    const int per = size / squares;
    return float(((i / per) + (j / per)) % 2);
  }
  /// The texture's value at T coordinates (u, v), exactly as OIIO's texel grid defines it: s = u,
  /// t = 1 - v (texture_shader.cpp), periodic wrap, texel i covering s in [i/size, (i+1)/size).
  double at(double u, double v) const {
    const double s = u - std::floor(u), t0 = 1 - v, t = t0 - std::floor(t0);
    const int i = std::min(int(s * size), size - 1), j = std::min(int(t * size), size - 1);
    return texel(i, j);
  }
  void write(const std::string& path) const {
    std::vector<float> px(size_t(size) * size_t(size));
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) px[size_t(j) * size_t(size) + size_t(i)] = texel(i, j);
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw std::runtime_error(path + ": " + OIIO::geterror());
    OIIO::ImageSpec spec(size, size, 1, OIIO::TypeDesc::FLOAT);
    spec.attribute("oiio:ColorSpace", "Linear");
    if (!out->open(path, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, px.data()) || !out->close())
      throw std::runtime_error(path + ": " + out->geterror());
  }
};

/// The filter modes in the order the tables list them.
inline const std::array<const char*, 4> kFilters = {"nearest", "bilinear", "trilinear", "anisotropic"};

/// The view: camera 1 above the plane y = 0, pitched 16.25 degrees down with a 29.5 degree vertical
/// field, so the pixel rays meet the plane from about 59 degrees (bottom row) to 88.5 degrees (top
/// row) off its normal. A 0.8 world-unit texture repeat makes a square 0.05 wide: at 80 degrees a
/// pixel covers about 1.4 squares in depth and 0.25 across (anisotropy 1/cos = 5.8), so 75-85 is
/// where the filters differ most. The checker is turned 30 degrees about the plane's normal so its
/// edges line up with neither the pixel rows nor columns.
struct PlaneSetup {
  int width = 320, height = 240;
  double pitch_deg = 16.25, fov_deg = 29.5, eye_height = 1, repeat = 0.8, turn_deg = 30;
};

/// The scene: an infinite plane (half_space) with the checker in planar mapping, shaded by ambient
/// light only (ambient 1, diffuse 0, specular 0, ambient_light 1, no lights), so a pixel's colour is
/// the filtered texture value itself.
inline nlohmann::json plane_scene(const PlaneSetup& ps, const std::string& texture_file, const std::string& filter) {
  using nlohmann::json;
  const double p = glm::radians(ps.pitch_deg);
  return {
      {"image", {{"width", ps.width}, {"height", ps.height}}},
      // Quadric rays are solved in closed form; a tight tolerance keeps hit points exact anyway.
      {"tolerance", 1e-6},
      {"background", {0, 0, 0}},
      {"ambient_light", {1, 1, 1}},
      {"camera",
       {{"type", "perspective"},
        {"position", {0, ps.eye_height, 0}},
        {"look_at", {0, ps.eye_height - std::sin(p), -std::cos(p)}},
        {"fov", ps.fov_deg},
        {"near", 0.05},
        {"far", 400}}},
      // Mapping frame: x, y scaled by the repeat, its xy plane turned onto the world's xz plane
      // (u = x, v = z before the turn about y).
      {"textures",
       {{"checker",
         {{"type", "image"},
          {"file", texture_file},
          {"filter", filter},
          {"colorspace", "linear"},
          {"mapping",
           {{"type", "planar"}, {"transform", {{"rotate", {90, ps.turn_deg, 0}}, {"scale", ps.repeat}}}}}}}}},
      {"materials",
       {{"checker",
         {{"color", {1, 1, 1}}, {"ambient", 1}, {"diffuse", 0}, {"specular", 0}, {"textures", {{"color", "checker"}}}}}}},
      {"lights", json::array()},
      {"objects", json::array({{{"type", "half_space"}, {"normal", {0, 1, 0}}, {"point", {0, 0, 0}}, {"material", "checker"}}})}};
}

/// Per pixel of the plane view: the angle (degrees) between the centre ray and the plane's normal.
inline std::vector<double> view_angles(const Scene& scene) {
  const View view(scene.camera, scene.width, scene.height);
  std::vector<double> a(size_t(scene.width) * size_t(scene.height));
  for (int j = 0; j < scene.height; ++j)
    for (int i = 0; i < scene.width; ++i) {
      const double x = view.pixel_x(i), y = view.pixel_y(j);
      const glm::dvec3 d = glm::normalize(view.to_world(x, y, 1) - view.to_world(x, y, -1));
      a[size_t(j) * size_t(scene.width) + size_t(i)] = glm::degrees(std::acos(std::min(1.0, std::fabs(d.y))));
    }
  return a;
}

/// The reference image: per pixel, the mean of the checker over the pixel's square in M (a box
/// pixel filter), by n x n stratified jittered samples, each a ray-plane intersection of barcast's
/// View mapped through the scene's own mapping (a half_space's object frame is the world's).
/// Deterministic: every pixel's jitter comes from a hash of (seed, pixel), whatever the threads.
/// `rows_step` > 1 computes only every rows_step-th row (the others stay NaN): for convergence
/// checks at high sample counts.
inline std::vector<double> reference(const Scene& scene, const Checker& ck, int n, uint64_t seed, int rows_step = 1) {
  const View view(scene.camera, scene.width, scene.height);
  const Mapping& mapping = scene.textures.at(0).mapping;
  const int w = scene.width, h = scene.height;
  std::vector<double> out(size_t(w) * size_t(h), std::nan(""));
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    for (int j = rows.begin(); j < rows.end(); ++j) {
      if (j % rows_step) continue;
      for (int i = 0; i < w; ++i) {
        // splitmix64 per pixel and sample: cheap, well mixed, independent of the schedule.
        uint64_t state = seed ^ (uint64_t(j) * uint64_t(w) + uint64_t(i)) * 0x9E3779B97F4A7C15ull;
        auto uniform = [&state] {
          uint64_t z = (state += 0x9E3779B97F4A7C15ull);
          z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
          z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
          return double((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
        };
        double sum = 0;
        std::array<MappedPoint, 3> mp;
        for (int b = 0; b < n; ++b)
          for (int a = 0; a < n; ++a) {
            const double x = -1 + 2 * (i + (a + uniform()) / n) / w, y = 1 - 2 * (j + (b + uniform()) / n) / h;
            const glm::dvec3 o = view.to_world(x, y, -1), d = view.to_world(x, y, 1) - o;
            const glm::dvec3 hit = o + (-o.y / d.y) * d;  // the plane y = 0
            map_point(mapping, hit, {0, 1, 0}, mp);
            sum += ck.at(mp[0].uvw.x, mp[0].uvw.y);
          }
        out[size_t(j) * size_t(w) + size_t(i)] = sum / (double(n) * n);
      }
    }
  });
  return out;
}

/// The rendered colour (red; the image is grey) of the plane view with one filter mode.
inline std::vector<double> render_plane(const nlohmann::json& doc, int threads = 2) {
  RenderOptions o;
  o.threads = threads;
  const FrameBuffer fb = render(parse_scene(doc, "texture filter check"), o);
  return std::vector<double>(fb.r.begin(), fb.r.end());
}

struct BandMetrics {
  double lo = 0, hi = 0;  ///< view angles, degrees
  size_t pixels = 0;
  double rmse = 0;        ///< vs the reference
  /// Contrast lost: 1 - std(result) / std(reference), 0 when the result has as much contrast or
  /// more (more is not blur; it is aliasing, measured below).
  double blur = 0;
  /// RMS of result - (a reference + b) for the least-squares a, b: what the true signal, scaled and
  /// offset, does not explain (moire, noise, wrong-frequency detail).
  double aliasing = 0;
  double std_result = 0, std_reference = 0;
};

/// Metrics over the pixels whose view angle is in [lo, hi) and whose reference is known.
inline BandMetrics band_metrics(const std::vector<double>& result, const std::vector<double>& ref,
                                const std::vector<double>& angle, double lo, double hi) {
  BandMetrics m;
  m.lo = lo, m.hi = hi;
  double sr = 0, sf = 0, srr = 0, sff = 0, srf = 0, se = 0;
  for (size_t k = 0; k < ref.size(); ++k) {
    if (!(angle[k] >= lo && angle[k] < hi) || std::isnan(ref[k])) continue;
    const double r = result[k], f = ref[k];
    ++m.pixels, sr += r, sf += f, srr += r * r, sff += f * f, srf += r * f, se += (r - f) * (r - f);
  }
  if (m.pixels == 0) return m;
  const double n = double(m.pixels);
  const double var_r = std::max(0.0, srr / n - (sr / n) * (sr / n)), var_f = std::max(0.0, sff / n - (sf / n) * (sf / n));
  const double cov = srf / n - (sr / n) * (sf / n);
  m.rmse = std::sqrt(se / n);
  m.std_result = std::sqrt(var_r), m.std_reference = std::sqrt(var_f);
  m.blur = var_f > 0 ? std::max(0.0, 1 - std::sqrt(var_r / var_f)) : 0.0;
  // Residual variance of the best affine fit: var_r - cov^2 / var_f.
  m.aliasing = std::sqrt(std::max(0.0, var_r - (var_f > 0 ? cov * cov / var_f : 0.0)));
  return m;
}

/// The angle bands the tables report; 75-85 is the one the assertions are about.
inline const std::vector<std::pair<double, double>> kBands = {{60, 75}, {75, 80}, {80, 85}, {75, 85}};

struct FilterTable {
  /// rows[filter][band], filters in kFilters' order, bands in kBands'.
  std::vector<std::vector<BandMetrics>> rows;
  /// Convergence of the reference: RMS and max |ref(n) - ref(2n)| over every 4th row, at the view
  /// angles the bands cover (60-85). A metric moves by at most about that RMS when the reference
  /// does (|RMSE(r, a) - RMSE(r, b)| <= RMS(a - b)), so a ranking of filters whose metrics differ by
  /// much more than it cannot be the reference's doing.
  double convergence_rms = 0, convergence_max = 0;
  int samples = 0;
};

/// Renders the plane with every filter mode and measures each against the reference of n x n
/// samples per pixel; `texture_file` is where the checker image is written.
inline FilterTable filter_table(const std::string& texture_file, int n = 32, const PlaneSetup& ps = {},
                                const Checker& ck = {}, int threads = 2) {
  ck.write(texture_file);
  const Scene scene = parse_scene(plane_scene(ps, texture_file, "anisotropic"), "texture filter check");
  const std::vector<double> angle = view_angles(scene), ref = reference(scene, ck, n, 1);
  FilterTable t;
  t.samples = n;
  {
    const std::vector<double> fine = reference(scene, ck, 2 * n, 2, 4);
    double s2 = 0;
    size_t count = 0;
    for (size_t k = 0; k < fine.size(); ++k) {
      if (std::isnan(fine[k]) || !(angle[k] >= 60 && angle[k] < 85)) continue;
      const double d = std::fabs(fine[k] - ref[k]);
      s2 += d * d, ++count, t.convergence_max = std::max(t.convergence_max, d);
    }
    t.convergence_rms = std::sqrt(s2 / double(std::max<size_t>(count, 1)));
  }
  for (const char* f : kFilters) {
    const std::vector<double> res = render_plane(plane_scene(ps, texture_file, f), threads);
    std::vector<BandMetrics> row;
    for (const auto& [lo, hi] : kBands) row.push_back(band_metrics(res, ref, angle, lo, hi));
    t.rows.push_back(row);
  }
  return t;
}

/// The table as text: one line per filter and band.
inline std::string format_table(const FilterTable& t) {
  std::string s = "filter        band     pixels   RMSE     blur     aliasing  std(result) std(ref)\n";
  char line[160];
  for (size_t f = 0; f < t.rows.size(); ++f)
    for (const BandMetrics& m : t.rows[f]) {
      std::snprintf(line, sizeof line, "%-12s  %2.0f-%2.0f  %7zu  %.4f   %.4f   %.4f    %.4f      %.4f\n", kFilters[f], m.lo,
                    m.hi, m.pixels, m.rmse, m.blur, m.aliasing, m.std_result, m.std_reference);
      s += line;
    }
  std::snprintf(line, sizeof line, "reference %dx%d vs %dx%d samples (60-85 deg): RMS %.2e, max %.2e\n", t.samples, t.samples,
                2 * t.samples, 2 * t.samples, t.convergence_rms, t.convergence_max);
  return s + line;
}

/// The table as JSON: {"filters": {"nearest": [{band...}, ...]}, "reference": {...}}.
inline nlohmann::json table_json(const FilterTable& t) {
  nlohmann::json j = {{"reference",
                       {{"samples_per_pixel", t.samples * t.samples},
                        {"convergence_rms", t.convergence_rms},
                        {"convergence_max", t.convergence_max}}}};
  for (size_t f = 0; f < t.rows.size(); ++f)
    for (const BandMetrics& m : t.rows[f])
      j["filters"][kFilters[f]].push_back({{"band_deg", {m.lo, m.hi}},
                                           {"pixels", m.pixels},
                                           {"rmse", m.rmse},
                                           {"blur", m.blur},
                                           {"aliasing", m.aliasing},
                                           {"std_result", m.std_result},
                                           {"std_reference", m.std_reference}});
  return j;
}

}  // namespace barcast::texcheck
