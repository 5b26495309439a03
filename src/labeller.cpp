#include "hgg/labeller.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "hgg/random.h"

namespace hgg {

void validate(const LabellerParams& p) {
  if (!(p.learning_rate > 0))
    throw std::invalid_argument("labeller: learning_rate must be positive");
  if (p.epochs < 1) throw std::invalid_argument("labeller: epochs must be at least 1");
}

namespace {
void normalise(double* v, int n) {
  double s = 0;
  for (int i = 0; i < n; ++i) s += v[i] * v[i];
  s = std::sqrt(s);
  if (s > 0)
    for (int i = 0; i < n; ++i) v[i] /= s;
}
}  // namespace

Labeller::Labeller(LabellerParams params, int classes, int dim, std::vector<double> weights)
    : params_(params), classes_(classes), dim_(dim), weights_(std::move(weights)) {
  if (classes < 1 || dim < 1 || weights_.size() != static_cast<std::size_t>(classes) * dim)
    throw std::invalid_argument("labeller: weights do not match classes x dim");
}

void Labeller::fit(const std::vector<double>& inputs, int dim, const std::vector<int>& labels,
                   int classes) {
  validate(params_);
  if (dim < 1 || classes < 1) throw std::invalid_argument("labeller: empty problem");
  const std::size_t n = labels.size();
  if (inputs.size() != n * static_cast<std::size_t>(dim))
    throw std::invalid_argument(
        fmt::format("labeller: {} inputs for {} labels of dimension {}", inputs.size(), n, dim));
  for (int l : labels)
    if (l < 0 || l >= classes)
      throw std::invalid_argument(fmt::format("labeller: label {} outside [0, {})", l, classes));
  classes_ = classes;
  dim_ = dim;
  Random rng(derive_seed(params_.seed, 3));
  weights_.resize(static_cast<std::size_t>(classes) * dim);
  for (auto& w : weights_) w = rng.uniform();
  for (int c = 0; c < classes; ++c) normalise(&weights_[static_cast<std::size_t>(c) * dim], dim);
  std::vector<double> x(inputs);
  for (std::size_t i = 0; i < n; ++i) normalise(&x[i * dim], dim);
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  epoch_accuracy_.clear();
  for (int e = 0; e < params_.epochs; ++e) {
    rng.shuffle(order);
    for (std::size_t i : order) {
      const double* xi = &x[i * dim];
      for (int c = 0; c < classes; ++c) {
        double* w = &weights_[static_cast<std::size_t>(c) * dim];
        double y = 0;
        for (int k = 0; k < dim; ++k) y += w[k] * xi[k];
        const double delta = params_.learning_rate * ((c == labels[i] ? 1.0 : 0.0) - y);
        for (int k = 0; k < dim; ++k) w[k] += delta * xi[k];
        normalise(w, dim);
      }
    }
    std::size_t correct = 0;
    for (std::size_t i = 0; i < n; ++i) correct += predict(&x[i * dim]) == labels[i];
    epoch_accuracy_.push_back(n ? static_cast<double>(correct) / static_cast<double>(n) : 0.0);
  }
}

std::vector<double> Labeller::scores(const double* x) const {
  double norm = 0;
  for (int k = 0; k < dim_; ++k) norm += x[k] * x[k];
  norm = std::sqrt(norm);
  std::vector<double> s(classes_, 0.0);
  for (int c = 0; c < classes_; ++c) {
    const double* w = &weights_[static_cast<std::size_t>(c) * dim_];
    double y = 0;
    for (int k = 0; k < dim_; ++k) y += w[k] * x[k];
    s[c] = norm > 0 ? y / norm : 0.0;
  }
  return s;
}

int Labeller::predict(const double* x) const {
  const auto s = scores(x);
  return static_cast<int>(std::max_element(s.begin(), s.end()) - s.begin());
}

}  // namespace hgg
