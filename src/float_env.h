// The floating-point environment of hgg's training loops.
#pragma once

#if defined(__SSE__) || defined(_M_X64)
#include <xmmintrin.h>
#define HGG_HAS_MXCSR 1
#endif

namespace hgg::detail {

// While alive, the calling thread treats subnormal floats as zero, on input (DAZ) and on output
// (FTZ); the previous setting comes back when it goes. Why: a map's weights on a feature that is
// always 0 (the ego frame's origin joint) decay towards 0 by a factor per update, through the
// subnormal range, and a SOM's far-neighbour rates exp(-d^2 / 2r^2) fall into it once the radius
// is small. On Intel cores every operation on a subnormal takes a microcode assist: the online
// SOM ran 20x slower on them than on AMD cores (Florence3D, 1600 epochs: 430 s against 18 s).
// Subnormal weights add nothing to any distance (their squares are 0 in float either way) and
// subnormal rates move no weight of normal size, so winners, and every weight of normal size,
// are the same with or without it; the subnormal weights become 0.
class SubnormalsAsZero {
 public:
  SubnormalsAsZero() {
#ifdef HGG_HAS_MXCSR
    saved_ = _mm_getcsr();
    _mm_setcsr(saved_ | 0x8040u);  // FTZ (bit 15) and DAZ (bit 6)
#endif
  }
  ~SubnormalsAsZero() {
#ifdef HGG_HAS_MXCSR
    _mm_setcsr(saved_);
#endif
  }
  SubnormalsAsZero(const SubnormalsAsZero&) = delete;
  SubnormalsAsZero& operator=(const SubnormalsAsZero&) = delete;

 private:
  unsigned saved_ = 0;
};

}  // namespace hgg::detail
