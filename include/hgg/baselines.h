// The simplest honest alternatives, run by experiments on the same splits and the same
// preprocessed frames as the hierarchical model: 1-nearest-neighbour under dynamic time warping,
// and a linear classifier on sequences resampled to a fixed length.
#pragma once

#include <vector>

#include "hgg/skeleton.h"

namespace hgg {

// Dynamic time warping between two sequences of feature rows (T x D, the same D): the least
// total Euclidean frame distance over monotone alignments that match first to first and last to
// last frames. `band` >= 0 limits |i - j * Ta / Tb| to band frames (Sakoe-Chiba, widened to make
// the ends reachable); -1 means no limit. Requires: both non-empty with equal column counts.
double dtw_distance(const Frames& a, const Frames& b, int band = -1);

struct DtwParams {
  int band = -1;  // Sakoe-Chiba half-width in frames (-1: none)
};

// 1-NN: predicts the label of the training sequence nearest under DTW (ties: the earliest).
class DtwNearestNeighbour {
 public:
  explicit DtwNearestNeighbour(DtwParams params = {}) : params_(params) {}
  // Requires: training and labels of equal size, non-empty. Keeps a copy of the sequences.
  void fit(const std::vector<Frames>& training, const std::vector<int>& labels);
  int predict(const Frames& sequence) const;

 private:
  DtwParams params_;
  std::vector<Frames> training_;
  std::vector<int> labels_;
};

struct LinearParams {
  int length = 16;  // frames every sequence is resampled to (linear interpolation in time)
  // L2 penalty on the standardised features; 0 chooses it on the training set alone, by
  // leave-one-out accuracy (closed form) over 10^-1 .. 10^5.
  double ridge = 0;
};

// Resamples a sequence to `length` frames evenly spaced from its first to its last frame,
// interpolating linearly, and flattens them row-major. Requires: a non-empty sequence.
std::vector<double> resample_flat(const Frames& sequence, int length);

// A one-vs-rest ridge regression classifier on resampled, standardised sequences: targets +1
// for the class, -1 otherwise; the prediction is the class with the largest output (ties: the
// lowest label). Solved in closed form (deterministic).
class LinearClassifier {
 public:
  explicit LinearClassifier(LinearParams params = {}) : params_(params) {}
  void fit(const std::vector<Frames>& training, const std::vector<int>& labels);
  int predict(const Frames& sequence) const;
  double ridge() const { return ridge_; }  // the penalty used (chosen, if params.ridge == 0)

 private:
  LinearParams params_;
  double ridge_ = 0;
  std::vector<int> classes_;            // labels, ascending
  std::vector<double> mean_, scale_;    // feature standardisation from training
  std::vector<double> weights_, bias_;  // classes x features, classes
  int features_ = 0;
};

}  // namespace hgg
