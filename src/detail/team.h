// How the threads that share one growing grid meet: each input's winner agreed by a
// point-to-point exchange, a spinning barrier around insertions, and when to fall back to one
// thread on a busy machine. Speed only: GrowingGrid::fit, which uses them, gives the grid of
// GrowingGrid::fit_reference bit for bit on any number of threads.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <limits>
#include <vector>

#include "hgg/map.h"

namespace hgg::detail {

// One thread's best two neurons for one input, with the number of the round (input) they are
// for, on a cache line of their own.
struct alignas(64) Top2Slot {
  std::atomic<long> round{-1};
  Winner best;
  float second_distance = 0;  // of best.second
};

// The overall winner and runner-up from each thread's best two of its own neurons, by
// (distance, index): what one scan over every neuron finds.
inline Winner merge_top2(const Top2Slot* slots, int count) {
  auto better = [](float v, int i, float u, int k) { return k < 0 || v < u || (v == u && i < k); };
  Winner w;
  w.distance_sq = std::numeric_limits<float>::infinity();
  for (int t = 0; t < count; ++t) {
    const Winner& s = slots[t].best;
    if (s.index >= 0 && better(s.distance_sq, s.index, w.distance_sq, w.index))
      w.index = s.index, w.distance_sq = s.distance_sq;
  }
  if (w.index < 0) {  // every distance is NaN or infinite, as in NeuronGrid::winner_of
    w.index = 0;
    return w;
  }
  // The runner-up is another thread's best or the winner's own thread's second.
  float d2 = std::numeric_limits<float>::infinity();
  for (int t = 0; t < count; ++t) {
    const Winner& s = slots[t].best;
    if (s.index < 0) continue;
    if (s.index != w.index) {
      if (better(s.distance_sq, s.index, d2, w.second)) w.second = s.index, d2 = s.distance_sq;
    } else if (s.second >= 0 && better(slots[t].second_distance, s.second, d2, w.second)) {
      w.second = s.second, d2 = slots[t].second_distance;
    }
  }
  return w;
}

inline void spin_pause() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

// Waits until `a` no longer holds what `still_waiting` rejects: spins `spins` pauses (about 20 ns
// each here), then sleeps on `a` (C++20 atomic wait), counted in `sleepers` so that the writer
// knows to wake it. The writer stores with sequentially consistent order and then reads
// `sleepers`, so either the sleeper sees the new value or the writer sees the sleeper. Returns
// true if it slept.
template <class T, class StillWaiting>
bool spin_then_sleep(std::atomic<T>& a, StillWaiting still_waiting, int spins,
                     std::atomic<int>& sleepers) {
  for (int i = 0; i < spins; ++i) {
    if (!still_waiting(a.load(std::memory_order_acquire))) return false;
    spin_pause();
  }
  sleepers.fetch_add(1, std::memory_order_seq_cst);
  for (T seen; still_waiting(seen = a.load(std::memory_order_seq_cst));)
    a.wait(seen, std::memory_order_seq_cst);
  sleepers.fetch_sub(1, std::memory_order_seq_cst);
  return true;
}

// How the threads that share a map agree on each input's winner. Each thread publishes its best
// two with the round number in the same cache line, and reads the others' lines as soon as their
// round numbers show the same round: one cache-line transfer each way per input. (A barrier
// followed by reading the slots took three: the arrival counter, the generation, the slots.)
// A thread that has spun for a while (another process has the core) sleeps on the slot it awaits
// (C++20 atomic wait), so an oversubscribed machine is not wasted.
class WinnerExchange {
 public:
  explicit WinnerExchange(int team)
      : team_(team), slots_(2 * static_cast<std::size_t>(team)), next_(team) {}
  int team() const { return team_; }
  // Rounds exchanged so far (thread 0's count), and how many times a thread gave up spinning
  // and slept: read between parallel regions.
  long rounds() const { return next_[0].value; }
  long sleeps() const { return sleeps_.load(std::memory_order_relaxed); }
  // Called by every thread of the team once per shared input, in the same order: publish()
  // this thread's best two, then collect() the overall winner. Between the two the thread may
  // prepare the next input while the others' slots are on their way. Two sets of slots
  // alternate: a thread that is ahead writes the next round's set while the others still read
  // this one, and it cannot get two rounds ahead, since that needs their next slots.
  void publish(int tid, const Winner& best, float second_distance) {
    const long round = next_[tid].value;
    Top2Slot& slot = slots_[static_cast<std::size_t>(round & 1) * team_ + tid];
    slot.best = best;
    slot.second_distance = second_distance;
    slot.round.store(round, std::memory_order_seq_cst);
    // Wake sleepers only if there are any: a wake-up is a system call. Both sides use
    // sequentially consistent operations, so either the sleeper sees the new round or this
    // thread sees the sleeper.
    if (sleepers_.load(std::memory_order_seq_cst) > 0) slot.round.notify_all();
  }
  Winner collect(int tid) {
    const long round = next_[tid].value++;
    Top2Slot* set = slots_.data() + static_cast<std::size_t>(round & 1) * team_;
    for (int t = 0; t < team_; ++t)
      if (t != tid) await(set[t].round, round);
    return merge_top2(set, team_);
  }

