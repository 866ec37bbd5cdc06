#pragma once
/// Slope and rounding bounds of an expression tape over a box: what certifies a run of point values
/// along a ray without bounding each step.
///
/// If every point of a box has |d/dt f(p + t d)| <= L, and point values there are within E of the
/// exact f, then two values fa, fb a step h apart on one ray (both in the box) prove the whole step
/// outside (f < 0) when fa + fb + L h + 2 E < 0: f lies below both cones fa + E + L (t - a) and
/// fb + E + L (b - t), whose lower envelope peaks at (fa + fb + L h) / 2 + E. So a march of point
/// values a tolerance apart is as conservative as the interval search it replaces, wherever the
/// formula is Lipschitz over the box: min, max and abs keep that (their slopes bound every one-sided
/// derivative), floor across an integer, division by an interval that holds 0, sqrt and log at 0,
/// noise and atan2 do not (slope_bound() then says invalid).
///
/// The slope is forward-mode differentiation in intervals along d; the rounding bound propagates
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

/// Per instruction: the slope along d and the rounding bound (slope_bound's working cells).
struct SlopeCell {
  Interval d;
  double e;
};

/// The bounds over the box x * y * z, for direction `dir` (per unit of the ray's parameter) and
/// inputs that err by at most input_error (per axis) from the exact point they stand for.
/// `values` and `cells` are scratch (resized as needed).
SlopeBound slope_bound(const Tape& t, Interval x, Interval y, Interval z, const glm::dvec3& dir,
                       const glm::dvec3& input_error, std::vector<Interval>& values, std::vector<SlopeCell>& cells);

/// The proof of a step outside, per lane, from the tape's sign structure: the min, max and neg
/// instructions from the root down, whose leaves (terms) are proved one by one, each with its own
/// slope and rounding. A step is outside where f < 0: for f = min(a, b) where a < 0 or b < 0, for
/// max(a, b) where both are, for -a where a > 0 (proved by the mirror condition fa + fb - margin
/// > 0). A term's own slope is what makes this pay: where a formula is cut by another (a gyroid
/// in a sphere), each branch's slope is far below the slope of the whole, which mixes them.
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
  /// keep()) is proved outside in lane l.
  uint64_t prove(const double* const* values, int width, double h) const;

 private:
  struct Node {
    enum Kind : uint8_t { kTerm, kAny, kAll } kind;
    bool positive;  ///< a term proved > 0 (under an odd number of negations), else < 0
    int term;       ///< kTerm: its index
    int a, b;       ///< kAny, kAll: the nodes combined (earlier in `nodes_`)
  };
  int add(const Tape& t, uint32_t slot, bool positive, int budget);
  template <int W>
  uint64_t prove_lanes(const double* const* values, double h) const;
  static constexpr int kMaxNodes = 2 * kMaxTerms;
  std::vector<Node> nodes_;  ///< postfix: the root last
  std::vector<uint32_t> slot_;
  std::vector<double> slope_, rounding_;  ///< per term: |slope| and 2 * rounding
  double before_[kMaxTerms][kLanes];
};

}  // namespace barcast::expr
