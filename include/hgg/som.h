// The fixed-size self-organising map of the paper's comparison architecture (docs/ALGORITHM.md §4).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "hgg/map.h"
#include "hgg/map_layer.h"

namespace hgg {

enum class SomSchedule { exponential, linear };
enum class SomMode { online, batch };
const char* som_schedule_name(SomSchedule s);
SomSchedule parse_som_schedule(const std::string& text);
const char* som_mode_name(SomMode m);
SomMode parse_som_mode(const std::string& text);

struct SomParams {
  int rows = 30, cols = 30;  // the growing grid's gamma as a grid (900 = 30 x 30)
  double initial_learning_rate = 0.1;
  double final_learning_rate = 0.01;
  double initial_radius = 0;  // 0: half the grid's larger side
  double final_radius = 1.0;
  int epochs = 1300;  // P, Table 4: 1300-1600
  InitMode init = InitMode::uniform;
  std::uint64_t seed = 0;
  // How alpha and the radius go from their initial to their final values (D: exponential;
  // linear is what R kohonen does).
  SomSchedule schedule = SomSchedule::exponential;
  // online: the paper's SOM, one update per input. batch: per epoch, every neuron becomes the
  // neighbourhood-weighted mean of the inputs (no learning rate); the winners are found in
  // parallel and each neuron's sum has a fixed order, so the result does not depend on threads.
  SomMode mode = SomMode::online;
  int threads = 0;  // batch mode: OpenMP threads (0: all cores)
  bool operator==(const SomParams&) const = default;
};
void validate(const SomParams& params);

// Online SOM: after each input every neuron moves towards it by alpha(t) * h, h = exp(-g^2 /
// (2 r(t)^2)) with g the grid distance to the winner. alpha and r decay (exponentially or
// linearly) from their initial to their final values over all the inputs of all epochs.
// Batch SOM: r decays over the epochs; each epoch sets w_n = sum_i h(c_i, n) x_i / sum_i h(c_i, n).
class Som final : public MapLayer {
 public:
  explicit Som(SomParams params = {});
  void fit(const TrainingSet& set, const EpochCallback& on_epoch = {}) override;
  // The same from a given initial codebook (params.init is not used). Requires initial to be
  // rows x cols of the set's dimension.
  void fit_from(const TrainingSet& set, const NeuronGrid& initial,
                const EpochCallback& on_epoch = {});
  const NeuronGrid& grid() const override { return grid_; }
  NeuronGrid& grid() { return grid_; }
  const SomParams& params() const { return params_; }
  const std::vector<EpochStats>& stats() const override { return stats_; }
  int planned_epochs() const override { return params_.epochs; }
  // The schedules, exposed for tests: values after `step` of `total` inputs.
  static double learning_rate_at(const SomParams& p, double step, double total);
  static double radius_at(const SomParams& p, double step, double total);

 private:
  void fit_batch(const TrainingSet& set, const EpochCallback& on_epoch);
  SomParams params_;
  NeuronGrid grid_;
  std::vector<EpochStats> stats_;
};

}  // namespace hgg
