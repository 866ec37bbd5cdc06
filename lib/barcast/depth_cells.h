#pragma once
/// Upper bounds of one univariate polynomial g over a fixed grid of depth cells in work space M,
/// for families of rays whose restrictions are g plus a constant c (an orthographic view of
/// p = a(x, y) + g(z): every ray sees the same g). One bound of g per cell, made once, then certifies
/// a span of any ray of the family for the cost of an addition: the ray is outside over a run of
/// cells where g's bound plus c is negative.
#include <algorithm>
#include <cmath>
#include <vector>

#include "interval.h"
#include "poly1.h"

namespace barcast {

class DepthCells {
 public:
  DepthCells() = default;
  /// g's bounds over `cells` equal cells of [lo, hi].
  DepthCells(const Poly1& g, double lo, double hi, int cells) : lo_(lo), width_((hi - lo) / cells) {
    cell_hi_.resize(size_t(cells));
    rest_hi_.resize(size_t(cells));
    for (int i = 0; i < cells; ++i) cell_hi_[size_t(i)] = g.bound(start(i), i + 1 == cells ? hi : start(i + 1)).hi;
    double rest = -INFINITY;
    for (int i = cells - 1; i >= 0; --i) rest_hi_[size_t(i)] = rest = std::max(rest, cell_hi_[size_t(i)]);
  }

  /// The first depth >= z (z in [lo, hi]) before which the ray g + c (its coefficients in error by at
  /// most err) is certified outside: z itself when its cell may hold the surface; the start of the
  /// first later cell that may; +infinity when none may (the ray is outside over [z, hi]).
  double first_maybe(double z, double c, double err) const {
    const int n = int(cell_hi_.size());
    int i = std::clamp(int((z - lo_) / width_), 0, n - 1);
    while (i > 0 && start(i) > z) --i;  // the cell that holds z, whatever the division rounded to
    while (i + 1 < n && start(i + 1) <= z) ++i;
    auto maybe = [&](double bound) { return !(round_up(bound + c) + err < 0); };
    if (!maybe(rest_hi_[size_t(i)])) return INFINITY;
    if (maybe(cell_hi_[size_t(i)])) return z;
    while (!maybe(cell_hi_[size_t(++i)])) {
    }
    return start(i);
  }

 private:
  double start(int i) const { return lo_ + i * width_; }
  double lo_ = 0, width_ = 0;
  std::vector<double> cell_hi_;  ///< g's upper bound over cell i
  std::vector<double> rest_hi_;  ///< over cells i and all after it
};

}  // namespace barcast
