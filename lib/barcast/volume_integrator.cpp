#include "volume_integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>
#include <oneapi/tbb/task_group.h>
#include <openvdb/tools/Interpolation.h>

#include "density_line.h"
#include "error.h"

namespace barcast {

namespace {
// A sub-step's light sample moves by this fraction of a sub-step from one sub-step to the next
// (the golden ratio's fraction: consecutive offsets spread evenly), starting at the pixel's jitter.
constexpr double kGolden = 0.6180339887498949;
// Sub-steps per cell at most (a cell is at most sqrt(3) voxels long).
constexpr int kMaxSubsteps = 256;
// Shadow marches stop once the light is attenuated below this.
constexpr double kDark = 1e-6;
// How much thicker (optically) a sub-step may be under the exponential source than under the
// linear one: the exponential form is exact for uniform extinction, so only the density's
// variation within a sub-step is left (bench_fog: RMSE 0.00380 at 1 and at 2, 0.00385 at 0.25).
constexpr double kExponentialOpticalScale = 4;

/// The weight of S1 - S0 in a sub-step of optical depth tau and transmittance dT = e^-tau under a
/// linear source: (1 - e^-tau) / tau - e^-tau, by its series where the difference would cancel.
double linear_source_weight(double tau, double dT) { return tau > 1e-4 ? (1 - dT) / tau - dT : tau * (0.5 - tau / 3); }

/// The emission-absorption integral of a sub-step, per unit of the transmittance before it, for a
/// source that falls exponentially from s0 to s1 across it (its optical path to the light linear)
/// while the extinction is uniform: the integral of s0 e^(-beta u) tau e^(-tau u) over u in [0, 1],
/// with s1 = s0 e^-beta, is tau (s0 - e^-tau s1) / (tau + beta); its series near tau + beta = 0.
double exponential_source(double tau, double dT, double beta, double s0, double s1) {
  const double x = tau + beta;
  return std::fabs(x) > 1e-4 ? tau * (s0 - dT * s1) / x : s0 * tau * (1 - x / 2 + x * x / 6);
}

/// e^v per channel; one exp when the channels agree (grey media, the usual case).
glm::dvec3 exp3(const glm::dvec3& v) {
  if (v.x == v.y && v.y == v.z) return glm::dvec3(std::exp(v.x));
  return {std::exp(v.x), std::exp(v.y), std::exp(v.z)};
}
}  // namespace

VolumeIntegrator::VolumeIntegrator(const Volume& v, const std::vector<Light>& lights, const VolumeQuality& q)
    : v_(v), q_(q) {
  if (!v.density) throw Error(v.where + ": a fog volume needs a density grid");
  world_to_index_ = v.density->local_to_index() * glm::inverse(v.to_world);
  index_to_world_ = glm::inverse(world_to_index_);
  dir_to_index_ = glm::dmat3(world_to_index_);
  extinction_ = v.absorb + v.scatter;
  for (int i = 0; i < 3; ++i) albedo_[i] = extinction_[i] > 0 ? v.scatter[i] / extinction_[i] : 0.0;
  max_extinction_ = std::max({extinction_.x, extinction_.y, extinction_.z});
  const double min_extinction = std::min({extinction_.x, extinction_.y, extinction_.z});
  dark_path_ = min_extinction > 0 ? -std::log(kDark) / min_extinction : std::numeric_limits<double>::infinity();
  step_ = v.step * q.step_scale;
  const openvdb::CoordBBox e = v.density->bounds().inside_extent();
  box_lo_ = glm::dvec3(e.min().x(), e.min().y(), e.min().z()) - 1.0;
  box_hi_ = glm::dvec3(e.max().x(), e.max().y(), e.max().z()) + 2.0;
  if (!(step_ > 0)) throw Error(v.where + ": step must be a positive number of voxels");
  paths_per_cell_ = step_ >= 1 && v.shadow_step >= 1 && !q.jittered_source;
  std::vector<glm::dvec3> cache_dirs;
  for (const Light& l : lights) {
    FogLight p(l);
    p.weight = albedo_ * p.radiance;
    if (p.directional && q.cache_shadows) {
      p.cache = int(cache_dirs.size());
      cache_dirs.push_back(dir_to_index_ * p.to_light);
    }
    lights_.push_back(p);
  }
  // Every light cached (so light k is cache k) and nothing sampled per point but the paths.
  lights_only_ = paths_per_cell_ && !v.color && !v.emission &&
                 std::all_of(lights_.begin(), lights_.end(), [](const FogLight& l) { return l.cache >= 0; });
  caches_.resize(cache_dirs.size());
  tbb::task_group g;
  for (size_t k = 0; k < cache_dirs.size(); ++k)
    g.run([&, k] { caches_[k] = std::make_unique<ShadowCache>(*v.density, cache_dirs[k], v.shadow_step, dark_path_); });
  g.wait();
}

std::unique_ptr<VolumeIntegrator::Scratch> VolumeIntegrator::scratch() const {
  auto s = std::make_unique<Scratch>(v_.density->bounds());
  for (const auto& c : caches_) s->caches.push_back(c->accessor());
  s->entry_paths.resize(caches_.size()), s->exit_paths.resize(caches_.size()), s->paths.resize(caches_.size());
  s->light_phase.resize(lights_.size()), s->light_path.resize(lights_.size()), s->light_source.resize(lights_.size());
  if (v_.color) s->color = std::make_unique<openvdb::Vec3SGrid::ConstAccessor>(v_.color->getConstAccessor());
  if (v_.emission) s->emission = std::make_unique<openvdb::FloatGrid::ConstAccessor>(v_.emission->getConstAccessor());
  return s;
}

size_t VolumeIntegrator::cache_bytes() const {
  size_t n = 0;
  for (const auto& c : caches_) n += c->memory_bytes();
  return n;
}

glm::dvec3 VolumeIntegrator::to_light_index(const FogLight& l, const glm::dvec3& p) const {
  return l.directional ? dir_to_index_ * l.to_light : glm::dvec3(world_to_index_ * glm::dvec4(l.position, 1)) - p;
}

bool VolumeIntegrator::clip_to_box(const glm::dvec3& p, const glm::dvec3& d, double& t0, double& t1) const {
  if (!(box_lo_.x <= box_hi_.x)) return false;  // no voxel reaches the cutoff
  for (int i = 0; i < 3 && t0 <= t1; ++i) {
    if (d[i] == 0) {
      if (p[i] < box_lo_[i] || p[i] > box_hi_[i]) return false;
      continue;
    }
    double a = (box_lo_[i] - p[i]) / d[i], b = (box_hi_[i] - p[i]) / d[i];
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a), t1 = std::min(t1, b);
  }
  return t0 <= t1;
}

