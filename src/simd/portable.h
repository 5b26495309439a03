// The map kernels' primitives in plain C++ (src/simd/simd.h states what each gives); the
// compiler vectorises the lane arithmetic for whatever the target has.
#pragma once

#include <algorithm>
#include <limits>

namespace hgg::simd {

inline constexpr char kInstructionSet[] = "portable";

inline Lanes broadcast(float x) {
  Lanes v;
  for (int l = 0; l < NeuronGrid::kBlock; ++l) v[l] = x;
  return v;
}

template <bool kOnFmaPipe>
inline Lanes minus(Lanes x, Lanes w) {
  return x - w;  // without AVX-512 there is no pipe balance to gain (avx512.h)
}

inline Lanes gather(const float* base, IndexLanes index) {
  Lanes v;
  for (int l = 0; l < NeuronGrid::kBlock; ++l) v[l] = base[index[l]];
  return v;
}

inline Lanes lane_min(Lanes a, Lanes b) { return a < b ? a : b; }

inline int find_first(const float* d, int begin, int end, float value) {
  for (int i = begin; i < end; ++i)
    if (d[i] == value) return i;
  return -1;
}

class SmallestTwo {
 public:
  SmallestTwo(const float* d, int begin, int n) : d_(d), begin_(begin), n_(n) {}
  float smallest() const { return min_value(begin_, n_); }
  float smallest_without(int i) const {
    return std::min(min_value(begin_, i), min_value(i + 1, n_));
  }

 private:
  // The smallest value in d[begin, end), NaN not counting; +inf if there is none.
  float min_value(int begin, int end) const {
    float m = std::numeric_limits<float>::infinity();
    for (int i = begin; i < end; ++i)
      if (d_[i] < m) m = d_[i];
    return m;
  }
  const float* d_;
  int begin_, n_;
};

}  // namespace hgg::simd
