#include "hgg/growing_grid.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <stdexcept>

#include "detail/fault_injection.h"
#include "detail/team.h"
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

long insertion_interval(const GrowingGridParams& p, std::size_t inputs_per_epoch) {
  return p.insertion_interval > 0
             ? p.insertion_interval
             : std::max<long>(
                   1, std::lround(p.insertion_fraction * static_cast<double>(inputs_per_epoch)));
}

int neighbourhood(const NeuronGrid& grid, int winner, double alpha, double neighbour_factor,
                  int* neurons, float* rates) {
  const int cols = grid.cols(), row = winner / cols, col = winner % cols;
  const auto a = static_cast<float>(alpha);
  const auto an = static_cast<float>(alpha * neighbour_factor);
  int n = 0;
  auto add = [&](int i, float rate) {
    neurons[n] = i;
    rates[n++] = rate;
  };
  add(winner, a);
  if (row > 0) add(winner - cols, an);
  if (row + 1 < grid.rows()) add(winner + cols, an);
  if (col > 0) add(winner - 1, an);
  if (col + 1 < cols) add(winner + 1, an);
  return n;
}

double fine_tuned_rate(double alpha, const GrowingGridParams& p) {
  return std::max(p.min_learning_rate, p.fine_tune_decay * alpha);
}

void GrowingGrid::restore(NeuronGrid grid, std::vector<EpochStats> stats,
                          std::vector<InsertionEvent> insertions, int growth_epochs) {
  if (!stats.empty() && (stats.back().rows != grid.rows() || stats.back().cols != grid.cols()))
    throw std::invalid_argument("GrowingGrid::restore: the grid is not the last epoch's shape");
  if (growth_epochs < 0 || growth_epochs > static_cast<int>(stats.size()))
    throw std::invalid_argument("GrowingGrid::restore: growth_epochs outside the epochs recorded");
  grid_ = std::move(grid);
  stats_ = std::move(stats);
  insertions_ = std::move(insertions);
  growth_epochs_ = growth_epochs;
  step_ = insertions_.empty() ? 0 : insertions_.back().step;
}

void GrowingGrid::start(const TrainingSet& set) {
  validate(set);
  grid_ = NeuronGrid(2, 2, set.dim);
  initialise(grid_, params_.init, set, derive_seed(params_.seed, 1));
  stats_.clear();
  insertions_.clear();
  growth_epochs_ = 0;
  step_ = 0;
}

