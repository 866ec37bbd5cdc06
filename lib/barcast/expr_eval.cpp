// Point, batch, interval and gradient evaluation of expression tapes (the rules are in expr_eval.h).
#include "expr_eval.h"
#include "expr_memo.h"

#include <algorithm>
#include <cfloat>
#include <cstring>
#include <limits>
#include <type_traits>

namespace barcast::expr {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.141592653589793;          // fl(pi), below pi by 1.2e-16
constexpr double kHalfPi = 1.5707963267948966;     // fl(pi/2)
constexpr double kTwoPi = 6.283185307179586;       // fl(2 pi)

// The point memo of sines and cosines is in expr_memo.h (the lane evaluators share it).
using memo::bits_of;
using memo::kMemoBits;
using memo::memo_slot;
inline double memo_sin_cos(double x, bool cosine) { return sin_cos_memo(x, cosine); }

/// apply() with sin and cos through the memo (the same values: see above).
[[gnu::always_inline]] inline double apply_memo(Opcode op, double a, double b, double c) {
  return apply_with(op, a, b, c, memo_sin_cos);
}

// ------------------------------------------------------------- interval ---
//
// Outward rounding as in interval.h, but safe at infinity (there, +inf - inf would be NaN): a bound
// that rounded to +inf may stand for any value above DBL_MAX, so its lower bound is DBL_MAX.
double down(double v) { return v == kInf ? DBL_MAX : v - (std::fabs(v) * 0x1p-52 + 0x1p-1022); }
double up(double v) { return v == -kInf ? -DBL_MAX : v + (std::fabs(v) * 0x1p-52 + 0x1p-1022); }
/// Widening of a libm result by kLibmUlps ulps: covers the function's error at the bound and at any
/// interior point (libm need not be monotone).
double down_libm(double v) {
  return v == kInf ? DBL_MAX : v - kLibmUlps * (std::fabs(v) * 0x1p-52 + 0x1p-1022);
}
double up_libm(double v) {
  return v == -kInf ? -DBL_MAX : v + kLibmUlps * (std::fabs(v) * 0x1p-52 + 0x1p-1022);
}

bool all_nan(Interval a) { return a.lo != a.lo; }
bool has_zero(Interval a) { return a.lo <= 0 && a.hi >= 0; }
bool unbounded(Interval a) { return a.lo == -kInf || a.hi == kInf; }
bool finite(Interval a) { return std::isfinite(a.lo) && std::isfinite(a.hi); }

const Interval kAll{-kInf, kInf};
const Interval kNone{kNaN, kNaN};

// Each returns the interval of non-NaN values over the operands' intervals of non-NaN values, and
// raises `nan` when some operand values make the result NaN. All-NaN operands are handled by the
// caller.

[[gnu::always_inline]] inline Interval iv_add(Interval a, Interval b, bool& nan) {
  if ((a.hi == kInf && b.lo == -kInf) || (a.lo == -kInf && b.hi == kInf)) return nan = true, kAll;
  Interval r{down(a.lo + b.lo), up(a.hi + b.hi)};
  // Sums of same-signed operands keep their sign (a rounded-down 0 would be -4.9e-324, and sqrt
  // of the sum of squares would then flag a domain error).
  if (a.lo >= 0 && b.lo >= 0) r.lo = std::max(r.lo, 0.0);
  if (a.hi <= 0 && b.hi <= 0) r.hi = std::min(r.hi, 0.0);
  return r;
}

[[gnu::always_inline]] inline Interval iv_neg(Interval a) { return {-a.hi, -a.lo}; }

[[gnu::always_inline]] inline Interval iv_mul(Interval a, Interval b, bool& nan) {
  if ((has_zero(a) && unbounded(b)) || (has_zero(b) && unbounded(a))) return nan = true, kAll;  // 0 * inf
  double p0 = a.lo * b.lo, p1 = a.lo * b.hi, p2 = a.hi * b.lo, p3 = a.hi * b.hi;
  Interval r{down(std::min({p0, p1, p2, p3})), up(std::max({p0, p1, p2, p3}))};
  if ((a.lo >= 0 && b.lo >= 0) || (a.hi <= 0 && b.hi <= 0)) r.lo = std::max(r.lo, 0.0);
  if ((a.lo >= 0 && b.hi <= 0) || (a.hi <= 0 && b.lo >= 0)) r.hi = std::min(r.hi, 0.0);
  return r;
}

Interval iv_div(Interval a, Interval b, bool& nan) {
  if (has_zero(b)) {
    // x/0 is +-inf by the sign of the zero, which intervals do not track: the whole line.
    if (has_zero(a) || (unbounded(a) && unbounded(b))) nan = true;  // 0/0, inf/inf
    return kAll;
  }
  if (unbounded(a) && unbounded(b)) return nan = true, kAll;  // inf/inf
  double q0 = a.lo / b.lo, q1 = a.lo / b.hi, q2 = a.hi / b.lo, q3 = a.hi / b.hi;
  Interval r{down(std::min({q0, q1, q2, q3})), up(std::max({q0, q1, q2, q3}))};
  if ((a.lo >= 0 && b.lo > 0) || (a.hi <= 0 && b.hi < 0)) r.lo = std::max(r.lo, 0.0);
  if ((a.lo >= 0 && b.hi < 0) || (a.hi <= 0 && b.lo > 0)) r.hi = std::min(r.hi, 0.0);
  return r;
}

[[gnu::always_inline]] inline Interval iv_abs(Interval a) {
  if (a.lo >= 0) return a;
  if (a.hi <= 0) return {-a.hi, -a.lo};
  return {0.0, std::max(-a.lo, a.hi)};
}

[[gnu::always_inline]] inline Interval iv_square(Interval a) {
  double l = std::fabs(a.lo), h = std::fabs(a.hi);
  if (has_zero(a)) return {0.0, up(std::max(l, h) * std::max(l, h))};
  double mn = std::min(l, h), mx = std::max(l, h);
  return {std::max(0.0, down(mn * mn)), up(mx * mx)};
}

[[gnu::always_inline]] inline Interval iv_sqrt(Interval a, bool& nan) {
  if (a.hi < 0) return kNone;
  if (a.lo < 0) nan = true;  // sqrt over the non-negative part; the rest is NaN
  return {std::max(0.0, down(std::sqrt(std::max(a.lo, 0.0)))), up(std::sqrt(a.hi))};
}

Interval iv_exp(Interval a) { return {std::max(0.0, down_libm(std::exp(a.lo))), up_libm(std::exp(a.hi))}; }

Interval iv_log(Interval a, bool& nan) {
  if (a.hi < 0) return kNone;
  if (a.lo < 0) nan = true;
  double lo = a.lo <= 0 ? -kInf : down_libm(std::log(a.lo));  // log(+-0) = -inf
  double hi = a.hi == 0 ? -kInf : up_libm(std::log(a.hi));
  return {lo, hi};
}

/// Whether phase + k * period lies in [lo, hi] for some integer k, conservatively: the slop exceeds
/// the rounding error of the quotients (|k| * 4e-16 from fl(pi) and three roundings), so a true
/// crossing is never missed; a crossing just outside may be reported (the bound is then looser).
bool crosses(double lo, double hi, double phase, double period) {
  double kl = (lo - phase) / period, kh = (hi - phase) / period;
  double slop = 1e-14 * (std::fabs(kl) + std::fabs(kh)) + 1e-12;
  return std::floor(kh + slop) >= std::ceil(kl - slop);
}

/// sin (phase 0) or cos (phase pi/2 shift of the peaks) through libm, for arguments beyond the reach
/// of the kernel below: the exact extrema where the interval contains a peak, else the (monotone)
/// end values widened.
Interval iv_sincos_libm(Interval a, bool cosine) {
  // Maxima of sin at pi/2 + 2k pi, minima at -pi/2 + 2k pi; of cos at 2k pi and pi + 2k pi.
  double max_phase = cosine ? 0.0 : kHalfPi, min_phase = cosine ? kPi : -kHalfPi;
  double fl = cosine ? std::cos(a.lo) : std::sin(a.lo), fh = cosine ? std::cos(a.hi) : std::sin(a.hi);
  double hi = crosses(a.lo, a.hi, max_phase, kTwoPi) ? 1.0 : std::min(1.0, up_libm(std::max(fl, fh)));
  double lo = crosses(a.lo, a.hi, min_phase, kTwoPi) ? -1.0 : std::max(-1.0, down_libm(std::min(fl, fh)));
  return {lo, hi};
}

// Interval sin and cos need both ends and where the peaks between them are. Through libm that is
// two calls and two crossing tests of two divisions each; one reduction by pi/2 and one short
// polynomial per end is cheaper (with interval_pass below, the gyroid's bound fell from 314 to 243
// ns a box), and the same quotient says which peaks lie between the ends.
//
// Reduction (Cody and Waite): k = nearest integer to x 2/pi, r = x - k pi/2 with pi/2 split in three
// parts, the first two of 32 significant bits, so for |k| < 2^21 the products k P1 and k P2 are
// exact, and x - k P1 is exact (Sterbenz: the two are within a factor of two for k != 0). r is then
// off by two roundings, at most one ulp of |r| <= pi/4 (1.1e-16), plus |k| P3 ulps and the 1e-37
// left of pi/2: below 1e-28. Kernels: Taylor polynomials of sin to degree 15 and cos to degree 16
// on |r| <= pi/4 + 1e-15, truncation below 5e-17, Horner rounding below 3e-16. Each value is within
// 5e-16 of the exact one (measured: 1.9e-16 against sinl/cosl over 2e7 points up to 1e6), and
// libm's within 1 ulp (1.1e-16) of it, so within 6.1e-16 of ours; kSinCosWiden (8e-16, less half an
// ulp of 1 for rounding the widened bound to nearest) covers both.
constexpr double kTwoOverPi = 0.6366197723675814;
constexpr double kPio2Hi = 0x1.921fb544p+0, kPio2Mid = 0x1.0b4611a6p-34, kPio2Lo = 0x1.3198a2e037073p-69;
constexpr double kReducedMax = 1e6;  // |k| <= 636620 < 2^20
constexpr double kSinCosWiden = 8e-16;

/// x reduced by pi/2 as above: x = k pi/2 + r, |r| <= pi/4 (|x| <= kReducedMax).
struct Reduced {
  int64_t k;
  double r, r2;
};
Reduced reduce(double x) {
  const double u = x * kTwoOverPi;
  const int64_t k = int64_t(u + (u < 0 ? -0.5 : 0.5));  // nearest (any neighbour would do)
  const double kd = double(k);
  const double r = ((x - kd * kPio2Hi) - kd * kPio2Mid) - kd * kPio2Lo;
  return {k, r, r * r};
}
/// The kernels: sin r and cos r for |r| <= pi/4 + 1e-15.
double sin_poly(const Reduced& x) {
  const double r = x.r, r2 = x.r2;
  return r + r * r2 *
                 (-1.0 / 6 + r2 * (1.0 / 120 + r2 * (-1.0 / 5040 + r2 * (1.0 / 362880 + r2 * (-1.0 / 39916800 +
                                   r2 * (1.0 / 6227020800 + r2 * (-1.0 / 1307674368000)))))));
}
double cos_poly(const Reduced& x) {
  const double r2 = x.r2;
  return 1 + r2 * (-0.5 + r2 * (1.0 / 24 + r2 * (-1.0 / 720 + r2 * (1.0 / 40320 + r2 * (-1.0 / 3628800 +
             r2 * (1.0 / 479001600 + r2 * (-1.0 / 87178291200 + r2 * (1.0 / 20922789888000))))))));
}
/// sin of k pi/2 + r in quadrant q = k & 3 (cos: q = (k + 1) & 3) from the kernels' values.
double in_quadrant(int64_t q, double sin_r, double cos_r) {
  const double v = q & 1 ? cos_r : sin_r;
  return q & 2 ? -v : v;
}

/// sin x (or with `cosine`, cos x = sin(x + pi/2): one quadrant on) for |x| <= kReducedMax, within
/// 5e-16 of the exact value.
double sin_kernel(double x, bool cosine) {
  const Reduced rx = reduce(x);
  const int64_t q = (rx.k + cosine) & 3;  // two's complement: -1 & 3 == 3
  return q & 1 ? in_quadrant(q, 0, cos_poly(rx)) : in_quadrant(q, sin_poly(rx), 0);  // only the kernel q needs
}

/// sin x and cos x at once, for |x| <= kReducedMax: sin_kernel(x, false) and sin_kernel(x, true)
/// bit for bit, from one reduction and each kernel once.
void sin_cos_kernel(double x, double& sine, double& cosine) {
  const Reduced rx = reduce(x);
  const double s = sin_poly(rx), c = cos_poly(rx);
  sine = in_quadrant(rx.k & 3, s, c);
  cosine = in_quadrant((rx.k + 1) & 3, s, c);
}

/// Floor and ceiling of |v| < 2^52 without a libm call (baseline x86-64 has no rounding instruction).
int64_t floor_small(double v) {
  const int64_t i = int64_t(v);
  return i - (double(i) > v);
}
int64_t ceil_small(double v) {
  const int64_t i = int64_t(v);
  return i + (double(i) < v);
}

/// How sin and cos of a finite interval are bounded, decided before its ends are evaluated:
/// [-1, 1] (kWhole) when it spans a period or is too large to reduce, libm's bound when it lies
/// beyond kReducedMax (kLibm), else from the ends and the peaks x 2/pi = m for m in [first, last]
/// (kEnds; four consecutive m, every peak, count as kWhole).
enum class SinCosBound { kWhole, kLibm, kEnds };
SinCosBound sin_cos_bound(Interval a, int64_t& first, int64_t& last) {
  if (a.hi - a.lo >= kTwoPi || std::fabs(a.lo) > 1e15 || std::fabs(a.hi) > 1e15) return SinCosBound::kWhole;
  if (std::fabs(a.lo) > kReducedMax || std::fabs(a.hi) > kReducedMax) return SinCosBound::kLibm;
  const double ul = a.lo * kTwoOverPi, uh = a.hi * kTwoOverPi;
  const double slop = 1e-14 * (std::fabs(ul) + std::fabs(uh)) + 1e-12;
  first = ceil_small(ul - slop), last = floor_small(uh + slop);
  return last - first >= 3 ? SinCosBound::kWhole : SinCosBound::kEnds;
}
/// The kEnds bound: the end values fl, fh widened, and +-1 where a peak lies inside (maxima at
/// m = max_at mod 4, minima two on).
Interval with_peaks(double fl, double fh, int64_t first, int64_t last, int64_t max_at) {
  Interval r{std::max(-1.0, std::min(fl, fh) - kSinCosWiden), std::min(1.0, std::max(fl, fh) + kSinCosWiden)};
  for (int64_t m = first; m <= last; ++m) {
    if ((m & 3) == max_at) r.hi = 1.0;
    if ((m & 3) == ((max_at + 2) & 3)) r.lo = -1.0;
  }
  return r;
}

/// sin or cos over a finite interval: the end values from sin_kernel widened, and +-1 where a
/// peak may lie inside. Peaks are where x 2/pi is an integer m: sin has its maxima at m = 1 mod 4 and
/// minima at 3 mod 4, cos at 0 and 2. The slop exceeds the rounding of x 2/pi (an ulp of |x 2/pi|
/// plus the 6e-17 relative error of fl(2/pi)), so a peak inside is never missed; one just outside
/// may be counted (the bound is then looser, never wrong).
Interval iv_sincos(Interval a, bool cosine, bool& nan) {
  if (!finite(a)) {
    if (a.lo == a.hi) return kNone;  // sin(+-inf) is NaN everywhere
    return nan = true, Interval{-1.0, 1.0};
  }
  int64_t first = 0, last = 0;
  switch (sin_cos_bound(a, first, last)) {
    case SinCosBound::kWhole: return {-1.0, 1.0};
    case SinCosBound::kLibm: return iv_sincos_libm(a, cosine);
    case SinCosBound::kEnds: break;
  }
  return with_peaks(sin_kernel(a.lo, cosine), sin_kernel(a.hi, cosine), first, last, cosine ? 0 : 1);
}

/// iv_sincos(a, false, ...) and iv_sincos(a, true, ...) of a finite interval at once, bit for bit:
/// the ends reduced once for both, the peaks between them found once.
void iv_sin_and_cos(Interval a, Interval& sine, Interval& cosine) {
  int64_t first = 0, last = 0;
  switch (sin_cos_bound(a, first, last)) {
    case SinCosBound::kWhole: sine = cosine = {-1.0, 1.0}; return;
    case SinCosBound::kLibm: sine = iv_sincos_libm(a, false), cosine = iv_sincos_libm(a, true); return;
    case SinCosBound::kEnds: break;
  }
  double sl, cl, sh, ch;
  sin_cos_kernel(a.lo, sl, cl);
  sin_cos_kernel(a.hi, sh, ch);
  sine = with_peaks(sl, sh, first, last, 1), cosine = with_peaks(cl, ch, first, last, 0);
}

struct IntervalMemo {
  struct Entry {
    uint64_t lo = 0x7ff8000000000000ull, hi = 0x7ff8000000000000ull;  // [NaN, NaN]: never asked (not finite)
    Interval value[2];  // sin, cos: both made on a miss (they usually come in pairs; the gyroid has three)
  };
  Entry e[1 << kMemoBits];
};
thread_local constinit IntervalMemo interval_memo;

/// iv_sincos() through the memo (see "trig memo"), for finite intervals (the others raise flags).
Interval iv_sincos_memo(Interval a, bool cosine, bool& nan) {
  if (!finite(a)) return iv_sincos(a, cosine, nan);
  const uint64_t lo = bits_of(a.lo), hi = bits_of(a.hi);
  IntervalMemo::Entry& e = interval_memo.e[memo_slot(lo ^ (hi * 0xC2B2AE3D27D4EB4Full))];
  if (e.lo != lo || e.hi != hi) {
    e.lo = lo, e.hi = hi;  // finite intervals raise no flag
    iv_sin_and_cos(a, e.value[0], e.value[1]);
  }
  return e.value[cosine];
}

Interval iv_tan(Interval a, bool& nan) {
  if (!finite(a)) {
    if (a.lo == a.hi) return kNone;
    return nan = true, kAll;
  }
  if (a.hi - a.lo >= kPi || std::fabs(a.lo) > 1e15 || std::fabs(a.hi) > 1e15 ||
      crosses(a.lo, a.hi, kHalfPi, kPi))
    return kAll;
  return {down_libm(std::tan(a.lo)), up_libm(std::tan(a.hi))};  // increasing between poles
}

/// atan2(y, x): continuous off the cut {x <= 0, y = 0} (where the sign of a zero y picks +-pi), and
/// over a box away from it the extremes are at corners.
Interval iv_atan2(Interval y, Interval x) {
  const Interval whole{down_libm(-kPi), up_libm(kPi)};
  if (has_zero(y) && x.lo <= 0) return whole;
  double c0 = std::atan2(y.lo, x.lo), c1 = std::atan2(y.lo, x.hi), c2 = std::atan2(y.hi, x.lo),
         c3 = std::atan2(y.hi, x.hi);
  return {std::max(whole.lo, down_libm(std::min({c0, c1, c2, c3}))),
          std::min(whole.hi, up_libm(std::max({c0, c1, c2, c3})))};
}

Interval iv_noise(Interval a, Interval b, Interval c, bool& nan) {
  if (!finite(a) || !finite(b) || !finite(c)) {
    if ((a.lo == a.hi && !std::isfinite(a.lo)) || (b.lo == b.hi && !std::isfinite(b.lo)) ||
        (c.lo == c.hi && !std::isfinite(c.lo)))
      return kNone;
    return nan = true, Interval{-1.0, 1.0};
  }
  return noise_bound(a, b, c);
}

}  // namespace

