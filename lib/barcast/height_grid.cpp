#include "height_grid.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include <OpenImageIO/imageio.h>

#include "error.h"

namespace barcast {

namespace {
/// The bilinear interpolant of one cell's corners (h00 at (0, 0), h10 at (1, 0), ...) at (t, s) in
/// [0, 1]^2, along u first; every evaluation of heights goes through it, so bounds and values agree.
double bilinear(double h00, double h10, double h01, double h11, double t, double s, double* dt = nullptr,
                double* ds = nullptr) {
  const double a = h00 + t * (h10 - h00), b = h01 + t * (h11 - h01);
  if (dt) *dt = (h10 - h00) + s * ((h11 - h01) - (h10 - h00));
  if (ds) *ds = b - a;
  return a + s * (b - a);
}

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s.empty() ? "unknown error" : s;
}
}  // namespace

HeightGrid::HeightGrid(const std::vector<float>& values, int width, int rows, const Placement& p, std::string where)
    : placement_(p), nx_(width), nz_(rows), where_(std::move(where)) {
  if (width < 2 || rows < 2)
    throw Error(where_ + ": a height grid needs at least 2x2 samples, this one has " + std::to_string(width) + "x" +
                std::to_string(rows));
  if (values.size() != size_t(width) * size_t(rows)) throw std::logic_error("HeightGrid: sample count");
  if (!(p.size_x > 0 && p.size_z > 0)) throw std::logic_error("HeightGrid: footprint size");
  h_.resize(values.size());
  double lo = INFINITY, hi = -INFINITY;
  max_abs_ = 0;
  for (size_t k = 0; k < values.size(); ++k) {
    const double v = double(values[k]);
    if (!std::isfinite(v))
      throw Error(where_ + ": sample (" + std::to_string(k % size_t(width)) + ", " + std::to_string(k / size_t(width)) +
                  ") is not a finite number");
    h_[k] = float(p.base + p.scale * v);
    if (!std::isfinite(h_[k])) throw Error(where_ + ": base + height * value overflows a float");
    lo = std::min(lo, double(h_[k])), hi = std::max(hi, double(h_[k]));
    max_abs_ = std::max(max_abs_, std::fabs(h_[k]));
  }
  const double relief = hi > lo ? hi - lo : (p.scale != 0 ? std::fabs(p.scale) : 1.0);
  floor_ = p.floor ? *p.floor : lo - 0.05 * relief;
  u_per_x_ = double(nx_ - 1) / p.size_x;
  v_per_z_ = double(nz_ - 1) / p.size_z;
  // Level 0: cells; each further level 2x2 coarser, up to one block.
  int cx = nx_ - 1, cz = nz_ - 1;
  std::vector<MinMax> cells(size_t(cx) * size_t(cz));
  for (int j = 0; j < cz; ++j)
    for (int i = 0; i < cx; ++i) {
      const float c[4] = {h_[size_t(j) * nx_ + i], h_[size_t(j) * nx_ + i + 1], h_[size_t(j + 1) * nx_ + i],
                          h_[size_t(j + 1) * nx_ + i + 1]};
      cells[size_t(j) * cx + i] = {*std::min_element(c, c + 4), *std::max_element(c, c + 4)};
    }
  pyramid_.push_back(std::move(cells));
  dims_.emplace_back(cx, cz);
  while (cx > 1 || cz > 1) {
    const int px = cx, pz = cz;
    cx = (cx + 1) / 2, cz = (cz + 1) / 2;
    const std::vector<MinMax>& fine = pyramid_.back();
    std::vector<MinMax> coarse(size_t(cx) * size_t(cz), MinMax{INFINITY, -INFINITY});
    for (int j = 0; j < pz; ++j)
      for (int i = 0; i < px; ++i) {
        MinMax& m = coarse[size_t(j / 2) * cx + i / 2];
        const MinMax& f = fine[size_t(j) * px + i];
        m.lo = std::min(m.lo, f.lo), m.hi = std::max(m.hi, f.hi);
      }
    pyramid_.push_back(std::move(coarse));
    dims_.emplace_back(cx, cz);
  }
}

