#include "frame_tile.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <limits>
#include <stdexcept>

#if defined(__SSE2__) && defined(__x86_64__)
#include <emmintrin.h>
#define BARCAST_STREAM_STORES 1
#endif

namespace barcast {

namespace {

/// Elements before the first cache line boundary at or after `p`.
template <class T>
int to_line(const T* p) {
  return int(((64 - (reinterpret_cast<uintptr_t>(p) & 63)) & 63) / sizeof(T));
}

// Rows go out in three parts: plain stores up to the first cache line boundary and after the last
// (a partly written line streamed to memory costs a partial write, far more than the read a plain
// store pays), non-temporal stores of whole lines in between.

/// Writes n <= 32 values to dst: src[e] where bit e of `bits` is set, `empty` elsewhere (src is not
/// read where no bit is set).
void stream_row(float* dst, const float* src, uint32_t bits, int n, float empty) {
  auto value = [&](int e) { return (bits >> e) & 1 ? src[e] : empty; };
  int e = 0;
#ifdef BARCAST_STREAM_STORES
  for (const int head = std::min(n, to_line(dst)); e < head; ++e) dst[e] = value(e);
  const __m128 ev = _mm_set1_ps(empty);
  const __m128i lanes = _mm_set_epi32(8, 4, 2, 1);
  for (; e + 16 <= n; e += 16)
    for (int q = e; q < e + 16; q += 4) {
      const unsigned b = (bits >> q) & 15;
      __m128 v = ev;
      if (b == 15) {
        v = _mm_loadu_ps(src + q);
      } else if (b) {
        const __m128 m = _mm_castsi128_ps(_mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(int(b)), lanes), lanes));
        v = _mm_or_ps(_mm_and_ps(m, _mm_loadu_ps(src + q)), _mm_andnot_ps(m, ev));
      }
      _mm_stream_ps(dst + q, v);
    }
#endif
  for (; e < n; ++e) dst[e] = value(e);
}

void stream_row(double* dst, const double* src, uint32_t bits, int n, double empty) {
  auto value = [&](int e) { return (bits >> e) & 1 ? src[e] : empty; };
  int e = 0;
#ifdef BARCAST_STREAM_STORES
  for (const int head = std::min(n, to_line(dst)); e < head; ++e) dst[e] = value(e);
  for (; e + 8 <= n; e += 8)
    for (int q = e; q < e + 8; ++q) _mm_stream_si64(reinterpret_cast<long long*>(dst + q), std::bit_cast<long long>(value(q)));
#endif
  for (; e < n; ++e) dst[e] = value(e);
}

/// n (any number) copies of `empty` from dst on.
void fill_row(float* dst, int n, float empty) {
  int e = 0;
#ifdef BARCAST_STREAM_STORES
  for (const int head = std::min(n, to_line(dst)); e < head; ++e) dst[e] = empty;
  const __m128 ev = _mm_set1_ps(empty);
  for (; e + 16 <= n; e += 16)
    for (int q = e; q < e + 16; q += 4) _mm_stream_ps(dst + q, ev);
#endif
  for (; e < n; ++e) dst[e] = empty;
}
void fill_row(double* dst, int n, double empty) {
  for (; n > 0; dst += FrameTile::kSize, n -= FrameTile::kSize) stream_row(dst, nullptr, 0, std::min(n, int(FrameTile::kSize)), empty);
}

void fence() {
#ifdef BARCAST_STREAM_STORES
  _mm_sfence();  // non-temporal stores are weakly ordered: make them visible before the task ends
#endif
}

}  // namespace

FrameTile::FrameTile(const FrameBuffer& fb) {
  const size_t n = size_t(fb.width) * size_t(fb.height);
  for (int c = 0; c < kChannels; ++c) has_[c] = fb.channel(Channel(c)).size() == n && n > 0;
  has_depth_ = fb.depth.size() == n && n > 0;
}

void FrameTile::open(int x0, int y0, int w, int h) {
  if (w < 1 || h < 1 || w > kSize || h > kSize) throw std::logic_error("FrameTile::open: bad tile size");
  x0_ = x0, y0_ = y0, w_ = w, h_ = h;
  std::memset(written_, 0, sizeof written_);
  open_ = true;
}

void FrameTile::flush(FrameBuffer& fb) {
  for (int c = 0; c < kChannels; ++c) {
    if (!has_[c]) continue;
    float* frame = fb.channel(Channel(c)).data();
    for (int j = 0; j < h_; ++j)
      stream_row(frame + fb.index(x0_, y0_ + j), data_[c] + j * kSize, written_[j], w_, FrameBuffer::no_hit(Channel(c)));
  }
  if (has_depth_)
    for (int j = 0; j < h_; ++j)
      stream_row(fb.depth.data() + fb.index(x0_, y0_ + j), depth_ + j * kSize, written_[j], w_,
                 std::numeric_limits<double>::infinity());
  fence();
  open_ = false;
}

void FrameTile::fill_empty(FrameBuffer& fb, int x0, int y0, int w, int h) {
  const size_t n = size_t(fb.width) * size_t(fb.height);
  for (int c = 0; c < kChannels; ++c) {
    AovChannel<float>& v = fb.channel(Channel(c));
    if (v.size() != n || n == 0) continue;
    for (int j = 0; j < h; ++j) fill_row(v.data() + fb.index(x0, y0 + j), w, FrameBuffer::no_hit(Channel(c)));
  }
  if (fb.depth.size() == n && n > 0)
    for (int j = 0; j < h; ++j)
      fill_row(fb.depth.data() + fb.index(x0, y0 + j), w, std::numeric_limits<double>::infinity());
  fence();
}

}  // namespace barcast
