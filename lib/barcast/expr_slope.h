#pragma once
/// Slope and rounding bounds of an expression tape over a box: what certifies a run of point values
/// along a ray without bounding each step.
///
/// If every point of a box has |d/dt f(p + t d)| <= L, and point values there are within E of the
/// exact f, then two values fa, fb a step h apart on one ray (both in the box) prove the whole step
/// outside (f < 0) when fa + fb + L h + 2 E < 0: f lies below both cones fa + E + L (t - a) and
/// fb + E + L (b - t), whose lower envelope peaks at (fa + fb + L h) / 2 + E. And if moreover
/// d2/dt2 f >= -K there (kinks whose slope jumps up allowed: max, abs), f lies below its chord plus
/// K (t - a)(b - t) / 2, so max(fa, fb) + K h^2 / 8 + E < 0 proves the step too: second order in
/// h, it proves the steps of rays that graze a surface, whose slope is near zero where the box's
/// is not, and lets steps far from a surface grow with the square root of the distance. So a
/// march of point values a tolerance apart is as conservative as the interval search it replaces,
/// wherever the formula is Lipschitz over the box: min, max and abs keep that (their slopes bound
/// every one-sided derivative), floor across an integer, division by an interval that holds 0,
/// sqrt and log at 0, noise and atan2 do not (slope_bound() then says invalid).
///
/// The slope and the bend are forward-mode differentiation in intervals along d (first and second
/// order; a kink's jump in slope is carried as a flag of its sign); the rounding bound propagates
/// each operand's error through the operation's sensitivity over the box (from the values'
/// enclosures) and adds the operation's own rounding: half an ulp for IEEE operations (an ulp is
/// taken), kLibmUlps ulps for libm's functions. Both are first order in the errors, which are a few
/// ulps of the values: the neglected terms are far below what the bound adds in its rounding up.
#include <cstdint>
#include <vector>

#include <glm/vec3.hpp>

#include "expr_tape.h"
#include "interval.h"

namespace barcast::expr {

struct SlopeBound {
  bool valid = false;   ///< false: f may be NaN or not Lipschitz over the box, or a bound is not finite
  Interval slope;       ///< encloses d/dt f(p + t d) (one-sided derivatives at kinks) for p in the box
  double rounding = 0;  ///< |eval(p~) - f(p)| <= rounding for p in the box, p~ its inputs as computed
};

/// Per instruction: the slope along d, its second derivative, and the rounding bound
/// (slope_bound's working cells).
///
/// Min, max and abs have kinks where their slope jumps; dd bounds the second derivative between
/// them, and the flags say which way the jumps may go: a function whose slope only jumps up (max,
/// abs) is still bounded above by its chord plus dd's lower bound's parabola, one whose slope only
/// jumps down (min) below by it.
struct SlopeCell {
  Interval d;
  double e = 0;
  Interval dd;
  bool kinks_up = false, kinks_down = false;
};

/// The bounds over the box x * y * z, for direction `dir` (per unit of the ray's parameter) and
/// inputs that err by at most input_error (per axis) from the exact point they stand for.
/// `values` and `cells` are scratch (resized as needed).
SlopeBound slope_bound(const Tape& t, Interval x, Interval y, Interval z, const glm::dvec3& dir,
                       const glm::dvec3& input_error, std::vector<Interval>& values, std::vector<SlopeCell>& cells);

/// The proof of a step outside, per lane, from the tape's sign structure: the min, max, abs and
/// neg instructions from the root down, with the constants added on the way (g - c < 0 where
/// g < c), whose leaves (terms) are proved one by one, each with its own slope, bend and rounding.
/// A step is outside where f < 0: for f = min(a, b) where a < 0 or b < 0, for max(a, b) where both
/// are, for -a where a > 0 (proved by the mirror conditions), for |a| - c where a < -c or a > c.
/// A term's own bounds are what make this pay: where a formula is cut by another (a gyroid in a
/// sphere), each branch's slope is far below the slope of the whole, which mixes them; and a shell
/// |g| - c, whose kink at g = 0 lies deep inside, is two smooth terms g - c and g + c that the chord
/// test can prove (outside a shell written negative inside, |g| - c > 0 is to be proved, and as a
/// whole it bends up without bound at the kink).
class StepProof {
 public:
  static constexpr int kMaxTerms = 16;
  static constexpr int kLanes = 64;
  /// The structure of `t`'s sign (expanded down to kMaxTerms terms; below that a node is a term).
  void build(const Tape& t);
  /// The instructions whose values the terms are: prove() takes their lanes in this order.
  const std::vector<uint32_t>& term_slots() const { return slot_; }
  /// Each term's slope and rounding, from slope_bound()'s cells over the box of the steps.
  void set_bounds(const std::vector<SlopeCell>& cells);
  /// The terms' values where a step starts (per term, `width` lanes: a power of two, 4 to kLanes).
  void keep(const double* const* values, int width);
  /// Bit l (l < width) set where the step, `h` long, from the values kept to `values` (as for
  /// keep()) is proved outside in lane l; lanes outside `need` may be left unproved (terms that
  /// only they would need are not tested).
  uint64_t prove(const double* const* values, int width, double h, uint64_t need = ~uint64_t(0)) const;

 private:
  struct Node {
    enum Kind : uint8_t { kTerm, kAny, kAll } kind;
    bool positive;  ///< a term proved > 0 (under an odd number of negations), else < 0
    int term;       ///< kTerm: its index
    int a, b;       ///< kAny, kAll: the nodes combined (earlier in `nodes_`)
  };
  int add(const Tape& t, uint32_t slot, bool positive, double offset, double error, int budget);
  template <int W, bool Avx2>
  uint64_t prove_node(int i, const double* const* values, double h, uint64_t need) const;
  template <bool Avx2>
  uint64_t prove_width(int root, const double* const* values, int width, double h, uint64_t need) const;
  std::vector<Node> nodes_;  ///< postfix: the root last
  std::vector<uint32_t> slot_;
  /// Per term: the constant added to its slot's value (a formula's `- 0.9`), and that sum's rounding.
  std::vector<double> offset_, offset_error_;
  std::vector<double> slope_, rounding_;  ///< per term: |slope| and 2 * rounding
  /// Per term: K for a proof < 0 (-dd's upper bound) and > 0 (dd's), +inf where kinks forbid it.
  std::vector<double> bend_below_, bend_above_;
  double before_[kMaxTerms][kLanes];
};

}  // namespace barcast::expr
