// bench_render: render timings of the benchmark scenes, their depth error against exact answers, a
// tolerance sweep and a scaling curve. See bench/README.md for what every figure means.
//
// Exact answers:
//  - sphere: the ray/sphere first root in closed form, in long double (64-bit significand) from the
//    same double ray the renderer uses (View::pixel_ray): exact to ~1e-18 relative, every pixel.
//  - tanglecube, spheres1000: CGAL (tests/exact): the exact first root of the scene's function along
//    the same double ray, composed in rationals (first_nonnegative), on a deterministic sample of
//    pixels (index = j * width + i a multiple of a prime stride). spheres1000 tests only the spheres
//    whose screen bounding box contains the pixel.
// A disagreement about hit/miss is "grazing" (not an error) when inflating and deflating the exact
// surface by the tolerance gives different answers on that ray.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

#include "barcast/camera.h"
#include "barcast/renderer.h"
#include "barcast/scene_json.h"
#include "bench_common.h"
#include "exact_reference.h"

namespace ex = barcast::exact;
using barcast::bench::loadavg;
using barcast::bench::median;
using barcast::bench::now_seconds;
using barcast::bench::read_json;
using barcast::bench::tape_lengths_json;
using CGAL::Gmpq;
using nlohmann::json;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kBenchTolerance = 2.0 / 1024;

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

// ------------------------------------------------------------------------------------ timing ---

struct Timing {
  std::vector<double> ms;  ///< render_seconds of each timed run, in ms
  barcast::RenderStats stats;  ///< of the last timed run
  double median = 0, min = 0, max = 0;
};

/// One warm-up render, then `runs` timed ones (RenderStats::render_seconds), without double depth.
/// `reuse`: every render goes into the same FrameBuffer (the library's API for frame sequences and
/// benchmarks: no new pages, clearing in parallel); otherwise each render returns a fresh one.
Timing time_render(const barcast::Scene& scene, double tol, int threads, int runs, bool reuse = true,
                   barcast::Aovs aovs = {}) {
  barcast::RenderOptions opt;
  opt.threads = threads;
  opt.tolerance = tol;
  opt.aovs = aovs;
  Timing t;
  barcast::FrameBuffer fb;
  auto once = [&] {
    if (reuse) barcast::render(scene, opt, fb, &t.stats);
    else barcast::render(scene, opt, &t.stats);
  };
  once();
  for (int r = 0; r < runs; ++r) {
    once();
    t.ms.push_back(t.stats.render_seconds * 1e3);
  }
  t.median = median(t.ms);
  t.min = *std::min_element(t.ms.begin(), t.ms.end());
  t.max = *std::max_element(t.ms.begin(), t.ms.end());
  return t;
}

/// The perspective/orthographic ratio from renders that alternate between the two views (one
/// warm-up each, then `runs` pairs, orthographic first), so that the host's drift, which over the
/// tens of seconds between two scenes' blocks of runs was seen to move the ratio from 1.24x to
/// 1.83x, hits both views alike. Each pair's ratio is taken; the verdict is their median.
struct PairedRatio {
  std::vector<double> ortho_ms, persp_ms, ratios;
  double ortho_median = 0, persp_median = 0, ratio_median = 0;
};

PairedRatio time_paired(const barcast::Scene& ortho, const barcast::Scene& persp, double tol, int threads, int runs) {
  barcast::RenderOptions opt;
  opt.threads = threads;
  opt.tolerance = tol;
  barcast::FrameBuffer fo, fp;
  barcast::RenderStats so, sp;
  barcast::render(ortho, opt, fo, &so);
  barcast::render(persp, opt, fp, &sp);
  PairedRatio p;
  for (int r = 0; r < runs; ++r) {
    barcast::render(ortho, opt, fo, &so);
    barcast::render(persp, opt, fp, &sp);
    p.ortho_ms.push_back(so.render_seconds * 1e3);
    p.persp_ms.push_back(sp.render_seconds * 1e3);
    p.ratios.push_back(sp.render_seconds / so.render_seconds);
  }
  p.ortho_median = median(p.ortho_ms);
  p.persp_median = median(p.persp_ms);
  p.ratio_median = median(p.ratios);
  return p;
}

/// The depth channel at the same settings (double_depth only changes what is written).
std::vector<double> render_depth(const barcast::Scene& scene, double tol, int threads) {
  barcast::RenderOptions opt;
  opt.threads = threads;
  opt.tolerance = tol;
  opt.double_depth = true;
  const barcast::FrameBuffer fb = barcast::render(scene, opt);
  return std::vector<double>(fb.depth.begin(), fb.depth.end());
}

// --------------------------------------------------------------------------- exact answers ---

/// Exact Z (distance along the pixel ray, +inf where nothing is hit) on a set of pixels, and a
/// grazing test for the pixels where the renderer disagrees about hit/miss.
struct ExactDepth {
  std::string method;
  std::vector<uint32_t> pixels;
  std::vector<long double> z;
  /// True when the surface inflated by `tol` and deflated by `tol` give different hit/miss answers.
  std::function<bool(uint32_t pixel, double tol)> grazing;
  double seconds = 0;  ///< time to compute the reference
};

/// A pixel's world ray, with its visible span [t0, t1] (between the near and far planes) and the
/// factor from ray parameter to the Z channel: Z = z_offset + t * z_scale.
struct Ray {
  std::array<double, 3> o, d;
  double t0, t1, z_offset, z_scale;
};

