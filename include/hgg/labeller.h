// The supervised labelling layer (docs/ALGORITHM.md §6): one neuron per class on the layer-2
// activity.
#pragma once

#include <cstdint>
#include <vector>

namespace hgg {

struct LabellerParams {
  double learning_rate = 0.35;  // beta (A)
  int epochs = 100;             // passes over the training patterns, seeded random order (D)
  std::uint64_t seed = 0;
  // Speed only: the class neurons learn independently of each other, so they are split between
  // `threads` OpenMP threads (0: all cores) with the same result whatever the count.
  int threads = 0;
  bool operator==(const LabellerParams&) const = default;
};
void validate(const LabellerParams& params);

class Labeller {
 public:
  explicit Labeller(LabellerParams params = {}) : params_(params) {}
  Labeller(LabellerParams params, int classes, int dim, std::vector<double> weights);

  // Requires: inputs is n x dim row-major, labels in [0, classes). Weights start U[0,1]
  // normalised; each step w_i += beta (d_i - y_i) x with x the L2-normalised input, y_i = cos(x,
  // w_i), d one-hot; then w_i is renormalised.
  // `inputs` is taken by value and normalised in place: move it in to avoid a copy.
  void fit(std::vector<double> inputs, int dim, const std::vector<int>& labels, int classes);
  // Cosine of x with every class neuron. Requires x.size() == dim().
  std::vector<double> scores(const double* x) const;
  int predict(const double* x) const;  // argmax of scores (ties: lowest class)

  int classes() const { return classes_; }
  int dim() const { return dim_; }
  const std::vector<double>& weights() const { return weights_; }
  const LabellerParams& params() const { return params_; }
  // Training accuracy of each epoch, measured on the fly (each sample scored before its update).
  const std::vector<double>& epoch_accuracy() const { return epoch_accuracy_; }

 private:
  LabellerParams params_;
  int classes_ = 0, dim_ = 0;
  std::vector<double> weights_;  // classes x dim, each row unit length
  std::vector<double> epoch_accuracy_;
};

}  // namespace hgg
