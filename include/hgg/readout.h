// A supervised read-out on fixed-length feature vectors: one class against the rest, a linear
// (or RBF) support vector machine or ridge regression on standardised features, its penalty
// chosen on the training rows alone by subject-grouped folds. The linear baseline runs it on
// resampled frames (baselines.h); the pyramid architecture on pooled growing-grid activity
// (pipeline.h).
#pragma once

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace hgg {

// Subject-grouped folds. // Requires: folds >= 2. Ensures: one fold index per element, in [0,
// min(folds, distinct groups)); every element of one group has the same fold, so no group is ever
// on both sides of a split. Groups are dealt largest first (ties: the smaller group id) to the fold
// holding the fewest elements so far (ties: the lower fold). Deterministic; labels play no part.
std::vector<int> grouped_folds(const std::vector<int>& groups, int folds);

enum class LinearLoss { squared_hinge, ridge };
enum class LinearKernel { linear, rbf };
const char* linear_loss_name(LinearLoss loss);
LinearLoss parse_linear_loss(const std::string& text);  // throws std::invalid_argument
const char* linear_kernel_name(LinearKernel kernel);
LinearKernel parse_linear_kernel(const std::string& text);  // throws std::invalid_argument

struct ReadoutParams {
  // squared_hinge: an L2-regularised support vector machine, one class against the rest (the
  // loss of liblinear's and scikit-learn's LinearSVC, the bias regularised as theirs), solved
  // exactly by Newton's method in the primal; the choice of C solves its candidates in
  // ascending order, each from the previous one's solution. Nothing in it is random. ridge: least
  // squares on +1/-1 targets, in closed form.
  LinearLoss loss = LinearLoss::squared_hinge;
  // rbf: exp(-gamma |x - y|^2) with gamma = 1 / features on the standardised features.
  LinearKernel kernel = LinearKernel::linear;
  // The SVM's C (the ridge's penalty is 1 / C). 0: chosen among penalty_candidates() by
  // accuracy over subject-grouped folds of the training rows (ties: the smaller C).
  double c = 0;
  int folds = 5;  // folds of that choice (fewer when there are fewer subjects)
  // Newton steps per class and C at most; each step solves one linear system over the rows
  // inside the margin, and the solution is exact once a step leaves that set unchanged (a few
  // steps; the limit only guards against rounding cycling between two sets).
  int max_steps = 100;
  // OpenMP threads over the folds (and views) of the choice (0: all cores). Each fold solves
  // its own path of Cs, the same on any thread count, so the model does not depend on it.
  int threads = 0;
};
// Throws std::invalid_argument naming the field: c >= 0 and finite, folds >= 2, max_steps >= 1,
// threads >= 0.
void validate(const ReadoutParams& params);

// The values of C that c = 0 chooses among: 10^-6 .. 10^1.
const std::vector<double>& penalty_candidates();

// Rows of features, row-major: rows() x features doubles.
struct FeatureRows {
  std::vector<double> values;
  int features = 0;
  // Optional, one per feature: multiplies the feature once standardised (the read-out's scale
  // includes it), so that blocks of features can count for more or less. Empty: all 1.
  std::vector<double> weights;
  std::size_t rows() const {
    return features > 0 ? values.size() / static_cast<std::size_t>(features) : 0;
  }
  const double* row(std::size_t i) const { return values.data() + i * features; }
};

// What a fitted read-out holds: enough to score new rows, and to save and load it.
struct ReadoutState {
  std::vector<int> classes;  // labels, ascending
  // With modes (fit's `modes`): each target's class, an index into `classes`, ascending, every
  // class at least once. A target is one (class, mode) pair of the training rows, fitted one
  // against all other targets, and a class scores the largest of its targets' scores, so that a
  // class's rare mode has a model of its own instead of being averaged into the class's. Empty:
  // one target per class (what every fit without modes gives, and files written before it).
  std::vector<int> target_class;
  std::size_t target_count() const {
    return target_class.empty() ? classes.size() : target_class.size();
  }
  std::vector<double> mean, scale;  // standardisation: (x - mean) * scale (1 / sd x weight)
  double c = 0;                     // the C used
  // Linear kernel: weights (targets x features, row-major) and biases; support empty.
  // RBF: dual coefficients (support rows x targets, column-major), the standardised training
  // rows (support rows x features, column-major) and, for ridge, the biases.
  std::vector<double> weights, bias, support;
  int features = 0, support_count = 0;
  // How scores become probabilities (calibrate(), below): fitted on the held-out rows of the
  // subject-grouped folds that chose C, at the chosen view and C. The identity mapping
  // (temperature 1, uniform 0: the plain softmax) when nothing was chosen (C fixed, or fewer
  // than two subjects) and in files written before it.
  double temperature = 1.0;
  double uniform = 0.0;
};

// Calibration of scores into probabilities: p = (1 - u) softmax(scores / T) + u / K over the K
// classes with a finite score (temperature scaling, with a share u of the uniform distribution
// so that a confident mistake does not cost its whole log-loss: one-against-the-rest ridge
// scores rank the right class first far more reliably than they rank the others).
struct Calibration {
  double temperature = 1.0;  // T > 0
  double uniform = 0.0;      // u in [0, 1)
};
// T finite and > 0, 0 <= u < 1: what calibrated_probabilities, a read-out state and a model
// file accept.
inline bool valid_calibration(double temperature, double uniform) {
  return temperature > 0 && std::isfinite(temperature) && uniform >= 0 && uniform < 1;
}
// Whether a non-empty list of targets' classes is one a read-out state and a model file accept:
// ascending, every class in [0, classes) at least once.
bool valid_target_classes(const std::vector<int>& target_class, std::size_t classes);
// Requires: scores row-major, labels.size() rows of `classes` finite values, each label in
// [0, classes). Ensures: the (T, u) of least mean log-loss against the labels, T among 241
// values spaced evenly in log over [1e-3, 1e3] then refined by golden section, u among 0, 0.001,
// 0.003, 0.01, 0.03, 0.1, 0.2, 0.3 and 0.5. Throws std::invalid_argument otherwise.
Calibration calibrate(const std::vector<double>& scores, int classes,
                      const std::vector<int>& labels);
// The least mean log-loss of softmax(scores / T) (u = 0) against the labels over T in [1e-3,
// 1e3], by golden section on log T (60 steps over the whole range): how well the scores rank the
// right class, every row's margin counted (pyramid.trajectory_weight_loss). Requires as
// calibrate.
double least_softmax_log_loss(const std::vector<double>& scores, int classes,
                              const std::vector<int>& labels);
// Requires: c.temperature > 0, 0 <= c.uniform < 1. Ensures: the probabilities above, in the
// scores' order; a score of -inf gets 0; all 0 if no score is finite.
std::vector<double> calibrated_probabilities(const std::vector<double>& scores,
                                             const Calibration& c);

class LinearReadout {
 public:
  explicit LinearReadout(ReadoutParams params = {});
  // Requires: labels.size() == x.rows() > 0, every value finite; subjects empty or one per row.
  // c = 0 needs subjects of at least two distinct values; without them C = 1. Nothing in it is
  // random: the same rows give the same read-out. Throws std::invalid_argument otherwise.
  // modes: empty, or one per row: then each distinct (label, mode) is a target of its own
  // (ReadoutState::target_class) and a class's score is its targets' largest; everything else
  // (the choice of C by class accuracy, the held-out scores, the calibration) stays by class.
  // Modes that give every class one target give the read-out without modes, bit for bit.
  void fit(const FeatureRows& x, const std::vector<int>& labels,
           const std::vector<int>& subjects = {}, const std::vector<int>& modes = {});
  // fit on one of several views of the same rows (the same labels and subjects; each view its
  // own features): with C chosen (c = 0, two subjects or more), every view's candidate Cs are
  // scored on the same subject-grouped folds and the view whose best C scores highest is kept
  // (ties: the earlier view); otherwise the last view. Returns the kept view's index; the
  // read-out is then what fit(views[kept], ...) gives, c_accuracy() that view's.
  // Requires: views not empty, each as fit requires.
  std::size_t fit_choosing(const std::vector<FeatureRows>& views, const std::vector<int>& labels,
                           const std::vector<int>& subjects = {},
                           const std::vector<int>& modes = {});
  // One score per class (state().classes order). Requires: fitted, `features` values.
  std::vector<double> scores(const double* x) const;
  // The class with the largest score (ties: the lowest label).
  int predict(const double* x) const;
  bool fitted() const { return !state_.classes.empty(); }
  // With c = 0: the grouped-fold accuracy of each candidate C.
  const std::vector<double>& c_accuracy() const { return c_accuracy_; }
  // With C chosen: every training row's scores when its fold was held out, at the kept view and
  // C (rows x classes, row-major, state().classes order): what the calibration was fitted on.
  // Empty otherwise, and in a read-out loaded from a file (it is not saved).
  const std::vector<double>& held_out_scores() const { return held_out_scores_; }
  const ReadoutParams& params() const { return params_; }
  const ReadoutState& state() const { return state_; }
  // For model files. Requires: a state that `fit` produced with these params (sizes checked:
  // std::invalid_argument otherwise).
  void set_state(ReadoutState state);

 private:
  ReadoutParams params_;
  ReadoutState state_;
  // Linear kernel: state_.weights transposed (features x targets), so that scores() adds one
  // feature's products to every class's sum at once; set with state_.
  std::vector<double> weights_by_feature_;
  void index_weights();
  // Target scores to class scores: each class's largest (ReadoutState::target_class).
  std::vector<double> by_class(std::vector<double> target_scores) const;
  std::vector<double> c_accuracy_;
  std::vector<double> held_out_scores_;
};

}  // namespace hgg