Ray pixel_ray(const barcast::View& view, uint32_t pixel) {
  int i = int(pixel % uint32_t(view.width())), j = int(pixel / uint32_t(view.width()));
  glm::dvec3 og, dg;
  view.pixel_ray(i, j, og, dg);
  const barcast::Camera& cam = view.camera();
  glm::dvec3 fwd = glm::normalize(cam.look_at - cam.position);
  double c = glm::dot(dg, fwd);
  Ray r;
  r.o = {og.x, og.y, og.z};
  r.d = {dg.x, dg.y, dg.z};
  if (view.perspective()) {  // from the eye: Z = t |d|
    r.t0 = cam.near / c, r.t1 = cam.far / c, r.z_offset = 0, r.z_scale = glm::length(dg);
  } else {  // from the near plane: Z = near + t
    r.t0 = 0, r.t1 = cam.far - cam.near, r.z_offset = cam.near, r.z_scale = 1;
  }
  return r;
}

std::vector<uint32_t> sample_pixels(int w, int h, int stride) {
  std::vector<uint32_t> s;
  for (uint32_t k = 0; k < uint32_t(w) * uint32_t(h); k += uint32_t(stride)) s.push_back(k);
  return s;
}

using QPoly = std::vector<Gmpq>;

struct SphereSet {
  std::vector<std::array<double, 3>> centre;
  std::vector<double> radius;
};

SphereSet spheres_of(const json& doc) {
  SphereSet s;
  std::function<void(const json&)> walk = [&](const json& o) {
    std::string type = o.at("type");
    if (type == "union" || type == "group") {
      if (o.contains("transform")) throw std::runtime_error("bench exact reference: transformed unions are not supported");
      for (const auto& c : o.at("children")) walk(c);
    } else if (type == "sphere") {
      if (o.contains("transform")) throw std::runtime_error("bench exact reference: transformed spheres are not supported");
      std::array<double, 3> c = {0, 0, 0};
      if (o.contains("center")) c = {o["center"][0].get<double>(), o["center"][1].get<double>(), o["center"][2].get<double>()};
      s.centre.push_back(c);
      s.radius.push_back(o.at("radius").get<double>());
    } else {
      throw std::runtime_error("bench exact reference: expected a union of spheres, got " + type);
    }
  };
  for (const auto& o : doc.at("objects")) walk(o);
  return s;
}

/// Exact first point of sphere k (radius + `grow`) on the ray: r^2 - |o + t d - c|^2 in rationals.
ex::FirstHit sphere_hit_exact(const SphereSet& s, size_t k, const Ray& ray, double grow) {
  Gmpq r = Gmpq(s.radius[k]) + Gmpq(grow);
  Gmpq oc[3], d[3];
  for (int a = 0; a < 3; ++a) oc[a] = Gmpq(ray.o[a]) - Gmpq(s.centre[k][size_t(a)]), d[a] = Gmpq(ray.d[a]);
  QPoly q = {r * r - (oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2]),
             Gmpq(-2) * (oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2]), -(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])};
  return ex::first_nonnegative(q, Gmpq(ray.t0), Gmpq(ray.t1));
}

// ---- sphere: closed form in long double ----

/// First t in [t0, t1] with r^2 - |o + t d - c|^2 >= 0, in long double; +inf if none.
long double sphere_first_root(const Ray& ray, const std::array<double, 3>& c, long double r) {
  long double oc[3], d[3];
  for (int k = 0; k < 3; ++k) oc[k] = (long double)ray.o[k] - c[k], d[k] = ray.d[k];
  long double a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  long double b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
  long double cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
  long double disc = b * b - a * cc;
  if (disc < 0) return kInf;
  // Stable roots: q = -(b + sign(b) sqrt(disc)), roots q / a and cc / q.
  long double s = std::sqrt(disc);
  long double q = -(b + (b >= 0 ? s : -s));
  long double ra = q / a, rb = q != 0 ? cc / q : ra;
  long double lo = std::min(ra, rb), hi = std::max(ra, rb);
  if (lo >= ray.t0 && lo <= ray.t1) return lo;
  if (lo < ray.t0 && hi >= ray.t0) return ray.t0;  // the span starts inside
  return kInf;
}

ExactDepth sphere_exact(const barcast::View& view, const std::array<double, 3>& centre, double radius) {
  double t_start = now_seconds();
  ExactDepth e;
  e.method = "closed form in long double from the same double ray (exact to ~1e-18), all pixels";
  e.pixels = sample_pixels(view.width(), view.height(), 1);
  e.z.resize(e.pixels.size());
  for (size_t k = 0; k < e.pixels.size(); ++k) {
    Ray ray = pixel_ray(view, e.pixels[k]);
    long double t = sphere_first_root(ray, centre, radius);
    e.z[k] = std::isinf(t) ? (long double)kInf : ray.z_offset + t * (long double)ray.z_scale;
  }
  // Cross-check against CGAL's correctly rounded exact root on every 1009th pixel.
  SphereSet one{{centre}, {radius}};
  long double worst = 0;
  uint64_t checked = 0;
  for (size_t k = 0; k < e.pixels.size(); k += 1009) {
    Ray ray = pixel_ray(view, e.pixels[k]);
    ex::FirstHit h = sphere_hit_exact(one, 0, ray, 0);
    bool hit = h.hit && !h.tangent;
    if (hit != !std::isinf(e.z[k])) throw std::runtime_error("sphere closed form disagrees with CGAL about a hit");
    if (hit) worst = std::max(worst, std::fabs(e.z[k] - (ray.z_offset + (long double)h.t * ray.z_scale))), ++checked;
  }
  char note[160];
  std::snprintf(note, sizeof note, "; agrees with CGAL's exact root (rounded to double) to %.2Le on %llu checked hit pixels",
                worst, (unsigned long long)checked);
  e.method += note;
  e.grazing = [view, centre, radius](uint32_t p, double tol) {
    Ray ray = pixel_ray(view, p);
    bool in = !std::isinf(sphere_first_root(ray, centre, (long double)radius + tol));
    bool out = !std::isinf(sphere_first_root(ray, centre, (long double)radius - tol));
    return in != out;
  };
  e.seconds = now_seconds() - t_start;
  return e;
}

