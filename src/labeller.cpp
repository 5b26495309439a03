#include "hgg/labeller.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "hgg/random.h"

namespace hgg {

void validate(const LabellerParams& p) {
  if (!(p.learning_rate > 0))
    throw std::invalid_argument("labeller: learning_rate must be positive");
  if (p.epochs < 1) throw std::invalid_argument("labeller: epochs must be at least 1");
  if (p.threads < 0) throw std::invalid_argument("labeller: threads must be >= 0 (0: all cores)");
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

void Labeller::fit(std::vector<double> inputs, int dim, const std::vector<int>& labels,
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
  std::vector<double>& x = inputs;
  for (std::size_t i = 0; i < n; ++i) normalise(&x[i * dim], dim);
  // Every epoch's presentation order, drawn up front in the order a serial run draws them.
  std::vector<std::vector<std::size_t>> orders(static_cast<std::size_t>(params_.epochs));
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  for (auto& o : orders) {
    rng.shuffle(order);
    o = order;
  }
  // Each class neuron's updates depend on its own output only, so each thread trains a fixed
  // range of classes through all epochs. For the training accuracy, taken on the fly (the class
  // scores before this sample's update), each thread records its best class per step; merging
  // them in thread order with strict comparisons gives the serial scan's answer.
  struct Best {
    double y = -2;
    int c = 0;
  };
  const int team =
      std::max(1, std::min(classes, params_.threads > 0 ? params_.threads : omp_get_max_threads()));
  const std::size_t steps = static_cast<std::size_t>(params_.epochs) * n;
  std::vector<Best> bests(steps * static_cast<std::size_t>(team));
#pragma omp parallel num_threads(team) if (team > 1)
  {
    const int tid = omp_get_thread_num(), size = omp_get_num_threads();
    const int c0 = classes * tid / size, c1 = classes * (tid + 1) / size;
    std::size_t step = 0;
    for (const auto& epoch_order : orders)
      for (std::size_t i : epoch_order) {
        const double* xi = &x[i * dim];
        Best best;
        best.c = c0;
        for (int c = c0; c < c1; ++c) {
          double* w = &weights_[static_cast<std::size_t>(c) * dim];
          const double y = dot(w, xi, dim);
          if (y > best.y) best.y = y, best.c = c;
          const double delta = params_.learning_rate * ((c == labels[i] ? 1.0 : 0.0) - y);
          for (int k = 0; k < dim; ++k) w[k] += delta * xi[k];
          normalise(w, dim);
        }
        bests[step++ * static_cast<std::size_t>(size) + static_cast<std::size_t>(tid)] = best;
      }
  }
  epoch_accuracy_.clear();
  for (int e = 0; e < params_.epochs; ++e) {
    std::size_t correct = 0;
    for (std::size_t pos = 0; pos < n; ++pos) {
      const std::size_t step = static_cast<std::size_t>(e) * n + pos;
      double best = -2;
      int predicted = 0;
      for (int t = 0; t < team; ++t) {
        const Best& b = bests[step * static_cast<std::size_t>(team) + static_cast<std::size_t>(t)];
        if (b.y > best) best = b.y, predicted = b.c;
      }
      correct += predicted == labels[orders[static_cast<std::size_t>(e)][pos]];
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