double VolumeIntegrator::shadow_path(const FogLight& l, const glm::dvec3& p, Scratch& s, VolumeCounters& c) const {
  if (l.cache >= 0) return caches_[size_t(l.cache)]->path(p, s.caches[size_t(l.cache)]);
  ++c.shadow_marches;
  // Directional: to where the grid's extent ends (the walk stops there); point: to the light.
  const glm::dvec3 d = to_light_index(l, p);
  const double n = glm::length(d);
  if (!(n > 0)) return 0;
  return DensityLine(*v_.density, p, d / n).path(0, l.directional ? std::numeric_limits<double>::max() : n, dark_path_, &s.shadow_blocks);
}

glm::dvec3 VolumeIntegrator::transmittance_to_light(size_t k, const glm::dvec3& pw, Scratch& s, VolumeCounters& c) const {
  const FogLight& l = lights_[k];
  if (!(max_extinction_ > 0)) return glm::dvec3(1);
  const glm::dvec3 p(world_to_index_ * glm::dvec4(pw, 1));
  // The way to the light, p + t d for t in [0, t1], against the box of the voxels with density.
  double t0 = 0, t1 = l.directional ? std::numeric_limits<double>::infinity() : 1;
  if (!clip_to_box(p, to_light_index(l, p), t0, t1)) return glm::dvec3(1);
  return exp3(-extinction_ * shadow_path(l, p, s, c));
}

