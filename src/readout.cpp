#include "hgg/readout.h"

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <map>
#include <numeric>
#include <stdexcept>

#include "detail/fold_kernels.h"
#include "enum_names.h"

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
  if (p.max_steps < 1) bad("max_steps must be >= 1");
  if (p.threads < 0) bad("threads must be >= 0");
}

namespace {

using Matrix = Eigen::MatrixXd;

// A solved one-against-the-rest model over some rows of the kernel: coefficients over those
// rows (rows x classes; the SVM's alpha_i y_i) and biases.
struct DualModel {
  Matrix coef;
  Eigen::RowVectorXd bias;
};

// exp(-gamma |a - b|^2) from the dot products k and the squared norms of a's and b's rows.
void rbf_in_place(Matrix& k, const Eigen::VectorXd& a_norm, const Eigen::VectorXd& b_norm,
                  double gamma) {
  for (Eigen::Index j = 0; j < k.cols(); ++j)
    for (Eigen::Index i = 0; i < k.rows(); ++i)
      k(i, j) = std::exp(-gamma * std::max(0.0, a_norm(i) + b_norm(j) - 2 * k(i, j)));
}

// The kernel between the rows of x and of y (standardised features).
Matrix kernel_matrix(const Matrix& x, const Matrix& y, LinearKernel kernel) {
  Matrix k = x * y.transpose();
  if (kernel == LinearKernel::rbf)
    rbf_in_place(k, x.rowwise().squaredNorm(), y.rowwise().squaredNorm(),
                 1.0 / static_cast<double>(x.cols()));
  return k;
}

// Targets: +1 for the class, -1 for the others (rows x classes).
Matrix targets(const std::vector<int>& y_index, Eigen::Index classes) {
  Matrix y = Matrix::Constant(static_cast<Eigen::Index>(y_index.size()), classes, -1.0);
  for (std::size_t i = 0; i < y_index.size(); ++i) y(static_cast<Eigen::Index>(i), y_index[i]) = 1;
  return y;
}

// L2-regularised squared-hinge SVM, one class against the rest: the loss of liblinear's and
// scikit-learn's LinearSVC, over a kernel with the bias folded in as K + 1 (their bias term with
// scaling 1): min_w 1/2 |w|^2 + C sum_i max(0, 1 - y_i f_i)^2. Solved exactly by Newton's method
// in the primal (Chapelle 2007, "Training a support vector machine in the primal"): with
// f = K' beta and S the rows inside the margin (y_i f_i < 1), each step solves
// (K'_SS + I / 2C) beta_S = y_S, beta = 0 off S, then moves by an exact line search; it stops
// when a full step leaves S unchanged, which is the optimum (beta_i = 2C y_i (1 - y_i f_i) on
// S). Every class of a C shares one factorisation per distinct S. Solved for each C of
// `penalties` in turn, each class starting from the previous C's solution, which holds the
// steps to a few. `emit(g, model)` receives the model of penalties[g].
template <typename Emit>
void solve_svm_path(const Matrix& kernel, const Matrix& y, const std::vector<double>& penalties,
                    const ReadoutParams& p, Emit&& emit) {
  const Eigen::Index n = kernel.rows(), classes = y.cols();
  const Matrix k1 = (kernel.array() + 1.0).matrix();  // K' = K + 1
  Matrix beta = Matrix::Zero(n, classes), f = Matrix::Zero(n, classes);
  for (std::size_t g = 0; g < penalties.size(); ++g) {
    const double c = penalties[g], diag = 1.0 / (2.0 * c);
    // Primal objective along beta + t d (f and df = K' d given), and its exact minimiser in t:
    // P'(t) is piecewise linear and increasing, so Newton's method on it ends in a few steps.
    auto line_search = [&](const Eigen::VectorXd& fb, const Eigen::VectorXd& d,
                           const Eigen::VectorXd& df, const Eigen::VectorXd& yc) {
      const double slope = d.dot(fb), curve = d.dot(df);
      double t = 1;
      for (int it = 0; it < 50; ++it) {
        double lin = slope, quad = curve;
        for (Eigen::Index i = 0; i < n; ++i) {
          const double r = 1 - yc(i) * fb(i), sl = yc(i) * df(i);
          if (r - t * sl > 0) {
            lin -= 2 * c * sl * r;
            quad += 2 * c * sl * sl;
          }
        }
        if (!(quad > 0)) break;
        const double next = std::max(0.0, -lin / quad);
        if (std::abs(next - t) <= 1e-12 * std::max(1.0, t)) break;
        t = next;
      }
      return t;
    };
    std::vector<char> open(static_cast<std::size_t>(classes), 1);
    for (int step = 0; step < p.max_steps; ++step) {
      // The margin set of each open class, then one Cholesky factorisation per distinct set.
      std::map<std::vector<char>, std::vector<Eigen::Index>> by_set;
      for (Eigen::Index cl = 0; cl < classes; ++cl) {
        if (!open[static_cast<std::size_t>(cl)]) continue;
        std::vector<char> in(static_cast<std::size_t>(n));
        for (Eigen::Index i = 0; i < n; ++i)
          in[static_cast<std::size_t>(i)] = y(i, cl) * f(i, cl) < 1;
        by_set[std::move(in)].push_back(cl);
      }
      if (by_set.empty()) break;
      for (const auto& [in, members] : by_set) {
        std::vector<Eigen::Index> rows;
        for (Eigen::Index i = 0; i < n; ++i)
          if (in[static_cast<std::size_t>(i)]) rows.push_back(i);
        const auto m = static_cast<Eigen::Index>(rows.size());
        Matrix a(m, m), rhs(m, static_cast<Eigen::Index>(members.size()));
        for (Eigen::Index u = 0; u < m; ++u) {
          for (Eigen::Index v = 0; v < m; ++v) a(u, v) = k1(rows[u], rows[v]);
          a(u, u) += diag;
          for (std::size_t q = 0; q < members.size(); ++q)
            rhs(u, static_cast<Eigen::Index>(q)) = y(rows[u], members[q]);
        }
        const Matrix sol = m > 0 ? Matrix(a.llt().solve(rhs)) : rhs;
        for (std::size_t q = 0; q < members.size(); ++q) {
          const Eigen::Index cl = members[q];
          Eigen::VectorXd target = Eigen::VectorXd::Zero(n);
          for (Eigen::Index u = 0; u < m; ++u)
            target(rows[u]) = sol(u, static_cast<Eigen::Index>(q));
          const Eigen::VectorXd d = target - beta.col(cl);
          const Eigen::VectorXd df = k1 * d;
          const Eigen::VectorXd yc = y.col(cl);
          const double t = line_search(f.col(cl), d, df, yc);
          beta.col(cl) += t * d;
          f.col(cl) += t * df;
          bool same = std::abs(t - 1) <= 1e-9;
          for (Eigen::Index i = 0; i < n && same; ++i)
            same = (y(i, cl) * f(i, cl) < 1) == (in[static_cast<std::size_t>(i)] != 0);
          // A full step that leaves the margin set as it was is the optimum; so is a step that
          // no longer moves anything (rounding).
          if (same || t * d.lpNorm<Eigen::Infinity>() <=
                          1e-12 * std::max(1.0, beta.col(cl).lpNorm<Eigen::Infinity>()))
            open[static_cast<std::size_t>(cl)] = 0;
        }
      }
    }
    DualModel m{beta, Eigen::RowVectorXd()};
    m.bias = m.coef.colwise().sum();
    emit(g, m);
  }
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

// The model of each of `penalties` (ascending), in order, to `emit(g, model)`.
template <typename Emit>
void solve_path(const Matrix& kernel, const Matrix& y, const std::vector<double>& penalties,
                const ReadoutParams& p, Emit&& emit) {
  if (p.loss == LinearLoss::ridge) {
    for (std::size_t g = 0; g < penalties.size(); ++g)
      emit(g, solve_ridge(kernel, y, penalties[g]));
  } else {
    solve_svm_path(kernel, y, penalties, p, emit);
  }
}

DualModel solve(const Matrix& kernel, const Matrix& y, double c, const ReadoutParams& p) {
  DualModel out;
  solve_path(kernel, y, {c}, p, [&](std::size_t, DualModel m) { out = std::move(m); });
  return out;
}

// Each class's score, the largest of its targets' (target_class empty: the scores as they are).
Matrix class_scores(Matrix scores, const std::vector<int>& target_class, Eigen::Index classes) {
  if (target_class.empty()) return scores;
  Matrix out = Matrix::Constant(scores.rows(), classes, -std::numeric_limits<double>::infinity());
  for (std::size_t t = 0; t < target_class.size(); ++t)
    out.col(target_class[t]) =
        out.col(target_class[t]).cwiseMax(scores.col(static_cast<Eigen::Index>(t)));
  return out;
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
void standardisation(const Eigen::Ref<const Matrix>& x, Eigen::RowVectorXd& mean,
                     Eigen::RowVectorXd& inv_scale) {
  mean = x.colwise().mean();
  inv_scale.resize(x.cols());
  for (Eigen::Index k = 0; k < x.cols(); ++k) {
    const double sd = std::sqrt((x.col(k).array() - mean(k)).square().mean());
    inv_scale(k) = sd > 1e-12 ? 1.0 / sd : 1.0;
  }
}
// x standardised, written over itself (a panel of the caller's copy: fold_kernels).
void standardise_in_place(Eigen::Ref<Matrix> x, const Eigen::RowVectorXd& mean,
                          const Eigen::RowVectorXd& inv_scale) {
  x = (x.rowwise() - mean).array().rowwise() * inv_scale.array();  // coefficient-wise: no alias
}

// A view's rows where the caller keeps them (FeatureRows are row-major): the read-out reads
// them without a copy of its own.
using detail::RowsView;

// Rows `rows` of x's columns [c0, c0 + width), into p's first `width` columns.
void gather_panel(const RowsView& x, const std::vector<Eigen::Index>& rows, Eigen::Index c0,
                  Eigen::Index width, Matrix& p) {
  for (std::size_t i = 0; i < rows.size(); ++i)
    p.row(static_cast<Eigen::Index>(i)).head(width) = x.row(rows[i]).segment(c0, width);
}

}  // namespace

namespace detail {

FoldKernels fold_kernels(const RowsView& x, const Eigen::RowVectorXd& weights,
                         const std::vector<Eigen::Index>& in, const std::vector<Eigen::Index>& out,
                         LinearKernel kernel, Eigen::Index panel) {
  const auto n_in = static_cast<Eigen::Index>(in.size());
  const auto n_out = static_cast<Eigen::Index>(out.size());
  const Eigen::Index cols = x.cols(), width = std::min(panel, cols);
  const bool rbf = kernel == LinearKernel::rbf;
  FoldKernels k;
  k.in_in = Matrix::Zero(n_in, n_in);
  k.out_in = Matrix::Zero(n_out, n_in);
  k.mean.resize(cols);
  k.scale.resize(cols);
  Eigen::VectorXd in_norm = Eigen::VectorXd::Zero(n_in), out_norm = Eigen::VectorXd::Zero(n_out);
  Matrix in_panel(n_in, width), out_panel(n_out, width);
  for (Eigen::Index c0 = 0; c0 < cols; c0 += panel) {
    const Eigen::Index w = std::min(panel, cols - c0);
    gather_panel(x, in, c0, w, in_panel);
    auto a = in_panel.leftCols(w);
    Eigen::RowVectorXd mu, inv;
    standardisation(a, mu, inv);
    inv.array() *= weights.segment(c0, w).array();
    standardise_in_place(a, mu, inv);
    k.mean.segment(c0, w) = mu;
    k.scale.segment(c0, w) = inv;
    k.in_in.selfadjointView<Eigen::Lower>().rankUpdate(a);  // half the products of a * a^T
    if (rbf) in_norm += a.rowwise().squaredNorm();
    if (n_out > 0) {
      gather_panel(x, out, c0, w, out_panel);
      auto b = out_panel.leftCols(w);
      standardise_in_place(b, mu, inv);
      k.out_in.noalias() += b * a.transpose();
      if (rbf) out_norm += b.rowwise().squaredNorm();
    }
  }
  for (Eigen::Index j = 1; j < n_in; ++j)  // the upper triangle from the lower
    for (Eigen::Index i = 0; i < j; ++i) k.in_in(i, j) = k.in_in(j, i);
  if (rbf) {
    const double gamma = 1.0 / static_cast<double>(cols);
    rbf_in_place(k.in_in, in_norm, in_norm, gamma);
    rbf_in_place(k.out_in, out_norm, in_norm, gamma);
  }
  return k;
}

Matrix standardised_transpose_times(const RowsView& x, const std::vector<Eigen::Index>& in,
                                    const Eigen::RowVectorXd& mean, const Eigen::RowVectorXd& scale,
                                    const Matrix& coef, Eigen::Index panel) {
  const Eigen::Index cols = x.cols();
  Matrix out(cols, coef.cols());
  Matrix p(static_cast<Eigen::Index>(in.size()), std::min(panel, cols));
  for (Eigen::Index c0 = 0; c0 < cols; c0 += panel) {
    const Eigen::Index w = std::min(panel, cols - c0);
    gather_panel(x, in, c0, w, p);
    auto a = p.leftCols(w);
    standardise_in_place(a, mean.segment(c0, w), scale.segment(c0, w));
    out.middleRows(c0, w).noalias() = a.transpose() * coef;
  }
  return out;
}

}  // namespace detail

LinearReadout::LinearReadout(ReadoutParams params) : params_(params) { validate(params_); }

namespace {

// The rows, after checking them against the labels and subjects.
RowsView checked_rows(const FeatureRows& rows, std::size_t labels, std::size_t subjects) {
  const auto n = static_cast<Eigen::Index>(rows.rows());
  if (n == 0 || rows.features <= 0 ||
      rows.values.size() != static_cast<std::size_t>(n) * static_cast<std::size_t>(rows.features))
    throw std::invalid_argument("read-out: no training rows, or a ragged feature matrix");
  if (labels != static_cast<std::size_t>(n))
    throw std::invalid_argument("read-out: needs one label per training row");
  if (subjects != 0 && subjects != static_cast<std::size_t>(n))
    throw std::invalid_argument("read-out: needs one subject per training row");
  for (double v : rows.values)
    if (!std::isfinite(v)) throw std::invalid_argument("read-out: a feature is not finite");
  if (!rows.weights.empty() && (rows.weights.size() != static_cast<std::size_t>(rows.features) ||
                                std::any_of(rows.weights.begin(), rows.weights.end(), [](double w) {
                                  return !(w > 0) || !std::isfinite(w);
                                })))
    throw std::invalid_argument("read-out: feature weights must be one per feature, positive");
  return RowsView(rows.values.data(), n, rows.features);
}

// Correct predictions of each candidate C on the held-out rows of one subject-grouped fold:
// standardisation and the model are refitted on the fold's training part, so that nothing of a
// held-out subject reaches its own scores.
struct FoldScores {
  std::vector<long> correct;      // per candidate C: held-out rows predicted right
  std::vector<Eigen::Index> out;  // the held-out rows
  std::vector<Matrix> scores;     // per candidate C: their scores (out rows x classes)
};

// Targets (y_target, target_class) as ReadoutState's; the scores and counts are the classes'.
FoldScores fold_correct(const RowsView& x, const Eigen::RowVectorXd& weights,
                        const std::vector<int>& y_index, Eigen::Index classes,
                        const std::vector<int>& y_target, const std::vector<int>& target_class,
                        const std::vector<int>& fold, int f, const ReadoutParams& p) {
  std::vector<Eigen::Index> in, out;
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    (fold[static_cast<std::size_t>(i)] == f ? out : in).push_back(i);
  const detail::FoldKernels k = detail::fold_kernels(x, weights, in, out, p.kernel);
  const Matrix& kin = k.in_in;
  const Matrix& kout = k.out_in;
  std::vector<int> yin;
  for (auto i : in) yin.push_back(y_target[static_cast<std::size_t>(i)]);
  const auto target_count =
      target_class.empty() ? classes : static_cast<Eigen::Index>(target_class.size());
  const auto& grid = penalty_candidates();
  FoldScores r;
  r.correct.assign(grid.size(), 0);
  r.scores.resize(grid.size());
  solve_path(kin, targets(yin, target_count), grid, p, [&](std::size_t g, const DualModel& m) {
    Matrix scores =
        class_scores(p.loss == LinearLoss::ridge ? Matrix((kout * m.coef).rowwise() + m.bias)
                                                 : Matrix(((kout.array() + 1.0).matrix()) * m.coef),
                     target_class, classes);
    const auto pred = argmax_rows(scores);
    for (std::size_t i = 0; i < out.size(); ++i)
      r.correct[g] += pred[i] == y_index[static_cast<std::size_t>(out[i])];
    r.scores[g] = std::move(scores);
  });
  r.out = std::move(out);
  return r;
}

// Mean log-loss of (1 - u) softmax(b s) + u / K for every u of `uniforms`, b = 1 / T.
std::vector<double> calibration_losses(const Eigen::Ref<const Matrix>& scores,
                                       const std::vector<int>& y, double b,
                                       const std::vector<double>& uniforms) {
  std::vector<double> loss(uniforms.size(), 0.0);
  const auto k = static_cast<double>(scores.cols());
  for (Eigen::Index i = 0; i < scores.rows(); ++i) {
    const double top = scores.row(i).maxCoeff();
    double z = 0;
    for (Eigen::Index j = 0; j < scores.cols(); ++j) z += std::exp(b * (scores(i, j) - top));
    const double p = std::exp(b * (scores(i, y[static_cast<std::size_t>(i)]) - top)) / z;
    for (std::size_t u = 0; u < uniforms.size(); ++u)
      loss[u] -= std::log((1 - uniforms[u]) * p + uniforms[u] / k);
  }
  for (double& v : loss) v /= static_cast<double>(scores.rows());
  return loss;
}

const std::vector<double>& calibration_uniforms() {
  static const std::vector<double> u{0, 0.001, 0.003, 0.01, 0.03, 0.1, 0.2, 0.3, 0.5};
  return u;
}

// calibrate() on a matrix: a grid over log T for every u, then golden section around the
// best grid point of the best u.
Calibration fit_calibration(const Eigen::Ref<const Matrix>& scores, const std::vector<int>& y) {
  const auto& uniforms = calibration_uniforms();
  constexpr int kSteps = 240;
  const double lo = std::log(1e-3), hi = std::log(1e3), step = (hi - lo) / kSteps;
  double best = std::numeric_limits<double>::infinity();
  int best_step = kSteps / 2;
  std::size_t best_u = 0;
  for (int t = 0; t <= kSteps; ++t) {
    const auto loss = calibration_losses(scores, y, std::exp(-(lo + t * step)), uniforms);
    for (std::size_t u = 0; u < uniforms.size(); ++u)
      if (loss[u] < best) best = loss[u], best_step = t, best_u = u;
  }
  const std::vector<double> one{uniforms[best_u]};
  auto at = [&](double log_t) { return calibration_losses(scores, y, std::exp(-log_t), one)[0]; };
  double a = lo + std::max(0, best_step - 1) * step,
         d = lo + std::min(kSteps, best_step + 1) * step;
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  double b = d - g * (d - a), c = a + g * (d - a), fb = at(b), fc = at(c);
  for (int it = 0; it < 40; ++it) {
    if (fb < fc) {
      d = c, c = b, fc = fb, b = d - g * (d - a), fb = at(b);
    } else {
      a = b, b = c, fb = fc, c = a + g * (d - a), fc = at(c);
    }
  }
  Calibration r;
  const double log_t = fb < fc ? b : c;
  r.temperature = at(log_t) <= best ? std::exp(log_t) : std::exp(lo + best_step * step);
  r.uniform = uniforms[best_u];
  return r;
}

}  // namespace

namespace {
// calibrate()'s and least_softmax_log_loss()'s input as a matrix, checked.
Matrix checked_calibration_scores(const std::vector<double>& scores, int classes,
                                  const std::vector<int>& labels) {
  if (classes < 1 || labels.empty() ||
      scores.size() != labels.size() * static_cast<std::size_t>(classes))
    throw std::invalid_argument("calibration: needs one row of scores per label");
  for (double v : scores)
    if (!std::isfinite(v)) throw std::invalid_argument("calibration: a score is not finite");
  for (int l : labels)
    if (l < 0 || l >= classes) throw std::invalid_argument("calibration: a label out of range");
  return RowsView(scores.data(), static_cast<Eigen::Index>(labels.size()), classes);
}
}  // namespace

Calibration calibrate(const std::vector<double>& scores, int classes,
                      const std::vector<int>& labels) {
  return fit_calibration(checked_calibration_scores(scores, classes, labels), labels);
}

double least_softmax_log_loss(const std::vector<double>& scores, int classes,
                              const std::vector<int>& labels) {
  const Matrix m = checked_calibration_scores(scores, classes, labels);
  const std::vector<double> plain{0.0};  // no uniform share
  const auto loss = [&](double log_t) {
    return calibration_losses(m, labels, std::exp(-log_t), plain)[0];
  };
  const double phi = (std::sqrt(5.0) - 1) / 2;
  double a = std::log(1e-3), b = std::log(1e3);
  double c = b - phi * (b - a), d = a + phi * (b - a);
  double fc = loss(c), fd = loss(d);
  for (int i = 0; i < 60; ++i) {
    if (fc <= fd) {
      b = d, d = c, fd = fc;
      c = b - phi * (b - a);
      fc = loss(c);
    } else {
      a = c, c = d, fc = fd;
      d = a + phi * (b - a);
      fd = loss(d);
    }
  }
  return std::min(fc, fd);
}

std::vector<double> calibrated_probabilities(const std::vector<double>& scores,
                                             const Calibration& c) {
  if (!valid_calibration(c.temperature, c.uniform))
    throw std::invalid_argument("calibration: needs T > 0 and 0 <= u < 1");
  double top = -std::numeric_limits<double>::infinity();
  std::size_t finite = 0;
  for (double v : scores) top = std::max(top, v), finite += std::isfinite(v);
  std::vector<double> p(scores.size(), 0.0);
  if (!std::isfinite(top)) return p;
  double sum = 0;
  for (std::size_t j = 0; j < scores.size(); ++j)
    sum += p[j] = std::exp((scores[j] - top) / c.temperature);
  for (std::size_t j = 0; j < scores.size(); ++j)
    p[j] = std::isfinite(scores[j])
               ? (1 - c.uniform) * p[j] / sum + c.uniform / static_cast<double>(finite)
               : 0.0;
  return p;
}

void LinearReadout::fit(const FeatureRows& rows, const std::vector<int>& labels,
                        const std::vector<int>& subjects, const std::vector<int>& modes) {
  fit_choosing({rows}, labels, subjects, modes);
}

std::size_t LinearReadout::fit_choosing(const std::vector<FeatureRows>& views,
                                        const std::vector<int>& labels,
                                        const std::vector<int>& subjects,
                                        const std::vector<int>& modes) {
  if (views.empty()) throw std::invalid_argument("read-out: no feature view to fit on");
  if (!modes.empty() && modes.size() != labels.size())
    throw std::invalid_argument("read-out: needs one mode per training row, or none");
  std::vector<RowsView> xs;
  std::vector<Eigen::RowVectorXd> weights;
  for (const FeatureRows& v : views) {
    xs.push_back(checked_rows(v, labels.size(), subjects.size()));
    weights.push_back(v.weights.empty() ? Eigen::RowVectorXd::Ones(v.features)
                                        : Eigen::RowVectorXd(Eigen::Map<const Eigen::RowVectorXd>(
                                              v.weights.data(), v.features)));
  }
  const auto n = xs.front().rows();
  ReadoutState s;
  s.classes = labels;
  std::sort(s.classes.begin(), s.classes.end());
  s.classes.erase(std::unique(s.classes.begin(), s.classes.end()), s.classes.end());
  const auto c = static_cast<Eigen::Index>(s.classes.size());
  std::vector<int> y_index;
  for (int l : labels)
    y_index.push_back(static_cast<int>(std::lower_bound(s.classes.begin(), s.classes.end(), l) -
                                       s.classes.begin()));
  // The targets: the distinct (class, mode) pairs in order; one per class needs none.
  std::vector<int> y_target = y_index;
  if (!modes.empty()) {
    std::vector<std::pair<int, int>> pairs;
    for (std::size_t i = 0; i < y_index.size(); ++i) pairs.emplace_back(y_index[i], modes[i]);
    std::sort(pairs.begin(), pairs.end());
    pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
    if (pairs.size() > s.classes.size()) {
      for (const auto& pr : pairs) s.target_class.push_back(pr.first);
      for (std::size_t i = 0; i < y_index.size(); ++i)
        y_target[i] = static_cast<int>(
            std::lower_bound(pairs.begin(), pairs.end(), std::pair{y_index[i], modes[i]}) -
            pairs.begin());
    }
  }
  const auto t_count = static_cast<Eigen::Index>(s.target_count());

  std::size_t kept = views.size() - 1;  // without a choice: the last view
  s.c = params_.c;
  c_accuracy_.clear();
  held_out_scores_.clear();
  std::vector<int> distinct = subjects;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (s.c == 0 && distinct.size() < 2) s.c = 1;  // nothing to validate on without a second subject
  if (s.c == 0) {
    const std::vector<int> fold = grouped_folds(subjects, params_.folds);
    const int folds = *std::max_element(fold.begin(), fold.end()) + 1;
    const auto& grid = penalty_candidates();
    // One task per (view, fold), each its own path of Cs and its own counts: the result does
    // not depend on the threads.
    const int tasks = static_cast<int>(views.size()) * folds;
    std::vector<FoldScores> results(static_cast<std::size_t>(tasks));
    const int threads = params_.threads > 0 ? params_.threads : omp_get_max_threads();
    std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, std::min(threads, tasks)))
    for (int t = 0; t < tasks; ++t) {
      try {
        const auto v = static_cast<std::size_t>(t / folds);
        results[static_cast<std::size_t>(t)] = fold_correct(
            xs[v], weights[v], y_index, c, y_target, s.target_class, fold, t % folds, params_);
      } catch (...) {
#pragma omp critical(hgg_readout_failure)
        if (!failure) failure = std::current_exception();
      }
    }
    if (failure) std::rethrow_exception(failure);
    double best_view = -1;
    std::size_t kept_g = 0;
    for (std::size_t v = 0; v < views.size(); ++v) {
      std::vector<double> accuracy;
      long best = -1;
      std::size_t best_g = 0;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        long sum = 0;
        for (int f = 0; f < folds; ++f)
          sum +=
              results[v * static_cast<std::size_t>(folds) + static_cast<std::size_t>(f)].correct[g];
        accuracy.push_back(static_cast<double>(sum) / static_cast<double>(n));
        if (sum > best) best = sum, best_g = g;  // ties: the smaller C
      }
      const double a = static_cast<double>(best) / static_cast<double>(n);
      if (a > best_view) {  // ties: the earlier view
        best_view = a;
        kept = v;
        kept_g = best_g;
        s.c = grid[best_g];
        c_accuracy_ = std::move(accuracy);
      }
    }
    // Every row is held out once: its scores there, at the kept view and C, calibrate.
    Matrix held_out(n, c);
    for (int f = 0; f < folds; ++f) {
      const FoldScores& r =
          results[kept * static_cast<std::size_t>(folds) + static_cast<std::size_t>(f)];
      for (std::size_t i = 0; i < r.out.size(); ++i)
        held_out.row(r.out[i]) = r.scores[kept_g].row(static_cast<Eigen::Index>(i));
    }
    const Calibration cal = fit_calibration(held_out, y_index);
    held_out_scores_.resize(static_cast<std::size_t>(n * c));
    for (Eigen::Index r = 0; r < n; ++r)
      for (Eigen::Index j = 0; j < c; ++j)
        held_out_scores_[static_cast<std::size_t>(r * c + j)] = held_out(r, j);
    s.temperature = cal.temperature;
    s.uniform = cal.uniform;
  }
  const RowsView& x = xs[kept];
  const int features = static_cast<int>(x.cols());
  s.features = features;
  std::vector<Eigen::Index> every_row(static_cast<std::size_t>(n));
  std::iota(every_row.begin(), every_row.end(), Eigen::Index{0});
  const detail::FoldKernels k =
      detail::fold_kernels(x, weights[kept], every_row, {}, params_.kernel);
  s.mean.assign(k.mean.data(), k.mean.data() + features);
  s.scale.assign(k.scale.data(), k.scale.data() + features);
  const DualModel m = solve(k.in_in, targets(y_target, t_count), s.c, params_);
  // The SVM's bias is folded into its kernel (K + 1): sum_i coef_i is its bias term.
  s.bias.assign(m.bias.data(), m.bias.data() + t_count);
  if (params_.kernel == LinearKernel::linear) {
    const Matrix w =  // features x targets
        detail::standardised_transpose_times(x, every_row, k.mean, k.scale, m.coef);
    s.weights.assign(static_cast<std::size_t>(t_count) * features, 0.0);
    for (Eigen::Index j = 0; j < t_count; ++j)
      for (int f = 0; f < features; ++f)
        s.weights[static_cast<std::size_t>(j * features + f)] = w(f, j);
  } else {
    // The support: every row standardised, column-major n x features.
    Matrix xstd = x;
    standardise_in_place(xstd, k.mean, k.scale);
    s.support_count = static_cast<int>(n);
    s.support.assign(xstd.data(), xstd.data() + xstd.size());
    s.weights.assign(m.coef.data(), m.coef.data() + m.coef.size());  // column-major n x targets
  }
  state_ = std::move(s);
  index_weights();
  return kept;
}