// ---- polynomials: exact composition along the ray, CGAL root isolation ----

QPoly mul(const QPoly& a, const QPoly& b) {
  QPoly r(a.size() + b.size() - 1, Gmpq(0));
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  return r;
}

/// F(x) = sign * sum coef * (x/s)^i (y/s)^j (z/s)^k: a "polynomial" object with "transform": {"scale": s}.
struct ExactPolynomial {
  std::vector<ex::Term> terms;
  int sign = 1;
  double scale = 1;
  double gradient_bound = 1;  ///< bound of |grad F| in world units near the surface, for the grazing test

  /// F(o + t d) in t, exactly, plus `offset`.
  QPoly along(const Ray& ray, double offset) const {
    int deg = 0;
    for (const auto& t : terms) deg = std::max(deg, t.i + t.j + t.k);
    Gmpq s(scale);
    std::array<std::vector<QPoly>, 3> pw;  // pw[axis][n] = ((o + t d) / s)^n
    for (int a = 0; a < 3; ++a) {
      QPoly lin = {Gmpq(ray.o[a]) / s, Gmpq(ray.d[a]) / s};
      pw[a].push_back({Gmpq(1)});
      for (int n = 1; n <= deg; ++n) pw[a].push_back(mul(pw[a].back(), lin));
    }
    QPoly f(size_t(deg) + 1, Gmpq(0));
    for (const auto& t : terms) {
      QPoly m = mul(mul(pw[0][size_t(t.i)], pw[1][size_t(t.j)]), pw[2][size_t(t.k)]);
      Gmpq c = Gmpq(t.coef) * Gmpq(sign);
      for (size_t n = 0; n < m.size(); ++n) f[n] += c * m[n];
    }
    f[0] += Gmpq(offset);
    return f;
  }
  ex::FirstHit first_hit(const Ray& ray, double offset) const {
    return ex::first_nonnegative(along(ray, offset), Gmpq(ray.t0), Gmpq(ray.t1));
  }
};

ExactPolynomial polynomial_of(const json& obj) {
  if (obj.at("type") != "polynomial") throw std::runtime_error("expected a polynomial object");
  ExactPolynomial p;
  for (const auto& t : obj.at("terms"))
    p.terms.push_back({t[0].get<double>(), t[1].get<int>(), t[2].get<int>(), t[3].get<int>()});
  p.sign = obj.value("inside", std::string("positive")) == "negative" ? -1 : 1;
  if (obj.contains("transform")) {
    const json& tr = obj.at("transform");
    if (tr.size() != 1 || !tr.contains("scale") || !tr.at("scale").is_number())
      throw std::runtime_error("bench exact reference: only a uniform \"scale\" transform is supported");
    p.scale = tr.at("scale").get<double>();
  }
  return p;
}

ExactDepth polynomial_exact(const barcast::View& view, const ExactPolynomial& poly, int stride) {
  double t_start = now_seconds();
  ExactDepth e;
  e.method = "CGAL exact first root (first_nonnegative) of the scene's polynomial composed exactly along the same double ray, every " +
             std::to_string(stride) + "th pixel";
  e.pixels = sample_pixels(view.width(), view.height(), stride);
  e.z.resize(e.pixels.size());
  for (size_t k = 0; k < e.pixels.size(); ++k) {
    Ray ray = pixel_ray(view, e.pixels[k]);
    ex::FirstHit h = poly.first_hit(ray, 0);
    e.z[k] = h.hit && !h.tangent ? ray.z_offset + (long double)h.t * ray.z_scale : (long double)kInf;
  }
  e.grazing = [view, poly](uint32_t p, double tol) {
    Ray ray = pixel_ray(view, p);
    auto hit = [&](double off) {
      ex::FirstHit h = poly.first_hit(ray, off);
      return h.hit && !h.tangent;
    };
    return hit(+tol * poly.gradient_bound) != hit(-tol * poly.gradient_bound);
  };
  e.seconds = now_seconds() - t_start;
  return e;
}

// ---- union of spheres: CGAL per sphere whose screen box holds the pixel ----