Interval sin_cos_interval(Interval a, bool cosine) {
  bool nan = false;
  const Interval r = iv_sincos(a, cosine, nan);
  return nan || r.lo != r.lo ? Interval{-1.0, 1.0} : r;
}

// ------------------------------------------------------------------ eval ---

namespace {

/// The instructions a loop visits: all of them, or a list (see eval_only). Two types, so that each
/// loop is compiled for one (testing which, instruction by instruction, was a tenth of a point pass).
struct VisitAll {
  static constexpr bool kList = false;
  size_t count;
  size_t operator[](size_t j) const { return j; }
};
struct VisitList {
  static constexpr bool kList = true;
  const uint32_t* only;
  size_t count;
  size_t operator[](size_t j) const { return only[j]; }
};

template <bool kMemo, class Visit>
double eval_visit(const Tape& t, Visit v, double x, double y, double z, std::vector<double>& scratch) {
  if (t.empty()) return kNaN;
  if (scratch.size() < t.size()) scratch.resize(t.size());
  double* s = scratch.data();
  for (size_t j = 0; j < v.count; ++j) {
    const size_t i = v[j];
    const Instr& ins = t.code[i];
    switch (ins.op) {
      case Opcode::X: s[i] = x; break;
      case Opcode::Y: s[i] = y; break;
      case Opcode::Z: s[i] = z; break;
      case Opcode::Const: s[i] = ins.value; break;
      default: s[i] = kMemo ? apply_memo(ins.op, s[ins.a], s[ins.b], s[ins.c]) : apply(ins.op, s[ins.a], s[ins.b], s[ins.c]); break;
    }
  }
  return s[t.size() - 1];
}

}  // namespace