std::vector<double> LinearReadout::scores(const double* v) const {
  if (!fitted()) throw std::logic_error("read-out: scores before fit");
  const ReadoutState& s = state_;
  const int features = s.features;
  Eigen::RowVectorXd xs(features);
  for (int k = 0; k < features; ++k) xs(k) = (v[k] - s.mean[k]) * s.scale[k];
  const auto c = static_cast<Eigen::Index>(s.target_count());
  if (params_.kernel == LinearKernel::linear) {
    // Every target's sum at once, a feature at a time (the weights transposed): each class's
    // bias plus the features' products added in their order, the same values as one class at a
    // time bit for bit, with the classes in vector lanes instead of one chain of dependent
    // additions per class.
    std::vector<double> sum(s.bias.begin(), s.bias.end());
    double* __restrict out = sum.data();
    const auto classes = static_cast<std::size_t>(c);
    for (int k = 0; k < features; ++k) {
      const double x = xs(k);
      const double* __restrict w =
          weights_by_feature_.data() + static_cast<std::size_t>(k) * classes;
      for (std::size_t j = 0; j < classes; ++j) out[j] += w[j] * x;
    }
    return by_class(std::move(sum));
  }
  const Eigen::Map<const Matrix> train(s.support.data(), s.support_count, features);
  const Eigen::Map<const Matrix> coef(s.weights.data(), s.support_count, c);
  Matrix k = kernel_matrix(Matrix(xs), Matrix(train), params_.kernel);
  if (params_.loss == LinearLoss::squared_hinge) k.array() += 1.0;
  Eigen::RowVectorXd scores = k * coef;
  if (params_.loss == LinearLoss::ridge)
    for (Eigen::Index j = 0; j < c; ++j) scores(j) += s.bias[static_cast<std::size_t>(j)];
  return by_class(std::vector<double>(scores.data(), scores.data() + c));
}

