// Growing grid and SOM: winner search, insertion, growth limit, counters, schedules.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "detail/fault_injection.h"  // src/
#include "hgg/growing_grid.h"
#include "hgg/random.h"
#include "hgg/som.h"

namespace hgg {
namespace {

std::vector<float> random_data(std::size_t rows, int dim, std::uint64_t seed, double scale = 1.0) {
  Random rng(seed);
  std::vector<float> v(rows * dim);
  for (auto& x : v) x = static_cast<float>(scale * rng.uniform());
  return v;
}

TEST(NeuronGrid, WinnerIsTheBruteForceArgmin) {
  for (int dim : {1, 3, 12, 17, 60, 181}) {
    NeuronGrid g(7, 9, dim);
    g.set_weights(random_data(63, dim, 1 + dim));
    const auto xs = random_data(200, dim, 100 + dim);
    for (int i = 0; i < 200; ++i) {
      const float* x = &xs[static_cast<std::size_t>(i) * dim];
      const Winner w = g.winner(x);
      // Brute force in double precision: the winner's distance is the minimum (up to float
      // rounding of the kernel), and the lowest index among exact ties.
      double best = 1e300;
      int best_index = -1;
      std::vector<double> d(63);
      for (int n = 0; n < 63; ++n) {
        double s = 0;
        for (int k = 0; k < dim; ++k) s += std::pow(double(x[k]) - g.weight(n, k), 2);
        d[n] = s;
        if (s < best) best = s, best_index = n;
      }
      EXPECT_NEAR(d[w.index], best, 1e-5 * (1 + best)) << "dim " << dim;
      // Where the minimum is clearly separated the indices agree exactly.
      std::vector<double> sorted = d;
      std::sort(sorted.begin(), sorted.end());
      if (sorted[1] - sorted[0] > 1e-4 * (1 + best)) {
        EXPECT_EQ(w.index, best_index);
        EXPECT_EQ(d[w.second], sorted[1]);
      }
      // And it is exactly the argmin of the plain reference kernel (ties: lowest index), with
      // bit-identical distances.
      const std::vector<float> weights = g.weights();
      std::vector<float> fast(63);
      g.distances_sq(x, fast.data());
      int exact = 0;
      float exact_d = squared_distance(x, &weights[0], dim);
      for (int n = 0; n < 63; ++n) {
        const float r = squared_distance(x, &weights[static_cast<std::size_t>(n) * dim], dim);
        EXPECT_EQ(fast[n], r);
        EXPECT_EQ(g.distance_sq(x, n), r);
        if (r < exact_d) exact = n, exact_d = r;
      }
      EXPECT_EQ(w.index, exact);
      EXPECT_EQ(w.distance_sq, exact_d);
    }
  }
}

TEST(NeuronGrid, WinnersAreWinnerInputByInput) {
  // Coarse values make exact ties common (lowest index wins, and the runner-up's rule matters);
  // some inputs are NaN or infinite in one coordinate. Counts cross the 16-input passes.
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  for (int dim : {1, 12, 60}) {
    for (const auto& [rows, cols] : {std::pair{7, 9}, std::pair{30, 31}}) {
      NeuronGrid g(rows, cols, dim);
      auto w = random_data(static_cast<std::size_t>(rows) * cols, dim, 7 + dim);
      for (auto& v : w) v = std::round(2 * v) / 2;
      g.set_weights(w);
      auto xs = random_data(40, dim, 300 + dim);
      for (auto& v : xs) v = std::round(2 * v) / 2;
      xs[static_cast<std::size_t>(3) * dim] = nan;
      xs[static_cast<std::size_t>(20) * dim + dim - 1] = inf;
      for (std::size_t count : {1, 15, 16, 17, 40}) {
        std::vector<Winner> out(count);
        g.winners(xs.data(), count, out.data());
        for (std::size_t r = 0; r < count; ++r) {
          const Winner one = g.winner(&xs[r * dim]);
          EXPECT_EQ(out[r].index, one.index) << dim << " " << rows << " " << r;
          EXPECT_EQ(out[r].second, one.second) << dim << " " << rows << " " << r;
          EXPECT_EQ(out[r].distance_sq, one.distance_sq) << dim << " " << rows << " " << r;
        }
      }
    }
  }
}

TEST(NeuronGrid, ManyInputKernelsAreBitIdenticalToTheReference) {
  for (int dim : {1, 3, 12, 17, 60, 181}) {
    NeuronGrid g(7, 9, dim);  // 63 neurons: four blocks, the last one padded
    g.set_weights(random_data(63, dim, 1 + dim));
    const std::vector<float> weights = g.weights();
    const auto xs = random_data(16, dim, 200 + dim);
    const float* inputs[16];
    for (int j = 0; j < 16; ++j) inputs[j] = &xs[static_cast<std::size_t>(j) * dim];
    auto reference = [&](int j, int n) {
      return squared_distance(inputs[j], &weights[static_cast<std::size_t>(n) * dim], dim);
    };
    for (int count : {1, 5, 8, 13, 16})
      for (int threads : {1, 2}) {
        std::vector<float> d(static_cast<std::size_t>(count) * g.padded_size(), -1.0f);
        g.distances_sq_many(inputs, count, d.data(), threads);
        for (int j = 0; j < count; ++j) {
          const float* dj = &d[static_cast<std::size_t>(j) * g.padded_size()];
          for (int n = 0; n < 63; ++n) ASSERT_EQ(dj[n], reference(j, n)) << dim << " " << j;
          const Winner a = NeuronGrid::winner_of(dj, g.size()), b = g.winner(inputs[j]);
          EXPECT_EQ(a.index, b.index);
          EXPECT_EQ(a.second, b.second);
          EXPECT_EQ(a.distance_sq, b.distance_sq);
        }
      }
    InputLanes lanes;
    lanes.assign(inputs, 11, dim);
    const std::vector<int> neurons = {62, 0, 17, 16, 5, 33, 40};
    for (int count = 1; count <= 7; ++count) {
      std::vector<float> out(static_cast<std::size_t>(count) * NeuronGrid::kBlock);
      g.distances_to_lanes(neurons.data(), count, lanes, out.data());
      for (int c = 0; c < count; ++c)
        for (int j = 0; j < 11; ++j)
          ASSERT_EQ(out[static_cast<std::size_t>(c) * NeuronGrid::kBlock + j],
                    reference(j, neurons[c]));
    }
  }
}

TEST(NeuronGrid, PullSomeIsPullNeuronByNeuron) {
  // Sets of neurons sharing blocks and not, more blocks than one pass takes (8), and the
  // growing grid's neighbourhoods: the weights must match pull() bit for bit.
  for (int dim : {1, 12, 61}) {
    const int rows = 9, cols = 23;  // 207 neurons: 13 blocks, the last one partial
    NeuronGrid a(rows, cols, dim), b(rows, cols, dim);
    const auto w = random_data(static_cast<std::size_t>(rows) * cols, dim, 5 + dim);
    a.set_weights(w);
    b.set_weights(w);
    Random rng(11 + dim);
    const auto xs = random_data(60, dim, 17 + dim, 3.0);
    for (int t = 0; t < 60; ++t) {
      std::vector<int> neurons;
      std::vector<float> rates;
      const int count = 1 + static_cast<int>(rng.below(14));
      while (static_cast<int>(neurons.size()) < count) {
        const int i = static_cast<int>(rng.below(static_cast<std::uint64_t>(rows) * cols));
        if (std::find(neurons.begin(), neurons.end(), i) != neurons.end()) continue;
        neurons.push_back(i);
        rates.push_back(static_cast<float>(rng.uniform()));
      }
      const float* x = &xs[static_cast<std::size_t>(t) * dim];
      a.pull_some(neurons.data(), rates.data(), count, x);
      for (int c = 0; c < count; ++c) b.pull(neurons[static_cast<std::size_t>(c)], x, rates[c]);
      ASSERT_EQ(a.weights(), b.weights()) << "dim " << dim << " trial " << t;
    }
  }
}

// winner_of against the plainest possible reference, on values drawn from a small set so that
// ties are common, with +inf and NaN among them, over every length and offset that exercises
// the unrolled, single-vector and masked-tail parts of its passes.
TEST(NeuronGrid, WinnerOfIsTheLexicographicArgminAndRunnerUp) {
  const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf("");
  const float values[] = {0.5f, 1.0f, 1.0f, 2.0f, 3.0f, inf, nan};
  hgg::Random rng(7);
  auto reference = [inf](const std::vector<float>& d, int begin, int n, int skip) {
    int best = -1;
    for (int i = begin; i < n; ++i)
      if (i != skip && d[i] < inf && (best < 0 || d[i] < d[best])) best = i;
    return best;  // strict comparison in index order: ties keep the lowest index
  };
  int trials = 0, with_second = 0;
  for (int n = 1; n <= 230; ++n)
    for (int begin : {0, 1, 16, 37}) {
      if (begin >= n) continue;
      for (int rep = 0; rep < 6; ++rep) {
        std::vector<float> d(static_cast<std::size_t>(n));
        // Some trials draw only from the large values, so that the minimum is often unique,
        // others only +inf and NaN.
        const int lo = rep == 4 ? 3 : (rep == 5 ? 5 : 0);
        for (auto& v : d) v = values[lo + static_cast<int>(rng.uniform() * (7 - lo)) % (7 - lo)];
        const Winner w = NeuronGrid::winner_of(d.data(), begin, n);
        const int first = reference(d, begin, n, -1);
        ++trials;
        if (first < 0) {
          EXPECT_EQ(w.index, begin == 0 ? 0 : -1) << n << " " << begin;
          EXPECT_EQ(w.distance_sq, inf);
          EXPECT_EQ(w.second, -1);
          continue;
        }
        ASSERT_EQ(w.index, first) << n << " " << begin << " " << rep;
        EXPECT_EQ(w.distance_sq, d[first]);
        const int second = reference(d, begin, n, first);
        with_second += second >= 0;
        ASSERT_EQ(w.second, second) << n << " " << begin << " " << rep;
      }
    }
  EXPECT_GT(with_second, trials / 2);  // the runner-up path was exercised, not only the winner
}

TEST(NeuronGrid, TiesGoToTheLowestIndex) {
  NeuronGrid g(2, 2, 2);
  g.set_weights({1, 0, 0, 1, 1, 0, 0, 1});  // neurons 0 and 2 identical, 1 and 3 identical
  const float x[2] = {1, 0};
  EXPECT_EQ(g.winner(x).index, 0);
  const float y[2] = {0, 1};
  EXPECT_EQ(g.winner(y).index, 1);
}

TEST(NeuronGrid, ActivityIsNormalisedAndDoesNotUnderflow) {
  NeuronGrid g(1, 3, 1);
  g.set_weights({0, 1000, 5});
  const float x[1] = {0};
  double a[3];
  g.activity(x, {1e-3, 10, false}, a);  // exp(-10 * 1000 / 1e-3) underflows without the log domain
  EXPECT_EQ(a[0], 1.0);
  EXPECT_EQ(a[1], 0.0);
  g.activity(x, {10, 2, false}, a);
  EXPECT_NEAR(a[2], std::exp(-2 * 5 / 10.0), 1e-12);
  g.activity(x, {10, 2, true}, a);
  EXPECT_NEAR(a[2], std::exp(-2 * 25 / 10.0), 1e-12);
}

// A 2x3 grid whose neuron `q` has the largest counter.
GrowingGrid grid_for_growth(const std::vector<float>& weights, int rows, int cols,
                            int max_neurons = 100) {
  GrowingGridParams p;
  p.max_neurons = max_neurons;
  GrowingGrid gg(p);
  gg.grid() = NeuronGrid(rows, cols, 1);
  gg.grid().set_weights(weights);
  return gg;
}

TEST(GrowingGrid, InsertsAColumnBetweenMaxCounterAndItsFarthestRowNeighbour) {
  // Row-major 2x3, dim 1. q = neuron 1 (row 0, col 1); neighbours: 0 (w 0), 2 (w 10), 4 (w 2).
  GrowingGrid gg = grid_for_growth({0, 1, 10, 3, 2, 7}, 2, 3);
  std::vector<long> lc{1, 9, 2, 0, 3, 1};
  ASSERT_TRUE(gg.grow(lc));
  const NeuronGrid& g = gg.grid();
  ASSERT_EQ(g.rows(), 2);
  ASSERT_EQ(g.cols(), 4);  // same row -> a new column, between columns 1 and 2
  const std::vector<float> expected{0, 1, 5.5f, 10, 3, 2, 4.5f, 7};  // means of left and right
  EXPECT_EQ(g.weights(), expected);
  EXPECT_EQ(lc, std::vector<long>(8, 0));  // every counter reset
  ASSERT_EQ(gg.insertions().size(), 1u);
  EXPECT_FALSE(gg.insertions()[0].row);
  EXPECT_EQ(gg.insertions()[0].max_local_counter, 9);
}

TEST(GrowingGrid, InsertsARowBetweenMaxCounterAndItsFarthestColumnNeighbour) {
  // 3x2, q = neuron 2 (row 1, col 0): neighbours 0 (w 0), 3 (w 1), 4 (w 9) -> 4 is farthest.
  GrowingGrid gg = grid_for_growth({0, 5, 1, 1, 9, 4}, 3, 2);
  std::vector<long> lc{0, 0, 5, 1, 2, 0};
  ASSERT_TRUE(gg.grow(lc));
  const NeuronGrid& g = gg.grid();
  ASSERT_EQ(g.rows(), 4);  // same column -> a new row, between rows 1 and 2
  ASSERT_EQ(g.cols(), 2);
  const std::vector<float> expected{0, 5, 1, 1, 5, 2.5f, 9, 4};
  EXPECT_EQ(g.weights(), expected);
  EXPECT_TRUE(gg.insertions()[0].row);
}

TEST(GrowingGrid, RefusesAnInsertionBeyondGamma) {
  GrowingGrid gg = grid_for_growth({0, 1, 10, 3, 2, 7}, 2, 3, 7);
  std::vector<long> lc{1, 9, 2, 0, 3, 1};
  const auto before = gg.grid().weights();
  EXPECT_FALSE(gg.grow(lc));  // a column would make 8 > 7
  EXPECT_EQ(gg.grid().weights(), before);
  EXPECT_EQ(lc[1], 9);
}

TEST(GrowingGrid, NeverExceedsGammaAndFineTuningDecaysToTheFloor) {
  const auto data = random_data(300, 4, 7);
  TrainingSet set{data.data(), 300, 4, {}};
  for (std::size_t b = 0; b < 300; b += 10) set.blocks.emplace_back(b, b + 10);
  for (int gamma : {4, 11, 30}) {
    GrowingGridParams p;
    p.max_neurons = gamma;
    p.epochs = 40;
    p.insertion_interval = 50;
    p.fine_tune_decay = 0.99;
    GrowingGrid gg(p);
    gg.fit(set);
    ASSERT_EQ(gg.stats().size(), 40u);
    for (const auto& s : gg.stats()) EXPECT_LE(s.rows * s.cols, gamma);
    EXPECT_GT(gg.growth_epochs(), 0);
    const auto& last = gg.stats().back();
    EXPECT_FALSE(last.growing);
    EXPECT_DOUBLE_EQ(last.learning_rate, p.min_learning_rate);  // 0.99^n reaches 0.01 quickly
    // While growing the rate stays alpha.
    for (const auto& s : gg.stats())
      if (s.growing) EXPECT_DOUBLE_EQ(s.learning_rate, p.learning_rate);
    // Growth stopped only because the next insertion would pass gamma.
    const int r = last.rows, c = last.cols;
    EXPECT_TRUE((r + 1) * c > gamma || r * (c + 1) > gamma);
  }
}

TEST(GrowingGrid, SameSeedSameGrid) {
  const auto data = random_data(200, 3, 9);
  const TrainingSet set = rows_as_blocks(data.data(), 200, 3);
  GrowingGridParams p;
  p.max_neurons = 20;
  p.epochs = 10;
  p.seed = 5;
  GrowingGrid a(p), b(p);
  a.fit(set);
  b.fit(set);
  EXPECT_EQ(a.grid().weights(), b.grid().weights());
  p.seed = 6;
  GrowingGrid c(p);
  c.fit(set);
  EXPECT_NE(a.grid().weights(), c.grid().weights());
}

// A feature that is always 0 (the ego frame's origin joint) pulls its weights towards 0 by a
// factor per update; without flushing they pass through the subnormal range, where every
// operation on them takes a microcode assist on Intel cores (20x slower training). Trained
// weights hold no subnormal value, and the other features' weights are what they would be.
TEST(GrowingGrid, TrainingLeavesNoSubnormalWeights) {
  auto data = random_data(300, 4, 21);
  for (std::size_t r = 0; r < 300; ++r) data[r * 4 + 2] = 0.0f;  // feature 2: always 0
  const TrainingSet set = rows_as_blocks(data.data(), 300, 4);
  auto subnormal = [](float w) {
    return w != 0 && std::abs(w) < std::numeric_limits<float>::min();
  };
  GrowingGridParams p;
  p.max_neurons = 16;
  p.epochs = 200;
  GrowingGrid gg(p);
  gg.fit(set);
  const auto w = gg.grid().weights();
  EXPECT_EQ(std::count_if(w.begin(), w.end(), subnormal), 0);
  SomParams s;
  s.rows = s.cols = 4;
  s.epochs = 200;
  Som som(s);
  som.fit(set);
  const auto v = som.grid().weights();
  EXPECT_EQ(std::count_if(v.begin(), v.end(), subnormal), 0);
  // The weights on feature 2 did decay: to the edge of the normal range, not beyond it.
  for (int i = 0; i < som.grid().size(); ++i) {
    float row[4];
    som.grid().get(i, row);
    EXPECT_LT(std::abs(row[2]), 1e-30f);
  }
}

// The growing grid as docs/ALGORITHM.md states it, written plainly: every input scored against
// every neuron with the reference distance, then the updates. The same seeds, the same steps.
GrowingGrid plain_growing_grid(const GrowingGridParams& p, const TrainingSet& set) {
  GrowingGrid gg(p);
  NeuronGrid& g = gg.grid();
  g = NeuronGrid(2, 2, set.dim);
  initialise(g, p.init, set, derive_seed(p.seed, 1));
  Random order_rng(derive_seed(p.seed, 2));
  std::vector<std::size_t> order(set.blocks.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::vector<long> lc(4, 0);
  bool growing = true;
  double alpha = p.learning_rate;
  long since = 0;
  for (int epoch = 1; epoch <= p.epochs; ++epoch) {
    order_rng.shuffle(order);
    for (std::size_t b : order)
      for (std::size_t r = set.blocks[b].first; r < set.blocks[b].second; ++r) {
        const float* x = set.row(r);
        const std::vector<float> w = g.weights();
        int best = 0;
        float best_d = squared_distance(x, w.data(), set.dim);
        for (int n = 1; n < g.size(); ++n) {
          const float d = squared_distance(x, &w[static_cast<std::size_t>(n) * set.dim], set.dim);
          if (d < best_d) best = n, best_d = d;
        }
        ++lc[best];
        const int cols = g.cols(), cr = best / cols, cc = best % cols;
        const auto a = static_cast<float>(alpha);
        const auto an = static_cast<float>(alpha * p.neighbour_factor);
        g.pull(best, x, a);
        if (cr > 0) g.pull(best - cols, x, an);
        if (cr + 1 < g.rows()) g.pull(best + cols, x, an);
        if (cc > 0) g.pull(best - 1, x, an);
        if (cc + 1 < cols) g.pull(best + 1, x, an);
        if (growing) {
          if (++since == p.insertion_interval) {
            since = 0;
            if (!gg.grow(lc)) growing = false;
          }
        } else {
          alpha = std::max(p.min_learning_rate, p.fine_tune_decay * alpha);
        }
      }
  }
  return gg;
}

TEST(GrowingGrid, AFailureInsideTheParallelRegionLeavesItAsAnException) {
  // Thread 0 grows the grid while the others wait at a barrier; an exception there once left
  // the OpenMP region and ended the process. Now it is rethrown once every thread has left, and
  // the next fit on the same thread pool works.
  const int dim = 48;
  const auto data = random_data(600, dim, 11);
  TrainingSet set{data.data(), 600, dim, {}};
  for (std::size_t b = 0; b < 600; b += 12) set.blocks.emplace_back(b, b + 12);
  struct Disarm {  // whatever happens, the tests after this one get no injected failure
    ~Disarm() { detail::fail_growth_after = 0; }
  } disarm;
  GrowingGridParams p;
  p.max_neurons = 800;
  p.epochs = 3;
  p.insertion_interval = 30;
  p.seed = 3;
  for (int threads : {1, 2})
    // The 3rd growth: a small grid, owned by thread 0; the 50th: about 27 x 27 neurons, past the
    // size from which the threads share the map.
    for (long failing : {3L, 50L}) {
      p.threads = threads;
      detail::fail_growth_after = failing;
      GrowingGrid gg(p);
      EXPECT_THROW(gg.fit(set), std::bad_alloc) << threads << " threads, growth " << failing;
      EXPECT_EQ(detail::fail_growth_after.load(), 0);
    }
  GrowingGrid after(p);
  after.fit(set);
  GrowingGrid reference(p);
  reference.fit_reference(set);
  EXPECT_EQ(after.grid().weights(), reference.grid().weights());
}

TEST(GrowingGrid, LookaheadAndThreadsGiveThePlainAlgorithmsGridBitForBit) {
  // Large enough that the map ends above the size from which threads share it (683 neurons of
  // dimension 48), small enough to grow through many blocks of 16 on the way.
  const int dim = 48;
  const auto data = random_data(600, dim, 11);
  TrainingSet set{data.data(), 600, dim, {}};
  for (std::size_t b = 0; b < 600; b += 12) set.blocks.emplace_back(b, b + 12);
  GrowingGridParams p;
  p.max_neurons = 800;
  p.epochs = 7;
  p.insertion_interval = 30;
  p.fine_tune_decay = 0.999;
  p.seed = 3;
  const GrowingGrid plain = plain_growing_grid(p, set);
  ASSERT_GT(plain.grid().size(), 700);
  // The library's reference implementation is this test's independent loop, bit for bit.
  GrowingGrid reference(p);
  reference.fit_reference(set);
  EXPECT_EQ(reference.grid().weights(), plain.grid().weights());
  ASSERT_EQ(reference.stats().size(), 7u);
  for (int lookahead : {1, 5, 16})
    for (int threads : {1, 2, 3}) {
      p.lookahead = lookahead;
      p.threads = threads;
      GrowingGrid gg(p);
      gg.fit(set);
      EXPECT_EQ(gg.grid().rows(), plain.grid().rows());
      EXPECT_EQ(gg.grid().cols(), plain.grid().cols());
      EXPECT_EQ(gg.grid().weights(), plain.grid().weights())
          << "lookahead " << lookahead << " threads " << threads;
      // The statistics and the growth come from the same winners and runners-up as the
      // reference's.
      ASSERT_EQ(gg.stats().size(), 7u);
      for (std::size_t e = 0; e < 7; ++e) {
        const EpochStats &a = gg.stats()[e], &b = reference.stats()[e];
        EXPECT_EQ(a.quantisation_error, b.quantisation_error) << e;
        EXPECT_EQ(a.topographic_error, b.topographic_error) << e;
        EXPECT_EQ(a.max_local_counter, b.max_local_counter) << e;
        EXPECT_EQ(a.learning_rate, b.learning_rate) << e;
        EXPECT_EQ(a.growing, b.growing) << e;
        EXPECT_EQ(a.rows * a.cols, b.rows * b.cols) << e;
      }
      ASSERT_EQ(gg.insertions().size(), reference.insertions().size());
      for (std::size_t i = 0; i < gg.insertions().size(); ++i) {
        EXPECT_EQ(gg.insertions()[i].step, reference.insertions()[i].step);
        EXPECT_EQ(gg.insertions()[i].max_local_counter,
                  reference.insertions()[i].max_local_counter);
        EXPECT_EQ(gg.insertions()[i].row, reference.insertions()[i].row);
      }
      EXPECT_EQ(gg.growth_epochs(), reference.growth_epochs());
    }
}

TEST(GrowingGrid, ReferenceAndFitAgreeThroughFineTuning) {
  // Growth ends early (a small gamma), so most of the run is fine-tuning with a decaying rate.
  const int dim = 7;
  const auto data = random_data(300, dim, 5);
  TrainingSet set{data.data(), 300, dim, {}};
  for (std::size_t b = 0; b < 300; b += 10) set.blocks.emplace_back(b, b + 10);
  GrowingGridParams p;
  p.max_neurons = 12;
  p.epochs = 9;
  p.seed = 8;
  GrowingGrid fast(p), reference(p);
  fast.fit(set);
  reference.fit_reference(set);
  ASSERT_GT(reference.growth_epochs(), 0);
  ASSERT_LT(reference.stats().back().learning_rate, p.learning_rate);
  EXPECT_EQ(fast.grid().weights(), reference.grid().weights());
  EXPECT_EQ(fast.growth_epochs(), reference.growth_epochs());
  EXPECT_EQ(fast.stats().back().learning_rate, reference.stats().back().learning_rate);
  EXPECT_EQ(fast.stats().back().quantisation_error, reference.stats().back().quantisation_error);
}

TEST(GrowingGrid, NeighbourhoodIsTheWinnerAndItsDirectNeighbours) {
  NeuronGrid g(3, 4, 2);
  int neurons[5];
  float rates[5];
  // A corner: itself, below, right.
  ASSERT_EQ(neighbourhood(g, 0, 0.5, 0.25, neurons, rates), 3);
  EXPECT_EQ(neurons[0], 0);
  EXPECT_EQ(rates[0], 0.5f);
  EXPECT_EQ(neurons[1], 4);
  EXPECT_EQ(neurons[2], 1);
  EXPECT_EQ(rates[1], 0.125f);
  // The middle of row 1: up, down, left, right.
  ASSERT_EQ(neighbourhood(g, 5, 0.5, 0.25, neurons, rates), 5);
  EXPECT_EQ((std::vector<int>(neurons, neurons + 5)), (std::vector<int>{5, 1, 9, 4, 6}));
  // The end of a row does not wrap to the next row's start.
  ASSERT_EQ(neighbourhood(g, 7, 0.5, 0.25, neurons, rates), 4);
  EXPECT_EQ((std::vector<int>(neurons, neurons + 4)), (std::vector<int>{7, 3, 11, 6}));
  GrowingGridParams p;
  p.fine_tune_decay = 0.5;
  p.min_learning_rate = 0.01;
  EXPECT_DOUBLE_EQ(fine_tuned_rate(0.1, p), 0.05);
  EXPECT_DOUBLE_EQ(fine_tuned_rate(0.015, p), 0.01);
  p.insertion_interval = 0;
  p.insertion_fraction = 0.25;
  EXPECT_EQ(insertion_interval(p, 10), 3);  // 2.5 rounds away from zero
  p.insertion_interval = 7;
  EXPECT_EQ(insertion_interval(p, 10), 7);
}

// thinned_frames (pyramid.map_frame_spacing): each block keeps its first row and then the rows
// that have moved at least spacing x the median step from the last one kept; a still block
// keeps its first row alone; spacing 0 keeps every row that moves.
TEST(MapLayer, ThinnedFramesKeepTheRowsThatMove) {
  // Block 0 on a line: steps 0.25, 0.25, 1.5, 0.125, 1.875; block 1 still. The median step over
  // both blocks' seven steps (two of them 0) is 0.25.
  const std::vector<float> x{0, 0.25f, 0.5f, 2, 2.125f, 4, 1, 1, 1};
  TrainingSet set{x.data(), 9, 1, {{0, 6}, {6, 9}}};
  auto kept = [&](double spacing) {
    std::vector<float> out;
    const TrainingSet t = thinned_frames(set, spacing, out);
    EXPECT_EQ(t.dim, 1);
    EXPECT_EQ(t.rows, out.size());
    EXPECT_EQ(t.blocks.size(), 2u);
    EXPECT_EQ(t.blocks.back().second, t.rows);
    EXPECT_EQ(t.blocks[1].second - t.blocks[1].first, 1u);  // the still block: its first row
    EXPECT_EQ(t.blocks[0].second, t.blocks[1].first);
    return std::vector<float>(out.begin(), out.begin() + static_cast<long>(t.blocks[0].second));
  };
  EXPECT_EQ(kept(0), (std::vector<float>{0, 0.25f, 0.5f, 2, 2.125f, 4}));
  EXPECT_EQ(kept(1), (std::vector<float>{0, 0.25f, 0.5f, 2, 4}));
  EXPECT_EQ(kept(2), (std::vector<float>{0, 0.5f, 2, 4}));
  EXPECT_EQ(kept(100), (std::vector<float>{0}));
  std::vector<float> out;
  EXPECT_THROW((void)thinned_frames(set, -1, out), std::invalid_argument);
}

TEST(MapLayer, GrowingGridAndSomTrainAndReportThroughOneInterface) {
  const auto data = random_data(200, 5, 21);
  const TrainingSet set = rows_as_blocks(data.data(), 200, 5);
  GrowingGridParams gp;
  gp.max_neurons = 20;
  gp.epochs = 6;
  SomParams sp;
  sp.rows = sp.cols = 4;
  sp.epochs = 5;
  GrowingGrid direct(gp);
  direct.fit(set);
  std::vector<std::unique_ptr<MapLayer>> layers;
  layers.push_back(std::make_unique<GrowingGrid>(gp));
  layers.push_back(std::make_unique<Som>(sp));
  for (const auto& layer : layers) {
    int calls = 0;
    layer->fit(set, [&](const EpochStats&) { ++calls; });
    EXPECT_EQ(calls, layer->planned_epochs());
    EXPECT_EQ(static_cast<int>(layer->stats().size()), layer->planned_epochs());
  }
  // Through the interface, the same grid as called directly; only the growing map grows.
  EXPECT_EQ(layers[0]->grid().weights(), direct.grid().weights());
  EXPECT_EQ(layers[0]->insertions().size(), direct.insertions().size());
  EXPECT_FALSE(layers[0]->insertions().empty());
  EXPECT_EQ(layers[0]->growth_epochs(), direct.growth_epochs());
  EXPECT_TRUE(layers[1]->insertions().empty());
  EXPECT_EQ(layers[1]->growth_epochs(), 0);
  EXPECT_EQ(layers[1]->grid().size(), 16);
}

TEST(GrowingGrid, RejectsBadParameters) {
  GrowingGridParams p;
  p.max_neurons = 3;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p = {};
  p.epochs = 0;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p = {};
  p.learning_rate = 1.5;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p = {};
  p.min_learning_rate = 0.5;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p = {};
  p.lookahead = 0;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p.lookahead = NeuronGrid::kBlock + 1;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
  p = {};
  p.threads = -1;
  EXPECT_THROW(GrowingGrid{p}, std::invalid_argument);
}

TEST(Som, SchedulesDecayFromTheirStartToTheirEnd) {
  SomParams p;
  p.rows = 10;
  p.cols = 20;
  EXPECT_DOUBLE_EQ(Som::learning_rate_at(p, 0, 1000), 0.1);
  EXPECT_NEAR(Som::learning_rate_at(p, 1000, 1000), 0.01, 1e-15);
  EXPECT_NEAR(Som::learning_rate_at(p, 500, 1000), std::sqrt(0.1 * 0.01), 1e-15);  // exponential
  EXPECT_DOUBLE_EQ(Som::radius_at(p, 0, 1000), 10.0);  // half the larger side
  EXPECT_NEAR(Som::radius_at(p, 1000, 1000), 1.0, 1e-12);
  EXPECT_GT(Som::radius_at(p, 400, 1000), Som::radius_at(p, 600, 1000));
}

TEST(Som, OneStepMovesEveryNeuronByTheGaussianOfItsGridDistance) {
  SomParams p;
  p.rows = 5;
  p.cols = 5;
  p.epochs = 1;
  p.init = InitMode::zeros;
  const std::vector<float> x{1.0f};
  Som som(p);
  som.fit(rows_as_blocks(x.data(), 1, 1));
  // All weights were 0 (ties: neuron 0 wins); after one input w = alpha0 * h(g), r = 2.5.
  const double r = 2.5;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      const double h = std::exp(-(i * i + j * j) / (2 * r * r));
      EXPECT_NEAR(som.grid().weight(i * 5 + j, 0), 0.1 * h, 1e-6) << i << "," << j;
    }
}

}  // namespace
}  // namespace hgg

