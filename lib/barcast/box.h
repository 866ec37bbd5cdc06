#pragma once
/// Axis-aligned boxes in work space M, and their centred form used by every bar test.
#include <algorithm>
#include <cmath>

#include "interval.h"

namespace barcast {

struct Box3 {
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};

  Interval axis(int i) const { return {lo[i], hi[i]}; }
};

/// Centre c and half-widths h with [c - h, c + h] guaranteed to contain the box despite rounding, so a
/// bound computed over the centred form is a bound over the box.
struct CentredBox {
  double c[3], h[3];
  explicit CentredBox(const Box3& b) {
    for (int i = 0; i < 3; ++i) {
      c[i] = 0.5 * b.lo[i] + 0.5 * b.hi[i];
      double r = std::max(b.hi[i] - c[i], c[i] - b.lo[i]);
      h[i] = r == 0 ? 0 : round_up(r);
    }
  }
};

/// Centred form of an interval [a, b] in one variable.
struct CentredSpan {
  double c, h;
  CentredSpan(double a, double b) {
    c = 0.5 * a + 0.5 * b;
    double r = std::max(b - c, c - a);
    h = r == 0 ? 0 : round_up(r);
  }
};

}  // namespace barcast
