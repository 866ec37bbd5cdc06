#pragma once
/// Two doubles side by side, for loops over pixels that the compiler will not vectorize itself
/// (its if-conversion gives up on their chains of conditions). SSE2, the x86-64 baseline, through
/// GCC's vector extensions: every operation is the scalar IEEE operation in each lane, and min, max
/// and abs here are lane-wise std::min, std::max and std::fabs (NaNs included), so code written on
/// lanes gives bit for bit what the same code on doubles gives.
#include <cstring>

#include <emmintrin.h>

namespace barcast {

using Lanes2 = double __attribute__((vector_size(16)));
/// A lane-wise condition: all bits set (true) or none (false) in each lane.
using Mask2 = long long __attribute__((vector_size(16)));

inline Lanes2 load2(const double* p) {
  Lanes2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline Lanes2 splat2(double v) { return Lanes2{v, v}; }
/// std::max(a, b) in each lane: b where a < b, else a.
inline Lanes2 max2(Lanes2 a, Lanes2 b) { return a < b ? b : a; }
/// std::min(a, b) in each lane: b where b < a, else a.
inline Lanes2 min2(Lanes2 a, Lanes2 b) { return b < a ? b : a; }
inline Lanes2 abs2(Lanes2 a) { return Lanes2(Mask2(a) & Mask2{0x7fffffffffffffffLL, 0x7fffffffffffffffLL}); }
/// std::sqrt in each lane (sqrtpd: the correctly rounded root, as sqrtsd).
inline Lanes2 sqrt2(Lanes2 a) { return Lanes2(_mm_sqrt_pd(__m128d(a))); }

}  // namespace barcast
