#include "hgg/readout.h"

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

#include "enum_names.h"
#include "hgg/random.h"

namespace hgg {

std::vector<int> grouped_folds(const std::vector<int>& groups, int folds) {
  if (folds < 2) throw std::invalid_argument("grouped folds: at least 2 folds");
  std::map<int, int> size;
  for (int g : groups) ++size[g];
  std::vector<std::pair<int, int>> order(size.begin(), size.end());  // (group, count)
  std::stable_sort(order.begin(), order.end(),
                   [](const auto& x, const auto& y) { return x.second > y.second; });
  const int k = std::min<int>(folds, static_cast<int>(order.size()));
  std::vector<long> load(static_cast<std::size_t>(std::max(k, 1)), 0);
  std::map<int, int> fold_of;
  for (const auto& [g, count] : order) {
    const auto at = std::min_element(load.begin(), load.end()) - load.begin();
    fold_of[g] = static_cast<int>(at);
    load[static_cast<std::size_t>(at)] += count;
  }
  std::vector<int> out;
  out.reserve(groups.size());
  for (int g : groups) out.push_back(fold_of.at(g));
  return out;
}

namespace {
constexpr detail::NamedValue<LinearLoss> kLosses[] = {{LinearLoss::squared_hinge, "squared_hinge"},
                                                      {LinearLoss::ridge, "ridge"}};
constexpr detail::NamedValue<LinearKernel> kKernels[] = {{LinearKernel::linear, "linear"},
                                                         {LinearKernel::rbf, "rbf"}};
}  // namespace

const char* linear_loss_name(LinearLoss loss) { return detail::name_of(kLosses, loss); }
LinearLoss parse_linear_loss(const std::string& text) {
  return detail::value_named(kLosses, text, "loss");
}
const char* linear_kernel_name(LinearKernel kernel) { return detail::name_of(kKernels, kernel); }
LinearKernel parse_linear_kernel(const std::string& text) {
  return detail::value_named(kKernels, text, "kernel");
}

const std::vector<double>& penalty_candidates() {
  static const std::vector<double> c{1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1e0, 1e1};
  return c;
}

void validate(const ReadoutParams& p) {
  auto bad = [](const char* what) {
    throw std::invalid_argument(std::string("read-out: ") + what);
  };
  if (!(p.c >= 0) || !std::isfinite(p.c))
    bad("c must be >= 0 and finite (0: chosen by validation)");
  if (p.folds < 2) bad("folds must be >= 2");
  if (!(p.tolerance > 0)) bad("tolerance must be > 0");
  if (p.max_epochs < 1) bad("max_epochs must be >= 1");
  if (p.threads < 0) bad("threads must be >= 0");
}

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using Matrix = Eigen::MatrixXd;

// A solved one-against-the-rest model over some rows of the kernel: dual coefficients
// (rows x classes, alpha_i y_i) and biases.
struct DualModel {
  Matrix coef;
  Eigen::RowVectorXd bias;
};

// The kernel between the rows of x and of y (standardised features).
Matrix kernel_matrix(const Matrix& x, const Matrix& y, LinearKernel kernel) {
  Matrix k = x * y.transpose();
  if (kernel == LinearKernel::rbf) {
    const double gamma = 1.0 / static_cast<double>(x.cols());
    const Eigen::VectorXd xn = x.rowwise().squaredNorm(), yn = y.rowwise().squaredNorm();
    for (Eigen::Index i = 0; i < k.rows(); ++i)
      for (Eigen::Index j = 0; j < k.cols(); ++j)
        k(i, j) = std::exp(-gamma * std::max(0.0, xn(i) + yn(j) - 2 * k(i, j)));
  }
  return k;
}

// Targets: +1 for the class, -1 for the others (rows x classes).
Matrix targets(const std::vector<int>& y_index, Eigen::Index classes) {
  Matrix y = Matrix::Constant(static_cast<Eigen::Index>(y_index.size()), classes, -1.0);
  for (std::size_t i = 0; i < y_index.size(); ++i) y(static_cast<Eigen::Index>(i), y_index[i]) = 1;
  return y;
}

// L2-regularised squared-hinge SVM in the dual (Hsieh et al. 2008, liblinear's solver 1),
// over a kernel with the bias folded in as K + 1 (liblinear's bias term with scaling 1):
// min_a 1/2 a^T (Q + I / 2C) a - sum a, a >= 0, Q_ij = y_i y_j (K_ij + 1).
DualModel solve_svm(const Matrix& kernel, const Matrix& y, double c, const ReadoutParams& p) {
  const Eigen::Index n = kernel.rows(), classes = y.cols();
  DualModel m{Matrix::Zero(n, classes), Eigen::RowVectorXd::Zero(classes)};
  const double diag = 1.0 / (2.0 * c);
  Random rng(derive_seed(p.seed, 300));
  std::vector<Eigen::Index> order(static_cast<std::size_t>(n));
  for (Eigen::Index c_ = 0; c_ < classes; ++c_) {
    Eigen::VectorXd alpha = Eigen::VectorXd::Zero(n);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(n);  // sum_j alpha_j y_j (K_ij + 1)
    std::iota(order.begin(), order.end(), Eigen::Index{0});
    for (int epoch = 0; epoch < p.max_epochs; ++epoch) {
      rng.shuffle(order);
      double pg_max = -kInf, pg_min = kInf;
      for (Eigen::Index i : order) {
        const double yi = y(i, c_);
        const double g = yi * f(i) - 1 + diag * alpha(i);
        const double pg = alpha(i) == 0 ? std::min(g, 0.0) : g;
        pg_max = std::max(pg_max, pg);
        pg_min = std::min(pg_min, pg);
        if (std::abs(pg) < 1e-12) continue;
        const double next = std::max(alpha(i) - g / (kernel(i, i) + 1 + diag), 0.0);
        const double delta = (next - alpha(i)) * yi;
        alpha(i) = next;
        f.noalias() += delta * (kernel.col(i).array() + 1.0).matrix();
      }
      if (pg_max - pg_min < p.tolerance) break;
    }
    for (Eigen::Index i = 0; i < n; ++i) m.coef(i, c_) = alpha(i) * y(i, c_);
    m.bias(c_) = m.coef.col(c_).sum();
  }
  return m;
}

// Ridge regression on the targets in the dual: coef = (K + I / C)^-1 (Y - mean), bias = mean.
DualModel solve_ridge(const Matrix& kernel, const Matrix& y, double c) {
  const Eigen::RowVectorXd ybar = y.colwise().mean();
  Matrix g = kernel;
  g.diagonal().array() += 1.0 / c;
  DualModel m;
  m.coef = g.ldlt().solve(y.rowwise() - ybar);
  m.bias = ybar;
  return m;
}

DualModel solve(const Matrix& kernel, const Matrix& y, double c, const ReadoutParams& p) {
  return p.loss == LinearLoss::ridge ? solve_ridge(kernel, y, c) : solve_svm(kernel, y, c, p);
}

// Index of the largest output in each row (ties: the lowest).
std::vector<int> argmax_rows(const Matrix& scores) {
  std::vector<int> out(static_cast<std::size_t>(scores.rows()));
  for (Eigen::Index i = 0; i < scores.rows(); ++i) {
    Eigen::Index best = 0;
    for (Eigen::Index j = 1; j < scores.cols(); ++j)
      if (scores(i, j) > scores(i, best)) best = j;
    out[static_cast<std::size_t>(i)] = static_cast<int>(best);
  }
  return out;
}

// Per-feature mean and 1/std of some rows (a constant feature keeps scale 1).
void standardisation(const Matrix& x, Eigen::RowVectorXd& mean, Eigen::RowVectorXd& inv_scale) {
  mean = x.colwise().mean();
  inv_scale.resize(x.cols());
  for (Eigen::Index k = 0; k < x.cols(); ++k) {
    const double sd = std::sqrt((x.col(k).array() - mean(k)).square().mean());
    inv_scale(k) = sd > 1e-12 ? 1.0 / sd : 1.0;
  }
}
Matrix standardised(const Matrix& x, const Eigen::RowVectorXd& mean,
                    const Eigen::RowVectorXd& inv_scale) {
  return (x.rowwise() - mean).array().rowwise() * inv_scale.array();
}

Matrix select_rows(const Matrix& x, const std::vector<Eigen::Index>& rows) {
  Matrix out(static_cast<Eigen::Index>(rows.size()), x.cols());
  for (std::size_t i = 0; i < rows.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = x.row(rows[i]);
  return out;
}

}  // namespace

LinearReadout::LinearReadout(ReadoutParams params) : params_(params) { validate(params_); }

void LinearReadout::fit(const FeatureRows& rows, const std::vector<int>& labels,
                        const std::vector<int>& subjects) {
  const auto n = static_cast<Eigen::Index>(rows.rows());
  if (n == 0 || rows.features <= 0 ||
      rows.values.size() != static_cast<std::size_t>(n) * static_cast<std::size_t>(rows.features))
    throw std::invalid_argument("read-out: no training rows, or a ragged feature matrix");
  if (labels.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("read-out: needs one label per training row");
  if (!subjects.empty() && subjects.size() != static_cast<std::size_t>(n))
    throw std::invalid_argument("read-out: needs one subject per training row");
  for (double v : rows.values)
    if (!std::isfinite(v)) throw std::invalid_argument("read-out: a feature is not finite");
  const int features = rows.features;
  Matrix x(n, features);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int k = 0; k < features; ++k) x(i, k) = rows.row(static_cast<std::size_t>(i))[k];
  ReadoutState s;
  s.features = features;
  s.classes = labels;
  std::sort(s.classes.begin(), s.classes.end());
  s.classes.erase(std::unique(s.classes.begin(), s.classes.end()), s.classes.end());
  const auto c = static_cast<Eigen::Index>(s.classes.size());
  std::vector<int> y_index;
  for (int l : labels)
    y_index.push_back(static_cast<int>(std::lower_bound(s.classes.begin(), s.classes.end(), l) -
                                       s.classes.begin()));

  s.c = params_.c;
  c_accuracy_.clear();
  if (s.c == 0) {
    std::vector<int> distinct = subjects;
    std::sort(distinct.begin(), distinct.end());
    distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
    if (distinct.size() < 2) {
      s.c = 1;  // nothing to validate on without a second subject
    } else {
      // Subject-grouped folds: standardisation and the model are refitted on each fold's
      // training part, so that nothing of a held-out subject reaches its own scores.
      const std::vector<int> fold = grouped_folds(subjects, params_.folds);
      const int folds = *std::max_element(fold.begin(), fold.end()) + 1;
      const auto& grid = penalty_candidates();
      std::vector<long> correct(grid.size(), 0);
      for (int f = 0; f < folds; ++f) {
        std::vector<Eigen::Index> in, out;
        for (Eigen::Index i = 0; i < n; ++i)
          (fold[static_cast<std::size_t>(i)] == f ? out : in).push_back(i);
        Eigen::RowVectorXd mu, inv;
        const Matrix xin_raw = select_rows(x, in);
        standardisation(xin_raw, mu, inv);
        const Matrix xin = standardised(xin_raw, mu, inv);
        const Matrix xout = standardised(select_rows(x, out), mu, inv);
        const Matrix kin = kernel_matrix(xin, xin, params_.kernel);
        const Matrix kout = kernel_matrix(xout, xin, params_.kernel);
        std::vector<int> yin;
        for (auto i : in) yin.push_back(y_index[static_cast<std::size_t>(i)]);
        const Matrix y = targets(yin, c);
        // The candidates are independent (each solve seeds its own order): one per thread,
        // each adding to its own count.
        const int candidates = static_cast<int>(grid.size());
        const int threads = params_.threads > 0 ? params_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(std::min(threads, candidates))
        for (int g = 0; g < candidates; ++g) {
          const DualModel m = solve(kin, y, grid[static_cast<std::size_t>(g)], params_);
          const Matrix scores = params_.loss == LinearLoss::ridge
                                    ? Matrix((kout * m.coef).rowwise() + m.bias)
                                    : Matrix(((kout.array() + 1.0).matrix()) * m.coef);
          const auto pred = argmax_rows(scores);
          for (std::size_t i = 0; i < out.size(); ++i)
            correct[static_cast<std::size_t>(g)] +=
                pred[i] == y_index[static_cast<std::size_t>(out[i])];
        }
      }
      long best = -1;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        c_accuracy_.push_back(static_cast<double>(correct[g]) / static_cast<double>(n));
        if (correct[g] > best) best = correct[g], s.c = grid[g];
      }
    }
  }
  Eigen::RowVectorXd mu, inv;
  standardisation(x, mu, inv);
  s.mean.assign(mu.data(), mu.data() + features);
  s.scale.assign(inv.data(), inv.data() + features);
  const Matrix xs = standardised(x, mu, inv);
  const DualModel m =
      solve(kernel_matrix(xs, xs, params_.kernel), targets(y_index, c), s.c, params_);
  // The SVM's bias is folded into its kernel (K + 1): sum_i coef_i is its bias term.
  s.bias.assign(m.bias.data(), m.bias.data() + c);
  if (params_.kernel == LinearKernel::linear) {
    const Matrix w = xs.transpose() * m.coef;  // features x classes
    s.weights.assign(static_cast<std::size_t>(c) * features, 0.0);
    for (Eigen::Index j = 0; j < c; ++j)
      for (int k = 0; k < features; ++k)
        s.weights[static_cast<std::size_t>(j * features + k)] = w(k, j);
  } else {
    s.support_count = static_cast<int>(n);
    s.support.assign(xs.data(), xs.data() + xs.size());              // column-major n x features
    s.weights.assign(m.coef.data(), m.coef.data() + m.coef.size());  // column-major n x classes
  }
  state_ = std::move(s);
}