double eval(const Tape& t, double x, double y, double z, std::vector<double>& scratch, bool memo) {
  const VisitAll v{t.size()};
  return memo ? eval_visit<true>(t, v, x, y, z, scratch) : eval_visit<false>(t, v, x, y, z, scratch);
}

double eval_only(const Tape& t, const std::vector<uint32_t>& only, double x, double y, double z,
                 std::vector<double>& scratch, bool memo) {
  const VisitList v{only.data(), only.size()};
  return memo ? eval_visit<true>(t, v, x, y, z, scratch) : eval_visit<false>(t, v, x, y, z, scratch);
}

void dependent_on(const Tape& t, unsigned varying, std::vector<uint32_t>& out) {
  out.clear();
  const uint8_t* inputs = t.inputs.data();
  thread_local std::vector<uint8_t> made;  // a tape assembled by hand has no masks of its own
  if (t.inputs.size() != t.size()) input_masks(t, made), inputs = made.data();
  for (size_t i = 0; i < t.size(); ++i)
    if (inputs[i] & varying) out.push_back(uint32_t(i));
}

// ------------------------------------------------------------ eval_batch ---

void eval_batch(const Tape& t, const double* x, const double* y, const double* z, size_t n, double* out,
                std::vector<double>& scratch) {
  constexpr size_t B = kBatchBlock;
  if (t.empty()) {
    std::fill(out, out + n, kNaN);
    return;
  }
  if (scratch.size() < t.size() * B) scratch.resize(t.size() * B);
  double* s = scratch.data();
  for (size_t base = 0; base < n; base += B) {
    const size_t m = std::min(B, n - base);
    for (size_t i = 0; i < t.size(); ++i) {
      const Instr& ins = t.code[i];
      double* __restrict r = s + i * B;
      const double* A = s + size_t(ins.a) * B;
      const double* Bv = s + size_t(ins.b) * B;
      const double* C = s + size_t(ins.c) * B;
      switch (ins.op) {
        case Opcode::X:
        case Opcode::Y:
        case Opcode::Z: {
          const double* src = (ins.op == Opcode::X ? x : ins.op == Opcode::Y ? y : z) + base;
          std::copy(src, src + m, r);
          std::fill(r + m, r + B, 0.0);  // defined lanes past the end (never read back)
          break;
        }
        case Opcode::Const: std::fill(r, r + B, ins.value); break;
        case Opcode::Add: for (size_t j = 0; j < B; ++j) r[j] = A[j] + Bv[j]; break;
        case Opcode::Sub: for (size_t j = 0; j < B; ++j) r[j] = A[j] - Bv[j]; break;
        case Opcode::Mul: for (size_t j = 0; j < B; ++j) r[j] = A[j] * Bv[j]; break;
        case Opcode::Div: for (size_t j = 0; j < B; ++j) r[j] = A[j] / Bv[j]; break;
        case Opcode::Neg: for (size_t j = 0; j < B; ++j) r[j] = -A[j]; break;
        case Opcode::Abs: for (size_t j = 0; j < B; ++j) r[j] = std::fabs(A[j]); break;
        case Opcode::Min: for (size_t j = 0; j < B; ++j) r[j] = min_op(A[j], Bv[j]); break;
        case Opcode::Max: for (size_t j = 0; j < B; ++j) r[j] = max_op(A[j], Bv[j]); break;
        case Opcode::Sqrt: for (size_t j = 0; j < B; ++j) r[j] = std::sqrt(A[j]); break;
        case Opcode::Square: for (size_t j = 0; j < B; ++j) r[j] = A[j] * A[j]; break;
        case Opcode::Floor: for (size_t j = 0; j < B; ++j) r[j] = std::floor(A[j]); break;
        default:  // libm and noise: scalar calls over the used lanes
          for (size_t j = 0; j < m; ++j) r[j] = apply(ins.op, A[j], Bv[j], C[j]);
          std::fill(r + m, r + B, 0.0);
          break;
      }
    }
    std::copy(s + (t.size() - 1) * B, s + (t.size() - 1) * B + m, out + base);
  }
}

