#pragma once
// Quartics with chosen roots, for tests whose exact references (CGAL) take these same doubles.
#include <array>

namespace barcast::testing {

/// The coefficients of (t - r[0])(t - r[1])(t - r[2])(t - r[3]), lowest degree first, expanded in
/// double one factor at a time.
inline std::array<double, 5> quartic_from_roots(const double r[4]) {
  std::array<double, 5> c = {1, 0, 0, 0, 0};
  for (int i = 0; i < 4; ++i)
    for (int e = 4; e >= 0; --e) c[size_t(e)] = (e > 0 ? c[size_t(e - 1)] : 0) - r[i] * c[size_t(e)];
  return c;
}

}  // namespace barcast::testing