std::shared_ptr<const HeightGrid> HeightGrid::read(const std::string& path, const Placement& p) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw Error(path + ": no such file");
  if (std::filesystem::is_directory(path, ec)) throw Error(path + ": is a directory, not an image");
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw Error(path + ": cannot read as an image (" + trimmed(OIIO::geterror()) + ")");
  const OIIO::ImageSpec spec = in->spec();
  if (spec.depth > 1) throw Error(path + ": a volume image (depth " + std::to_string(spec.depth) + ") is not a height grid");
  const int channels = spec.nchannels >= 3 ? 3 : 1;
  std::vector<float> pixels(size_t(spec.width) * size_t(spec.height) * size_t(channels));
  if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, pixels.data()))
    throw Error(path + ": cannot read pixels (" + trimmed(in->geterror()) + ")");
  std::vector<float> values(size_t(spec.width) * size_t(spec.height));
  for (size_t k = 0; k < values.size(); ++k) {
    const float* c = &pixels[k * size_t(channels)];
    // Rec. 709 luminance, the weights OIIO and OCIO use for linear RGB.
    values[k] = channels == 1 ? c[0] : 0.2126f * c[0] + 0.7152f * c[1] + 0.0722f * c[2];
  }
  return std::make_shared<const HeightGrid>(values, spec.width, spec.height, p, path);
}

double HeightGrid::at(double u, double v, double* dhdu, double* dhdv) const {
  const int i = std::min(int(u), nx_ - 2), j = std::min(int(v), nz_ - 2);
  const size_t k = size_t(j) * size_t(nx_) + size_t(i);
  return bilinear(h_[k], h_[k + 1], h_[k + size_t(nx_)], h_[k + size_t(nx_) + 1], u - i, v - j, dhdu, dhdv);
}

double HeightGrid::height(double x, double z, double* dhdx, double* dhdz) const {
  const double u = u_of(x), v = v_of(z);
  const double uc = std::clamp(u, 0.0, double(nx_ - 1)), vc = std::clamp(v, 0.0, double(nz_ - 1));
  double du, dv;
  const double h = at(uc, vc, &du, &dv);
  // Beyond the edge h is constant across it (clamped).
  if (dhdx) *dhdx = uc == u ? du * u_per_x_ : 0.0;
  if (dhdz) *dhdz = vc == v ? dv * v_per_z_ : 0.0;
  return h;
}

double HeightGrid::value(const glm::dvec3& p, glm::dvec3* gradient) const {
  double dhdx, dhdz;
  const double ax = 0.5 * placement_.size_x, az = 0.5 * placement_.size_z;
  // The terms of F and their gradients; F is the least, its gradient that term's.
  const double terms[6] = {height(p.x, p.z, &dhdx, &dhdz) - p.y, p.y - floor_, p.x + ax, ax - p.x, p.z + az, az - p.z};
  const int k = int(std::min_element(terms, terms + 6) - terms);
  if (gradient) {
    const glm::dvec3 g[6] = {{dhdx, -1, dhdz}, {0, 1, 0}, {1, 0, 0}, {-1, 0, 0}, {0, 0, 1}, {0, 0, -1}};
    *gradient = g[k];
  }
  return terms[k];
}

struct HeightGrid::Accumulator {
  double u0, u1, v0, v1;       ///< the rectangle in cell coordinates, widened for rounding
  int ci0, ci1, cj0, cj1;      ///< the cells it touches
  double fi0, fi1, fj0, fj1;   ///< the cells it covers: fi0 <= i and i + 1 <= fi1
  const Interval* decide;
  double lo = INFINITY, hi = -INFINITY;
  int finest;  ///< the finest level read
  /// The range so far already holds both signs of h - y (see heights()): more cannot change that.
  bool both() const { return decide && lo < decide->hi && hi >= decide->lo; }
  void add(double l, double h) { lo = std::min(lo, l), hi = std::max(hi, h); }
};

bool HeightGrid::settle(int level, int bi, int bj, Accumulator& acc) const {
  const MinMax& m = pyramid_[size_t(level)][size_t(bj) * size_t(dims_[size_t(level)].first) + size_t(bi)];
  acc.finest = std::min(acc.finest, level);
  const int i0 = bi << level, i1 = std::min((bi + 1) << level, nx_ - 1) - 1;
  const int j0 = bj << level, j1 = std::min((bj + 1) << level, nz_ - 1) - 1;
  const bool covered = i0 >= acc.fi0 && i1 + 1 <= acc.fi1 && j0 >= acc.fj0 && j1 + 1 <= acc.fj1;
  const bool decided = acc.decide && (m.hi < acc.decide->lo || m.lo >= acc.decide->hi);
  // A constant block (flat ground) is exact over any part of it, like a VDB tile.
  if (!(covered || decided || m.lo == m.hi)) return false;
  // Widened like a cut cell's range, so it holds the rounded point values too (a convex combination
  // of samples can round an ulp past them), not only the exact ones.
  acc.add(m.lo - rounding(), m.hi + rounding());
  return true;
}

