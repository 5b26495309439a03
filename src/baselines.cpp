#include "hgg/baselines.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace hgg {

double dtw_distance(const Frames& a, const Frames& b, int band) {
  if (a.rows() == 0 || b.rows() == 0) throw std::invalid_argument("dtw: empty sequence");
  if (a.cols() != b.cols())
    throw std::invalid_argument(
        fmt::format("dtw: sequences of {} and {} features", a.cols(), b.cols()));
  const Eigen::Index n = a.rows(), m = b.rows();
  const double inf = std::numeric_limits<double>::infinity();
  // Two rows of the cost table suffice: row i depends on row i - 1 only.
  std::vector<double> prev(static_cast<std::size_t>(m + 1), inf), cur(prev.size(), inf);
  prev[0] = 0;
  const double slope = static_cast<double>(m) / static_cast<double>(n);
  const Eigen::Index width =
      band < 0 ? m : std::max<Eigen::Index>(band, static_cast<Eigen::Index>(std::ceil(slope)));
  for (Eigen::Index i = 1; i <= n; ++i) {
    std::fill(cur.begin(), cur.end(), inf);
    const auto centre = static_cast<Eigen::Index>(std::llround(static_cast<double>(i) * slope));
    const Eigen::Index lo = band < 0 ? 1 : std::max<Eigen::Index>(1, centre - width);
    const Eigen::Index hi = band < 0 ? m : std::min<Eigen::Index>(m, centre + width);
    for (Eigen::Index j = lo; j <= hi; ++j) {
      const double cost = (a.row(i - 1) - b.row(j - 1)).norm();
      const double best =
          std::min({prev[static_cast<std::size_t>(j - 1)], prev[static_cast<std::size_t>(j)],
                    cur[static_cast<std::size_t>(j - 1)]});
      cur[static_cast<std::size_t>(j)] = cost + best;
    }
    std::swap(prev, cur);
  }
  return prev[static_cast<std::size_t>(m)];
}

void DtwNearestNeighbour::fit(const std::vector<Frames>& training, const std::vector<int>& labels) {
  if (training.empty() || training.size() != labels.size())
    throw std::invalid_argument("dtw 1-nn: needs as many labels as training sequences");
  training_ = training;
  labels_ = labels;
}

int DtwNearestNeighbour::predict(const Frames& sequence) const {
  double best = std::numeric_limits<double>::infinity();
  int label = labels_.empty() ? -1 : labels_[0];
  for (std::size_t i = 0; i < training_.size(); ++i) {
    const double d = dtw_distance(sequence, training_[i], params_.band);
    if (d < best) best = d, label = labels_[i];
  }
  return label;
}

std::vector<double> resample_flat(const Frames& s, int length) {
  if (s.rows() == 0 || length < 1) throw std::invalid_argument("resample: empty sequence");
  const Eigen::Index d = s.cols();
  std::vector<double> out(static_cast<std::size_t>(length) * static_cast<std::size_t>(d));
  for (int t = 0; t < length; ++t) {
    const double at = length == 1 ? 0.0
                                  : static_cast<double>(t) * static_cast<double>(s.rows() - 1) /
                                        static_cast<double>(length - 1);
    const auto lo = static_cast<Eigen::Index>(std::floor(at));
    const Eigen::Index hi = std::min<Eigen::Index>(lo + 1, s.rows() - 1);
    const double w = at - static_cast<double>(lo);
    for (Eigen::Index k = 0; k < d; ++k)
      out[static_cast<std::size_t>(t * d + k)] = (1 - w) * s(lo, k) + w * s(hi, k);
  }
  return out;
}

