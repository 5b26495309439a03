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

// Dot products in eight fixed lanes, combined in a fixed order: vectorised, and the same result
// on every machine (the order of every addition is set here).
double dot(const double* a, const double* b, int n) {
  constexpr int kLanes = 8;
  double acc[kLanes] = {};
  int k = 0;
  for (; k + kLanes <= n; k += kLanes)
    for (int l = 0; l < kLanes; ++l) acc[l] += a[k + l] * b[k + l];
  for (int l = 0; k < n; ++k, ++l) acc[l] += a[k] * b[k];
  for (int width = kLanes / 2; width > 0; width /= 2)
    for (int l = 0; l < width; ++l) acc[l] += acc[l + width];
  return acc[0];
}

void normalise(double* v, int n) {
  const double s = std::sqrt(dot(v, v, n));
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
    std::size_t correct = 0;
    for (std::size_t i : order) {
      const double* xi = &x[i * dim];
      // Training accuracy is taken on the fly: the class scores before this sample's update.
      double best = -2;
      int predicted = 0;
      for (int c = 0; c < classes; ++c) {
        double* w = &weights_[static_cast<std::size_t>(c) * dim];
        const double y = dot(w, xi, dim);
        if (y > best) best = y, predicted = c;
        const double delta = params_.learning_rate * ((c == labels[i] ? 1.0 : 0.0) - y);
        for (int k = 0; k < dim; ++k) w[k] += delta * xi[k];
        normalise(w, dim);
      }
      correct += predicted == labels[i];
    }
    epoch_accuracy_.push_back(n ? static_cast<double>(correct) / static_cast<double>(n) : 0.0);
  }
}

std::vector<double> Labeller::scores(const double* x) const {
  const double norm = std::sqrt(dot(x, x, dim_));
  std::vector<double> s(classes_, 0.0);
  for (int c = 0; c < classes_; ++c) {
    s[c] = norm > 0 ? dot(&weights_[static_cast<std::size_t>(c) * dim_], x, dim_) / norm : 0.0;
  }
  return s;
}

int Labeller::predict(const double* x) const {
  const auto s = scores(x);
  return static_cast<int>(std::max_element(s.begin(), s.end()) - s.begin());
}

}  // namespace hgg
