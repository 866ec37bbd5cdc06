#pragma once
/// Evaluators of expression tapes (expr_tape.h): one point, a batch of points (structure of arrays,
/// vectorised), a box (conservative intervals, recording min/max decisions for prune()) and the
/// gradient (forward mode, for normals).
///
/// Point semantics are plain IEEE double with glibc's libm, exactly apply() below, identical in
/// eval, eval_batch, eval_gradient's value and the Builder's constant folding. Domain errors follow
/// IEEE: sqrt(x < 0) = NaN, log(0) = -inf, log(x < 0) = NaN, x/0 = +-inf or NaN, sin(inf) = NaN,
/// noise of a non-finite point = NaN; every operation maps NaN to NaN (Min/Max included), so a NaN
/// anywhere in the tape reaches the root. The renderer reads NaN as "not inside" (NaN >= 0 is false).
///
/// Interval rule (eval_interval). The result R for a box B is conservative for every point p of B:
///  - if f(p) is not NaN, R.lo <= f(p) <= R.hi; this also holds for the exact real value of the
///    formula wherever it is defined (every bound is rounded outward; libm's exp, log, tan and atan2
///    are widened by kLibmUlps ulps, covering glibc's documented < 1-2 ulp errors and its
///    non-monotonicity; sin and cos of |x| <= 1e6 come from barcast's own kernel, within 5e-16 of
///    the exact value, widened by 8e-16, which covers libm's values too; beyond 1e6 from libm);
///  - if f(p) may be NaN for some p in B, R.lo = -inf, so "R.lo >= 0" (certainly inside) is never
///    claimed where a NaN (outside) point exists, while "R.hi < 0" (certainly outside) stays
///    available (NaN points are outside too);
///  - if f(p) is NaN for every p in B, R = {NaN, NaN}: neither test passes (undecided).
/// Inside, each slot carries its interval of non-NaN values plus a "may be NaN here" flag (kept in
/// the tail of `scratch`); a slot whose points are all NaN has lo = hi = NaN. Flags are raised by
/// sqrt/log of a partly negative interval, inf - inf, 0 * inf, 0/0, inf/inf, trigonometry and noise
/// of an infinite bound, and are propagated by every operation.
///
/// Signed zeros are not tracked, so a divisor interval containing 0 gives [-inf, inf] (a half line
/// would be wrong: x / -0 = -inf), and atan2 on the negative x axis gives [-pi, pi].
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "expr_tape.h"
#include "interval.h"
#include "noise.h"