ExactDepth spheres_exact(const barcast::View& view, const SphereSet& s, int stride, uint64_t* tests_out) {
  if (view.perspective()) throw std::runtime_error("bench exact reference: sphere sets need an orthographic view");
  double t_start = now_seconds();
  const int w = view.width(), h = view.height();
  const barcast::Camera& cam = view.camera();
  glm::dvec3 fwd = glm::normalize(cam.look_at - cam.position);
  glm::dvec3 right = glm::normalize(glm::cross(fwd, cam.up)), up = glm::cross(right, fwd);
  double half_h = cam.height / 2, half_w = half_h * double(w) / h;
  // Screen bounding box of each sphere in pixels, one pixel of margin (covers r + tol for grazing).
  std::vector<std::vector<uint32_t>> bins(size_t(w) * size_t(h));
  for (size_t k = 0; k < s.radius.size(); ++k) {
    glm::dvec3 c(s.centre[k][0], s.centre[k][1], s.centre[k][2]);
    double u = glm::dot(c - cam.position, right) / half_w, v = glm::dot(c - cam.position, up) / half_h;
    double ru = s.radius[k] / half_w, rv = s.radius[k] / half_h;
    // pixel centre x = -1 + (2 i + 1) / w  <=>  i = (x + 1) w / 2 - 1/2
    int i0 = std::max(0, int(std::floor((u - ru + 1) * w / 2 - 0.5)) - 1);
    int i1 = std::min(w - 1, int(std::ceil((u + ru + 1) * w / 2 - 0.5)) + 1);
    int j0 = std::max(0, int(std::floor((1 - (v + rv)) * h / 2 - 0.5)) - 1);
    int j1 = std::min(h - 1, int(std::ceil((1 - (v - rv)) * h / 2 - 0.5)) + 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) bins[size_t(j) * size_t(w) + size_t(i)].push_back(uint32_t(k));
  }
  auto first = [&s, view](const std::vector<uint32_t>& bin, uint32_t p, double grow, uint64_t* tests) {
    Ray ray = pixel_ray(view, p);
    double best = kInf;
    for (uint32_t k : bin) {
      if (tests) ++*tests;
      ex::FirstHit hit = sphere_hit_exact(s, k, ray, grow);
      if (hit.hit && !hit.tangent) best = std::min(best, hit.t);
    }
    return std::isinf(best) ? (long double)kInf : ray.z_offset + (long double)best * ray.z_scale;
  };
  ExactDepth e;
  e.method = "CGAL exact first root (first_nonnegative on the exact quadratic) per sphere whose screen box holds the pixel, every " +
             std::to_string(stride) + "th pixel";
  e.pixels = sample_pixels(w, h, stride);
  e.z.resize(e.pixels.size());
  uint64_t tests = 0;
  for (size_t k = 0; k < e.pixels.size(); ++k) e.z[k] = first(bins[e.pixels[k]], e.pixels[k], 0, &tests);
  if (tests_out) *tests_out = tests;
  auto shared_bins = std::make_shared<std::vector<std::vector<uint32_t>>>(std::move(bins));
  e.grazing = [first, shared_bins](uint32_t p, double tol) {
    const auto& bin = (*shared_bins)[p];
    return std::isinf(first(bin, p, +tol, nullptr)) != std::isinf(first(bin, p, -tol, nullptr));
  };
  e.seconds = now_seconds() - t_start;
  return e;
}

// ------------------------------------------------------------------------ error statistics ---

struct DepthError {
  uint64_t sample = 0, compared = 0;   ///< pixels checked; of those, hit by both
  double mean = 0, p99 = 0, max = 0;   ///< |Z - Z_exact| over the pixels hit by both
  uint64_t over_tolerance = 0;         ///< compared pixels with error > tolerance
  uint64_t missed = 0, extra = 0;      ///< hit/miss disagreements that are errors
  uint64_t grazing_missed = 0, grazing_extra = 0;  ///< disagreements the tolerance decides
  bool within = false;                 ///< every sampled pixel within tolerance, no missed/extra hits
};

DepthError measure(const std::vector<double>& depth, const ExactDepth& e, double tol) {
  DepthError r;
  std::vector<double> errs;
  errs.reserve(e.pixels.size());
  for (size_t k = 0; k < e.pixels.size(); ++k) {
    double z = depth[e.pixels[k]];
    bool got = std::isfinite(z), want = std::isfinite(e.z[k]);
    if (got && want) {
      errs.push_back(double(std::fabs((long double)z - e.z[k])));
    } else if (got != want) {
      bool g = e.grazing(e.pixels[k], tol);
      if (got) ++(g ? r.grazing_extra : r.extra);
      else ++(g ? r.grazing_missed : r.missed);
    }
  }
  r.sample = e.pixels.size();
  r.compared = errs.size();
  if (!errs.empty()) {
    r.mean = std::accumulate(errs.begin(), errs.end(), 0.0) / double(errs.size());
    r.max = *std::max_element(errs.begin(), errs.end());
    size_t k99 = std::min(errs.size() - 1, size_t(std::ceil(0.99 * double(errs.size()))) - 1);
    std::nth_element(errs.begin(), errs.begin() + long(k99), errs.end());
    r.p99 = errs[k99];
    for (double x : errs) r.over_tolerance += x > tol * (1 + 1e-9);
  }
  r.within = r.over_tolerance == 0 && r.missed == 0 && r.extra == 0;
  return r;
}

json to_json(const DepthError& d) {
  return {{"sample_pixels", d.sample}, {"compared_pixels", d.compared}, {"mean", d.mean}, {"p99", d.p99}, {"max", d.max},
          {"over_tolerance", d.over_tolerance}, {"missed", d.missed}, {"extra", d.extra},
          {"grazing_missed", d.grazing_missed}, {"grazing_extra", d.grazing_extra}, {"within_tolerance", d.within}};
}

json to_json(const barcast::RenderStats& s) {
  return {{"render_seconds", s.render_seconds}, {"pixels", s.pixels}, {"hit_pixels", s.hit_pixels},
          {"bar_tests", s.bar_tests}, {"depth_steps", s.depth_steps}, {"point_evals", s.point_evals},
          {"bars_culled", s.bars_culled}, {"tape_instructions", s.tape_instructions},
          {"unreachable_tolerance", s.unreachable_tolerance}, {"threads", s.threads}, {"tolerance", s.tolerance},
          {"tape_length_by_bar_size", tape_lengths_json(s.tape_length_by_bar_size)}};
}

