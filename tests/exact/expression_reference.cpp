// Dense march and bisection reference for expression renders: see expression_reference.h.
#include "expression_reference.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include <glm/geometric.hpp>
#include <tbb/parallel_for.h>

#include "barcast/expr_eval.h"

namespace barcast::reference {

namespace ex = barcast::expr;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

PixelRay pixel_ray(const barcast::View& view, int i, int j) {
  PixelRay r;
  view.pixel_ray(i, j, r.o, r.d);
  const barcast::Camera& cam = view.camera();
  if (view.perspective()) {
    double c = glm::dot(r.d, glm::normalize(cam.look_at - cam.position));
    r.t0 = cam.near / c, r.t1 = cam.far / c, r.z_offset = 0;
  } else {
    r.t0 = 0, r.t1 = cam.far - cam.near, r.z_offset = cam.near;
  }
  return r;
}

RefPixel DenseReference::pixel(const PixelRay& ray) const {
  const size_t B = ex::kBatchBlock;
  thread_local std::vector<double> scratch, xs(B), ys(B), zs(B), fs(B);
  thread_local std::vector<ex::Gradient> gs;
  RefPixel out;
  const double dt = (ray.t1 - ray.t0) / steps, near = 2 * dt;
  auto value = [&](double t) {
    glm::dvec3 p = ray.at(t);
    return ex::eval(tape, p.x, p.y, p.z, scratch);
  };
  auto near_surface = [&](double t, double f) {
    if (!(f >= -near * lipschitz)) return false;  // (NaN: not near)
    glm::dvec3 p = ray.at(t);
    ex::Gradient g = ex::eval_gradient(tape, p.x, p.y, p.z, gs);
    return f + near * std::sqrt(g.dx * g.dx + g.dy * g.dy + g.dz * g.dz) >= 0;
  };
  // The span of the ray inside the ball grown by two steps, in whole steps and one more each side.
  const double b = glm::dot(ray.o, ray.d), c = glm::dot(ray.o, ray.o) - (ball + near) * (ball + near);
  if (b * b - c < 0) return out;
  const double ta = std::max(ray.t0, -b - std::sqrt(b * b - c)), tb = std::min(ray.t1, -b + std::sqrt(b * b - c));
  if (ta >= tb) return out;
  const int k0 = std::max(0, int(std::floor((ta - ray.t0) / dt)) - 1);
  const int k1 = std::min(steps, int(std::ceil((tb - ray.t0) / dt)) + 1);
  double f2 = -kInf, f1 = -kInf;  // values at k - 2 and k - 1 (NaN read as -inf: outside, never near)
  int entry = -1;
  for (int kb = k0; kb <= k1; kb += int(B)) {
    const int n = std::min(int(B), k1 + 1 - kb);
    for (int l = 0; l < n; ++l) {
      glm::dvec3 p = ray.at(ray.t0 + (kb + l) * dt);
      xs[size_t(l)] = p.x, ys[size_t(l)] = p.y, zs[size_t(l)] = p.z;
    }
    ex::eval_batch(tape, xs.data(), ys.data(), zs.data(), size_t(n), fs.data(), scratch);
    for (int l = 0; l < n; ++l) {
      const int k = kb + l;
      const double f = fs[size_t(l)] != fs[size_t(l)] ? -kInf : fs[size_t(l)];
      if (entry >= 0) {  // the sample after the first inside one
        if (!(f >= 0)) {
          out.kind = RefPixel::Sliver;
          return out;
        }
        double lo = ray.t0 + (entry - 1) * dt, hi = ray.t0 + entry * dt;
        for (int it = 0; it < 80 && hi - lo > 1e-15; ++it) {
          double mid = 0.5 * (lo + hi);
          (value(mid) >= 0 ? hi : lo) = mid;
        }
        out.kind = RefPixel::Hit;
        out.z = ray.z_offset + hi;
        return out;
      }
      if (f1 >= f2 && f1 >= f && f1 < 0 && near_surface(ray.t0 + (k - 1) * dt, f1)) {
        out.kind = RefPixel::Graze;
        return out;
      }
      if (f >= 0) entry = k;
      f2 = f1, f1 = f;
    }
  }
  if (entry >= 0) out.kind = RefPixel::Sliver;  // (the span ended right after it)
  return out;
}

std::vector<RefPixel> DenseReference::pixels(const barcast::View& view) const {
  const size_t w = size_t(view.width()), n = w * size_t(view.height());
  std::vector<RefPixel> px(n);
  tbb::parallel_for(size_t(0), n, [&](size_t k) { px[k] = pixel(pixel_ray(view, int(k % w), int(k / w))); });
  return px;
}

}  // namespace barcast::reference
