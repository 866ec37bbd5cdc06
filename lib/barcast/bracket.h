#pragma once
/// A root bracket [za, zb] along a ray, value(za) = fa < 0 <= fb = value(zb), narrowed by point
/// values: what every search of the renderer ends with once bounds have proved the span before za
/// outside (and rising_root() once p' has proved a single root inside).

namespace barcast {

/// Halves the bracket while `longer(za, zb)`; false when the midpoint no longer falls strictly
/// inside (the parameter cannot resolve the tolerance there).
template <class Value, class Longer>
bool halve_while(double& za, double& zb, double& fa, double& fb, Value value, Longer longer) {
  while (longer(za, zb)) {
    const double zm = 0.5 * (za + zb);
    if (!(zm > za && zm < zb)) return false;
    const double fm = value(zm);
    (fm >= 0 ? zb : za) = zm, (fm >= 0 ? fb : fa) = fm;
  }
  return true;
}

/// The false-position point of the bracket, kept inside it.
inline double false_position(double za, double zb, double fa, double fb) {
  const double zr = za - fa * (zb - za) / (fb - fa);
  return zr > za && zr < zb ? zr : 0.5 * (za + zb);
}

}  // namespace barcast