 private:
  void await(std::atomic<long>& slot_round, long round) {
    // 1000 pauses: 20 us, far longer than an exchange takes when both threads have a core.
    if (spin_then_sleep(
            slot_round, [round](long seen) { return seen != round; }, 1000, sleepers_))
      sleeps_.fetch_add(1, std::memory_order_relaxed);
  }
  struct alignas(64) Counter {
    long value = 0;
  };
  const int team_;
  std::vector<Top2Slot> slots_;
  std::vector<Counter> next_;  // each thread's next round
  alignas(64) std::atomic<int> sleepers_{0};
  std::atomic<long> sleeps_{0};
};

// A barrier for the threads of one team that spins before it sleeps on the generation counter:
// the growing grid's threads meet at two of them around each insertion, while thread 0 grows the
// grid.
class SpinBarrier {
 public:
  explicit SpinBarrier(int team) : team_(team) {}
  void wait() {
    const unsigned generation = generation_.load(std::memory_order_acquire);
    if (arrived_.fetch_add(1, std::memory_order_acq_rel) == team_ - 1) {
      arrived_.store(0, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_seq_cst);
      // Wake sleepers only if there are any: a wake-up is a system call. Both sides use
      // sequentially consistent operations, so either the sleeper sees the new generation or
      // this thread sees the sleeper.
      if (sleepers_.load(std::memory_order_seq_cst) > 0) generation_.notify_all();
      return;
    }
    spin_then_sleep(
        generation_, [generation](unsigned seen) { return seen == generation; }, 4000, sleepers_);
  }

 private:
  const int team_;
  alignas(64) std::atomic<int> arrived_{0};
  alignas(64) std::atomic<unsigned> generation_{0};
  std::atomic<int> sleepers_{0};
};

// Maps smaller than this (neurons x dimension) are trained on one thread: below it an exchange
// per input costs more than the half of the distances it saves.
constexpr double kSharedWork = 32768;

// When another process has one of the cores, each exchange can wait for the scheduler, and two
// threads end up far slower than one (MSR-P2 with two trainings at once: 53 s each, against 7 s
// alone). So the exchanges are counted in windows of at least kWindow inputs: if in more than
// one in kSleepyShare a thread gave up spinning and slept, the next epochs (eight windows'
// worth, at least kSoloEpochs) run on one thread (the result is the same on any number), and
// then two are tried again. Alone, about one exchange in 300 sleeps (the hypervisor takes a core
// now and then), in bursts that now and again cross the threshold: that costs a few epochs at
// one thread's speed.
constexpr long kWindow = 16384;
constexpr long kSleepyShare = 100;
constexpr int kSoloEpochs = 8;

}  // namespace hgg::detail