void VolumeIntegrator::cached_paths(const glm::dvec3& p, Scratch& s, double* out) const {
  for (size_t k = 0; k < caches_.size(); ++k) out[k] = caches_[k]->path(p, s.caches[k]);
}

double VolumeIntegrator::phase(const glm::dvec3& to_light, const glm::dvec3& ray_dir) const {
  // Henyey-Greenstein relative to the isotropic phase (which is what vdb_render's albedo assumes).
  const double g = v_.phase_g;
  if (g == 0) return 1;
  const double cos_theta = glm::dot(to_light, ray_dir);
  return (1 - g * g) / std::pow(1 + g * g - 2 * g * cos_theta, 1.5);
}

glm::dvec3 VolumeIntegrator::source(const glm::dvec3& p, const glm::dvec3& ray_dir, const double* cached_paths,
                                    Scratch& s, VolumeCounters& c) const {
  glm::dvec3 albedo = albedo_;
  // The optional grids live in the density grid's world frame, each with its own transform.
  openvdb::Vec3d grid_world;
  if (s.color || s.emission) grid_world = v_.density->grid().indexToWorld(openvdb::Vec3d(p.x, p.y, p.z));
  if (s.color) {
    openvdb::Vec3s tint;
    openvdb::tools::BoxSampler::sample(*s.color, v_.color->worldToIndex(grid_world), tint);
    albedo *= glm::dvec3(tint.x(), tint.y(), tint.z());
  }
  glm::dvec3 out(0);
  for (const FogLight& l : lights_) {
    glm::dvec3 to_light, radiance;
    // The world position matters for point lights only.
    if (!l.arriving(l.directional ? glm::dvec3(0) : glm::dvec3(index_to_world_ * glm::dvec4(p, 1)), to_light, radiance)) continue;
    const double phase = this->phase(to_light, ray_dir);
    const double path = cached_paths && l.cache >= 0 ? cached_paths[size_t(l.cache)] : shadow_path(l, p, s, c);
    out += albedo * radiance * exp3(-extinction_ * path) * phase;
  }
  if (s.emission) {
    float e;
    openvdb::tools::BoxSampler::sample(*s.emission, v_.emission->worldToIndex(grid_world), e);
    out += v_.emission_color * double(e);
  }
  return out;
}