namespace hgg {
namespace {

TEST(Som, LinearScheduleAsInKohonen) {
  SomParams p;
  p.rows = p.cols = 10;
  p.schedule = SomSchedule::linear;
  EXPECT_DOUBLE_EQ(Som::learning_rate_at(p, 500, 1000), 0.055);
  EXPECT_DOUBLE_EQ(Som::radius_at(p, 500, 1000), 3.0);  // 5 -> 1
}

TEST(Som, OneBatchEpochIsTheNeighbourhoodWeightedMeanByHand) {
  // A 1 x 3 map at 0, 5, 10 on one feature; radius 1 throughout. Winners: 0.4 -> neuron 0,
  // 4.6 -> 1, 9.9 and 10.2 -> 2. Each neuron's new weight is sum_c h(c) S_c / sum_c h(c) N_c over
  // the winners c, with S_c, N_c the sum and count of c's inputs and h(c) = exp(-g^2 / 2r^2) of
  // the grid distance g: h = 1, e^-1/2, e^-2 for g = 0, 1, 2.
  SomParams p;
  p.rows = 1;
  p.cols = 3;
  p.epochs = 1;
  p.mode = SomMode::batch;
  p.initial_radius = p.final_radius = 1.0;
  p.threads = 1;
  const std::vector<float> x{0.4f, 4.6f, 9.9f, 10.2f};
  NeuronGrid initial(1, 3, 1);
  initial.set_weights({0.0f, 5.0f, 10.0f});
  Som som(p);
  som.fit_from(rows_as_blocks(x.data(), 4, 1), initial);
  const double h1 = std::exp(-0.5), h2 = std::exp(-2.0);
  const double s0 = 0.4f, s1 = 4.6f, s2 = double(9.9f) + double(10.2f);
  const double expected[3] = {(s0 + h1 * s1 + h2 * s2) / (1 + h1 + 2 * h2),
                              (h1 * s0 + s1 + h1 * s2) / (h1 + 1 + 2 * h1),
                              (h2 * s0 + h1 * s1 + s2) / (h2 + h1 + 2)};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(som.grid().weight(i, 0), expected[i], 1e-5) << i;
  EXPECT_DOUBLE_EQ(som.stats().front().radius, 1.0);
}

TEST(Som, BatchModeConvergesAndDoesNotDependOnThreads) {
  const auto data = random_data(500, 6, 21);
  const TrainingSet set = rows_as_blocks(data.data(), 500, 6);
  SomParams p;
  p.rows = 6;
  p.cols = 7;
  p.epochs = 15;
  p.mode = SomMode::batch;
  p.init = InitMode::samples;
  p.threads = 1;
  Som one(p);
  one.fit(set);
  p.threads = 2;
  Som two(p);
  two.fit(set);
  EXPECT_EQ(one.grid().weights(), two.grid().weights());
  // The first epochs pull every neuron towards the mean; shrinking the radius spreads them again.
  EXPECT_LT(one.stats().back().quantisation_error, one.stats()[1].quantisation_error);
  // Each neuron is the weighted mean of inputs in [0, 1): it stays inside the data's box.
  for (float w : one.grid().weights()) {
    EXPECT_GE(w, 0.0f);
    EXPECT_LT(w, 1.0f);
  }
}

}  // namespace
}  // namespace hgg