namespace barcast::expr {

/// NaN-propagating min and max (std::fmin/fmax would drop a NaN; `a < b ? a : b` alone is not
/// symmetric in NaN). Ties return b: the values are equal (up to the sign of zero).
inline double min_op(double a, double b) { return a != a ? a : (a < b ? a : b); }
inline double max_op(double a, double b) { return a != a ? a : (a > b ? a : b); }

/// The point value of an operation on operand values (not for X, Y, Z, Const), with sines and
/// cosines from `sin_cos(v, cosine)`: apply() passes libm's, the memoised evaluators their memo,
/// which returns the same values.
template <class SinCos>
[[gnu::always_inline]] inline double apply_with(Opcode op, double a, double b, double c, SinCos sin_cos) {
  switch (op) {
    case Opcode::Add: return a + b;
    case Opcode::Sub: return a - b;
    case Opcode::Mul: return a * b;
    case Opcode::Div: return a / b;
    case Opcode::Neg: return -a;
    case Opcode::Abs: return std::fabs(a);
    case Opcode::Min: return min_op(a, b);
    case Opcode::Max: return max_op(a, b);
    case Opcode::Sqrt: return std::sqrt(a);
    case Opcode::Square: return a * a;
    case Opcode::Exp: return std::exp(a);
    case Opcode::Log: return std::log(a);
    case Opcode::Sin: return sin_cos(a, false);
    case Opcode::Cos: return sin_cos(a, true);
    case Opcode::Tan: return std::tan(a);
    case Opcode::Atan2: return std::atan2(a, b);
    case Opcode::Floor: return std::floor(a);
    case Opcode::Noise: return noise(a, b, c);
    default: return std::nan("");
  }
}

/// The point value of an operation on operand values (not for X, Y, Z, Const).
inline double apply(Opcode op, double a, double b, double c) {
  return apply_with(op, a, b, c, [](double v, bool cosine) { return cosine ? std::cos(v) : std::sin(v); });
}

/// How many ulps of their result libm's transcendental functions are widened by in intervals.
inline constexpr double kLibmUlps = 4;

/// `memo` (eval, eval_only, eval_interval, eval_interval_only, eval_gradient): look sin and cos up
/// in a per-thread table of the 128 most recent arguments of each (sin and cos bounds of finite
/// intervals up to 1e6, likewise) before computing them. The values are the same either way. It
/// pays where arguments recur bit for bit, as along the rays of a view down a local axis (sibling
/// bars' depth slabs, sibling pixels' probes, a column of pixels' functions of x alone), and costs
/// a few per cent where they do not (perspective views).

/// f(x, y, z). `scratch` is resized as needed (one double per instruction).
double eval(const Tape& t, double x, double y, double z, std::vector<double>& scratch, bool memo = false);

/// Points evaluated per block by eval_batch: every instruction runs over a block of this many lanes
/// in a fixed-length loop (the compiler vectorises them); libm calls run over the used lanes only.
inline constexpr size_t kBatchBlock = 64;

/// out[i] = eval(t, x[i], y[i], z[i]) for i < n, bit for bit. `scratch`: kBatchBlock doubles per
/// instruction.
void eval_batch(const Tape& t, const double* x, const double* y, const double* z, size_t n, double* out,
                std::vector<double>& scratch);

/// Encloses f over the box x * y * z by the rule above. With `choices`, also records per instruction
/// (resized to t.size()) the Min/Max decisions prune() takes: kChooseA when the result is certainly
/// operand a over the box (Min: a.hi <= b.lo; Max: a.lo >= b.hi), kChooseB symmetrically, only when
/// the dropped operand cannot be NaN there (a NaN in it would reach the root); 0 elsewhere.
///
/// With `sign_only`, the caller needs only the root's relation to zero (>= 0 inside), not its value,
/// and the choices go further where an instruction's value reaches the root only through min, max
/// and negation: a max may drop an operand that is negative all over the box (max(a, b) with a < 0
/// is >= 0 exactly where b is), a min one that is positive all over it. This is what prunes a union
/// of many objects written as one formula: over a bar, every object it misses is negative there. The
/// pruned tape then has the same sign as the original everywhere in the box, and near its zero set
/// the same values (so normals are unchanged), but not the same values elsewhere.
Interval eval_interval(const Tape& t, Interval x, Interval y, Interval z, std::vector<Interval>& scratch,
                       std::vector<uint8_t>* choices = nullptr, bool sign_only = false, bool memo = false);

/// An enclosure of sin (or with `cosine`, cos) over `a`, as eval_interval bounds them ([-1, 1]
/// where an end is not finite).
Interval sin_cos_interval(Interval a, bool cosine);

/// The instructions of `t` that depend on the inputs in `varying` (bit 0: x, 1: y, 2: z), in tape
/// order, into `out`. Along a pixel's ray in an axis-aligned view some local coordinates are
/// constant: the instructions that depend only on them need evaluating once per ray, not per step.
void dependent_on(const Tape& t, unsigned varying, std::vector<uint32_t>& out);

/// eval and eval_interval recomputing only the instructions `only` (from dependent_on): every other
/// slot of `scratch` must hold its value from an earlier full evaluation with the same values of
/// the inputs that are not varying. The results are those of the full evaluation.
double eval_only(const Tape& t, const std::vector<uint32_t>& only, double x, double y, double z,
                 std::vector<double>& scratch, bool memo = false);
Interval eval_interval_only(const Tape& t, const std::vector<uint32_t>& only, Interval x, Interval y, Interval z,
                            std::vector<Interval>& scratch, bool memo = false);

struct Gradient {
  double value;
  double dx, dy, dz;
};

/// Value (== eval) and gradient by forward mode. At kinks one side is taken: abs at 0 takes +1,
/// min/max ties take operand b (the one apply() returns), floor has derivative 0. Derivatives are
/// finite wherever the value is finite except where the formula's derivative genuinely is infinite,
/// with these exceptions: sqrt at 0 has derivative 0 (not inf), and atan2 has derivative 0 at the
/// origin and where x^2 + y^2 is infinite, so a normal is never NaN from those alone.
Gradient eval_gradient(const Tape& t, double x, double y, double z, std::vector<Gradient>& scratch,
                       bool memo = false);

}  // namespace barcast::expr