VolumeSample VolumeIntegrator::integrate(const glm::dvec3& a, const glm::dvec3& b, double jitter, Scratch& s,
                                         VolumeCounters& c) const {
  VolumeSample out;
  const glm::dvec3 ia(world_to_index_ * glm::dvec4(a, 1)), ib(world_to_index_ * glm::dvec4(b, 1));
  const double len = glm::length(ib - ia);
  // Emission is the medium's radiance, weighted by its opacity: without extinction nothing shows.
  if (!(len > 0) || !(max_extinction_ > 0)) return out;
  const glm::dvec3 u = (ib - ia) / len, ray_dir = glm::normalize(b - a);
  const DensityLine line(*v_.density, ia, u);
  glm::dvec3& T = out.transmittance;
  glm::dvec3& L = out.radiance;
  double offset = jitter;
  // Linear source: S at both ends of each sub-step (the end of one is the start of the next).
  glm::dvec3 s_end(0);
  double t_end = -1;
  // The cached lights' optical paths at the current cell's ends (the exit's is the next cell's
  // entry when the cells touch), and interpolated between them.
  const size_t nc = paths_per_cell_ ? caches_.size() : 0;
  double *p_entry = s.entry_paths.data(), *p_exit = s.exit_paths.data(), *p_at = s.paths.data();
  double t_exit = -1;
  auto same = [](double t, double u) { return std::fabs(t - u) <= 1e-9 * (1 + std::fabs(t)); };
  // With only cached lights and no grid sampled per point, S is each light's albedo * radiance *
  // phase (fixed along the ray) times its transmittance: source()'s terms, in its order.
  if (lights_only_)
    for (size_t k = 0; k < lights_.size(); ++k) s.light_phase[k] = phase(lights_[k].to_light, ray_dir);
  auto light_source = [&](size_t k, double path) {
    return lights_[k].weight * exp3(-extinction_ * path) * s.light_phase[k];
  };
  line.walk(0, len, [&](double ta, double tb, const CellCubic& cubic) {
    ++c.cells;
    const double seg = tb - ta, path = cubic.integral(seg);
    if (!(path > 0)) return false;
    if (nc > 0) {
      if (same(ta, t_exit)) {
        std::swap(p_entry, p_exit);
      } else {
        cached_paths(line.point(ta), s, p_entry);
      }
      cached_paths(line.point(tb), s, p_exit);
      t_exit = tb;
    }
    // Cached light k's path at fraction f of the cell, interpolated between its ends (exactly the
    // ends' at f = 0 and 1), and the source at depth t of the cell from those paths.
    auto path_at = [&](size_t k, double f) { return (1 - f) * p_entry[k] + f * p_exit[k]; };
    auto source_at = [&](double t) {
      const double f = (t - ta) / seg;
      for (size_t k = 0; k < nc; ++k) p_at[k] = path_at(k, f);
      return source(line.point(t), ray_dir, nc > 0 ? p_at : nullptr, s, c);
    };
    const double optical_step = q_.max_optical_step * (lights_only_ ? kExponentialOpticalScale : 1.0);
    const int n = int(std::clamp(std::ceil(std::max(seg / step_, max_extinction_ * path / optical_step)), 1.0,
                                 double(kMaxSubsteps)));
    double before = 0;
    for (int m = 0; m < n; ++m) {
      const double s0 = seg * m / n, s1 = seg * (m + 1) / n, after = cubic.integral(s1), d = after - before;
      before = after;
      if (!(d > 0)) continue;
      ++c.substeps;
      const glm::dvec3 tau = extinction_ * d, dT = exp3(-tau);
      if (lights_only_) {
        // Each light's path is linear across the cell, so its source falls exponentially along
        // the sub-step: that integral in closed form, light by light (see exponential_source).
        const bool reuse = same(ta + s0, t_end);
        glm::dvec3 add(0);
        for (size_t k = 0; k < nc; ++k) {
          if (!reuse) s.light_path[k] = path_at(k, s0 / seg), s.light_source[k] = light_source(k, s.light_path[k]);
          const double p1 = path_at(k, s1 / seg);
          const glm::dvec3 s1v = light_source(k, p1);
          const glm::dvec3 beta = extinction_ * (p1 - s.light_path[k]), &s0v = s.light_source[k];
          for (int ch = 0; ch < 3; ++ch) add[ch] += exponential_source(tau[ch], dT[ch], beta[ch], s0v[ch], s1v[ch]);
          s.light_path[k] = p1, s.light_source[k] = s1v;
        }
        t_end = ta + s1;
        L += T * add;
      } else if (q_.jittered_source) {
        const double ts = ta + s0 + offset * (s1 - s0);
        offset += kGolden;
        offset -= std::floor(offset);
        L += T * (1.0 - dT) * source(line.point(ts), ray_dir, nullptr, s, c);
      } else {
        // With S linear over the sub-step and the extinction uniform in it, the emission-absorption
        // integral is T (S0 (1 - e^-tau) + (S1 - S0) ((1 - e^-tau) / tau - e^-tau)).
        const double t0 = ta + s0, t1 = ta + s1;
        const glm::dvec3 s_start = same(t0, t_end) ? s_end : source_at(t0);
        s_end = source_at(t1), t_end = t1;
        // Grey media (the usual case) divide once.
        const glm::dvec3 w = tau.x == tau.y && tau.y == tau.z
                                 ? glm::dvec3(linear_source_weight(tau.x, dT.x))
                                 : glm::dvec3(linear_source_weight(tau.x, dT.x), linear_source_weight(tau.y, dT.y),
                                              linear_source_weight(tau.z, dT.z));
        L += T * (s_start * (1.0 - dT) + (s_end - s_start) * w);
      }
      T *= dT;
      if (glm::dot(T, T) < v_.cutoff) return true;  // vdb_render's transmittance cutoff
    }
    return false;
  }, &s.blocks);
  return out;
}

}  // namespace barcast