// ------------------------------------------------------------------------------- scenes ---

/// Perspective variant: eye at distance 4 on +z looking at the origin; the plane through the
/// origin spans [-1, 1] vertically (tan(fov/2) = 1/4), as the orthographic view does.
json perspective_variant(json doc) {
  double fov = 2 * std::atan(0.25) * 180 / M_PI;
  doc["camera"] = {{"type", "perspective"}, {"position", {0, 0, 4}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}},
                   {"fov", fov}, {"near", 2}, {"far", 6}};
  return doc;
}

/// n random spheres with the distribution of data/scenes/spheres1000.json (centres uniform in
/// [-0.9,0.9]^3, radii uniform in [0.02,0.08]), fixed seed, in the same view.
json random_spheres(int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * double(rng() >> 11) * 0x1p-53; };
  json children = json::array();
  for (int k = 0; k < n; ++k) {
    double x = uniform(-0.9, 0.9), y = uniform(-0.9, 0.9), z = uniform(-0.9, 0.9), r = uniform(0.02, 0.08);
    children.push_back({{"type", "sphere"}, {"center", {x, y, z}}, {"radius", r}});
  }
  return {{"description", "bench_render scaling: " + std::to_string(n) + " random spheres"},
          {"image", {{"width", 1024}, {"height", 1024}}},
          {"tolerance", kBenchTolerance},
          {"camera", {{"type", "orthographic"}, {"position", {0, 0, 1}}, {"look_at", {0, 0, 0}}, {"up", {0, 1, 0}},
                      {"height", 2}, {"near", 0}, {"far", 2}}},
          {"lights", json::array({{{"type", "directional"}, {"direction", {-1, -1, -2}}}})},
          {"objects", json::array({{{"type", "union"}, {"children", children}}})}};
}

/// The exact reference for a benchmark scene document (by its name).
ExactDepth exact_for(const std::string& name, const json& doc, const barcast::Scene& scene, int stride,
                     uint64_t* sphere_tests) {
  barcast::View view(scene.camera, scene.width, scene.height);
  if (name.rfind("sphere", 0) == 0 && name.rfind("spheres", 0) != 0) {
    const json& o = doc.at("objects").at(0);
    std::array<double, 3> c = {0, 0, 0};
    if (o.contains("center")) c = {o["center"][0].get<double>(), o["center"][1].get<double>(), o["center"][2].get<double>()};
    return sphere_exact(view, c, o.at("radius").get<double>());
  }
  if (name.rfind("tanglecube", 0) == 0) {
    ExactPolynomial p = polynomial_of(doc.at("objects").at(0));
    // |dP/dX| = |4X^3 - 10X| <= 4 X^3 + 10 X per axis, with |X| <= 2.34 on and near the surface
    // (X^4 - 5X^2 <= 2.5 there); world gradient is that / scale. Offsetting F by tol * bound moves the
    // surface by at least tol (the test suite's convention).
    double X = 2.34;
    p.gradient_bound = std::sqrt(3.0) * (4 * X * X * X + 10 * X) / p.scale;
    return polynomial_exact(view, p, stride);
  }
  if (name.rfind("spheres", 0) == 0) return spheres_exact(view, spheres_of(doc), stride, sphere_tests);
  throw std::runtime_error("no exact reference for " + name);
}

// -------------------------------------------------------------------------------- output ---

struct Quoted {
  const char* who;
  double sphere, tanglecube;  ///< ms, NaN where not quoted
};

