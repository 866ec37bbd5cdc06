// Reference first hits of pixel rays on expression objects, by a dense march and bisection.
//
// What it computes: for each pixel ray of a View, the first crossing into the expression (the
// renderer's own tape, positive inside) within the view depth. The tape is evaluated with
// expr::eval_batch at `steps` points evenly spaced over the view depth (only those inside a bounding
// ball of radius `ball` about the origin, outside which the formula must be outside), and the first
// sign change from outside to inside is bisected with expr::eval down to 1e-15 in the ray parameter.
//
// Why: an expression has no closed-form root along a ray, and the exact (CGAL) references only
// cover polynomials. A march of the very values the renderer's point evaluator gives, at a step far
// below the tolerance, is independent of the renderer's interval bounds and depth search, so it
// checks both: a miss must be a miss, and a hit must be within tolerance + step of the reference.
//
// What it cannot decide: both this march and the renderer can miss an inside sliver shorter than
// their resolution along the ray (a step here, about tolerance / 64 for the renderer's thin-feature
// search), so where such a sliver may decide the first hit the pixel is classified apart and must
// not be compared:
//  - Graze: before the first inside sample (or anywhere on a ray with none) the samples have a
//    local maximum within two steps of the surface, f + 2 step |grad f| >= 0 (first order): the ray
//    passes a tangency it may or may not touch between samples;
//  - Sliver: the first inside run is a single sample, which the renderer's search may step over.
// On every other ray the answer (Hit with its Z, or Miss) is unique at this resolution.
//
// NaN values read as outside (as in the renderer: expr_eval.h), and never as near the surface.
// Used by tests/test_render_expr.cpp and bench/bench_expr.cpp.
#pragma once

#include <cstdint>
#include <limits>
#include <vector>

#include <glm/vec3.hpp>

#include "barcast/camera.h"
#include "barcast/expr_tape.h"

namespace barcast::reference {

/// A pixel's world ray: point(t) = o + t d (d unit), visible for t in [t0, t1], Z = z_offset + t (the
/// Z channel: perspective, o is the eye and z_offset 0; orthographic, o is on the near plane and
/// z_offset the near distance).
struct PixelRay {
  glm::dvec3 o, d;
  double t0, t1, z_offset;
  glm::dvec3 at(double t) const { return o + t * d; }
};

/// The ray of pixel (i, j) of `view` (View::pixel_ray) with its visible span, near to far plane.
PixelRay pixel_ray(const barcast::View& view, int i, int j);

/// The reference's answer for one pixel. The Kind values are stable (bench_expr caches them).
struct RefPixel {
  enum Kind : uint8_t { Miss = 0, Hit = 1, Graze = 2, Sliver = 3 } kind = Miss;
  double z = std::numeric_limits<double>::infinity();  ///< Z of the reference hit (Hit only)
};

/// The dense march over one tape (see the top of this file). The tape must outlive this object.
struct DenseReference {
  const expr::Tape& tape;  ///< positive inside
  double lipschitz;        ///< bound of |grad f|: gradients are computed only where f >= -2 step lipschitz
  int steps;               ///< march points over the view depth [t0, t1]
  double ball;             ///< radius about the origin outside which the formula is outside

  /// The answer for one ray. Thread-safe (per-thread scratch).
  RefPixel pixel(const PixelRay& ray) const;

  /// pixel() for every pixel of `view`, row-major (k = j * width + i), in parallel with
  /// tbb::parallel_for. Deterministic: each result depends on its ray only.
  std::vector<RefPixel> pixels(const barcast::View& view) const;
};

}  // namespace barcast::reference
