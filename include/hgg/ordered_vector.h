// Ordered vector representation (docs/ALGORITHM.md §5, eqs 15-20): a sequence's trajectory of
// layer-1 winners as a fixed-length pattern vector for layer 2.
#pragma once

#include <utility>
#include <vector>

namespace hgg {

// A winner on the layer-1 grid as (row, col).
using Activation = std::pair<int, int>;

// Consecutive repeats collapsed into one activation (eq 15's counting).
std::vector<Activation> collapse_repeats(const std::vector<Activation>& winners);

// The polyline through `activations` resampled to exactly k points equally spaced in arc length,
// the first and last kept; a longer polyline is downsampled the same way; a single activation is
// repeated k times. Returns [r1, c1, r2, c2, ...] (2k values).
// Requires: activations non-empty, k >= 1 (k == 1 gives the first activation).
std::vector<float> resample_pattern(const std::vector<Activation>& activations, int k);

class OrderedVector {
 public:
  // K_max = the largest number of activations (after collapsing) over the training sequences.
  // Requires: at least one non-empty sequence.
  void fit(const std::vector<std::vector<Activation>>& training_winners);
  explicit OrderedVector(int k_max = 0) : k_max_(k_max) {}
  int k_max() const { return k_max_; }
  int dim() const { return 2 * k_max_; }
  // Requires: k_max() >= 1 and winners non-empty.
  std::vector<float> transform(const std::vector<Activation>& winners) const;

 private:
  int k_max_ = 0;
};

}  // namespace hgg
