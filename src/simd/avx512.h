// The map kernels' primitives on AVX-512F intrinsics (src/simd/simd.h states what each gives;
// portable.h gives the same values).
#pragma once

#include <immintrin.h>

#include <limits>

namespace hgg::simd {

inline constexpr char kInstructionSet[] = "avx512";

inline Lanes broadcast(float x) { return static_cast<Lanes>(_mm512_set1_ps(x)); }

// x - w, bit for bit, computed either by a subtraction (on the FP-add pipes) or as the fused
// -(w * 1) + x (on the FMA pipes): w * 1 is exact and the fused operation rounds x - w once, as
// the subtraction does. The distance kernels issue a subtract, a multiply and an add per
// neuron-dimension; with every subtract on the add pipes those pipes carry two thirds of the
// work, so the kernels alternate the two forms and keep all four pipes busy.
template <bool kOnFmaPipe>
inline Lanes minus(Lanes x, Lanes w) {
  if constexpr (kOnFmaPipe) {
    __m512 one = _mm512_set1_ps(1.0f);
    asm("" : "+v"(one));  // keep the compiler from folding the fused form back to a subtract
    return static_cast<Lanes>(
        _mm512_fnmadd_ps(static_cast<__m512>(w), one, static_cast<__m512>(x)));
  }
  return x - w;
}

inline Lanes gather(const float* base, IndexLanes index) {
  __m512i i;
  std::memcpy(&i, &index, sizeof i);  // the same 16 int32 lanes, as the intrinsic's type
  // The masked form with every lane on: the plain one starts from _mm512_undefined_ps, which
  // GCC 12 warns of as uninitialised.
  return static_cast<Lanes>(_mm512_mask_i32gather_ps(_mm512_setzero_ps(), 0xFFFF, i, base, 4));
}

inline Lanes lane_min(Lanes a, Lanes b) { return a < b ? a : b; }  // vminps: a < b ? a : b

inline int find_first(const float* d, int begin, int end, float value) {
  const __m512 v = _mm512_set1_ps(value);
  int i = begin;
  for (; i + 64 <= end; i += 64) {  // one branch per four vectors
    const __mmask16 k0 = _mm512_cmpeq_ps_mask(_mm512_loadu_ps(d + i), v);
    const __mmask16 k1 = _mm512_cmpeq_ps_mask(_mm512_loadu_ps(d + i + 16), v);
    const __mmask16 k2 = _mm512_cmpeq_ps_mask(_mm512_loadu_ps(d + i + 32), v);
    const __mmask16 k3 = _mm512_cmpeq_ps_mask(_mm512_loadu_ps(d + i + 48), v);
    if ((k0 | k1 | k2 | k3) == 0) continue;
    if (k0) return i + __builtin_ctz(k0);
    if (k1) return i + 16 + __builtin_ctz(k1);
    if (k2) return i + 32 + __builtin_ctz(k2);
    return i + 48 + __builtin_ctz(k3);
  }
  for (; i + 16 <= end; i += 16)
    if (const __mmask16 k = _mm512_cmpeq_ps_mask(_mm512_loadu_ps(d + i), v))
      return i + __builtin_ctz(k);
  if (i < end) {
    const auto tail = static_cast<__mmask16>((1u << (end - i)) - 1);
    if (const __mmask16 k = _mm512_mask_cmpeq_ps_mask(tail, _mm512_maskz_loadu_ps(tail, d + i), v))
      return i + __builtin_ctz(k);
  }
  return -1;
}

// One pass keeps, in each lane l, the two smallest values at positions p = l (mod 16) from begin
// (four pairs of vectors, so that the minima do not wait on each other; NaN never enters:
// min(v, m) keeps m, and max(m, v) gives the NaN, which min(.., second) drops). The runner-up's
// value is then the smallest of the other lanes' firsts and the winner's lane's second.
class SmallestTwo {
 public:
  SmallestTwo(const float* d, int begin, int n) : begin_(begin) {
    const __m512 infs = _mm512_set1_ps(std::numeric_limits<float>::infinity());
    __m512 a[4] = {infs, infs, infs, infs}, b[4] = {infs, infs, infs, infs};
    auto fold = [](__m512 v, __m512& m1, __m512& m2) {
      const __m512 larger = _mm512_max_ps(m1, v);
      m1 = _mm512_min_ps(v, m1);
      m2 = _mm512_min_ps(larger, m2);
    };
    int i = begin;
    for (; i + 64 <= n; i += 64)
      for (int g = 0; g < 4; ++g) fold(_mm512_loadu_ps(d + i + 16 * g), a[g], b[g]);
    for (int g = 0; i < n; ++g, i += 16) {
      const auto valid = static_cast<__mmask16>(n - i >= 16 ? 0xffff : (1u << (n - i)) - 1);
      fold(_mm512_mask_loadu_ps(infs, valid, d + i), a[g], b[g]);
    }
    auto merge = [](__m512& x1, __m512& x2, __m512 y1, __m512 y2) {
      const __m512 larger = _mm512_max_ps(x1, y1);
      x1 = _mm512_min_ps(x1, y1);
      x2 = _mm512_min_ps(larger, _mm512_min_ps(x2, y2));
    };
    merge(a[0], b[0], a[1], b[1]);
    merge(a[2], b[2], a[3], b[3]);
    merge(a[0], b[0], a[2], b[2]);
    first_ = a[0];
    second_ = b[0];
  }
  float smallest() const { return _mm512_reduce_min_ps(first_); }
  float smallest_without(int i) const {
    const auto bit = static_cast<__mmask16>(1u << ((i - begin_) % 16));
    return _mm512_reduce_min_ps(_mm512_mask_mov_ps(first_, bit, second_));
  }

 private:
  int begin_;
  __m512 first_, second_;
};

}  // namespace hgg::simd