// --------------------------------------------------------- eval_interval ---

namespace {

/// One pass of eval_interval over the instructions `v` visits. With kFlags, each slot also carries
/// its "may be NaN" flag (`nan`) by the rule in the header. Without, the flags are taken to be clear
/// everywhere and the pass gives up (returns false) where an operation would raise one or a result
/// is NaN throughout; as long as it has not, every flag of the flagged pass would have stayed clear,
/// so its slots and choices are exactly the flagged pass's. Formulas whose domain is never left over
/// a box (the gyroid, sums of spheres) pay for no flag then.
template <bool kFlags, bool kMemo, class Visit>
bool interval_pass(const Tape& t, Visit v, Interval x, Interval y, Interval z, Interval* s, uint8_t* nan,
                   uint8_t* choice, const uint8_t* sign) {
  for (size_t j = 0; j < v.count; ++j) {
    const size_t i = v[j];
    const Instr& ins = t.code[i];
    Interval a, b, c;
    bool f = false;
    if constexpr (kFlags) {
      const int k = arity(ins.op);
      a = k > 0 ? s[ins.a] : Interval{}, b = k > 1 ? s[ins.b] : Interval{}, c = k > 2 ? s[ins.c] : Interval{};
      f = (k > 0 && nan[ins.a]) || (k > 1 && nan[ins.b]) || (k > 2 && nan[ins.c]);
      if ((k > 0 && all_nan(a)) || (k > 1 && all_nan(b)) || (k > 2 && all_nan(c))) {
        // NaN at every point of an operand is NaN at every point here (and so at the root).
        s[i] = kNone, nan[i] = 1;
        if (choice && (ins.op == Opcode::Min || ins.op == Opcode::Max))
          choice[i] = all_nan(a) ? kChooseA : kChooseB;  // the result is that NaN operand
        continue;
      }
    } else {
      a = s[ins.a], b = s[ins.b];  // unused operands name slot 0: a defined read, ignored
    }
    Interval r;
    switch (ins.op) {
      case Opcode::X: r = x; break;
      case Opcode::Y: r = y; break;
      case Opcode::Z: r = z; break;
      case Opcode::Const: r = ins.value != ins.value ? kNone : Interval{ins.value}; f = r.lo != r.lo; break;
      case Opcode::Add: r = iv_add(a, b, f); break;
      case Opcode::Sub: r = iv_add(a, iv_neg(b), f); break;
      case Opcode::Mul: r = ins.a == ins.b ? iv_square(a) : iv_mul(a, b, f); break;
      case Opcode::Div: r = iv_div(a, b, f); break;
      case Opcode::Neg: r = iv_neg(a); break;
      case Opcode::Abs: r = iv_abs(a); break;
      case Opcode::Min:
      case Opcode::Max: {
        const bool is_min = ins.op == Opcode::Min;
        r = is_min ? Interval{std::min(a.lo, b.lo), std::min(a.hi, b.hi)}
                   : Interval{std::max(a.lo, b.lo), std::max(a.hi, b.hi)};
        if (choice) {
          // Decided only if the dropped operand cannot be NaN: its NaN would be the result.
          bool a_wins = is_min ? a.hi <= b.lo : a.lo >= b.hi;
          bool b_wins = is_min ? b.hi <= a.lo : b.lo >= a.hi;
          if (sign && sign[i]) {
            // Only the sign matters: an operand that cannot decide it is dropped (see the header).
            a_wins = a_wins || (is_min ? b.lo > 0 : b.hi < 0);
            b_wins = b_wins || (is_min ? a.lo > 0 : a.hi < 0);
          }
          const bool nan_a = kFlags && nan[ins.a], nan_b = kFlags && nan[ins.b];
          if (a_wins && !nan_b) choice[i] = kChooseA;
          else if (b_wins && !nan_a) choice[i] = kChooseB;
        }
        break;
      }
      case Opcode::Sqrt: r = iv_sqrt(a, f); break;
      case Opcode::Square: r = iv_square(a); break;
      case Opcode::Exp: r = iv_exp(a); break;
      case Opcode::Log: r = iv_log(a, f); break;
      case Opcode::Sin: r = kMemo ? iv_sincos_memo(a, false, f) : iv_sincos(a, false, f); break;
      case Opcode::Cos: r = kMemo ? iv_sincos_memo(a, true, f) : iv_sincos(a, true, f); break;
      case Opcode::Tan: r = iv_tan(a, f); break;
      case Opcode::Atan2: r = iv_atan2(a, b); break;
      case Opcode::Floor: r = {std::floor(a.lo), std::floor(a.hi)}; break;
      case Opcode::Noise:
        if constexpr (!kFlags) c = s[ins.c];
        r = iv_noise(a, b, c, f);
        break;
    }
    if (all_nan(r)) f = true;
    if constexpr (!kFlags) {
      if (f) return false;
    } else {
      nan[i] = f;
    }
    s[i] = r;
  }
  return true;
}

template <class Visit>
Interval eval_interval_visit(const Tape& t, Visit v, Interval x, Interval y, Interval z, std::vector<Interval>& scratch,
                             std::vector<uint8_t>* choices, bool sign_only, bool memo) {
  // The tape's own sign-only flags (tapes made by hand lack them: then worked out here).
  thread_local std::vector<uint8_t> sign;
  const uint8_t* sign_of = nullptr;
  if (choices && sign_only) {
    if (t.sign_only.size() == t.size()) sign_of = t.sign_only.data();
    else sign_only_slots(t, sign), sign_of = sign.data();
  }
  if (choices) choices->assign(t.size(), kUndecided);
  if (t.empty()) return kNone;
  const size_t n = t.size();
  // Intervals, then one "may be NaN" byte per slot packed into the tail, then one byte saying
  // whether every flag is clear (what a partial pass may assume of the slots it does not visit).
  const size_t flag_cells = (n + 1 + sizeof(Interval) - 1) / sizeof(Interval);
  if (scratch.size() < n + flag_cells) scratch.resize(n + flag_cells);
  Interval* s = scratch.data();
  uint8_t* nan = reinterpret_cast<uint8_t*>(s + n);
  uint8_t& clean = nan[n];
  uint8_t* choice = choices ? choices->data() : nullptr;
  constexpr bool partial = Visit::kList;

  auto pass = [&](auto flags) {
    constexpr bool kFlags = decltype(flags)::value;
    return memo ? interval_pass<kFlags, true>(t, v, x, y, z, s, nan, choice, sign_of)
                : interval_pass<kFlags, false>(t, v, x, y, z, s, nan, choice, sign_of);
  };
  if ((!partial || clean) && pass(std::false_type{})) {
    if (!partial && !clean) std::memset(nan, 0, n), clean = 1;
    return s[n - 1];
  }
  if (choices) choices->assign(n, kUndecided);  // the unflagged pass gave up part way
  pass(std::true_type{});
  clean = 0;
  Interval r = s[n - 1];
  if (all_nan(r)) return kNone;
  if (nan[n - 1]) r.lo = -kInf;
  return r;
}

}  // namespace

