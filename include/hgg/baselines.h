// The simplest honest alternatives, run by experiments on the same splits as the hierarchical
// model, each at full strength: 1-nearest-neighbour under dynamic time warping, and a linear
// (or RBF) support vector machine on sequences resampled to a fixed length. Every setting they
// choose (the DTW band, the SVM's penalty) is chosen on the training subjects alone, by
// validation grouped by subject.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hgg/preprocess.h"
#include "hgg/readout.h"
#include "hgg/skeleton.h"

namespace hgg {

// ---- Dynamic time warping ----------------------------------------------------------------------

// The rows of `b` that row i of `a` may be aligned with under a Sakoe-Chiba band: 0-based,
// inclusive. band < 0: all of them. band >= 0: within w = max(ceil(band * max(n, m)),
// ceil(m / n)) of the diagonal j = round((i + 1) m / n) - 1, so that the last frames stay
// reachable. Requires n, m >= 1 and 0 <= i < n.
struct DtwWindow {
  int lo, hi;
};
DtwWindow dtw_window(int n, int m, double band, int i);

// The least total Euclidean frame cost over monotone, continuous alignments that match first
// to first and last to last frames, divided by n + m when `normalise` (so that long and short
// references compete fairly), within the band above. Requires: both non-empty, equal column
// counts (throws std::invalid_argument otherwise).
double dtw_distance(const Frames& a, const Frames& b, double band = -1, bool normalise = true);

// A lower bound of dtw_distance(a, b, band, normalise) for every band that costs O((n + m) D):
// the first and last pairs of frames are in every alignment, and every other row of either
// sequence is aligned with some row of the other, at no less than its distance to the box
// that holds all of the other's rows (LB_Keogh with the whole sequence as its window, taken
// both ways). Same requirements.
double dtw_lower_bound(const Frames& a, const Frames& b, bool normalise = true);

struct DtwParams {
  // Sakoe-Chiba half-width, as a fraction of the longer sequence's length (dtw_window);
  // negative: no band.
  double band = -1;
  // Choose the band among dtw_band_candidates() by leave-one-subject-out 1-NN accuracy over
  // the training sequences (ties: the earlier candidate, no band first). Needs subjects.
  bool choose_band = false;
  bool normalise = true;  // divide by n + m (false: the plain sum, which favours short references)
  // Skip candidates by lower bounds and abandon alignments early. The neighbour found is the
  // exhaustive search's, ties included (the earliest training sequence); false searches
  // exhaustively.
  bool lower_bounds = true;
  int threads = 1;  // queries searched in parallel (0: all cores)
};

// The bands choose_band tries: none, 5 %, 10 %, 20 %, 30 %.
const std::vector<double>& dtw_band_candidates();

// What a search did, summed over queries.
struct DtwSearchStats {
  std::uint64_t pairs = 0;      // (query, candidate) pairs considered
  std::uint64_t pruned = 0;     // skipped by the lower bound alone
  std::uint64_t abandoned = 0;  // alignments stopped before their last row
};

// 1-NN: predicts the label of the training sequence nearest under DTW (ties: the earliest).
class DtwNearestNeighbour {
 public:
  explicit DtwNearestNeighbour(DtwParams params = {});
  // Requires: training and labels of equal size, non-empty, every sequence non-empty with one
  // column count; subjects empty or one per sequence, and with choose_band at least two
  // distinct subjects. Keeps a copy of the sequences.
  void fit(const std::vector<Frames>& training, const std::vector<int>& labels,
           const std::vector<int>& subjects = {});
  int predict(const Frames& sequence) const;
  std::vector<int> predict(const std::vector<Frames>& sequences) const;  // on params.threads

  struct Neighbour {
    int index = -1;  // into the training sequences
    double distance = 0;
  };
  // The nearest training sequence, skipping those of subject `exclude_subject` (-1: none).
  Neighbour nearest(const Frames& query, double band, int exclude_subject = -1,
                    DtwSearchStats* stats = nullptr) const;

  double band() const { return band_; }  // the band used (chosen, with choose_band)
  // With choose_band: the leave-one-subject-out accuracy of each candidate band.
  const std::vector<double>& band_accuracy() const { return band_accuracy_; }
  DtwSearchStats stats() const { return stats_; }  // of the last predict()

 private:
  struct Index;  // the training sequences, laid out for the search (immutable once built)
  DtwParams params_;
  double band_ = -1;
  std::shared_ptr<const Index> index_;
  std::vector<double> band_accuracy_;
  mutable DtwSearchStats stats_;
};

// ---- A linear or RBF support vector machine on resampled sequences ------------------------------

struct LinearParams {
  int length = 16;  // frames every sequence is resampled to (linear interpolation)
  // Append the length - 1 differences of consecutive resampled frames. Off by default: on all
  // six honest conditions positions alone scored higher (docs/EXPERIMENTS.md).
  bool differences = false;
  // The read-out on the standardised features: the loss, the kernel, C (0: chosen on
  // subject-grouped folds of the training sequences) and the solver's settings. Its fields are
  // config keys of the linear section themselves (linear.c, linear.kernel, ...).
  ReadoutParams readout;
};

// Resamples a sequence to `length` frames evenly spaced from its first to its last frame,
// interpolating linearly, and flattens them row-major. Requires: a non-empty sequence.
std::vector<double> resample_flat(const Frames& sequence, int length);

// The classifier's input: resample_flat, then (with differences) the differences of
// consecutive resampled frames. Requires: a non-empty sequence.
std::vector<double> sequence_features(const Frames& sequence, const LinearParams& params);

// One class against the rest on standardised sequence_features; the prediction is the class
// with the largest output (ties: the lowest label). Deterministic for a seed.
class LinearClassifier {
 public:
  explicit LinearClassifier(LinearParams params = {}) : params_(params) {}
  // Requires: equal sizes, non-empty; subjects empty or one per sequence. c = 0 needs subjects
  // of at least two distinct values; without them C = 1.
  void fit(const std::vector<Frames>& training, const std::vector<int>& labels,
           const std::vector<int>& subjects = {});
  int predict(const Frames& sequence) const;
  double c() const { return readout_.state().c; }  // the C used (chosen, if readout.c == 0)
  // With readout.c = 0: the grouped-fold accuracy of each candidate C.
  const std::vector<double>& c_accuracy() const { return readout_.c_accuracy(); }

 private:
  LinearParams params_;
  LinearReadout readout_;  // on standardised sequence_features
};

// ---- What the experiments run -----------------------------------------------------------------

// The baselines' own parameters: the preprocessing that serves them best (chosen once, for every
// dataset: docs/PREPROCESSING.md) and each classifier's. Experiments override them with
// "set": {"dtw-1nn": [...], "linear": [...]} (sections preprocess, dtw, linear).
struct BaselineParams {
  PreprocessParams preprocess;
  DtwParams dtw;
  LinearParams linear;
};
// heading frame, body scale, no attention, positions only; DTW normalised, no band (choosing
// one on the training subjects gained nothing, at five times the cost); the linear SVM on 16
// resampled frames, C chosen on subject-grouped folds of the training subjects.
BaselineParams default_baseline_params();
// One baseline's defaults ("dtw-1nn" or "linear"): default_baseline_params(), and for DTW 1-NN
// each joint weighed by its spread over the training frames (preprocess.joint_weight_power 1,
// chosen by the baseline-variants experiment: docs/EXPERIMENTS.md). The linear SVM
// standardises every feature, which undoes any weight a joint is given, so it has none. Throws
// std::invalid_argument for another name.
BaselineParams default_baseline_params(const std::string& method);

}  // namespace hgg
