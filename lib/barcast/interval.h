#pragma once
/// Closed intervals of doubles whose arithmetic encloses the exact result.
///
/// Every operation rounds to nearest and then moves each bound one ulp outward, which encloses the
/// exact value because round-to-nearest errs by at most half an ulp. No rounding-mode switches, so it
/// is cheap enough for the inner loops of the bar test and safe under compiler reordering.
///
/// The absolute part of the outward step is the smallest *normal* double, 2^-1022, not the smallest
/// subnormal: bounds that are exactly 0 (a zero coefficient times anything) are common, and a
/// subnormal result costs a microcode assist of about a hundred cycles on x86 (it made the bounds
/// of expression leaves, whose coordinate maps are mostly zeros, several times slower). The wider
/// step is still negligible and still encloses.
#include <algorithm>
#include <cmath>
#include <limits>

namespace barcast {

/// Largest value certainly <= x, where x is a round-to-nearest result.
inline double round_down(double x) { return x - (std::fabs(x) * 0x1p-52 + 0x1p-1022); }
/// Smallest value certainly >= x, where x is a round-to-nearest result.
inline double round_up(double x) { return x + (std::fabs(x) * 0x1p-52 + 0x1p-1022); }

struct Interval {
  double lo = 0, hi = 0;

  Interval() = default;
  constexpr Interval(double v) : lo(v), hi(v) {}
  constexpr Interval(double l, double h) : lo(l), hi(h) {}

  bool negative() const { return hi < 0; }        ///< every value < 0: outside
  bool nonnegative() const { return lo >= 0; }    ///< every value >= 0: inside
  double width() const { return hi - lo; }
  double magnitude() const { return std::max(std::fabs(lo), std::fabs(hi)); }
};

inline Interval operator+(Interval a, Interval b) { return {round_down(a.lo + b.lo), round_up(a.hi + b.hi)}; }
inline Interval operator-(Interval a, Interval b) { return {round_down(a.lo - b.hi), round_up(a.hi - b.lo)}; }
inline Interval operator-(Interval a) { return {-a.hi, -a.lo}; }
inline Interval operator*(Interval a, Interval b) {
  double p0 = a.lo * b.lo, p1 = a.lo * b.hi, p2 = a.hi * b.lo, p3 = a.hi * b.hi;
  return {round_down(std::min({p0, p1, p2, p3})), round_up(std::max({p0, p1, p2, p3}))};
}
inline Interval operator*(double s, Interval a) {
  return s >= 0 ? Interval{round_down(s * a.lo), round_up(s * a.hi)}
                : Interval{round_down(s * a.hi), round_up(s * a.lo)};
}
/// x^2: tight (never negative), unlike x*x for intervals containing zero.
inline Interval square(Interval a) {
  double l = std::fabs(a.lo), h = std::fabs(a.hi);
  if (a.lo <= 0 && a.hi >= 0) return {0.0, round_up(std::max(l, h) * std::max(l, h))};
  double mn = std::min(l, h), mx = std::max(l, h);
  return {std::max(0.0, round_down(mn * mn)), round_up(mx * mx)};
}
/// x^3 is monotone, so the bounds map directly (two roundings: widen by 4 ulp).
inline Interval cube(Interval a) {
  double l = a.lo * a.lo * a.lo, h = a.hi * a.hi * a.hi;
  return {l - (std::fabs(l) * 0x1p-50 + 0x1p-1022), h + (std::fabs(h) * 0x1p-50 + 0x1p-1022)};
}
inline Interval sqrt_nonneg(Interval a) {
  return {std::max(0.0, round_down(std::sqrt(std::max(0.0, a.lo)))), round_up(std::sqrt(std::max(0.0, a.hi)))};
}
inline Interval max(Interval a, Interval b) { return {std::max(a.lo, b.lo), std::max(a.hi, b.hi)}; }
inline Interval min(Interval a, Interval b) { return {std::min(a.lo, b.lo), std::min(a.hi, b.hi)}; }
/// Reciprocal of an interval that excludes zero.
inline Interval reciprocal(Interval a) { return {round_down(1.0 / a.hi), round_up(1.0 / a.lo)}; }
/// Hull of two intervals.
inline Interval hull(Interval a, Interval b) { return {std::min(a.lo, b.lo), std::max(a.hi, b.hi)}; }
/// Widens by an absolute error bound `e` (from an a-posteriori rounding analysis).
inline Interval widen(Interval a, double e) { return {round_down(a.lo - e), round_up(a.hi + e)}; }

}  // namespace barcast