Interval eval_interval(const Tape& t, Interval x, Interval y, Interval z, std::vector<Interval>& scratch,
                       std::vector<uint8_t>* choices, bool sign_only, bool memo) {
  return eval_interval_visit(t, VisitAll{t.size()}, x, y, z, scratch, choices, sign_only, memo);
}

Interval eval_interval_only(const Tape& t, const std::vector<uint32_t>& only, Interval x, Interval y, Interval z,
                            std::vector<Interval>& scratch, bool memo) {
  return eval_interval_visit(t, VisitList{only.data(), only.size()}, x, y, z, scratch, nullptr, false, memo);
}

// --------------------------------------------------------- eval_gradient ---

namespace {

/// eval_gradient's pass, for kMemo (sines and cosines through the memo) or not. Inputs, constants,
/// sums, differences and noise form their gradient whole; every other operation forms its value as
/// apply() does and the chain rule's factors ka, kb (r' = ka a' + kb b'), calling each libm
/// function once for both.
template <bool kMemo>
Gradient gradient_pass(const Tape& t, double x, double y, double z, Gradient* s) {
  auto sin_of = [](double v) { return kMemo ? memo_sin_cos(v, false) : std::sin(v); };
  auto cos_of = [](double v) { return kMemo ? memo_sin_cos(v, true) : std::cos(v); };
  // Terms with a zero factor are skipped, so an infinite derivative elsewhere cannot make 0*inf.
  auto term = [](double k, double d) { return k == 0 ? 0.0 : k * d; };
  // Along an axis a value does not depend on (Tape::inputs) its derivative is 0, exactly: not the
  // -0 or NaN that a chain of factors (a negative, an infinite one) would make of operands' zeros.
  const bool masked = t.inputs.size() == t.size();
  for (size_t i = 0; i < t.size(); ++i) {
    const Instr& ins = t.code[i];
    const Gradient& a = s[ins.a];
    const Gradient& b = s[ins.b];
    double v = 0, ka = 0, kb = 0;
    Gradient r;
    bool chain = true;  // r from v and the chain rule's factors (else formed whole in the switch)
    switch (ins.op) {
      case Opcode::X: r = {x, 1, 0, 0}, chain = false; break;
      case Opcode::Y: r = {y, 0, 1, 0}, chain = false; break;
      case Opcode::Z: r = {z, 0, 0, 1}, chain = false; break;
      case Opcode::Const: r = {ins.value, 0, 0, 0}, chain = false; break;
      case Opcode::Add: r = {a.value + b.value, a.dx + b.dx, a.dy + b.dy, a.dz + b.dz}, chain = false; break;
      case Opcode::Sub: r = {a.value - b.value, a.dx - b.dx, a.dy - b.dy, a.dz - b.dz}, chain = false; break;
      case Opcode::Neg: v = -a.value, ka = -1; break;
      case Opcode::Mul: v = a.value * b.value, ka = b.value, kb = a.value; break;
      case Opcode::Div: v = a.value / b.value, ka = 1 / b.value, kb = -a.value / (b.value * b.value); break;
      case Opcode::Abs: v = std::fabs(a.value), ka = a.value < 0 ? -1 : 1; break;
      // Min and max: the derivative of the operand apply() returns.
      case Opcode::Min: v = min_op(a.value, b.value), (a.value < b.value ? ka : kb) = 1; break;
      case Opcode::Max: v = max_op(a.value, b.value), (a.value > b.value ? ka : kb) = 1; break;
      case Opcode::Sqrt: v = std::sqrt(a.value), ka = v == 0 ? 0 : 0.5 / v; break;
      case Opcode::Square: v = a.value * a.value, ka = 2 * a.value; break;
      case Opcode::Exp: v = std::exp(a.value), ka = v; break;
      case Opcode::Log: v = std::log(a.value), ka = 1 / a.value; break;
      case Opcode::Sin: v = sin_of(a.value), ka = cos_of(a.value); break;
      case Opcode::Cos: v = cos_of(a.value), ka = -sin_of(a.value); break;
      case Opcode::Tan: v = std::tan(a.value), ka = 1 + v * v; break;
      case Opcode::Atan2: {
        // d/dy = x/d, d/dx = -y/d with d = x^2 + y^2; 0 at the origin and at infinity (where an
        // infinite operand gives inf/inf, and an overflowing d a true derivative below 1e-154).
        v = std::atan2(a.value, b.value);
        const double d = a.value * a.value + b.value * b.value;
        if (d != 0 && std::isfinite(d)) ka = b.value / d, kb = -a.value / d;
        break;
      }
      case Opcode::Floor: v = std::floor(a.value); break;
      case Opcode::Noise: {
        const Gradient& c = s[ins.c];
        const NoiseGradient g = noise_gradient(a.value, b.value, c.value);
        r = {g.value, g.dx * a.dx + g.dy * b.dx + g.dz * c.dx, g.dx * a.dy + g.dy * b.dy + g.dz * c.dy,
             g.dx * a.dz + g.dy * b.dz + g.dz * c.dz};
        chain = false;
        break;
      }
      default: v = kNaN; break;
    }
    if (chain) r = {v, term(ka, a.dx) + term(kb, b.dx), term(ka, a.dy) + term(kb, b.dy), term(ka, a.dz) + term(kb, b.dz)};
    const unsigned mask = masked ? t.inputs[i] : 7u;
    if (!(mask & 1)) r.dx = 0;
    if (!(mask & 2)) r.dy = 0;
    if (!(mask & 4)) r.dz = 0;
    s[i] = r;
  }
  return s[t.size() - 1];
}

}  // namespace

Gradient eval_gradient(const Tape& t, double x, double y, double z, std::vector<Gradient>& scratch, bool memo) {
  if (t.empty()) return {kNaN, kNaN, kNaN, kNaN};
  if (scratch.size() < t.size()) scratch.resize(t.size());
  return memo ? gradient_pass<true>(t, x, y, z, scratch.data()) : gradient_pass<false>(t, x, y, z, scratch.data());
}

}  // namespace barcast::expr