std::string fmt(const char* f, double v) {
  if (std::isnan(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

struct SceneResult {
  std::string name;
  Timing timing;        ///< into a reused frame buffer
  Timing fresh;         ///< a new frame buffer per render
  Timing depth_normals; ///< only Z and N (no shading), reused frame buffer: what libfive's heightmap+normals makes
  DepthError error;
  ExactDepth* exact = nullptr;
};

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot write");
  out << text;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"barcast render benchmark: timings, exact depth errors, tolerance sweep, scaling"};
  std::string data = BARCAST_SOURCE_DATA_DIR;
  int threads = 2, runs = 7, sweep_runs = 5, stride = 13;
  std::string json_path, sweep_csv, scaling_csv;
  bool no_sweep = false, no_scaling = false;
  app.add_option("--data", data, "data directory (holds scenes/)")->capture_default_str();
  app.add_option("--threads", threads, "render threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_option("--runs", runs, "timed renders per scene (after one warm-up)")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--sweep-runs", sweep_runs, "timed renders per tolerance in the sweep")->capture_default_str()->check(CLI::Range(1, 1000));
  app.add_option("--stride", stride, "exact references sample pixels whose index is a multiple of this (prime)")
      ->capture_default_str()->check(CLI::Range(1, 1 << 20));
  app.add_option("--json", json_path, "write all results as JSON to this file");
  app.add_option("--sweep-csv", sweep_csv, "write the tolerance sweep as CSV to this file");
  app.add_option("--scaling-csv", scaling_csv, "write the scaling curve as CSV to this file");
  app.add_flag("--no-sweep", no_sweep, "skip the tolerance sweep");
  app.add_flag("--no-scaling", no_scaling, "skip the scaling curve");
  CLI11_PARSE(app, argc, argv);

  try {
    const double t_begin = now_seconds();
    const std::string load_before = loadavg();
    json out;
    out["machine"] = {{"hardware_threads", std::thread::hardware_concurrency()}, {"cpu", cpu_model()}, {"loadavg_before", load_before}};
    out["settings"] = {{"threads", threads}, {"runs", runs}, {"sweep_runs", sweep_runs}, {"stride", stride},
                       {"tolerance", kBenchTolerance}, {"width", 1024}, {"height", 1024}};
    std::printf("bench_render: %s, %u hardware threads; %d render threads, %d runs after 1 warm-up; load average %s\n",
                cpu_model().c_str(), std::thread::hardware_concurrency(), threads, runs, load_before.c_str());

    // ---- main scenes, orthographic and perspective ----
    struct Spec {
      std::string name, file;
      bool perspective;
    };
    std::vector<Spec> specs = {{"sphere", "sphere.json", false},
                               {"tanglecube", "tanglecube.json", false},
                               {"spheres1000", "spheres1000.json", false},
                               {"sphere_perspective", "sphere.json", true},
                               {"tanglecube_perspective", "tanglecube.json", true}};
    std::vector<SceneResult> results;
    std::vector<std::unique_ptr<ExactDepth>> exacts;
    std::vector<json> docs;
    std::vector<barcast::Scene> scenes;
    json jscenes = json::array();
    for (const Spec& sp : specs) {
      json doc = read_json(data + "/scenes/" + sp.file);
      if (sp.perspective) doc = perspective_variant(doc);
      barcast::Scene scene = barcast::parse_scene(doc, sp.name);
      scene.width = 1024, scene.height = 1024;
      SceneResult r;
      r.name = sp.name;
      r.timing = time_render(scene, kBenchTolerance, threads, runs, true);
      r.fresh = time_render(scene, kBenchTolerance, threads, runs, false);
      r.depth_normals = time_render(scene, kBenchTolerance, threads, runs, true, barcast::Aovs{false, true, true, false, false});
      std::vector<double> depth = render_depth(scene, kBenchTolerance, threads);
      uint64_t sphere_tests = 0;
      exacts.push_back(std::make_unique<ExactDepth>(exact_for(sp.name, doc, scene, stride, &sphere_tests)));
      r.exact = exacts.back().get();
      r.error = measure(depth, *r.exact, kBenchTolerance);
      const auto& st = r.timing.stats;
      std::printf("  %-23s median %7.2f ms (min %.2f, max %.2f), fresh frame buffer %.2f ms; exact reference: %llu pixels in %.1f s\n",
                  sp.name.c_str(), r.timing.median, r.timing.min, r.timing.max, r.fresh.median,
                  (unsigned long long)r.error.sample, r.exact->seconds);
      json j = {{"name", sp.name}, {"file", sp.file}, {"camera", doc["camera"]},
                {"times_ms", r.timing.ms}, {"median_ms", r.timing.median}, {"min_ms", r.timing.min}, {"max_ms", r.timing.max},
                {"fresh_frame_buffer", {{"times_ms", r.fresh.ms}, {"median_ms", r.fresh.median}, {"min_ms", r.fresh.min},
                                        {"max_ms", r.fresh.max}}},
                {"depth_and_normals_only", {{"times_ms", r.depth_normals.ms}, {"median_ms", r.depth_normals.median}}},
                {"throughput_mpix_per_s", double(st.pixels) / (r.timing.median * 1e-3) / 1e6},
                {"bar_tests_per_pixel", double(st.bar_tests) / double(st.pixels)},
                {"depth_steps_per_pixel", double(st.depth_steps) / double(st.pixels)},
                {"mean_tape_length", st.mean_tape_length()},
                {"stats", to_json(st)}, {"exact_method", r.exact->method}, {"exact_seconds", r.exact->seconds},
                {"depth_error", to_json(r.error)}};
      if (sphere_tests) j["exact_sphere_tests"] = sphere_tests;
      jscenes.push_back(j);
      results.push_back(std::move(r));
      docs.push_back(doc);
      scenes.push_back(std::move(scene));
    }
    out["scenes"] = jscenes;

    // The fixed cost of a frame: a scene whose only object is out of view.
    {
      json doc = read_json(data + "/scenes/sphere.json");
      doc["objects"] = json::array({{{"type", "sphere"}, {"center", {10, 0, 0}}, {"radius", 0.5}}});
      barcast::Scene empty = barcast::parse_scene(doc, "empty");
      Timing t = time_render(empty, kBenchTolerance, threads, runs, true);
      Timing f = time_render(empty, kBenchTolerance, threads, runs, false);
      out["empty_frame"] = {{"median_ms", t.median}, {"min_ms", t.min}, {"max_ms", t.max},
                            {"fresh_frame_buffer", {{"median_ms", f.median}, {"min_ms", f.min}, {"max_ms", f.max}}},
                            {"note", "1024x1024, one sphere out of view: frame buffer set-up and the top bar tests"}};
      std::printf("  %-23s median %7.2f ms (min %.2f, max %.2f), fresh frame buffer %.2f ms\n", "empty frame", t.median, t.min,
                  t.max, f.median);
    }

    // ---- table ----
    std::printf("\n1024x1024, tolerance 2/1024 = %.9g (1024 depth levels over the view depth of 2), %d threads\n", kBenchTolerance, threads);
    std::printf("(times into a reused frame buffer; \"fresh ms\": median with a new frame buffer per render)\n");
    std::printf("\n%-23s %9s %9s %9s %9s %8s %9s %9s %8s %9s %9s %9s %6s %6s %8s %8s %7s\n", "scene", "median ms", "min ms",
                "max ms", "fresh ms", "Mpix/s", "bars/px", "steps/px", "hit px", "mean err", "p99 err", "max err", "missed", "extra", "grazing",
                "sample", "within");
    for (const SceneResult& r : results) {
      const auto& st = r.timing.stats;
      const auto& e = r.error;
      std::printf("%-23s %9.2f %9.2f %9.2f %9.2f %8.1f %9.3f %9.3f %8llu %9.2e %9.2e %9.2e %6llu %6llu %8llu %8llu %7s\n",
                  r.name.c_str(), r.timing.median, r.timing.min, r.timing.max, r.fresh.median,
                  double(st.pixels) / (r.timing.median * 1e-3) / 1e6, double(st.bar_tests) / double(st.pixels),
                  double(st.depth_steps) / double(st.pixels), (unsigned long long)st.hit_pixels, e.mean, e.p99, e.max,
                  (unsigned long long)e.missed, (unsigned long long)e.extra,
                  (unsigned long long)(e.grazing_missed + e.grazing_extra), (unsigned long long)e.sample,
                  e.within ? "yes" : "NO");
    }
    std::printf("\nexact references:\n");
    for (const SceneResult& r : results)
      std::printf("  %-23s %s (%llu pixels)\n", r.name.c_str(), r.exact->method.c_str(), (unsigned long long)r.error.sample);

    // Perspective / orthographic, from alternating renders (see time_paired).
    json ratios = json::object(), paired = json::object();
    std::printf("\nperspective (eye at distance 4, fov %.3f deg, near 2, far 6) / orthographic, all AOVs shaded, %d alternating pairs\n"
                "(median of the pairs' ratios; target <= 1.5):\n",
                2 * std::atan(0.25) * 180 / M_PI, runs);
    for (const char* base : {"sphere", "tanglecube"}) {
      size_t o = 0, p = 0;
      for (size_t i = 0; i < results.size(); ++i) {
        if (results[i].name == base) o = i;
        if (results[i].name == std::string(base) + "_perspective") p = i;
      }
      const PairedRatio pr = time_paired(scenes[o], scenes[p], kBenchTolerance, threads, runs);
      ratios[base] = pr.ratio_median;
      paired[base] = {{"orthographic_ms", pr.ortho_ms}, {"perspective_ms", pr.persp_ms}, {"ratios", pr.ratios},
                      {"orthographic_median_ms", pr.ortho_median}, {"perspective_median_ms", pr.persp_median},
                      {"ratio_median", pr.ratio_median},
                      {"ratio_of_separate_blocks", results[p].timing.median / results[o].timing.median}};
      std::printf("  %-11s %.2fx  %s  (medians in the pairs %.2f / %.2f ms; pairs' ratios %.2f .. %.2f; the two views' separate\n"
                  "              blocks of runs above give %.2fx)\n",
                  base, pr.ratio_median, pr.ratio_median <= 1.5 ? "(met)" : "(NOT met)", pr.persp_median, pr.ortho_median,
                  *std::min_element(pr.ratios.begin(), pr.ratios.end()), *std::max_element(pr.ratios.begin(), pr.ratios.end()),
                  results[p].timing.median / results[o].timing.median);
    }
    out["perspective_over_orthographic_pairs"] = paired;
    out["perspective_over_orthographic"] = ratios;

    // Peers, quoted.
    const double nan = std::nan("");
    std::vector<Quoted> peers = {{"libfive heightmap+normals", 40.7, 108.6},
                                 {"fidget 0.5.1 JIT", 75, nan},
                                 {"fidget 0.5.1 VM", 100, nan},
                                 {"naive quadtree+interval+bisection", 26, 18},
                                 {"target", 8, 10}};
    auto ms_of = [&](const char* n, bool fresh = false, bool zn = false) {
      for (const auto& r : results)
        if (r.name == n) return zn ? r.depth_normals.median : fresh ? r.fresh.median : r.timing.median;
      return nan;
    };
    std::printf("\nside by side, ms at 1024x1024 (1024^3), 2-core machine of this kind; peers are quoted from the issue, not run here:\n");
    std::printf("  %-58s %10s %10s\n", "", "sphere", "tanglecube");
    std::printf("  %-58s %10s %10s\n", "barcast (measured here, median, reused frame buffer)", fmt("%.2f", ms_of("sphere")).c_str(),
                fmt("%.2f", ms_of("tanglecube")).c_str());
    std::printf("  %-58s %10s %10s\n", "barcast (measured here, median, new frame buffer per render)",
                fmt("%.2f", ms_of("sphere", true)).c_str(), fmt("%.2f", ms_of("tanglecube", true)).c_str());
    std::printf("  %-58s %10s %10s\n", "barcast, Z and N only, no shading (measured here, median)",
                fmt("%.2f", ms_of("sphere", false, true)).c_str(), fmt("%.2f", ms_of("tanglecube", false, true)).c_str());
    json jpeers = json::array();
    for (const Quoted& q : peers) {
      std::string label = std::string(q.who) + (std::string(q.who) == "target" ? " (<=, from the issue)" : " (quoted from the issue)");
      std::printf("  %-58s %10s %10s\n", label.c_str(), fmt("%.1f", q.sphere).c_str(), fmt("%.1f", q.tanglecube).c_str());
      json jq = {{"who", q.who}, {"source", "quoted from the issue"}};
      jq["sphere_ms"] = std::isnan(q.sphere) ? json(nullptr) : json(q.sphere);
      jq["tanglecube_ms"] = std::isnan(q.tanglecube) ? json(nullptr) : json(q.tanglecube);
      jpeers.push_back(jq);
    }
    out["peers_quoted"] = jpeers;
    // The peers' figures are heightmaps with normals, so Z and N is the like-for-like time; the
    // full shaded frame is judged against the same targets too.
    auto verdict = [](double ms, double target) { return ms <= target ? "met" : "NOT met"; };
    std::printf("  targets, Z and N (what the peers make): sphere %s, tanglecube %s\n",
                verdict(ms_of("sphere", false, true), 8), verdict(ms_of("tanglecube", false, true), 10));
    std::printf("  targets, all AOVs shaded: sphere %s, tanglecube %s\n", verdict(ms_of("sphere"), 8),
                verdict(ms_of("tanglecube"), 10));

    // ---- tolerance sweep ----
    if (!no_sweep) {
      std::printf("\ntolerance sweep (median of %d runs; error against the same exact references):\n", sweep_runs);
      std::printf("  %-11s %11s %10s %10s %10s %9s %7s\n", "scene", "tolerance", "median ms", "mean err", "max err", "bars/px",
                  "within");
      std::ostringstream csv;
      csv << "scene,tolerance,median_ms,mean_error,max_error,within_tolerance\n";
      json jsweep = json::array();
      const double tols[] = {1e-1, 1e-2, kBenchTolerance, 1e-3, 1e-4, 1e-5, 1e-6};
      for (size_t s = 0; s < 2; ++s) {  // sphere, tanglecube (orthographic)
        for (double tol : tols) {
          Timing t = time_render(scenes[s], tol, threads, sweep_runs);
          DepthError e = measure(render_depth(scenes[s], tol, threads), *results[s].exact, tol);
          std::printf("  %-11s %11.6g %10.2f %10.2e %10.2e %9.3f %7s\n", results[s].name.c_str(), tol, t.median, e.mean, e.max,
                      double(t.stats.bar_tests) / double(t.stats.pixels), e.within ? "yes" : "NO");
          char line[256];
          std::snprintf(line, sizeof line, "%s,%.9g,%.4f,%.6e,%.6e,%s\n", results[s].name.c_str(), tol, t.median, e.mean, e.max,
                        e.within ? "true" : "false");
          csv << line;
          jsweep.push_back({{"scene", results[s].name}, {"tolerance", tol}, {"median_ms", t.median}, {"times_ms", t.ms},
                            {"bar_tests_per_pixel", double(t.stats.bar_tests) / double(t.stats.pixels)},
                            {"depth_steps_per_pixel", double(t.stats.depth_steps) / double(t.stats.pixels)},
                            {"unreachable_tolerance", t.stats.unreachable_tolerance}, {"depth_error", to_json(e)}});
        }
      }
      out["tolerance_sweep"] = jsweep;
      if (!sweep_csv.empty()) write_text(sweep_csv, csv.str());
    }

    // ---- scaling ----
    if (!no_scaling) {
      std::printf("\nscaling: n random spheres (seed 1000, spheres1000's distribution), tolerance 2/1024, median of %d runs:\n", runs);
      std::printf("  %6s %10s %9s %9s %12s %8s\n", "n", "median ms", "bars/px", "steps/px", "tape length", "hit px");
      std::ostringstream csv;
      csv << "spheres,median_ms,bar_tests_per_pixel,depth_steps_per_pixel,mean_tape_length,hit_pixels\n";
      json jscale = json::array();
      for (int n : {1, 10, 100, 1000}) {
        barcast::Scene scene = barcast::parse_scene(random_spheres(n, 1000), "scaling");
        Timing t = time_render(scene, kBenchTolerance, threads, runs);
        const auto& st = t.stats;
        double bars = double(st.bar_tests) / double(st.pixels), steps = double(st.depth_steps) / double(st.pixels);
        double tape = st.mean_tape_length();
        std::printf("  %6d %10.2f %9.3f %9.3f %12.2f %8llu\n", n, t.median, bars, steps, tape, (unsigned long long)st.hit_pixels);
        char line[256];
        std::snprintf(line, sizeof line, "%d,%.4f,%.6f,%.6f,%.4f,%llu\n", n, t.median, bars, steps, tape,
                      (unsigned long long)st.hit_pixels);
        csv << line;
        jscale.push_back({{"spheres", n}, {"median_ms", t.median}, {"min_ms", t.min}, {"max_ms", t.max}, {"times_ms", t.ms},
                          {"bar_tests_per_pixel", bars}, {"depth_steps_per_pixel", steps}, {"mean_tape_length", tape},
                          {"stats", to_json(st)}});
      }
      out["scaling"] = jscale;
      if (!scaling_csv.empty()) write_text(scaling_csv, csv.str());
    }

    const std::string load_after = loadavg();
    out["machine"]["loadavg_after"] = load_after;
    out["wall_seconds"] = now_seconds() - t_begin;
    std::printf("\nload average after: %s; bench wall time %.1f s\n", load_after.c_str(), now_seconds() - t_begin);
    if (!json_path.empty()) write_text(json_path, out.dump(1) + "\n");
    bool all_within = true;
    for (const auto& r : results) all_within &= r.error.within;
    std::printf("every sampled pixel of every benchmark scene within tolerance: %s\n", all_within ? "yes" : "NO");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_render: %s\n", e.what());
    return 1;
  }
  return 0;
}
