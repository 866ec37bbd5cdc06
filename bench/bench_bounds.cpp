// bench_bounds: Google Benchmark micro benchmarks of the bar-test bounds, ns per call.
//
// Every benchmark cycles through a fixed set of 4096 pseudo-random inputs (fixed seed): boxes in
// work space M ([-1,1]^3) whose half-widths are log-uniform between 2^-11 and 1/2, i.e. bars from a
// pixel to half the screen, and depth spans [a, b] in [-1, 1] of the same widths.
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <glm/gtc/matrix_transform.hpp>

#include "barcast/box.h"
#include "barcast/poly1.h"
#include "barcast/polynomial.h"
#include "barcast/quadric.h"

namespace {

using barcast::Box3;
using barcast::Interval;
using barcast::Poly1;
using barcast::Polynomial;
using barcast::Quadric;

constexpr size_t kInputs = 4096;  // a power of two

struct Inputs {
  std::vector<Box3> boxes;
  std::vector<std::array<double, 2>> spans;  ///< depth spans [a, b]
  std::vector<std::array<double, 2>> rays;   ///< (x, y) of pixel rays
  Inputs() {
    std::mt19937_64 rng(20240607);
    auto u = [&](double lo, double hi) { return lo + (hi - lo) * double(rng() >> 11) * 0x1p-53; };
    for (size_t k = 0; k < kInputs; ++k) {
      Box3 b;
      for (int i = 0; i < 3; ++i) {
        double h = std::exp2(u(-11, -1)), c = u(-1 + h, 1 - h);
        b.lo[i] = c - h, b.hi[i] = c + h;
      }
      boxes.push_back(b);
      double h = std::exp2(u(-11, -1)), c = u(-1 + h, 1 - h);
      spans.push_back({c - h, c + h});
      rays.push_back({u(-1, 1), u(-1, 1)});
    }
  }
};

const Inputs& inputs() {
  static const Inputs in;
  return in;
}

// ---- objects ----

/// Sphere r = 0.8 at the origin (axis-aligned: the exact case).
Quadric sphere() { return Quadric::from_coefficients({-1, -1, -1, 0, 0, 0, 0, 0, 0, 0.64}); }

/// A rotated ellipsoid (all cross terms non-zero), placed off centre.
Quadric rotated_ellipsoid() {
  glm::dmat4 place = glm::translate(glm::dmat4(1.0), {0.1, -0.2, 0.05}) *
                     glm::rotate(glm::dmat4(1.0), 0.7, glm::normalize(glm::dvec3(1, 2, 3)));
  Quadric local = Quadric::from_coefficients({-1 / 0.36, -1 / 0.09, -1 / 0.16, 0, 0, 0, 0, 0, 0, 1});
  return local.mapped(glm::inverse(place));
}

/// The benchmark tanglecube, X = 4.5 x: -(X^4 - 5X^2 + Y^4 - 5Y^2 + Z^4 - 5Z^2 + 10) >= 0 inside.
Polynomial tanglecube() {
  const double c4 = 410.0625, c2 = -101.25;
  return Polynomial::from_terms(
             {{c4, 4, 0, 0}, {c2, 2, 0, 0}, {c4, 0, 4, 0}, {c2, 0, 2, 0}, {c4, 0, 0, 4}, {c2, 0, 0, 2}, {10, 0, 0, 0}})
      .negated();
}

/// The tanglecube seen through a perspective map (eye at distance 4, as bench_render's perspective
/// variant): in M it is a dense quartic, which is what a perspective bar test bounds.
Polynomial tanglecube_perspective() {
  // M -> camera: x tan, y tan, depth d with 1/d = ((f+n) - z (f-n)) / (2 f n), camera at z = 4.
  const double n = 2, f = 6, t = 0.25;
  glm::dmat4 hc(0.0);
  hc[0] = {t, 0, 0, 0};
  hc[1] = {0, t, 0, 0};
  hc[2] = {0, 0, 0, -(f - n) / (2 * f * n)};
  hc[3] = {0, 0, -1, (f + n) / (2 * f * n)};
  glm::dmat4 cam_to_world = glm::translate(glm::dmat4(1.0), {0, 0, 4});
  return tanglecube().mapped(cam_to_world * hc);
}

// ---- benchmarks ----

template <class F>
void cycle(benchmark::State& state, F&& f) {
  size_t k = 0;
  for (auto _ : state) {
    f(k);
    k = (k + 1) & (kInputs - 1);
  }
  state.SetItemsProcessed(int64_t(state.iterations()));
}

void BM_Quadric_bound_sphere(benchmark::State& state) {
  const Quadric q = sphere();
  const auto& in = inputs();
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(q.bound(in.boxes[k])); });
}
BENCHMARK(BM_Quadric_bound_sphere);

