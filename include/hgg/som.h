// The fixed-size self-organising map of the paper's comparison architecture (ALGORITHM.md §4).
#pragma once

#include <cstdint>
#include <vector>

#include "hgg/map.h"

namespace hgg {

struct SomParams {
  int rows = 30, cols = 30;  // the growing grid's gamma as a grid (900 = 30 x 30)
  double initial_learning_rate = 0.1;
  double final_learning_rate = 0.01;
  double initial_radius = 0;  // 0: half the grid's larger side
  double final_radius = 1.0;
  int epochs = 1300;  // P, Table 4: 1300-1600
  InitMode init = InitMode::uniform;
  std::uint64_t seed = 0;
  bool operator==(const SomParams&) const = default;
};
void validate(const SomParams& params);

// Online SOM: after each input every neuron moves towards it by alpha(t) * h, h = exp(-g^2 /
// (2 r(t)^2)) with g the grid distance to the winner. alpha and r decay exponentially from their
// initial to their final values over all the inputs of all epochs.
class Som {
 public:
  explicit Som(SomParams params = {});
  void fit(const TrainingSet& set, const EpochCallback& on_epoch = {});
  const NeuronGrid& grid() const { return grid_; }
  NeuronGrid& grid() { return grid_; }
  const SomParams& params() const { return params_; }
  const std::vector<EpochStats>& stats() const { return stats_; }
  // The schedules, exposed for tests: values after `step` of `total` inputs.
  static double learning_rate_at(const SomParams& p, double step, double total);
  static double radius_at(const SomParams& p, double step, double total);

 private:
  SomParams params_;
  NeuronGrid grid_;
  std::vector<EpochStats> stats_;
};

}  // namespace hgg
