// The map kernels' vector primitives, one file per instruction set: avx512.h where the compiler
// targets AVX-512F (HGG_NATIVE on such a machine), portable.h everywhere else. Both give the same
// values bit for bit: every primitive is a comparison, a selection or one correctly rounded
// operation, so the model a build trains does not depend on which file it took (the CI suite
// runs on both builds). src/map.cpp writes its kernels once, on these.
#pragma once

#include <cstdint>
#include <cstring>

#include "hgg/map.h"

namespace hgg::simd {

// kBlock floats as one value: GCC and Clang map it to one AVX-512 register, two AVX2 registers or
// four SSE registers, with the same lane-wise arithmetic on each.
typedef float Lanes __attribute__((vector_size(64)));
typedef std::int32_t IndexLanes __attribute__((vector_size(64)));
static_assert(NeuronGrid::kBlock * sizeof(float) == sizeof(Lanes));
static_assert(NeuronGrid::kBlock * sizeof(std::int32_t) == sizeof(IndexLanes));

inline Lanes load(const float* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
inline void store(float* p, Lanes v) { std::memcpy(p, &v, sizeof v); }

}  // namespace hgg::simd

// Each defines, in hgg::simd:
//   const char kInstructionSet[];          the file's name, for diagnostics
//   Lanes broadcast(float x);              x in every lane
//   template <bool kOnFmaPipe> Lanes minus(Lanes x, Lanes w);   x - w, bit for bit
//   int find_first(const float* d, int begin, int end, float value);
//       the first index in [begin, end) whose value equals value, or -1
//   Lanes gather(const float* base, IndexLanes index);   base[index[l]] in lane l
//   Lanes lane_min(Lanes a, Lanes b);      a < b ? a : b in each lane (the trajectory layer's
//       costs hold no NaN)
//   class SmallestTwo;  constructed on d[begin, n): smallest(), the smallest value (NaN never
//       counts; +inf if there is none), and smallest_without(i), the smallest value at any
//       position but i, where i holds smallest() and is the first that does.
#if defined(__AVX512F__)
#include "avx512.h"
#else
#include "portable.h"
#endif
