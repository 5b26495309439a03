#include "hgg/growing_grid.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>

#include "float_env.h"
#include "hgg/random.h"

namespace hgg {

void validate(const GrowingGridParams& p) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("growing grid: " + what); };
  if (p.max_neurons < 4)
    bad(fmt::format("max_neurons {} is below the initial 2x2 grid", p.max_neurons));
  if (p.insertion_interval < 0) bad("insertion_interval must be >= 0 (0: use insertion_fraction)");
  if (p.insertion_interval == 0 && !(p.insertion_fraction > 0))
    bad("insertion_fraction must be positive");
  if (!(p.learning_rate > 0 && p.learning_rate <= 1)) bad("learning_rate must be in (0, 1]");
  if (!(p.neighbour_factor >= 0 && p.neighbour_factor <= 1))
    bad("neighbour_factor must be in [0, 1]");
  if (!(p.fine_tune_decay > 0 && p.fine_tune_decay <= 1)) bad("fine_tune_decay must be in (0, 1]");
  if (!(p.min_learning_rate >= 0 && p.min_learning_rate <= p.learning_rate))
    bad("min_learning_rate must be in [0, learning_rate]");
  if (p.epochs < 1) bad("epochs must be at least 1");
  if (p.threads < 0) bad("threads must be >= 0 (0: all cores)");
  if (p.lookahead < 1 || p.lookahead > NeuronGrid::kBlock)
    bad(fmt::format("lookahead must be in [1, {}]", NeuronGrid::kBlock));
}

GrowingGrid::GrowingGrid(GrowingGridParams params) : params_(params) { validate(params_); }

bool GrowingGrid::grow(std::vector<long>& lc) {
  NeuronGrid& g = grid_;
  const int q = static_cast<int>(std::max_element(lc.begin(), lc.end()) - lc.begin());
  const int qr = q / g.cols(), qc = q % g.cols();
  // The direct neighbour farthest from q in weight space (ties: lowest index).
  int f = -1;
  float best = -1;
  for (int nb : {q - g.cols(), q - 1, q + 1, q + g.cols()}) {
    if (nb < 0 || nb >= g.size() || !g.adjacent(q, nb)) continue;
    const float d = g.distance_sq_between(q, nb);
    if (d > best) {
      best = d;
      f = nb;
    }
  }
  const bool same_row = (f / g.cols() == qr);
  const int after_rows = same_row ? g.rows() : g.rows() + 1;
  const int after_cols = same_row ? g.cols() + 1 : g.cols();
  if (after_rows * after_cols > params_.max_neurons) return false;
  const long max_lc = lc[q];
  if (same_row)
    g.insert_column_after(std::min(qc, f % g.cols()));
  else
    g.insert_row_after(std::min(qr, f / g.cols()));
  lc.assign(static_cast<std::size_t>(g.size()), 0);
  insertions_.push_back({step_, max_lc, !same_row, g.rows(), g.cols()});
  return true;
}

