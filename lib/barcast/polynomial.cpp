#include "polynomial.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>

namespace barcast {

Polynomial::Polynomial(int degree) : degree_(degree), n_(degree + 1), c_(size_t(n_) * n_ * n_, 0.0) {
  if (degree < 0 || degree > kMaxDegree) throw std::invalid_argument("polynomial degree out of range");
}

Polynomial Polynomial::from_terms(const std::vector<Monomial>& terms) {
  int d = 0;
  for (const auto& t : terms) d = std::max(d, t.i + t.j + t.k);
  Polynomial p(d);
  for (const auto& t : terms) p.c_[p.index(t.i, t.j, t.k)] += t.coef;
  p.prepare();
  return p;
}

std::vector<Monomial> Polynomial::terms() const {
  std::vector<Monomial> out;
  for (const auto& t : nonzero_) out.push_back({c_[t.index], t.i, t.j, t.k});
  return out;
}

void Polynomial::prepare() {
  // Identifies these coefficients for caches (never reused, unlike an address).
  static std::atomic<uint64_t> next_serial{1};
  serial_ = next_serial++;
  nonzero_.clear();
  fill_.clear();
  shifted_.clear();
  for (auto& s : shift_) s.clear();
  std::vector<char> pattern(c_.size(), 0);
  for (int k = 0; k <= degree_; ++k)
    for (int j = 0; j + k <= degree_; ++j)
      for (int i = 0; i + j + k <= degree_; ++i) {
        int id = index(i, j, k);
        if (c_[id] != 0) {
          nonzero_.push_back({id, uint8_t(i), uint8_t(j), uint8_t(k)});
          pattern[id] = 1;
        }
      }
  // nonzero_ is in order of k already (the loops above): mark where each exponent of z starts.
  by_z_.assign(size_t(degree_) + 2, uint32_t(nonzero_.size()));
  for (size_t n = nonzero_.size(); n-- > 0;) by_z_[nonzero_[n].k] = uint32_t(n);
  for (int k = degree_; k >= 0; --k) by_z_[k] = std::min(by_z_[k], by_z_[k + 1]);
  // Shifting variable v mixes the coefficients along each line of exponents of v; a line needs it only
  // if it holds a term with a positive exponent of v, and then fills every lower exponent.
  const int stride[3] = {1, n_, n_ * n_};
  for (int v = 0; v < 3; ++v) {
    int a = (v + 1) % 3, b = (v + 2) % 3;
    for (int eb = 0; eb <= degree_; ++eb)
      for (int ea = 0; ea + eb <= degree_; ++ea) {
        int base = ea * stride[a] + eb * stride[b];
        int top = -1;
        for (int e = 1; e + ea + eb <= degree_; ++e)
          if (pattern[base + e * stride[v]]) top = e;
        if (top < 1) continue;
        shift_[v].push_back({base, stride[v], top + 1});
        for (int e = 0; e <= top; ++e) {
          int id = base + e * stride[v];
          if (!pattern[id]) {
            pattern[id] = 1;
            if (c_[id] == 0) fill_.push_back(id);
          }
        }
      }
  }
  abs_by_degree_.assign(size_t(degree_) + 1, 0.0);
  for (const auto& t : nonzero_) abs_by_degree_[size_t(t.i + t.j + t.k)] += std::fabs(c_[t.index]);
  depth_separate_ = true;
  for (const auto& t : nonzero_)
    if (t.k > 0 && (t.i > 0 || t.j > 0)) depth_separate_ = false;
  separable_ = true;
  for (int v = 0; v < 3; ++v) {
    axis_[v].degree = degree_;
    for (int e = 0; e <= degree_; ++e) axis_[v].c[e] = 0;
    axis_[v].coefficient_error = 0;
  }
  for (const auto& t : nonzero_) {
    int e[3] = {t.i, t.j, t.k}, axes = (t.i > 0) + (t.j > 0) + (t.k > 0);
    if (axes > 1) separable_ = false;
    int v = t.j > 0 ? 1 : t.k > 0 ? 2 : 0;
    if (axes <= 1) axis_[v].c[e[v]] += c_[t.index];
  }
  for (int v = 0; v < 3; ++v) axis_slope_[v] = axis_[v].derivative();
  for (int v = 0; v < 3; ++v) linear_[v] = square_[v] = -1;
  for (int k = 0; k <= degree_; ++k)
    for (int j = 0; j + k <= degree_; ++j)
      for (int i = 0; i + j + k <= degree_; ++i) {
        int id = index(i, j, k);
        if (!pattern[id] || id == 0) continue;
        int e[3] = {i, j, k};
        bool pure = false;
        for (int v = 0; v < 3; ++v)
          if (e[v] == i + j + k && e[v] <= 2) {
            (e[v] == 1 ? linear_[v] : square_[v]) = id;
            pure = true;
          }
        if (!pure) shifted_.push_back({id, uint8_t(i), uint8_t(j), uint8_t(k), i % 2 == 0 && j % 2 == 0 && k % 2 == 0});
      }
}

double Polynomial::eval(const glm::dvec3& x) const {
  if (separable_) return axis_[0].eval(x.x) + axis_[1].eval(x.y) + axis_[2].eval(x.z);
  double px[kMaxDegree + 1], py[kMaxDegree + 1], pz[kMaxDegree + 1];
  px[0] = py[0] = pz[0] = 1;
  for (int e = 1; e <= degree_; ++e) px[e] = px[e - 1] * x.x, py[e] = py[e - 1] * x.y, pz[e] = pz[e - 1] * x.z;
  double v = 0;
  for (const auto& t : nonzero_) v += c_[t.index] * px[t.i] * py[t.j] * pz[t.k];
  return v;
}

glm::dvec3 Polynomial::gradient(const glm::dvec3& x) const {
  if (separable_) return {axis_slope_[0].eval(x.x), axis_slope_[1].eval(x.y), axis_slope_[2].eval(x.z)};
  double px[kMaxDegree + 1], py[kMaxDegree + 1], pz[kMaxDegree + 1];
  px[0] = py[0] = pz[0] = 1;
  for (int e = 1; e <= degree_; ++e) px[e] = px[e - 1] * x.x, py[e] = py[e - 1] * x.y, pz[e] = pz[e - 1] * x.z;
  glm::dvec3 g(0);
  for (const auto& t : nonzero_) {
    double a = c_[t.index];
    if (t.i) g.x += a * t.i * px[t.i - 1] * py[t.j] * pz[t.k];
    if (t.j) g.y += a * t.j * px[t.i] * py[t.j - 1] * pz[t.k];
    if (t.k) g.z += a * t.k * px[t.i] * py[t.j] * pz[t.k - 1];
  }
  return g;
}

void Polynomial::gradient2(const Lanes2 x[3], Lanes2 g[3]) const {
  if (!separable_) {
    for (int l = 0; l < 2; ++l) {
      const glm::dvec3 d = gradient({x[0][l], x[1][l], x[2][l]});
      for (int a = 0; a < 3; ++a) g[a][l] = d[a];
    }
    return;
  }
  for (int a = 0; a < 3; ++a) {  // Poly1::eval's Horner chain, in each lane
    const Poly1& p = axis_slope_[a];
    Lanes2 v = splat2(p.c[p.degree]);
    for (int i = p.degree - 1; i >= 0; --i) v = v * x[a] + p.c[i];
    g[a] = v;
  }
}

Polynomial Polynomial::product(const Polynomial& a, const Polynomial& b) {
  Polynomial r(a.degree_ + b.degree_);
  for (const auto& s : a.nonzero_)
    for (const auto& t : b.nonzero_)
      r.c_[r.index(s.i + t.i, s.j + t.j, s.k + t.k)] += a.c_[s.index] * b.c_[t.index];
  r.prepare();
  return r;
}

void Polynomial::add_scaled(const Polynomial& o, double s) {
  for (const auto& t : o.nonzero_) c_[index(t.i, t.j, t.k)] += s * o.c_[t.index];
}

Polynomial Polynomial::mapped(const glm::dmat4& g) const {
  // Linear forms of m: row r of G (glm is column-major: g[col][row]).
  auto row = [&](int r) {
    return Polynomial::from_terms({{g[0][r], 1, 0, 0}, {g[1][r], 0, 1, 0}, {g[2][r], 0, 0, 1}, {g[3][r], 0, 0, 0}});
  };
  Polynomial one = Polynomial::from_terms({{1.0, 0, 0, 0}});
  std::vector<Polynomial> pw[4];
  for (int r = 0; r < 4; ++r) {
    Polynomial base = row(r);
    pw[r].push_back(one);
    for (int e = 1; e <= degree_; ++e) pw[r].push_back(product(pw[r].back(), base));
  }
  Polynomial out(degree_);
  for (const auto& t : nonzero_) {
    Polynomial m = product(product(pw[0][t.i], pw[1][t.j]), product(pw[2][t.k], pw[3][degree_ - t.i - t.j - t.k]));
    out.add_scaled(m, c_[t.index]);
  }
  // Cancellation leaves tiny residues where exact arithmetic gives zero; drop those far below the
  // largest coefficient so the sparsity that makes bounds cheap survives a rotation-free map.
  double big = 0;
  for (double v : out.c_) big = std::max(big, std::fabs(v));
  for (double& v : out.c_)
    if (std::fabs(v) <= big * 0x1p-60) v = 0;
  out.prepare();
  return out;
}

Polynomial Polynomial::scaled(double s) const {
  Polynomial r = *this;
  for (double& v : r.c_) v *= s;
  r.prepare();
  return r;
}

Polynomial Polynomial::negated() const { return scaled(-1.0); }

namespace {

/// Taylor shift of the line a[0], a[stride], ..., a[n * stride] by s, unrolled for a fixed length.
template <int N>
void shift_fixed(double* a, int stride, double s) {
  double t[N + 1];
  for (int i = 0; i <= N; ++i) t[i] = a[i * stride];
  for (int i = 0; i < N; ++i)
    for (int j = N - 1; j >= i; --j) t[j] += s * t[j + 1];
  for (int i = 0; i <= N; ++i) a[i * stride] = t[i];
}

void shift_line(double* a, int stride, int n, double s) {
  switch (n) {
    case 1: return shift_fixed<1>(a, stride, s);
    case 2: return shift_fixed<2>(a, stride, s);
    case 3: return shift_fixed<3>(a, stride, s);
    case 4: return shift_fixed<4>(a, stride, s);
    case 5: return shift_fixed<5>(a, stride, s);
    case 6: return shift_fixed<6>(a, stride, s);
    default:
      for (int i = 0; i < n; ++i)
        for (int j = n - 1; j >= i; --j) a[j * stride] += s * a[(j + 1) * stride];
  }
}

}  // namespace

Interval Polynomial::bound(const Box3& box) const {
  if (separable_) {
    // A bar's depth search bounds many slabs of one footprint: the x and y parts are remembered.
    thread_local struct {
      uint64_t serial = 0;
      double x0, x1, y0, y1;
      Interval xy;
    } last;
    if (last.serial != serial_ || last.x0 != box.lo[0] || last.x1 != box.hi[0] || last.y0 != box.lo[1] ||
        last.y1 != box.hi[1]) {
      last.serial = serial_, last.x0 = box.lo[0], last.x1 = box.hi[0], last.y0 = box.lo[1], last.y1 = box.hi[1];
      last.xy = axis_[0].bound(box.lo[0], box.hi[0]) + axis_[1].bound(box.lo[1], box.hi[1]);
    }
    return last.xy + axis_[2].bound(box.lo[2], box.hi[2]);
  }
  CentredBox cb(box);
  thread_local std::vector<double> t;
  if (t.size() < c_.size()) t.resize(c_.size());
  for (const auto& s : nonzero_) t[s.index] = c_[s.index];
  for (int id : fill_) t[id] = 0;
  t[0] = c_[0];
  for (int v = 0; v < 3; ++v) {
    double s = cb.c[v];
    if (s == 0) continue;
    for (const Line& l : shift_[v]) shift_line(t.data() + l.base, l.stride, l.length - 1, s);
  }
  double hp[3][kMaxDegree + 1];
  double reach = 0;  // the largest |coordinate| in the box
  for (int v = 0; v < 3; ++v) {
    hp[v][0] = 1;
    for (int e = 1; e <= degree_; ++e) hp[v][e] = hp[v][e - 1] * cb.h[v];
    reach = std::max(reach, std::fabs(cb.c[v]) + cb.h[v]);
  }
  double lo = t[0], hi = t[0];
  for (int v = 0; v < 3; ++v) {
    double g = linear_[v] >= 0 ? t[linear_[v]] : 0, q = square_[v] >= 0 ? t[square_[v]] : 0;
    double l, u;
    linear_quadratic_range(g, q, cb.h[v], l, u);
    lo += l, hi += u;
  }
  for (const auto& s : shifted_) {
    double v = t[s.index] * hp[0][s.i] * hp[1][s.j] * hp[2][s.k];
    if (s.even) {
      (v < 0 ? lo : hi) += v;
    } else {
      lo -= std::fabs(v);
      hi += std::fabs(v);
    }
  }
  // The magnitude that bounds every intermediate of the shift and the sum: the polynomial with
  // absolute coefficients at |centre| + half width in each axis, itself at most its terms' absolute
  // sums by total degree at the box's largest such reach (one Horner chain, not a pass over the terms).
  double mag = abs_by_degree_[size_t(degree_)];
  for (int e = degree_ - 1; e >= 0; --e) mag = mag * reach + abs_by_degree_[size_t(e)];
  double ops = 6.0 * degree_ + double(shifted_.size()) + 16;
  return widen({lo, hi}, mag * ops * 0x1p-51);
}

namespace {
/// The part of a separable polynomial's restriction that is each ray's own: the constant coefficient
/// (g's constant g0 plus the ray's x and y parts) and the coefficient error (the parts' rounding
/// magnitudes and |g0|, times `scale`). (Taking g0 and scale as values, not through the polynomial:
/// a loop storing the results would otherwise reload them after every store.)
[[gnu::always_inline]] inline void separable_constant(double g0, double scale, double vx, double mx, double vy, double my,
                                                      double& c0, double& err) {
  c0 = g0;
  c0 += vx + vy;
  err = (mx + my + std::fabs(g0)) * scale;
}
}  // namespace

// (Inlined into its callers: as a call it cost about a tenth of an orthographic block's restrictions.)
[[gnu::always_inline]] inline void Polynomial::along_z_separable(double vx, double mx, double vy, double my, Poly1& p) const {
  p.degree = degree_;  // (only the meaningful coefficients copied: the whole Poly1 is 25)
  for (int e = 1; e <= degree_; ++e) p.c[e] = axis_[2].c[e];
  separable_constant(axis_[2].c[0], separable_error_scale(), vx, mx, vy, my, p.c[0], p.coefficient_error);
}

[[gnu::always_inline]] inline void Polynomial::axis_parts(const double* xs, int w, const double* ys, int h, double* vx,
                                                         double* mx, double* vy, double* my) const {
  for (int i = 0; i < w; ++i) vx[i] = axis_[0].eval(xs[i]), mx[i] = axis_[0].magnitude(xs[i]);
  for (int j = 0; j < h; ++j) vy[j] = axis_[1].eval(ys[j]), my[j] = axis_[1].magnitude(ys[j]);
}

void Polynomial::along_z_grid(const double* xs, int w, const double* ys, int h, Poly1* out) const {
  if (!separable_ || w > 8 || h > 8) {
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i) along_z(xs[i], ys[j], out[j * w + i]);
    return;
  }
  double vx[8], vy[8], mx[8], my[8];
  axis_parts(xs, w, ys, h, vx, mx, vy, my);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) along_z_separable(vx[i], mx[i], vy[j], my[j], out[j * w + i]);
}