std::vector<double> LinearReadout::by_class(std::vector<double> target_scores) const {
  const auto& tc = state_.target_class;
  if (tc.empty()) return target_scores;
  std::vector<double> out(state_.classes.size(), -std::numeric_limits<double>::infinity());
  for (std::size_t t = 0; t < tc.size(); ++t)
    out[static_cast<std::size_t>(tc[t])] =
        std::max(out[static_cast<std::size_t>(tc[t])], target_scores[t]);
  return out;
}

int LinearReadout::predict(const double* v) const {
  const std::vector<double> sc = scores(v);
  std::size_t best = 0;
  for (std::size_t j = 1; j < sc.size(); ++j)
    if (sc[j] > sc[best]) best = j;
  return state_.classes[best];
}

bool valid_target_classes(const std::vector<int>& target_class, std::size_t classes) {
  if (target_class.empty() || classes == 0 || target_class.front() != 0 ||
      target_class.back() != static_cast<int>(classes) - 1)
    return false;
  for (std::size_t t = 1; t < target_class.size(); ++t)  // each step stays or moves to the next
    if (target_class[t] - target_class[t - 1] != 0 && target_class[t] - target_class[t - 1] != 1)
      return false;
  return true;
}

void LinearReadout::set_state(ReadoutState s) {
  const bool targets_ok =
      s.target_class.empty() || valid_target_classes(s.target_class, s.classes.size());
  if (!targets_ok)
    throw std::invalid_argument("read-out: its targets' classes must ascend and cover every class");
  const auto classes = s.target_count();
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
  if (!valid_calibration(s.temperature, s.uniform))
    throw std::invalid_argument("read-out: its calibration needs T > 0 and 0 <= u < 1");
  state_ = std::move(s);
  index_weights();
}

void LinearReadout::index_weights() {
  weights_by_feature_.clear();
  if (params_.kernel != LinearKernel::linear) return;
  const auto c = state_.target_count();
  const auto f = static_cast<std::size_t>(state_.features);
  weights_by_feature_.resize(c * f);
  for (std::size_t j = 0; j < c; ++j)
    for (std::size_t k = 0; k < f; ++k) weights_by_feature_[k * c + j] = state_.weights[j * f + k];
}

}  // namespace hgg
