// Test-only fault injection: makes a chosen step fail on demand, so that the tests can check
// that a failure inside a parallel region leaves it as an exception (never std::terminate) and
// leaves the other threads free. Zero (the default) injects nothing; the cost is one relaxed
// atomic load per growth step, thousands per fit.
#pragma once

#include <atomic>
#include <new>

namespace hgg::detail {

// > 0: the growing grid's insertion that counts it down to 0 throws std::bad_alloc, as running out
// of memory while the grid grows would.
inline std::atomic<long> fail_growth_after{0};

inline void maybe_fail_growth() {
  if (fail_growth_after.load(std::memory_order_relaxed) > 0 &&
      fail_growth_after.fetch_sub(1, std::memory_order_relaxed) == 1)
    throw std::bad_alloc();
}

}  // namespace hgg::detail
