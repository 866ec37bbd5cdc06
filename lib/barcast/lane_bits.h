#pragma once
/// Bit masks of comparisons over lanes of doubles: bit l set where the comparison holds in lane l,
/// for the lockstep marches (expr_lanes.h, expr_slope.h), which keep their per-lane states as bits.
/// SSE2 (baseline x86-64) packs two lanes an instruction, the _avx2 variants four; elsewhere a plain
/// loop.
#include <cstdint>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#endif

/// On x86-64 a function marked so is compiled twice, for AVX2 and the baseline, and the loader
/// picks the one the CPU runs (ifunc): the lane loops go four doubles an instruction instead of
/// two. No FMA is enabled, so the two compute the same IEEE operations bit for bit.
#if defined(__x86_64__) && defined(__GNUC__) && defined(__ELF__)
#define BARCAST_AVX2_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define BARCAST_AVX2_CLONES
#endif

namespace barcast {

/// Bits of (a[l] + b[l] + m < 0), or with `Above` of (a[l] + b[l] + m > 0), for l < w (w a
/// multiple of 2, at most 64). NaN sets no bit.
template <bool Above>
inline uint64_t sum_sign_bits(const double* a, const double* b, double m, int w) {
  uint64_t bits = 0;
#if defined(__SSE2__)
  const __m128d mm = _mm_set1_pd(m), zero = _mm_setzero_pd();
  for (int l = 0; l < w; l += 2) {
    const __m128d s = _mm_add_pd(_mm_add_pd(_mm_loadu_pd(a + l), _mm_loadu_pd(b + l)), mm);
    bits |= uint64_t(_mm_movemask_pd(Above ? _mm_cmpgt_pd(s, zero) : _mm_cmplt_pd(s, zero))) << l;
  }
#else
  for (int l = 0; l < w; ++l) bits |= uint64_t(Above ? a[l] + b[l] + m > 0 : a[l] + b[l] + m < 0) << l;
#endif
  return bits;
}

/// Bits of (a[l] + b[l] + m < 0 or both a[l] + k < 0 and b[l] + k < 0), or with `Above` of the
/// same with > 0, for l < w (as above): StepProof's cone and chord tests in one pass.
template <bool Above>
inline uint64_t sum_or_both_sign_bits(const double* a, const double* b, double m, double k, int w) {
  uint64_t bits = 0;
#if defined(__SSE2__)
  const __m128d mm = _mm_set1_pd(m), kk = _mm_set1_pd(k), zero = _mm_setzero_pd();
  for (int l = 0; l < w; l += 2) {
    const __m128d va = _mm_loadu_pd(a + l), vb = _mm_loadu_pd(b + l);
    const __m128d s = _mm_add_pd(_mm_add_pd(va, vb), mm), sa = _mm_add_pd(va, kk), sb = _mm_add_pd(vb, kk);
    const __m128d ok = Above ? _mm_or_pd(_mm_cmpgt_pd(s, zero), _mm_and_pd(_mm_cmpgt_pd(sa, zero), _mm_cmpgt_pd(sb, zero)))
                             : _mm_or_pd(_mm_cmplt_pd(s, zero), _mm_and_pd(_mm_cmplt_pd(sa, zero), _mm_cmplt_pd(sb, zero)));
    bits |= uint64_t(_mm_movemask_pd(ok)) << l;
  }
#else
  for (int l = 0; l < w; ++l)
    bits |= uint64_t(Above ? a[l] + b[l] + m > 0 || (a[l] + k > 0 && b[l] + k > 0)
                           : a[l] + b[l] + m < 0 || (a[l] + k < 0 && b[l] + k < 0)) << l;
#endif
  return bits;
}

#if defined(__x86_64__) && defined(__GNUC__)
#define BARCAST_AVX2_LANE_BITS 1
/// Whether the CPU runs the _avx2 variants below.
inline bool cpu_has_avx2() {
  static const bool has = __builtin_cpu_supports("avx2");
  return has;
}

/// sum_sign_bits() and sum_or_both_sign_bits() four lanes an instruction (w a multiple of 4), for
/// CPUs with AVX2: the same additions and comparisons, so the same bits.
template <bool Above>
[[gnu::target("avx2")]] inline uint64_t sum_sign_bits_avx2(const double* a, const double* b, double m, int w) {
  uint64_t bits = 0;
  const __m256d mm = _mm256_set1_pd(m), zero = _mm256_setzero_pd();
  for (int l = 0; l < w; l += 4) {
    const __m256d s = _mm256_add_pd(_mm256_add_pd(_mm256_loadu_pd(a + l), _mm256_loadu_pd(b + l)), mm);
    bits |= uint64_t(_mm256_movemask_pd(_mm256_cmp_pd(s, zero, Above ? _CMP_GT_OQ : _CMP_LT_OQ))) << l;
  }
  return bits;
}
template <bool Above>
[[gnu::target("avx2")]] inline uint64_t sum_or_both_sign_bits_avx2(const double* a, const double* b, double m, double k,
                                                                    int w) {
  uint64_t bits = 0;
  constexpr int kCmp = Above ? _CMP_GT_OQ : _CMP_LT_OQ;
  const __m256d mm = _mm256_set1_pd(m), kk = _mm256_set1_pd(k), zero = _mm256_setzero_pd();
  for (int l = 0; l < w; l += 4) {
    const __m256d va = _mm256_loadu_pd(a + l), vb = _mm256_loadu_pd(b + l);
    const __m256d s = _mm256_add_pd(_mm256_add_pd(va, vb), mm), sa = _mm256_add_pd(va, kk), sb = _mm256_add_pd(vb, kk);
    const __m256d ok = _mm256_or_pd(_mm256_cmp_pd(s, zero, kCmp),
                                    _mm256_and_pd(_mm256_cmp_pd(sa, zero, kCmp), _mm256_cmp_pd(sb, zero, kCmp)));
    bits |= uint64_t(_mm256_movemask_pd(ok)) << l;
  }
  return bits;
}
#endif

/// Bits of (a[l] < 0) for l < w (as above).
inline uint64_t below_zero_bits(const double* a, int w) {
  uint64_t bits = 0;
#if defined(__SSE2__)
  const __m128d zero = _mm_setzero_pd();
  for (int l = 0; l < w; l += 2) bits |= uint64_t(_mm_movemask_pd(_mm_cmplt_pd(_mm_loadu_pd(a + l), zero))) << l;
#else
  for (int l = 0; l < w; ++l) bits |= uint64_t(a[l] < 0) << l;
#endif
  return bits;
}

}  // namespace barcast
