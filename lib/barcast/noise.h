#pragma once
/// Ken Perlin's improved gradient noise (SIGGRAPH 2002) in 3-D, with a proven Lipschitz constant so
/// that hypertexture formulas (surfaces displaced by noise and fbm) keep a conservative bar test.
///
/// Deterministic: Perlin's fixed permutation table, no global state, the same value on every
/// machine with IEEE doubles. The value is Perlin's, clamped to [-1, 1] (so the global range is
/// proven by construction; dense sampling finds |value| < 1 anyway, the clamp never acts there),
/// and NaN when a coordinate is not finite.
///
/// Lipschitz bound (per axis): with s(t) = 6t^5 - 15t^4 + 10t^3 the fade, noise is
/// sum_c w_c(p) g_c.(p - c) over the 8 cell corners, g_c having two components +-1 and one 0.
/// d/dx = s'(fx) (B - A) + [(1 - s) dA/dx + s dB/dx], A and B the yz-interpolants on the two x-faces.
/// The bracket is a convex combination of the g_x (|.| <= 1). Pairing each corner with its x-neighbour,
/// |g1.(d - e_x) - g0.d| <= |g1x (fx - 1) - g0x fx| + 2|d_y| + 2|d_z|, and the yz-weighted means of
/// |d_y| are phi(fy) = (1 - s(fy)) fy + s(fy) (1 - fy) <= 1/2 (s(t) <= t on [0, 1/2], symmetry), so
/// |B - A| <= 1 + 1 + 1 = 3. With max s' = 30/16: |d noise / d x_i| <= 1.875 * 3 + 1 = 6.625 for
/// every axis i, everywhere (noise is C^1 across cells), hence
///   |noise(p) - noise(q)| <= kNoiseSlope * (|px - qx| + |py - qy| + |pz - qz|).
#include "interval.h"

namespace barcast::expr {

/// The proven per-axis bound on |d noise / d x_i| (see above).
inline constexpr double kNoiseSlope = 6.625;
/// Absolute bound on the rounding error of one evaluation of noise() against the exact function
/// (a few dozen operations on O(1) values: ~1e-15; 64x margin).
inline constexpr double kNoiseRounding = 0x1p-44;

double noise(double x, double y, double z);
/// Value and gradient (the exact derivative of the formula noise() evaluates).
struct NoiseGradient { double value, dx, dy, dz; };
NoiseGradient noise_gradient(double x, double y, double z);
/// Encloses noise() over the box: the centre value +- kNoiseSlope * (sum of half-widths) + rounding,
/// within [-1, 1]; NaN-free for finite boxes (callers flag non-finite ones).
Interval noise_bound(Interval x, Interval y, Interval z);

/// Perlin's permutation table (exposed for the tests: it must be a permutation of 0..255).
extern const unsigned char kPerlinPermutation[256];

}  // namespace barcast::expr
