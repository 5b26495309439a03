// The growing grid (Fritzke; docs/ALGORITHM.md §3): layers 1 and 2 of the hierarchical model.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "hgg/map.h"
#include "hgg/map_layer.h"

namespace hgg {

struct GrowingGridParams {
  int max_neurons = 900;            // gamma: growth never makes the grid larger (P: 900 layer 1)
  double insertion_fraction = 0.5;  // lambda as a fraction of one epoch's inputs ("middle", P)
  long insertion_interval = 0;      // lambda in inputs; > 0 overrides insertion_fraction
  double learning_rate = 0.1;       // alpha, constant during growth (P)
  double neighbour_factor = 1.0;    // neighbours learn at alpha * this (P: 1.0; author: 0.8)
  double fine_tune_decay = 0.9999;  // alpha <- max(min, decay * alpha) after every input (A)
  double min_learning_rate = 0.01;
  int epochs = 150;                   // growth + fine-tuning (A: 150 layer 1, 300 layer 2)
  InitMode init = InitMode::uniform;  // U[0,1] (P)
  std::uint64_t seed = 0;
  // Speed only; neither changes the trained grid (tests check it bit for bit). The winner search
  // scores the next `lookahead` inputs against the weights in one pass, on `threads` OpenMP
  // threads (0: all cores), and rescores exactly the neurons that the updates in between change.
  int threads = 0;
  int lookahead = 16;
  bool operator==(const GrowingGridParams&) const = default;
};
// Throws std::invalid_argument naming the offending field.
void validate(const GrowingGridParams& params);

// The paper's steps (docs/ALGORITHM.md §3), each on its own; fit_reference is made of them.

// lambda: the inputs between two insertions (insertion_interval, else the fraction of an epoch).
long insertion_interval(const GrowingGridParams& params, std::size_t inputs_per_epoch);
// Step 4 (eq 11): the neurons one input moves and the rate of each, the winner at alpha and its
// direct grid neighbours (up, down, left, right; no wrap-around) at alpha * neighbour_factor, in
// that order. Requires: 0 <= winner < grid.size(); room for 5 in neurons and rates. Returns how
// many (2 to 5; 1 only on a 1 x 1 grid).
int neighbourhood(const NeuronGrid& grid, int winner, double alpha, double neighbour_factor,
                  int* neurons, float* rates);
// After growth, the learning rate after one more input: max(min_learning_rate, decay * alpha).
double fine_tuned_rate(double alpha, const GrowingGridParams& params);

class GrowingGrid final : public MapLayer {
 public:
  explicit GrowingGrid(GrowingGridParams params = {});

  // Requires: validate(set) passes. Trains from a fresh 2x2 grid. Ensures: the grid never has
  // more than max_neurons neurons; stats() holds one entry per epoch, insertions() every growth.
  // The grid, the statistics and the insertions are fit_reference's, bit for bit, for any
  // lookahead and thread count (tested): fit scores the inputs ahead in one pass, rescoring
  // exactly the neurons each update changes, and splits the map between threads
  // (src/detail/team.h).
  void fit(const TrainingSet& set, const EpochCallback& on_epoch = {}) override;

  // The growing grid as docs/ALGORITHM.md §3 states it, written plainly: one input at a time on
  // the calling thread, every neuron scored with the reference distance, then the paper's steps
  // (neighbourhood, grow, fine_tuned_rate). The specification that fit accelerates: read it
  // beside the paper, or check fit against it (at many times fit's cost). Same requirements and
  // guarantees as fit, timings aside.
  void fit_reference(const TrainingSet& set, const EpochCallback& on_epoch = {});

  const NeuronGrid& grid() const override { return grid_; }
  NeuronGrid& grid() { return grid_; }
  const GrowingGridParams& params() const { return params_; }
  const std::vector<EpochStats>& stats() const override { return stats_; }
  int planned_epochs() const override { return params_.epochs; }
  const std::vector<InsertionEvent>& insertions() const override { return insertions_; }
  // The epoch in which growth ended (0 if it never did).
  int growth_epochs() const override { return growth_epochs_; }

  // A grid trained earlier, with its record, as fit would have left it (the Python binding's
  // unpickling). Requires: grid's shape is the last epoch's (when there is one), and
  // 0 <= growth_epochs <= stats.size(); throws std::invalid_argument otherwise. A later fit
  // starts afresh, as always.
  void restore(NeuronGrid grid, std::vector<EpochStats> stats,
               std::vector<InsertionEvent> insertions, int growth_epochs);

  // For tests and the fine-grained steps of the algorithm: the growth step on the current grid
  // and local counters. Returns false (and changes nothing) if the insertion would exceed
  // max_neurons.
  bool grow(std::vector<long>& local_counters);

 private:
  // Both fits' start: validates the set, a fresh initialised 2 x 2 grid, no statistics yet.
  void start(const TrainingSet& set);
  GrowingGridParams params_;
  NeuronGrid grid_;
  std::vector<EpochStats> stats_;
  std::vector<InsertionEvent> insertions_;
  int growth_epochs_ = 0;
  long step_ = 0;
};

}  // namespace hgg
