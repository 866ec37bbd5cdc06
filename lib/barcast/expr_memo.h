#pragma once
/// The per-thread memo of point sines and cosines that the expression evaluators share (expr_eval,
/// expr_lanes): inline, since the lanes call it once a lane.
///
/// Neighbouring bars and pixels ask for the same sines and cosines: in an orthographic view along
/// an axis, sibling bars start their depth slabs at their parent's front and sibling pixels probe
/// at the same depths, so sin(10 z) over a slab, or at a probe, recurs bit for bit; a column of
/// pixels shares every function of x alone. A small per-thread table keyed by the argument's bits
/// returns what the same call returned before: the values are identical by construction (so images
/// and thread counts are unaffected), a hit costs a hash and a compare, a miss ~3 ns on top of the
/// call it makes. Direct-mapped; the point tables start valid (the argument +0 and its value), the
/// interval table with a key no finite interval has. Where nothing recurs (perspective views) the
/// misses cost more than the hits save, so the evaluators come in two variants (kMemo) and the
/// caller says which (`memo`): the one without is the code as it was before the table.
#include <cmath>
#include <cstdint>
#include <cstring>

namespace barcast::expr {

namespace memo {

constexpr int kMemoBits = 7;

inline uint32_t memo_slot(uint64_t key) { return uint32_t((key * 0x9E3779B97F4A7C15ull) >> (64 - kMemoBits)); }

inline uint64_t bits_of(double v) {
  uint64_t b;
  std::memcpy(&b, &v, sizeof b);
  return b;
}

struct PointMemo {
  struct Entry {
    uint64_t arg = 0;  // +0.0, whose sine is 0 and cosine 1
    double value = 0;
  };
  Entry e[2][1 << kMemoBits];  // sin, cos
  constexpr PointMemo() {
    for (Entry& c : e[1]) c.value = 1;
  }
};
inline thread_local constinit PointMemo point_memo;

}  // namespace memo

/// std::sin or std::cos of x, through the memo: the same double the call returns.
inline double sin_cos_memo(double x, bool cosine) {
  using namespace memo;
  const uint64_t b = bits_of(x);
  PointMemo::Entry& e = point_memo.e[cosine][memo_slot(b)];
  if (e.arg != b) e.arg = b, e.value = cosine ? std::cos(x) : std::sin(x);
  return e.value;
}

}  // namespace barcast::expr