void GrowingGrid::fit_reference(const TrainingSet& set, const EpochCallback& on_epoch) {
  const detail::SubnormalsAsZero subnormals_as_zero;  // as fit's threads (float_env.h)
  // 1. A 2 x 2 grid, every local counter 0.
  start(set);
  Random order_rng(derive_seed(params_.seed, 2));
  const long lambda = insertion_interval(params_, set.rows);
  std::vector<long> lc(4, 0);
  bool growing = true;
  double alpha = params_.learning_rate;
  long since_insertion = 0;
  std::vector<std::size_t> order(set.blocks.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<float> distance, weights(static_cast<std::size_t>(set.dim));
  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    EpochTally tally;
    // 2. The sequences in a seeded random order, each one's frames in time order.
    order_rng.shuffle(order);
    for (std::size_t b : order)
      for (std::size_t r = set.blocks[b].first; r < set.blocks[b].second; ++r) {
        const float* x = set.row(r);
        // 3. The winner: the nearest neuron by the reference distance (ties: the lowest index).
        distance.resize(static_cast<std::size_t>(grid_.size()));
        for (int n = 0; n < grid_.size(); ++n) {
          grid_.get(n, weights.data());
          distance[static_cast<std::size_t>(n)] = squared_distance(x, weights.data(), set.dim);
        }
        const Winner w = NeuronGrid::winner_of(distance.data(), grid_.size());
        tally.add(grid_, w);
        tally.local_counter(++lc[static_cast<std::size_t>(w.index)]);
        ++step_;
        // 4. The winner and its direct neighbours move towards the input (eq 11).
        int neurons[5];
        float rates[5];
        const int moved =
            neighbourhood(grid_, w.index, alpha, params_.neighbour_factor, neurons, rates);
        for (int i = 0; i < moved; ++i) grid_.pull(neurons[i], x, rates[i]);
        // 5. Every lambda inputs, growth; once it can go no further, fine-tuning.
        if (growing) {
          if (++since_insertion == lambda) {
            since_insertion = 0;
            if (!grow(lc)) {
              growing = false;
              growth_epochs_ = epoch;
            }
          }
        } else {
          alpha = fine_tuned_rate(alpha, params_);
        }
      }
    // 6. The epoch's statistics.
    EpochStats s = tally.finish(epoch, grid_, set.rows);
    s.growing = growing;
    s.learning_rate = alpha;
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

bool GrowingGrid::grow(std::vector<long>& lc) {
  detail::maybe_fail_growth();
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

void GrowingGrid::fit(const TrainingSet& set, const EpochCallback& on_epoch) {
  start(set);
  Random order_rng(derive_seed(params_.seed, 2));

  const long lambda = insertion_interval(params_, set.rows);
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
  // A failure inside the parallel region (the team's set-up, an insertion's allocation): kept
  // here and rethrown after it, once every thread has left it at the same barrier. An exception
  // leaving an OpenMP region would end the process.
  std::exception_ptr failure;
  std::unique_ptr<detail::SpinBarrier> barrier;
  std::unique_ptr<detail::WinnerExchange> exchange;  // lives across epochs: its round numbers go on
  long base_rounds = 0, base_sleeps = 0;             // the exchange's counts at the epoch's start
  long window_rounds = 0, window_sleeps = 0;         // since the last decision
  int solo_until = 0;                                // epochs before this one run on one thread

  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    EpochTally tally;
    order_rng.shuffle(order);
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
        try {
          if (!exchange || exchange->team() != team) {
            barrier = std::make_unique<detail::SpinBarrier>(team);
            exchange = std::make_unique<detail::WinnerExchange>(team);
          }
          base_rounds = exchange->rounds();
          base_sleeps = exchange->sleeps();
        } catch (...) {
          failure = std::current_exception();
        }
      }
      bool my_growing = growing;
      double my_alpha = alpha;
      long my_since = since_insertion;
      const float* inputs[kBlock];
      InputLanes lanes;
      int mine[5];
      float rescored[5 * kBlock];
      bool failed = failure != nullptr;  // read by every thread after the single's barrier
      for (std::size_t p = 0; p < sequence.size() && !failed;) {
        // Score the next inputs against the current weights in one pass. An update changes
        // only the winner and its neighbours, so after each update those neurons (and only
        // those) are rescored exactly against the inputs still ahead: the winners are those of
        // scoring every input against every neuron, as the plain online algorithm does.
        const int count = static_cast<int>(
            std::min<std::size_t>(static_cast<std::size_t>(lookahead), sequence.size() - p));
        const int n = grid_.size(), blocks = grid_.padded_size() / kBlock;
        const auto stride = static_cast<std::size_t>(grid_.padded_size());
        const bool shared = team > 1 && static_cast<double>(n) * set.dim >= detail::kSharedWork &&
                            blocks >= 2 * team;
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
            tally.add(grid_, w);
            tally.local_counter(++lc[static_cast<std::size_t>(w.index)]);
            ++step_;
          }
          if (owner) {
            // The paper's step 4, on this thread's neurons only.
            int all[5], changed = 0;
            float all_rates[5], rates[5];
            const int moved =
                neighbourhood(grid_, w.index, my_alpha, params_.neighbour_factor, all, all_rates);
            for (int i = 0; i < moved; ++i)
              if (all[i] >= n0 && all[i] < n1) {  // else another thread's neuron
                rates[changed] = all_rates[i];
                mine[changed++] = all[i];
              }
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
                try {
                  grew_shared = grow(lc);
                  if (!grew_shared) growth_epochs_ = epoch;
                } catch (...) {
                  failure = std::current_exception();
                }
              }
              barrier->wait();
              if (failure) {  // every thread sees it after the same barrier, and leaves
                failed = true;
                break;
              }
              if (grew_shared)
                grew = true;  // every index moved: score the inputs ahead afresh
              else
                my_growing = false;  // the next insertion would exceed gamma: fine-tuning starts
            }
          } else {
            my_alpha = fine_tuned_rate(my_alpha, params_);
          }
        }
        p += static_cast<std::size_t>(j);
      }
      if (tid == 0 && !failed) {
        growing = my_growing;
        alpha = my_alpha;
        since_insertion = my_since;
      }
    }
    if (failure) std::rethrow_exception(failure);

    if (exchange->team() > 1) {
      window_rounds += exchange->rounds() - base_rounds;
      window_sleeps += exchange->sleeps() - base_sleeps;
      if (window_rounds >= detail::kWindow) {
        // Solo for eight windows' worth of inputs (at least detail::kSoloEpochs epochs), so that
        // the windows spent trying two threads again are one in nine.
        const long solo_epochs =
            std::max<long>(detail::kSoloEpochs, 8 * detail::kWindow / static_cast<long>(set.rows));
        if (window_sleeps * detail::kSleepyShare > window_rounds)
          solo_until = epoch + 1 + static_cast<int>(std::min<long>(solo_epochs, params_.epochs));
        window_rounds = window_sleeps = 0;
      }
    }

    EpochStats s = tally.finish(epoch, grid_, set.rows);
    s.growing = growing;
    s.learning_rate = alpha;
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

}  // namespace hgg