void BM_Quadric_bound_rotated_ellipsoid(benchmark::State& state) {
  const Quadric q = rotated_ellipsoid();
  const auto& in = inputs();
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(q.bound(in.boxes[k])); });
}
BENCHMARK(BM_Quadric_bound_rotated_ellipsoid);

void BM_Polynomial_bound_tanglecube(benchmark::State& state) {
  const Polynomial p = tanglecube();
  const auto& in = inputs();
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(p.bound(in.boxes[k])); });
}
BENCHMARK(BM_Polynomial_bound_tanglecube);

void BM_Polynomial_bound_tanglecube_perspective(benchmark::State& state) {
  const Polynomial p = tanglecube_perspective();
  const auto& in = inputs();
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(p.bound(in.boxes[k])); });
}
BENCHMARK(BM_Polynomial_bound_tanglecube_perspective);

void BM_Quadric_along_z(benchmark::State& state) {
  const Quadric q = rotated_ellipsoid();
  const auto& in = inputs();
  Poly1 out;
  cycle(state, [&](size_t k) {
    q.along_z(in.rays[k][0], in.rays[k][1], out);
    benchmark::DoNotOptimize(out);
  });
}
BENCHMARK(BM_Quadric_along_z);

void BM_Polynomial_along_z_tanglecube(benchmark::State& state) {
  const Polynomial p = tanglecube();
  const auto& in = inputs();
  Poly1 out;
  cycle(state, [&](size_t k) {
    p.along_z(in.rays[k][0], in.rays[k][1], out);
    benchmark::DoNotOptimize(out);
  });
}
BENCHMARK(BM_Polynomial_along_z_tanglecube);

void BM_Polynomial_along_z_tanglecube_perspective(benchmark::State& state) {
  const Polynomial p = tanglecube_perspective();
  const auto& in = inputs();
  Poly1 out;
  cycle(state, [&](size_t k) {
    p.along_z(in.rays[k][0], in.rays[k][1], out);
    benchmark::DoNotOptimize(out);
  });
}
BENCHMARK(BM_Polynomial_along_z_tanglecube_perspective);

/// Poly1::bound on the tanglecube's restriction to 64 fixed rays (degree 4), over the fixed spans.
void BM_Poly1_bound_tanglecube_ray(benchmark::State& state) {
  const Polynomial p = tanglecube();
  const auto& in = inputs();
  std::vector<Poly1> rays(64);
  for (size_t r = 0; r < rays.size(); ++r) p.along_z(in.rays[r][0], in.rays[r][1], rays[r]);
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(rays[k & 63].bound(in.spans[k][0], in.spans[k][1])); });
}
BENCHMARK(BM_Poly1_bound_tanglecube_ray);

/// Poly1::bound on a quadric's restriction (degree 2).
void BM_Poly1_bound_quadric_ray(benchmark::State& state) {
  const Quadric q = rotated_ellipsoid();
  const auto& in = inputs();
  std::vector<Poly1> rays(64);
  for (size_t r = 0; r < rays.size(); ++r) q.along_z(in.rays[r][0], in.rays[r][1], rays[r]);
  cycle(state, [&](size_t k) { benchmark::DoNotOptimize(rays[k & 63].bound(in.spans[k][0], in.spans[k][1])); });
}
BENCHMARK(BM_Poly1_bound_quadric_ray);

}  // namespace

BENCHMARK_MAIN();