void Polynomial::along_z_grid_constants(const double* xs, int w, const double* ys, int h, double* c0, double* err) const {
  double vx[8], vy[8], mx[8], my[8];
  axis_parts(xs, w, ys, h, vx, mx, vy, my);
  const double g0 = axis_[2].c[0], scale = separable_error_scale();
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) separable_constant(g0, scale, vx[i], mx[i], vy[j], my[j], c0[j * w + i], err[j * w + i]);
}

void Polynomial::along_z(double x, double y, Poly1& p) const {
  if (separable_)
    return along_z_separable(axis_[0].eval(x), axis_[0].magnitude(x), axis_[1].eval(y), axis_[1].magnitude(y), p);
  p.degree = degree_;
  double px[kMaxDegree + 1], py[kMaxDegree + 1];
  px[0] = py[0] = 1;
  for (int e = 1; e <= degree_; ++e) px[e] = px[e - 1] * x, py[e] = py[e - 1] * y;
  double mag = 0;
  // Each coefficient summed in a register (summing into p.c[k] in memory chained every term
  // through a store and a load).
  for (int k = 0; k <= degree_; ++k) {
    double sum = 0, abs_sum = 0;
    for (uint32_t n = by_z_[k]; n < by_z_[k + 1]; ++n) {
      const Term& t = nonzero_[n];
      const double v = c_[t.index] * px[t.i] * py[t.j];
      sum += v, abs_sum += std::fabs(v);
    }
    p.c[k] = sum, mag += abs_sum;
  }
  p.coefficient_error = mag * (2.0 * degree_ + 4) * 0x1p-52;
}

}  // namespace barcast