std::vector<double> LinearReadout::scores(const double* v) const {
  if (!fitted()) throw std::logic_error("read-out: scores before fit");
  const ReadoutState& s = state_;
  const int features = s.features;
  Eigen::RowVectorXd xs(features);
  for (int k = 0; k < features; ++k) xs(k) = (v[k] - s.mean[k]) * s.scale[k];
  const auto c = static_cast<Eigen::Index>(s.classes.size());
  Eigen::RowVectorXd scores(c);
  if (params_.kernel == LinearKernel::linear) {
    for (Eigen::Index j = 0; j < c; ++j) {
      double sum = s.bias[static_cast<std::size_t>(j)];
      for (int k = 0; k < features; ++k)
        sum += s.weights[static_cast<std::size_t>(j * features + k)] * xs(k);
      scores(j) = sum;
    }
  } else {
    const Eigen::Map<const Matrix> train(s.support.data(), s.support_count, features);
    const Eigen::Map<const Matrix> coef(s.weights.data(), s.support_count, c);
    Matrix k = kernel_matrix(Matrix(xs), Matrix(train), params_.kernel);
    if (params_.loss == LinearLoss::squared_hinge) k.array() += 1.0;
    scores = k * coef;
    if (params_.loss == LinearLoss::ridge)
      for (Eigen::Index j = 0; j < c; ++j) scores(j) += s.bias[static_cast<std::size_t>(j)];
  }
  return std::vector<double>(scores.data(), scores.data() + c);
}

int LinearReadout::predict(const double* v) const {
  const std::vector<double> sc = scores(v);
  std::size_t best = 0;
  for (std::size_t j = 1; j < sc.size(); ++j)
    if (sc[j] > sc[best]) best = j;
  return state_.classes[best];
}

void LinearReadout::set_state(ReadoutState s) {
  const auto classes = s.classes.size();
  const auto f = static_cast<std::size_t>(s.features);
  bool ok = classes > 0 && s.features > 0 && std::is_sorted(s.classes.begin(), s.classes.end()) &&
            std::adjacent_find(s.classes.begin(), s.classes.end()) == s.classes.end() &&
            s.mean.size() == f && s.scale.size() == f && s.bias.size() == classes;
  if (params_.kernel == LinearKernel::linear)
    ok = ok && s.support.empty() && s.support_count == 0 && s.weights.size() == classes * f;
  else
    ok = ok && s.support_count > 0 &&
         s.support.size() == static_cast<std::size_t>(s.support_count) * f &&
         s.weights.size() == static_cast<std::size_t>(s.support_count) * classes;
  if (!ok) throw std::invalid_argument("read-out: a state of inconsistent sizes");
  state_ = std::move(s);
}

}  // namespace hgg
