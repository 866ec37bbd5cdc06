// Perlin's improved noise (the 2002 reference implementation's formula, in double), its exact
// derivative by forward-mode duals, and the Lipschitz enclosure derived in noise.h.
#include "noise.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace barcast::expr {

const unsigned char kPerlinPermutation[256] = {
    151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233, 7,   225, 140, 36,  103, 30,
    69,  142, 8,   99,  37,  240, 21,  10,  23,  190, 6,   148, 247, 120, 234, 75,  0,   26,  197, 62,
    94,  252, 219, 203, 117, 35,  11,  32,  57,  177, 33,  88,  237, 149, 56,  87,  174, 20,  125, 136,
    171, 168, 68,  175, 74,  165, 71,  134, 139, 48,  27,  166, 77,  146, 158, 231, 83,  111, 229, 122,
    60,  211, 133, 230, 220, 105, 92,  41,  55,  46,  245, 40,  244, 102, 143, 54,  65,  25,  63,  161,
    1,   216, 80,  73,  209, 76,  132, 187, 208, 89,  18,  169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3,   64,  52,  217, 226, 250, 124, 123, 5,   202, 38,  147, 118, 126,
    255, 82,  85,  212, 207, 206, 59,  227, 47,  16,  58,  17,  182, 189, 28,  42,  223, 183, 170, 213,
    119, 248, 152, 2,   44,  154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,   129, 22,  39,  253,
    19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246, 97,  228, 251, 34,  242, 193,
    238, 210, 144, 12,  191, 179, 162, 241, 81,  51,  145, 235, 249, 14,  239, 107, 49,  192, 214, 31,
    181, 199, 106, 157, 184, 84,  204, 176, 115, 121, 50,  45,  127, 4,   150, 254, 138, 236, 205, 93,
    222, 114, 67,  29,  24,  72,  243, 141, 128, 195, 78,  66,  215, 61,  156, 180};

namespace {

int perm(int i) { return kPerlinPermutation[i & 255]; }

/// The lattice coordinate floor(v) modulo 256 (exact for any finite v: beyond 2^62 through fmod).
int wrap(double f) {
  if (std::fabs(f) < 0x1p62) return int(int64_t(f) & 255);
  return int(int64_t(std::fmod(f, 256.0)) & 255);
}

/// A value with its gradient, for the one formula both evaluators share.
struct Dual {
  double v, d[3];
};
Dual operator+(Dual a, Dual b) { return {a.v + b.v, {a.d[0] + b.d[0], a.d[1] + b.d[1], a.d[2] + b.d[2]}}; }
Dual operator-(Dual a, Dual b) { return {a.v - b.v, {a.d[0] - b.d[0], a.d[1] - b.d[1], a.d[2] - b.d[2]}}; }
Dual operator*(Dual a, Dual b) {
  return {a.v * b.v, {a.d[0] * b.v + a.v * b.d[0], a.d[1] * b.v + a.v * b.d[1], a.d[2] * b.v + a.v * b.d[2]}};
}

template <class T> T lerp(const T& t, const T& a, const T& b) { return a + t * (b - a); }

/// Perlin's fade 6t^5 - 15t^4 + 10t^3, as the reference evaluates it.
double fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }
Dual fade_dual(double t, int axis) {
  Dual r{fade(t), {0, 0, 0}};
  r.d[axis] = 30 * t * t * (t - 1) * (t - 1);
  return r;
}
template <class T> T make_fade(double t, int axis);
template <> double make_fade<double>(double t, int) { return fade(t); }
template <> Dual make_fade<Dual>(double t, int axis) { return fade_dual(t, axis); }

/// Perlin's grad(): the dot product of one of 12 edge directions with (x, y, z).
template <class T> T grad(int hash, double x, double y, double z);
template <> double grad<double>(int hash, double x, double y, double z) {
  int h = hash & 15;
  double u = h < 8 ? x : y;
  double v = h < 4 ? y : h == 12 || h == 14 ? x : z;
  return ((h & 1) == 0 ? u : -u) + ((h & 2) == 0 ? v : -v);
}
template <> Dual grad<Dual>(int hash, double x, double y, double z) {
  int h = hash & 15;
  int iu = h < 8 ? 0 : 1;
  int iv = h < 4 ? 1 : h == 12 || h == 14 ? 0 : 2;
  double su = (h & 1) == 0 ? 1 : -1, sv = (h & 2) == 0 ? 1 : -1;
  Dual r{grad<double>(hash, x, y, z), {0, 0, 0}};
  r.d[iu] += su;
  r.d[iv] += sv;
  return r;
}

template <class T> T perlin(double x, double y, double z) {
  double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  int X = wrap(fx), Y = wrap(fy), Z = wrap(fz);
  x -= fx, y -= fy, z -= fz;
  T u = make_fade<T>(x, 0), v = make_fade<T>(y, 1), w = make_fade<T>(z, 2);
  int A = perm(X) + Y, AA = perm(A) + Z, AB = perm(A + 1) + Z;
  int B = perm(X + 1) + Y, BA = perm(B) + Z, BB = perm(B + 1) + Z;
  return lerp(w,
              lerp(v, lerp(u, grad<T>(perm(AA), x, y, z), grad<T>(perm(BA), x - 1, y, z)),
                   lerp(u, grad<T>(perm(AB), x, y - 1, z), grad<T>(perm(BB), x - 1, y - 1, z))),
              lerp(v, lerp(u, grad<T>(perm(AA + 1), x, y, z - 1), grad<T>(perm(BA + 1), x - 1, y, z - 1)),
                   lerp(u, grad<T>(perm(AB + 1), x, y - 1, z - 1), grad<T>(perm(BB + 1), x - 1, y - 1, z - 1))));
}

bool finite3(double x, double y, double z) { return std::isfinite(x) && std::isfinite(y) && std::isfinite(z); }


}  // namespace

double noise(double x, double y, double z) {
  if (!finite3(x, y, z)) return std::numeric_limits<double>::quiet_NaN();
  return std::clamp(perlin<double>(x, y, z), -1.0, 1.0);
}

NoiseGradient noise_gradient(double x, double y, double z) {
  if (!finite3(x, y, z)) {
    double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan, nan};
  }
  Dual r = perlin<Dual>(x, y, z);
  if (r.v > 1) return {1, 0, 0, 0};  // the clamp (never seen acting: |value| < 1 when sampled)
  if (r.v < -1) return {-1, 0, 0, 0};
  return {r.v, r.d[0], r.d[1], r.d[2]};
}

Interval noise_bound(Interval x, Interval y, Interval z) {
  const Interval whole{-1.0, 1.0};
  if (!finite3(x.lo, y.lo, z.lo) || !finite3(x.hi, y.hi, z.hi)) return whole;
  // Centre and half-widths; the half-widths are rounded up so the box is inside centre +- h.
  double c[3], h = 0;
  const Interval* b[3] = {&x, &y, &z};
  for (int i = 0; i < 3; ++i) {
    c[i] = 0.5 * b[i]->lo + 0.5 * b[i]->hi;
    h = round_up(h + round_up(std::max(b[i]->hi - c[i], c[i] - b[i]->lo)));
  }
  double r = round_up(round_up(kNoiseSlope * h) + 2 * kNoiseRounding);
  if (!(r < 2)) return whole;
  double v = noise(c[0], c[1], c[2]);
  return {std::max(-1.0, round_down(v - r)), std::min(1.0, round_up(v + r))};
}

}  // namespace barcast::expr