void LinearClassifier::fit(const std::vector<Frames>& training, const std::vector<int>& labels) {
  if (training.empty() || training.size() != labels.size())
    throw std::invalid_argument("linear: needs as many labels as training sequences");
  if (params_.length < 1 || !(params_.ridge >= 0))
    throw std::invalid_argument("linear: length must be >= 1 and ridge >= 0");
  const auto n = static_cast<Eigen::Index>(training.size());
  std::vector<std::vector<double>> rows;
  for (const auto& s : training) rows.push_back(resample_flat(s, params_.length));
  features_ = static_cast<int>(rows[0].size());
  Eigen::MatrixXd x(n, features_);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < features_; ++k) x(i, k) = rows[static_cast<std::size_t>(i)][k];
  mean_.assign(static_cast<std::size_t>(features_), 0.0);
  scale_.assign(static_cast<std::size_t>(features_), 1.0);
  for (int k = 0; k < features_; ++k) {
    const double mu = x.col(k).mean();
    const double sd = std::sqrt((x.col(k).array() - mu).square().mean());
    mean_[k] = mu;
    scale_[k] = sd > 1e-12 ? sd : 1.0;
    x.col(k) = (x.col(k).array() - mu) / scale_[k];
  }
  classes_ = labels;
  std::sort(classes_.begin(), classes_.end());
  classes_.erase(std::unique(classes_.begin(), classes_.end()), classes_.end());
  const auto c = static_cast<Eigen::Index>(classes_.size());
  Eigen::MatrixXd y = Eigen::MatrixXd::Constant(n, c, -1.0);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto at =
        std::lower_bound(classes_.begin(), classes_.end(), labels[i]) - classes_.begin();
    y(i, at) = 1.0;
  }
  // Centre the targets so that the bias is their mean; solve in the dual (n is far below the
  // number of features): W = X^T (X X^T + ridge I)^-1 Y.
  const Eigen::RowVectorXd ybar = y.colwise().mean();
  y.rowwise() -= ybar;
  const Eigen::MatrixXd kernel = x * x.transpose();
  ridge_ = params_.ridge;
  if (ridge_ == 0) {
    // Leave-one-out in closed form: with H = K (K + r I)^-1 the held-out output of sample i is
    // (yhat_i - H_ii y_i) / (1 - H_ii). The most accurate penalty wins; ties go to the larger.
    long best_correct = -1;
    for (double r : {1e5, 1e4, 1e3, 1e2, 1e1, 1e0, 1e-1}) {
      Eigen::MatrixXd g = kernel;
      g.diagonal().array() += r;
      const Eigen::MatrixXd h = kernel * g.ldlt().solve(Eigen::MatrixXd::Identity(n, n));
      const Eigen::MatrixXd fitted = h * y;
      long correct = 0;
      for (Eigen::Index i = 0; i < n; ++i) {
        Eigen::Index best = 0;
        double best_score = -std::numeric_limits<double>::infinity();
        for (Eigen::Index j = 0; j < c; ++j) {
          const double loo = (fitted(i, j) - h(i, i) * y(i, j)) / (1 - h(i, i)) + ybar(j);
          if (loo > best_score) best_score = loo, best = j;
        }
        correct += y(i, best) + ybar(best) > 0;  // the true class has target +1
      }
      if (correct > best_correct) best_correct = correct, ridge_ = r;
    }
  }
  Eigen::MatrixXd gram = kernel;
  gram.diagonal().array() += ridge_;
  const Eigen::MatrixXd alpha = gram.ldlt().solve(y);
  const Eigen::MatrixXd w = x.transpose() * alpha;  // features x classes
  weights_.assign(static_cast<std::size_t>(c) * features_, 0.0);
  bias_.assign(static_cast<std::size_t>(c), 0.0);
  for (Eigen::Index j = 0; j < c; ++j) {
    bias_[j] = ybar(j);
    for (int k = 0; k < features_; ++k) weights_[j * features_ + k] = w(k, j);
  }
}

int LinearClassifier::predict(const Frames& sequence) const {
  if (classes_.empty()) throw std::logic_error("linear: predict before fit");
  const std::vector<double> v = resample_flat(sequence, params_.length);
  if (static_cast<int>(v.size()) != features_)
    throw std::invalid_argument("linear: sequence features differ from training");
  int best = 0;
  double best_score = -std::numeric_limits<double>::infinity();
  for (std::size_t j = 0; j < classes_.size(); ++j) {
    double s = bias_[j];
    for (int k = 0; k < features_; ++k)
      s += weights_[j * features_ + k] * (v[k] - mean_[k]) / scale_[k];
    if (s > best_score) best_score = s, best = static_cast<int>(j);
  }
  return classes_[static_cast<std::size_t>(best)];
}

}  // namespace hgg