void HeightGrid::cut_cell(int i, int j, Accumulator& acc) const {
  // The patch's extremes over the part of the cell in the rectangle are at that part's corners.
  const size_t k = size_t(j) * size_t(nx_) + size_t(i);
  const double h00 = h_[k], h10 = h_[k + 1], h01 = h_[k + size_t(nx_)], h11 = h_[k + size_t(nx_) + 1];
  const double t[2] = {std::max(acc.u0, double(i)) - i, std::min(acc.u1, double(i + 1)) - i};
  const double s[2] = {std::max(acc.v0, double(j)) - j, std::min(acc.v1, double(j + 1)) - j};
  double lo = INFINITY, hi = -INFINITY;
  for (int c = 0; c < 4; ++c) {
    const double h = bilinear(h00, h10, h01, h11, t[c & 1], s[c >> 1]);
    lo = std::min(lo, h), hi = std::max(hi, h);
  }
  acc.add(lo - rounding(), hi + rounding());
}

void HeightGrid::descend(int level, int bi, int bj, Accumulator& acc) const {
  // The children the rectangle touches; those that settle first (cheap, and they may already hold
  // both signs), then the others, each only while the answer can still change.
  const int s = level - 1;
  const auto [nx, nz] = dims_[size_t(s)];
  int open[4][2], n = 0;
  for (int dj = 0; dj < 2; ++dj)
    for (int di = 0; di < 2; ++di) {
      const int ci = 2 * bi + di, cj = 2 * bj + dj;
      if (ci >= nx || cj >= nz) continue;
      if ((ci << s) > acc.ci1 || (((ci + 1) << s) - 1) < acc.ci0 || (cj << s) > acc.cj1 || (((cj + 1) << s) - 1) < acc.cj0)
        continue;
      if (acc.both()) return;
      if (!settle(s, ci, cj, acc)) open[n][0] = ci, open[n][1] = cj, ++n;
    }
  for (int k = 0; k < n; ++k) {
    if (acc.both()) return;
    if (s == 0) {
      cut_cell(open[k][0], open[k][1], acc);
    } else {
      descend(s, open[k][0], open[k][1], acc);
    }
  }
}

Interval HeightGrid::heights(double x0, double x1, double z0, double z1, const Interval* decide, Query* q) const {
  Accumulator acc;
  // Cell coordinates, widened for the rounding of the two operations that map x to u.
  const double eu = (std::max(std::fabs(x0), std::fabs(x1)) + 0.5 * placement_.size_x) * u_per_x_ * 0x1p-50 + 0x1p-1022;
  const double ev = (std::max(std::fabs(z0), std::fabs(z1)) + 0.5 * placement_.size_z) * v_per_z_ * 0x1p-50 + 0x1p-1022;
  const double umax = double(nx_ - 1), vmax = double(nz_ - 1);
  acc.u0 = std::clamp(u_of(x0) - eu, 0.0, umax), acc.u1 = std::clamp(u_of(x1) + eu, 0.0, umax);
  acc.v0 = std::clamp(v_of(z0) - ev, 0.0, vmax), acc.v1 = std::clamp(v_of(z1) + ev, 0.0, vmax);
  acc.ci0 = std::min(int(acc.u0), nx_ - 2), acc.ci1 = std::min(int(acc.u1), nx_ - 2);
  acc.cj0 = std::min(int(acc.v0), nz_ - 2), acc.cj1 = std::min(int(acc.v1), nz_ - 2);
  acc.fi0 = std::ceil(acc.u0), acc.fi1 = acc.u1, acc.fj0 = std::ceil(acc.v0), acc.fj1 = acc.v1;
  acc.decide = decide;
  acc.finest = levels() - 1;
  const int top = levels() - 1;
  if (!settle(top, 0, 0, acc)) {
    if (top == 0) {
      cut_cell(0, 0, acc);
    } else {
      descend(top, 0, 0, acc);
    }
  }
  if (q) q->finest = acc.finest;
  return {acc.lo, acc.hi};
}

Interval HeightGrid::range(const glm::dvec3& lo, const glm::dvec3& hi, bool sign_only, Query* q) const {
  const Interval x(lo.x, hi.x), y(lo.y, hi.y), z(lo.z, hi.z);
  const double ax = 0.5 * placement_.size_x, az = 0.5 * placement_.size_z;
  const Interval walls = min(min(x + Interval(ax), Interval(ax) - x), min(z + Interval(az), Interval(az) - z));
  const Interval others = min(walls, y - Interval(floor_));
  if (others.negative()) {
    // Beside the footprint or under the floor: outside whatever the heights are, so the top block's
    // range is as good a bound of them as any.
    const MinMax& top = pyramid_.back()[0];
    if (q) q->finest = levels();
    return min(Interval(top.lo, top.hi) - y, others);
  }
  return min(heights(lo.x, hi.x, lo.z, hi.z, sign_only ? &y : nullptr, q) - y, others);
}

}  // namespace barcast