namespace {

// One thread's best two neurons for one input, with the number of the round (input) they are
// for, on a cache line of their own.
struct alignas(64) Top2Slot {
  std::atomic<long> round{-1};
  Winner best;
  float second_distance = 0;  // of best.second
};

// The overall winner and runner-up from each thread's best two of its own neurons, by
// (distance, index): what one scan over every neuron finds.
Winner merge_top2(const Top2Slot* slots, int count) {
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

}  // namespace

void GrowingGrid::fit(const TrainingSet& set, const EpochCallback& on_epoch) {
  validate(set);
  grid_ = NeuronGrid(2, 2, set.dim);
  initialise(grid_, params_.init, set, derive_seed(params_.seed, 1));
  stats_.clear();
  insertions_.clear();
  growth_epochs_ = 0;
  step_ = 0;
  Random order_rng(derive_seed(params_.seed, 2));

  const long lambda = params_.insertion_interval > 0
                          ? params_.insertion_interval
                          : std::max<long>(1, std::lround(params_.insertion_fraction *
                                                          static_cast<double>(set.rows)));
  constexpr int kBlock = NeuronGrid::kBlock;
  const int lookahead = params_.lookahead;
  const int nthreads = params_.threads > 0 ? params_.threads : omp_get_max_threads();
  std::vector<long> lc(4, 0);
  bool growing = true;
  double alpha = params_.learning_rate;
  long since_insertion = 0;
  std::vector<std::size_t> order(set.blocks.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<std::size_t> sequence;
  sequence.reserve(set.rows);
  // Distances of the inputs ahead: lookahead rows of padded_size() floats. The grid never holds
  // more than max_neurons neurons, so this never reallocates.
  const std::size_t max_padded =
      static_cast<std::size_t>((params_.max_neurons + kBlock - 1) / kBlock * kBlock);
  AlignedFloats distances(static_cast<std::size_t>(lookahead) * max_padded);
  bool grew_shared = false;  // thread 0's growth result, read by all after a barrier
  std::unique_ptr<SpinBarrier> barrier;
  std::unique_ptr<WinnerExchange> exchange;   // lives across epochs: its round numbers go on
  long base_rounds = 0, base_sleeps = 0;      // the exchange's counts at the epoch's start
  long window_rounds = 0, window_sleeps = 0;  // since the last decision
  int solo_until = 0;                         // epochs before this one run on one thread

  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    const auto start = std::chrono::steady_clock::now();
    order_rng.shuffle(order);
    double qe = 0;
    long topo_errors = 0, max_lc = 0;
    // The epoch's inputs in presentation order.
    sequence.clear();
    for (std::size_t b : order)
      for (std::size_t r = set.blocks[b].first; r < set.blocks[b].second; ++r)
        sequence.push_back(r);

    // Each thread owns a range of neuron blocks: it scores the inputs ahead against them, finds
    // its best two for each input, and updates and rescores its own neurons; one exchange per
    // input lets every thread merge the bests into the same winner. Thread 0 alone keeps the
    // counters and grows the grid, between barriers. The learning-rate schedule runs on every
    // thread alike. Small maps run on thread 0 alone.
    const int epoch_threads = epoch < solo_until ? 1 : nthreads;
#pragma omp parallel num_threads(epoch_threads) if (epoch_threads > 1)
    {
      const detail::SubnormalsAsZero subnormals_as_zero;  // float_env.h: why, and why it is exact
      const int tid = omp_get_thread_num(), team = omp_get_num_threads();
#pragma omp single
      {  // the single's end is a barrier
        if (!exchange || exchange->team() != team) {
          barrier = std::make_unique<SpinBarrier>(team);
          exchange = std::make_unique<WinnerExchange>(team);
        }
        base_rounds = exchange->rounds();
        base_sleeps = exchange->sleeps();
      }
      bool my_growing = growing;
      double my_alpha = alpha;
      long my_since = since_insertion;
      const float* inputs[kBlock];
      InputLanes lanes;
      int mine[5];
      float rescored[5 * kBlock];
      for (std::size_t p = 0; p < sequence.size();) {
        // Score the next inputs against the current weights in one pass. An update changes
        // only the winner and its neighbours, so after each update those neurons (and only
        // those) are rescored exactly against the inputs still ahead: the winners are those of
        // scoring every input against every neuron, as the plain online algorithm does.
        const int count = static_cast<int>(
            std::min<std::size_t>(static_cast<std::size_t>(lookahead), sequence.size() - p));
        const int n = grid_.size(), blocks = grid_.padded_size() / kBlock;
        const auto stride = static_cast<std::size_t>(grid_.padded_size());
        const bool shared =
            team > 1 && static_cast<double>(n) * set.dim >= kSharedWork && blocks >= 2 * team;
        const int b0 = shared ? blocks * tid / team : 0;
        const int b1 = shared ? blocks * (tid + 1) / team : (tid == 0 ? blocks : 0);
        const int n0 = std::min(n, b0 * kBlock), n1 = std::min(n, b1 * kBlock);
        const bool owner = n1 > n0;
        for (int j = 0; j < count; ++j)
          inputs[j] = set.row(sequence[p + static_cast<std::size_t>(j)]);
        if (owner) {
          grid_.distances_sq_many_blocks(inputs, count, distances.data(), b0, b1);
          lanes.assign(inputs, count, set.dim);
        }
        int j = 0;
        bool grew = false;
        while (j < count && !grew) {
          const float* x = inputs[j];
          const float* d = distances.data() + static_cast<std::size_t>(j) * stride;
          Winner w;
          if (shared) {
            const Winner mine_best = NeuronGrid::winner_of(d, n0, n1);
            exchange->publish(tid, mine_best, mine_best.second >= 0 ? d[mine_best.second] : 0.0f);
            // While the other slots travel, bring the next input's distances in from L2.
            if (j + 1 < count)
              for (int i = n0; i < n1; i += kBlock) __builtin_prefetch(d + stride + i);
            w = exchange->collect(tid);
          } else if (tid == 0) {
            w = NeuronGrid::winner_of(d, n);
          }
          ++j;
          if (tid == 0) {
            qe += std::sqrt(static_cast<double>(w.distance_sq));
            if (w.second >= 0 && !grid_.adjacent(w.index, w.second)) ++topo_errors;
            const long c_lc = ++lc[static_cast<std::size_t>(w.index)];
            max_lc = std::max(max_lc, c_lc);
            ++step_;
          }
          if (owner) {
            const int cols = grid_.cols(), cr = w.index / cols, cc = w.index % cols;
            const auto a = static_cast<float>(my_alpha);
            const auto an = static_cast<float>(my_alpha * params_.neighbour_factor);
            int changed = 0;
            float rates[5];
            auto update = [&](int i, float rate) {
              if (i < n0 || i >= n1) return;  // another thread's neuron
              rates[changed] = rate;
              mine[changed++] = i;
            };
            update(w.index, a);
            if (cr > 0) update(w.index - cols, an);
            if (cr + 1 < grid_.rows()) update(w.index + cols, an);
            if (cc > 0) update(w.index - 1, an);
            if (cc + 1 < cols) update(w.index + 1, an);
            grid_.pull_some(mine, rates, changed, x);
            // The inputs ahead see the changed neurons as they are now.
            if (j < count && changed > 0) {
              grid_.distances_to_lanes(mine, changed, lanes, rescored);
              for (int c = 0; c < changed; ++c)
                for (int ahead = j; ahead < count; ++ahead)
                  distances[static_cast<std::size_t>(ahead) * stride +
                            static_cast<std::size_t>(mine[c])] = rescored[c * kBlock + ahead];
            }
          }
          if (my_growing) {
            if (++my_since == lambda) {
              my_since = 0;
              barrier->wait();
              if (tid == 0) {
                grew_shared = grow(lc);
                if (!grew_shared) growth_epochs_ = epoch;
              }
              barrier->wait();
              if (grew_shared)
                grew = true;  // every index moved: score the inputs ahead afresh
              else
                my_growing = false;  // the next insertion would exceed gamma: fine-tuning starts
            }
          } else {
            my_alpha = std::max(params_.min_learning_rate, params_.fine_tune_decay * my_alpha);
          }
        }
        p += static_cast<std::size_t>(j);
      }
      if (tid == 0) {
        growing = my_growing;
        alpha = my_alpha;
        since_insertion = my_since;
      }
    }

    if (exchange->team() > 1) {
      window_rounds += exchange->rounds() - base_rounds;
      window_sleeps += exchange->sleeps() - base_sleeps;
      if (window_rounds >= kWindow) {
        // Solo for eight windows' worth of inputs (at least kSoloEpochs epochs), so that the
        // windows spent trying two threads again are one in nine.
        const long solo_epochs =
            std::max<long>(kSoloEpochs, 8 * kWindow / static_cast<long>(set.rows));
        if (window_sleeps * kSleepyShare > window_rounds)
          solo_until = epoch + 1 + static_cast<int>(std::min<long>(solo_epochs, params_.epochs));
        window_rounds = window_sleeps = 0;
      }
    }

    EpochStats s;
    s.epoch = epoch;
    s.rows = grid_.rows();
    s.cols = grid_.cols();
    s.growing = growing;
    s.max_local_counter = max_lc;
    s.quantisation_error = qe / static_cast<double>(set.rows);
    s.topographic_error = static_cast<double>(topo_errors) / static_cast<double>(set.rows);
    s.learning_rate = alpha;
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

}  // namespace hgg
