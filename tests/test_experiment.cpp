// Experiments: the file format is checked, jobs give the same results serially and in parallel,
// an interrupted run resumes, results are never overwritten unasked, and the report is written.
// The baselines are checked on small known cases.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "detail/fold_kernels.h"  // src/
#include "hgg/baselines.h"
#include "hgg/experiment.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/random.h"
#include "hgg/report.h"
#include "mpi_dealer.h"
#include "test_support.h"

namespace hgg {
namespace {

using nlohmann::json;
using test::TempDir;
namespace fs = std::filesystem;

Frames column(std::initializer_list<double> v) {
  Frames f(static_cast<Eigen::Index>(v.size()), 1);
  Eigen::Index i = 0;
  for (double x : v) f(i++, 0) = x;
  return f;
}

TEST(Baselines, DtwMatchesAHandComputedTable) {
  // |a_i - b_j| for a = 0 1 2, b = 0 2: the best alignment (0-0, 1-0 or 1-2, 2-2) costs 1.
  EXPECT_DOUBLE_EQ(dtw_distance(column({0, 1, 2}), column({0, 2}), -1, false), 1.0);
  // Normalised by n + m: 1 / (3 + 2).
  EXPECT_DOUBLE_EQ(dtw_distance(column({0, 1, 2}), column({0, 2})), 0.2);
  EXPECT_DOUBLE_EQ(dtw_distance(column({0, 1, 2}), column({0, 1, 2})), 0.0);
  // Repeating frames costs nothing: DTW absorbs a change of speed.
  EXPECT_DOUBLE_EQ(dtw_distance(column({0, 0, 1, 1, 2}), column({0, 1, 2})), 0.0);
  EXPECT_DOUBLE_EQ(dtw_distance(column({5}), column({1, 2}), -1, false), 7.0);
  EXPECT_DOUBLE_EQ(dtw_distance(column({5}), column({1, 2})), 7.0 / 3);
  // A band that allows the diagonal only still reaches the end.
  EXPECT_DOUBLE_EQ(dtw_distance(column({0, 1, 2}), column({0, 1, 2}), 0), 0.0);
  // A narrow band forbids the cheap alignment of a shifted sequence.
  const Frames early = column({0, 5, 0, 0, 0, 0, 0, 0, 0, 0});
  const Frames late = column({0, 0, 0, 0, 0, 0, 0, 0, 5, 0});
  EXPECT_DOUBLE_EQ(dtw_distance(early, late, -1, false), 0.0);
  EXPECT_GT(dtw_distance(early, late, 0.1, false), 0.0);
  EXPECT_THROW(dtw_distance(Frames(0, 1), column({1})), std::invalid_argument);
  EXPECT_THROW(dtw_distance(column({1}), Frames::Zero(2, 2)), std::invalid_argument);
}

TEST(Baselines, DtwWindowsFollowTheDiagonalAndReachTheEnds) {
  for (auto [n, m] : {std::pair{5, 17}, {17, 5}, {9, 9}, {1, 4}, {4, 1}})
    for (double band : {-1.0, 0.0, 0.1, 0.3}) {
      EXPECT_EQ(dtw_window(n, m, band, 0).lo, 0);
      EXPECT_EQ(dtw_window(n, m, band, n - 1).hi, m - 1);
      for (int i = 1; i < n; ++i) {
        const DtwWindow a = dtw_window(n, m, band, i - 1), b = dtw_window(n, m, band, i);
        EXPECT_LE(a.lo, b.lo);
        EXPECT_LE(a.hi, b.hi);
        EXPECT_GE(a.hi + 1, b.lo) << "row " << i << " cannot be reached";
      }
    }
}

// Random walks of random lengths, some of them near copies of others (so that neighbours are
// close and the bounds have something to prune), with exact ties among them.
std::vector<Frames> random_walks(unsigned seed, int count, int dims) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> step(0, 1);
  std::uniform_int_distribution<int> length(3, 30);
  std::vector<Frames> out;
  for (int k = 0; k < count; ++k) {
    if (k > 4 && k % 5 == 0) {
      out.push_back(out[static_cast<std::size_t>(k / 2)]);  // an exact duplicate: a tie
      continue;
    }
    Frames f(length(rng), dims);
    Eigen::RowVectorXd x = Eigen::RowVectorXd::Zero(dims);
    for (Eigen::Index t = 0; t < f.rows(); ++t) {
      for (int d = 0; d < dims; ++d) x(d) += step(rng);
      f.row(t) = x;
    }
    if (k > 4 && k % 3 == 0)  // a noisy copy of an earlier one
      f = out[static_cast<std::size_t>(k - 3)] + 0.05 * Frames::Random(out[k - 3].rows(), dims);
    out.push_back(f);
  }
  return out;
}

TEST(Baselines, DtwLowerBoundsNeverExceedTheDistance) {
  const auto seqs = random_walks(11, 40, 3);
  for (double band : {-1.0, 0.05, 0.2})
    for (bool normalise : {true, false})
      for (std::size_t i = 0; i < seqs.size(); ++i)
        for (std::size_t j = 0; j < seqs.size(); j += 3) {
          const double d = dtw_distance(seqs[i], seqs[j], band, normalise);
          const double lb = dtw_lower_bound(seqs[i], seqs[j], normalise);
          EXPECT_LE(lb, d * (1 + 1e-12) + 1e-12) << i << " " << j << " band " << band;
          EXPECT_GE(lb, 0.0);
        }
}

TEST(Baselines, DtwWithLowerBoundsFindsTheExhaustiveSearchsNeighbour) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const auto train = random_walks(seed, 60, 4), queries = random_walks(seed + 100, 25, 4);
    std::vector<int> labels(train.size()), subjects(train.size());
    for (std::size_t i = 0; i < train.size(); ++i)
      labels[i] = static_cast<int>(i % 7), subjects[i] = static_cast<int>(i % 4);
    std::vector<Frames> all = queries;
    all.insert(all.end(), train.begin(), train.end());  // exact copies: distance 0, ties
    for (double band : {-1.0, 0.1}) {
      DtwParams exhaustive, pruned;
      exhaustive.lower_bounds = false;
      exhaustive.band = pruned.band = band;
      pruned.threads = 2;
      DtwNearestNeighbour a(exhaustive), b(pruned);
      a.fit(train, labels, subjects);
      b.fit(train, labels, subjects);
      std::uint64_t skipped = 0;
      for (const auto& q : all)
        for (int exclude : {-1, 2}) {
          DtwSearchStats stats;
          const auto x = a.nearest(q, band, exclude), y = b.nearest(q, band, exclude, &stats);
          EXPECT_EQ(x.index, y.index) << "seed " << seed << " band " << band;
          EXPECT_EQ(x.distance, y.distance);
          skipped += stats.pruned + stats.abandoned;
        }
      EXPECT_EQ(a.predict(all), b.predict(all));
      EXPECT_GT(skipped, 0u);  // the bounds did prune: the test compared two different searches
    }
  }
}

TEST(Baselines, DtwChoosesItsBandOnTheTrainingSubjectsOnly) {
  const auto train = random_walks(5, 40, 2);
  std::vector<int> labels(train.size()), subjects(train.size());
  for (std::size_t i = 0; i < train.size(); ++i)
    labels[i] = static_cast<int>(i % 3), subjects[i] = 1 + static_cast<int>(i % 5);
  DtwParams p;
  p.choose_band = true;
  DtwNearestNeighbour nn(p);
  nn.fit(train, labels, subjects);
  ASSERT_EQ(nn.band_accuracy().size(), dtw_band_candidates().size());
  const auto best = std::max_element(nn.band_accuracy().begin(), nn.band_accuracy().end());
  EXPECT_EQ(nn.band(), dtw_band_candidates()[best - nn.band_accuracy().begin()]);
  // Leave one subject out: a sequence's own copy (the same subject) never counts.
  std::vector<Frames> twice = train;
  twice.insert(twice.end(), train.begin(), train.end());
  std::vector<int> l2 = labels, s2 = subjects;
  l2.insert(l2.end(), labels.begin(), labels.end());
  s2.insert(s2.end(), subjects.begin(), subjects.end());
  DtwNearestNeighbour dup(p);
  dup.fit(twice, l2, s2);
  EXPECT_LT(*std::max_element(dup.band_accuracy().begin(), dup.band_accuracy().end()), 1.0);
  EXPECT_THROW(DtwNearestNeighbour(p).fit(train, labels, std::vector<int>(train.size(), 1)),
               std::invalid_argument);
}

TEST(Baselines, GroupedFoldsNeverPutOneSubjectOnBothSides) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + static_cast<int>(rng() % 80), groups = 1 + static_cast<int>(rng() % 12);
    const int folds = 2 + static_cast<int>(rng() % 6);
    std::vector<int> g(static_cast<std::size_t>(n));
    for (auto& v : g) v = static_cast<int>(rng() % groups) * 7 - 3;  // any ids, negative too
    const std::vector<int> f = grouped_folds(g, folds);
    ASSERT_EQ(f.size(), g.size());
    std::map<int, int> fold_of;
    std::set<int> used;
    for (std::size_t i = 0; i < g.size(); ++i) {
      auto [it, fresh] = fold_of.emplace(g[i], f[i]);
      EXPECT_EQ(it->second, f[i]) << "subject " << g[i] << " on both sides of a split";
      used.insert(f[i]);
    }
    const int expected = std::min<int>(folds, static_cast<int>(fold_of.size()));
    EXPECT_EQ(static_cast<int>(used.size()), expected);
    for (int v : f) EXPECT_TRUE(v >= 0 && v < expected);
  }
  EXPECT_THROW(grouped_folds({1, 2}, 1), std::invalid_argument);
}

TEST(Baselines, ResamplingKeepsTheEndsAndInterpolates) {
  const auto v = resample_flat(column({0, 10}), 5);
  EXPECT_EQ(v, (std::vector<double>{0, 2.5, 5, 7.5, 10}));
  EXPECT_EQ(resample_flat(column({3}), 3), (std::vector<double>{3, 3, 3}));
  LinearParams p;
  p.length = 3;
  p.differences = true;
  EXPECT_EQ(sequence_features(column({0, 10}), p), (std::vector<double>{0, 5, 10, 5, 5}));
  p.differences = false;
  EXPECT_EQ(sequence_features(column({0, 10}), p), (std::vector<double>{0, 5, 10}));
}

TEST(Baselines, AllClassifySeparableSequences) {
  // Class 0 rises, class 1 falls, at different speeds and lengths.
  std::vector<Frames> train, test;
  std::vector<int> labels, truth, subjects;
  for (int i = 0; i < 24; ++i) {
    const int len = 6 + i % 5, label = i % 2;
    Frames f(len, 2);
    for (int t = 0; t < len; ++t) {
      const double u = static_cast<double>(t) / (len - 1);
      f(t, 0) = label ? 1 - u : u;
      f(t, 1) = 0.1 * std::sin(i + t);
    }
    (i < 16 ? train : test).push_back(f);
    (i < 16 ? labels : truth).push_back(label + 3);  // labels need not start at 0
    if (i < 16) subjects.push_back(i / 4);
  }
  DtwNearestNeighbour nn;
  nn.fit(train, labels);
  std::vector<LinearClassifier> linear;
  for (LinearLoss loss : {LinearLoss::squared_hinge, LinearLoss::ridge})
    for (LinearKernel kernel : {LinearKernel::linear, LinearKernel::rbf}) {
      LinearParams p;
      p.readout.loss = loss;
      p.readout.kernel = kernel;
      linear.emplace_back(p);
      linear.back().fit(train, labels, subjects);
      EXPECT_GT(linear.back().c(), 0);
      EXPECT_EQ(linear.back().c_accuracy().size(), penalty_candidates().size());
    }
  for (std::size_t i = 0; i < test.size(); ++i) {
    EXPECT_EQ(nn.predict(test[i]), truth[i]);
    for (const auto& l : linear) EXPECT_EQ(l.predict(test[i]), truth[i]);
  }
  // Without subjects there is nothing to validate on: C = 1.
  LinearClassifier plain;
  plain.fit(train, labels);
  EXPECT_EQ(plain.c(), 1.0);
  EXPECT_THROW(nn.fit({}, {}), std::invalid_argument);
  EXPECT_THROW(plain.fit(train, {1}), std::invalid_argument);
  EXPECT_THROW(plain.fit(train, labels, {1, 2}), std::invalid_argument);
}

TEST(Baselines, SvmMatchesAHandSolvedProblem) {
  // Two points, +1 at x = 1 and -1 at x = -1, one feature standardised to +-1. With the bias
  // folded in (K + 1) the dual's solution is alpha = 2C / (1 + 4C) each, so the decision at
  // x is 4C x / (1 + 4C): positive on the right, negative on the left, at any C.
  std::vector<Frames> train{column({1}), column({-1})};
  LinearParams p;
  p.length = 1;
  p.differences = false;
  p.readout.c = 0.25;
  LinearClassifier svm(p);
  svm.fit(train, {1, 0});
  EXPECT_EQ(svm.predict(column({0.3})), 1);
  EXPECT_EQ(svm.predict(column({-0.3})), 0);
  EXPECT_EQ(svm.c(), 0.25);
  // The solver is exact: the read-out's own decision is 4C x / (1 + 4C) = x / 2 to rounding.
  ReadoutParams rp;
  rp.c = 0.25;
  LinearReadout readout(rp);
  readout.fit(FeatureRows{{1.0, -1.0}, 1, {}}, {1, 0});
  for (double x : {0.3, -0.7, 2.0}) {
    const auto scores = readout.scores(&x);  // classes 0 and 1
    EXPECT_NEAR(scores[1], x / 2, 1e-12) << x;
    EXPECT_NEAR(scores[0], -x / 2, 1e-12) << x;
  }
}

// The read-out's kernels, a panel of columns at a time, against the same computed from whole
// standardised copies: for panels narrower than, as wide as and wider than the matrix, with a
// constant column (scale 1, times its weight) and either kernel. The linear read-out's primal
// weights likewise.
TEST(Readout, PanelledKernelsEqualTheWholeMatricesToRounding) {
  using detail::RowsView;
  Random rng(3);
  const Eigen::Index n = 23, cols = 37;
  std::vector<double> values(static_cast<std::size_t>(n * cols));
  for (double& v : values) v = 4 * rng.uniform() - 1;
  for (Eigen::Index i = 0; i < n; ++i) values[static_cast<std::size_t>(i * cols + 5)] = 0.5;
  const RowsView x(values.data(), n, cols);
  Eigen::RowVectorXd weights(cols);
  for (Eigen::Index k = 0; k < cols; ++k) weights(k) = 0.5 + rng.uniform();
  std::vector<Eigen::Index> in, out;
  for (Eigen::Index i = 0; i < n; ++i) (i % 4 == 1 ? out : in).push_back(i);
  // The reference: mean and population standard deviation over rows `in`, by plain loops.
  Eigen::MatrixXd a(static_cast<Eigen::Index>(in.size()), cols),
      b(static_cast<Eigen::Index>(out.size()), cols);
  Eigen::RowVectorXd mean(cols), scale(cols);
  for (Eigen::Index k = 0; k < cols; ++k) {
    double sum = 0, sq = 0;
    for (const auto i : in) sum += x(i, k);
    mean(k) = sum / static_cast<double>(in.size());
    for (const auto i : in) sq += (x(i, k) - mean(k)) * (x(i, k) - mean(k));
    const double sd = std::sqrt(sq / static_cast<double>(in.size()));
    scale(k) = (sd > 1e-12 ? 1 / sd : 1.0) * weights(k);
    for (std::size_t r = 0; r < in.size(); ++r)
      a(static_cast<Eigen::Index>(r), k) = (x(in[r], k) - mean(k)) * scale(k);
    for (std::size_t r = 0; r < out.size(); ++r)
      b(static_cast<Eigen::Index>(r), k) = (x(out[r], k) - mean(k)) * scale(k);
  }
  EXPECT_DOUBLE_EQ(scale(5), weights(5));
  auto rbf = [&](const Eigen::MatrixXd& p, const Eigen::MatrixXd& q) {
    Eigen::MatrixXd k(p.rows(), q.rows());
    for (Eigen::Index i = 0; i < p.rows(); ++i)
      for (Eigen::Index j = 0; j < q.rows(); ++j)
        k(i, j) = std::exp(-(p.row(i) - q.row(j)).squaredNorm() / static_cast<double>(cols));
    return k;
  };
  Eigen::MatrixXd coef(static_cast<Eigen::Index>(in.size()), 3);
  for (Eigen::Index i = 0; i < coef.size(); ++i) coef(i) = rng.uniform() - 0.5;
  const Eigen::MatrixXd primal = a.transpose() * coef;
  for (const LinearKernel kernel : {LinearKernel::linear, LinearKernel::rbf}) {
    const Eigen::MatrixXd want_in = kernel == LinearKernel::linear ? a * a.transpose() : rbf(a, a);
    const Eigen::MatrixXd want_out = kernel == LinearKernel::linear ? b * a.transpose() : rbf(b, a);
    for (const Eigen::Index panel : {1, 5, 36, 37, 64}) {
      const auto k = detail::fold_kernels(x, weights, in, out, kernel, panel);
      SCOPED_TRACE(fmt::format("kernel {}, panel {}", linear_kernel_name(kernel), panel));
      ASSERT_EQ(k.in_in.rows(), want_in.rows());
      ASSERT_EQ(k.in_in.cols(), want_in.cols());
      ASSERT_EQ(k.out_in.rows(), want_out.rows());
      ASSERT_EQ(k.out_in.cols(), want_out.cols());
      EXPECT_LT((k.in_in - want_in).cwiseAbs().maxCoeff(),
                1e-12 * (1 + want_in.cwiseAbs().maxCoeff()));
      EXPECT_LT((k.out_in - want_out).cwiseAbs().maxCoeff(),
                1e-12 * (1 + want_out.cwiseAbs().maxCoeff()));
      EXPECT_TRUE(k.in_in.isApprox(k.in_in.transpose(), 0)) << "not exactly symmetric";
      EXPECT_LT((k.mean - mean).cwiseAbs().maxCoeff(), 1e-14);
      EXPECT_LT((k.scale - scale).cwiseAbs().maxCoeff(), 1e-12);
      const Eigen::MatrixXd w =
          detail::standardised_transpose_times(x, in, k.mean, k.scale, coef, panel);
      EXPECT_LT((w - primal).cwiseAbs().maxCoeff(), 1e-12 * (1 + primal.cwiseAbs().maxCoeff()));
    }
  }
  // No held-out rows: an empty out_in, the same in_in.
  const auto alone = detail::fold_kernels(x, weights, in, {}, LinearKernel::linear, 5);
  EXPECT_EQ(alone.out_in.rows(), 0);
  EXPECT_LT((alone.in_in - a * a.transpose()).cwiseAbs().maxCoeff(), 1e-10);
}

// The linear scores run eight classes at a time: each is still its bias plus the features'
// products added in their order, bit for bit, for class counts below, at and past a block.
TEST(Readout, LinearScoresAreEachClassSumInFeatureOrderBitForBit) {
  Random rng(5);
  for (const int classes : {1, 7, 8, 11, 20}) {
    ReadoutState st;
    st.features = 37;
    for (int c = 0; c < classes; ++c) st.classes.push_back(3 * c);
    for (int k = 0; k < st.features; ++k) {
      st.mean.push_back(rng.uniform() - 0.5);
      st.scale.push_back(0.5 + rng.uniform());
    }
    for (int i = 0; i < classes * st.features; ++i) st.weights.push_back(rng.uniform() - 0.5);
    for (int c = 0; c < classes; ++c) st.bias.push_back(rng.uniform() - 0.5);
    LinearReadout r;
    r.set_state(st);
    std::vector<double> v(static_cast<std::size_t>(st.features));
    for (double& x : v) x = 4 * rng.uniform() - 2;
    const std::vector<double> got = r.scores(v.data());
    ASSERT_EQ(got.size(), static_cast<std::size_t>(classes));
    for (int c = 0; c < classes; ++c) {
      double sum = st.bias[static_cast<std::size_t>(c)];
      for (int k = 0; k < st.features; ++k) {
        const double xs = (v[static_cast<std::size_t>(k)] - st.mean[static_cast<std::size_t>(k)]) *
                          st.scale[static_cast<std::size_t>(k)];
        sum += st.weights[static_cast<std::size_t>(c * st.features + k)] * xs;
      }
      EXPECT_EQ(got[static_cast<std::size_t>(c)], sum) << classes << " classes, class " << c;
    }
  }
}

TEST(Readout, ScoresFromItsStateAloneAndRejectsBadInput) {
  // Three classes on two features, four subjects: a fitted read-out, its state copied into a
  // fresh one (as a model file does), scores the same.
  FeatureRows x;
  x.features = 2;
  std::vector<int> labels, subjects;
  for (int s = 0; s < 4; ++s)
    for (int c = 0; c < 3; ++c) {
      x.values.insert(x.values.end(), {c + 0.1 * s, (c == 2 ? 1.0 : -1.0) - 0.05 * s});
      labels.push_back(10 + c);
      subjects.push_back(s);
    }
  for (LinearKernel kernel : {LinearKernel::linear, LinearKernel::rbf}) {
    ReadoutParams p;
    p.kernel = kernel;
    LinearReadout fitted(p);
    fitted.fit(x, labels, subjects);
    EXPECT_EQ(fitted.c_accuracy().size(), penalty_candidates().size());
    EXPECT_EQ(fitted.state().classes, (std::vector<int>{10, 11, 12}));
    LinearReadout copy(p);
    EXPECT_FALSE(copy.fitted());
    copy.set_state(fitted.state());
    for (std::size_t i = 0; i < x.rows(); ++i) {
      EXPECT_EQ(copy.scores(x.row(i)), fitted.scores(x.row(i)));
      EXPECT_EQ(copy.predict(x.row(i)), fitted.predict(x.row(i)));
    }
    ReadoutState broken = fitted.state();
    broken.mean.pop_back();
    EXPECT_THROW(copy.set_state(broken), std::invalid_argument);
  }
  LinearReadout r;
  EXPECT_THROW(r.scores(x.row(0)), std::logic_error);
  EXPECT_THROW(r.fit(x, {1, 2}), std::invalid_argument);
  FeatureRows bad = x;
  bad.values[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(r.fit(bad, labels), std::invalid_argument);
  ReadoutParams p;
  p.folds = 1;
  EXPECT_THROW(LinearReadout{p}, std::invalid_argument);
  p = {};
  p.c = -1;
  EXPECT_THROW(LinearReadout{p}, std::invalid_argument);
}

// Modes: a class done two ways, at either end of a line, with another class between them. One
// linear model per class cannot score the class high at both ends and low in the middle; a
// target per (class, mode), the class's score the larger, can. The choice of C, the held-out
// scores and the calibration stay by class; modes that split no class change nothing.
TEST(Readout, ModesGiveAClassRareWayATargetOfItsOwn) {
  FeatureRows x;
  x.features = 2;
  std::vector<int> labels, subjects, modes;
  Random rng(11);
  auto add = [&](double at, int label, int mode, int subject) {
    x.values.insert(x.values.end(), {at + 0.2 * (rng.uniform() - 0.5), rng.uniform() - 0.5});
    labels.push_back(label);
    modes.push_back(mode);
    subjects.push_back(subject);
  };
  for (int s = 0; s < 5; ++s) {
    for (int k = 0; k < 4; ++k) add(-2, 7, 0, s);  // class 7, its usual way
    add(2, 7, 1, s);                               // class 7, its rare way
    for (int k = 0; k < 4; ++k) add(0, 9, 0, s);   // class 9, between them
  }
  LinearReadout plain, split;
  plain.fit(x, labels, subjects);
  split.fit(x, labels, subjects, modes);
  EXPECT_TRUE(plain.state().target_class.empty());
  EXPECT_EQ(split.state().classes, (std::vector<int>{7, 9}));
  EXPECT_EQ(split.state().target_class, (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(split.state().weights.size(), 3u * 2u);
  ASSERT_EQ(split.held_out_scores().size(), x.rows() * 2);
  EXPECT_EQ(split.c_accuracy().size(), penalty_candidates().size());
  auto correct = [&](const LinearReadout& r) {
    int right = 0;
    for (std::size_t i = 0; i < x.rows(); ++i) right += r.predict(x.row(i)) == labels[i];
    return right;
  };
  auto held_out_correct = [&](const LinearReadout& r) {
    int right = 0;
    const auto& h = r.held_out_scores();
    for (std::size_t i = 0; i < x.rows(); ++i)
      right += (h[2 * i + 1] > h[2 * i] ? 9 : 7) == labels[i];
    return right;
  };
  const double rare[2] = {2.0, 0.0}, usual[2] = {-2.0, 0.0}, between[2] = {0.0, 0.0};
  EXPECT_EQ(split.predict(rare), 7);
  EXPECT_EQ(split.predict(usual), 7);
  EXPECT_EQ(split.predict(between), 9);
  EXPECT_EQ(correct(split), static_cast<int>(x.rows()));
  EXPECT_LT(correct(plain), static_cast<int>(x.rows()));
  EXPECT_GT(held_out_correct(split), held_out_correct(plain));
  // A class's score is the larger of its targets' (the targets' models are the state's rows).
  const std::vector<double> sc = split.scores(rare);
  ASSERT_EQ(sc.size(), 2u);
  const ReadoutState& st = split.state();
  std::vector<double> target(3);
  for (std::size_t t = 0; t < 3; ++t) {
    target[t] = st.bias[t];
    for (std::size_t k = 0; k < 2; ++k)
      target[t] += st.weights[t * 2 + k] * (rare[k] - st.mean[k]) * st.scale[k];
  }
  EXPECT_NEAR(sc[0], std::max(target[0], target[1]), 1e-12);
  EXPECT_NEAR(sc[1], target[2], 1e-12);
  // Its state alone scores the same, for either kernel; inconsistent targets are refused.
  for (LinearKernel kernel : {LinearKernel::linear, LinearKernel::rbf}) {
    ReadoutParams p;
    p.kernel = kernel;
    LinearReadout fitted(p), copy(p);
    fitted.fit(x, labels, subjects, modes);
    copy.set_state(fitted.state());
    for (std::size_t i = 0; i < x.rows(); ++i)
      EXPECT_EQ(copy.scores(x.row(i)), fitted.scores(x.row(i)));
    for (const std::vector<int>& bad :
         {std::vector<int>{0, 1, 0}, std::vector<int>{0, 0, 2}, std::vector<int>{1, 1, 1}}) {
      ReadoutState broken = fitted.state();
      broken.target_class = bad;
      EXPECT_THROW(copy.set_state(broken), std::invalid_argument);
    }
    ReadoutState fewer = fitted.state();
    fewer.target_class = {0, 1};  // the weights are three targets'
    EXPECT_THROW(copy.set_state(fewer), std::invalid_argument);
  }
  // Modes that split no class: the read-out without modes, bit for bit.
  LinearReadout same;
  same.fit(x, labels, subjects, std::vector<int>(x.rows(), 3));
  EXPECT_TRUE(same.state().target_class.empty());
  EXPECT_EQ(same.state().weights, plain.state().weights);
  EXPECT_EQ(same.held_out_scores(), plain.held_out_scores());
  EXPECT_THROW(split.fit(x, labels, subjects, {0, 1}), std::invalid_argument);
}

// Three actions by four subjects, twice each: a hand or a foot moves, each in its own way.
fs::path write_synthetic_dataset(const fs::path& dir) {
  Dataset d;
  d.name = "generic";
  d.topology = msr_topology();
  d.class_names = {"raise right hand", "raise left hand", "kick"};
  int k = 0;
  for (int label = 0; label < 3; ++label)
    for (int subject = 1; subject <= 4; ++subject)
      for (int rep = 1; rep <= 2; ++rep) {
        Sequence s;
        s.id = fmt::format("a{}_s{}_e{}", label + 1, subject, rep);
        s.label = label;
        s.subject = subject;
        s.repetition = rep;
        const int frames = 14 + (subject + rep) % 5;
        s.frames = test::msr_pose_sequence(frames, static_cast<unsigned>(++k), 0.004);
        for (int t = 0; t < frames; ++t) {
          const double u = static_cast<double>(t) / (frames - 1);
          const int joint = label == 0   ? 12
                            : label == 1 ? 11
                                         : 18;  // R hand, L hand, R foot (0-based)
          s.frames(t, 3 * joint + (label == 2 ? 2 : 1)) += (label == 2 ? -0.4 : 0.6) * u;
        }
        s.source_frames.resize(static_cast<std::size_t>(frames));
        for (int t = 0; t < frames; ++t) s.source_frames[static_cast<std::size_t>(t)] = t;
        d.sequences.push_back(std::move(s));
      }
  write_generic(d, dir);
  return dir;
}

json small_experiment() {
  return json::parse(R"({
    "name": "unit",
    "description": "synthetic",
    "seeds": 2,
    "set": {
      "gg": ["layer1_gg.epochs=4", "layer2_gg.epochs=6", "layer1_gg.max_neurons=30",
             "layer2_gg.max_neurons=20", "labeller.epochs=20"],
      "som": ["layer1_som.epochs=4", "layer2_som.epochs=6", "layer1_som.rows=5", "layer1_som.cols=5",
              "layer2_som.rows=4", "layer2_som.cols=4", "labeller.epochs=20"],
      "pyramid": ["pyramid_map.epochs=10", "motion_map.epochs=10", "pyramid_map.max_neurons=30",
                  "motion_map.max_neurons=20"]
    },
    "conditions": [
      {"label": "synth-rand25", "dataset": "generic", "protocol": "rand25"},
      {"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 2},
      {"label": "synth-cv10", "dataset": "generic", "protocol": "rand25-cv10",
       "set": ["preprocess.dynamics_order=0"]}
    ]
  })");
}

// Every run's result without its timings, keyed by file.
std::map<std::string, json> results_without_time(const fs::path& dir) {
  std::map<std::string, json> out;
  for (const auto& e : fs::recursive_directory_iterator(dir / "runs")) {
    if (!e.is_regular_file()) continue;
    json j = json::parse(test::read_text(e.path()));
    j.erase("seconds");
    out[fs::relative(e.path(), dir).string()] = j;
  }
  return out;
}

// --shard K/N: three shards one after another into one directory run every job once, write no
// report, and a --resume after them writes what the serial run wrote.
TEST(Experiment, ShardsPartitionTheJobsAndResumeAggregatesThem) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json file = small_experiment();
  file["methods"] = {"gg", "som", "dtw-1nn", "linear"};  // the pyramid's 10 s are not needed here
  const ExperimentSpec spec = parse_experiment(file, "unit.json");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "serial";
  run_experiment(spec, o);
  o.output = tmp / "sharded";
  o.shards = 3;
  std::size_t runs_before = 0;
  for (int k = 1; k <= 3; ++k) {
    o.shard = k;
    const ExperimentSummary s = run_experiment(spec, o);
    EXPECT_EQ(s.jobs, 24);
    EXPECT_EQ(s.skipped, static_cast<int>(runs_before)) << k;  // earlier shards' jobs, not redone
    const std::size_t runs = results_without_time(tmp / "sharded").size();
    EXPECT_EQ(runs - runs_before, 8u) << k;  // the longest first, dealt in turn: 8 each
    EXPECT_EQ(s.missing.size(), 24 - runs) << k;
    runs_before = runs;
    EXPECT_FALSE(fs::exists(tmp / "sharded" / "metrics.json")) << k;  // no shard reports
    EXPECT_FALSE(fs::exists(tmp / "sharded" / "timing.json")) << k;
  }
  EXPECT_EQ(results_without_time(tmp / "sharded"), results_without_time(tmp / "serial"));
  // A shard again finds its jobs done.
  o.shard = 2;
  EXPECT_EQ(run_experiment(spec, o).skipped, 24);
  // Another experiment, --force, or a shard out of range are refused.
  ExperimentSpec other = spec;
  other.source["seeds"] = 3;
  EXPECT_THROW(run_experiment(other, o), std::invalid_argument);
  o.force = true;
  EXPECT_THROW(run_experiment(spec, o), std::invalid_argument);
  o.force = false;
  for (const auto& [k, n] : {std::pair{0, 3}, {4, 3}, {1, -1}, {2, 0}}) {
    o.shard = k;
    o.shards = n;
    EXPECT_THROW(run_experiment(spec, o), std::invalid_argument) << k << "/" << n;
  }
  // A directory another shard is just creating (runs/ and no experiment.json yet) is joined;
  // one holding anything else, without experiment.json, is not an experiment's.
  o.shard = 1;
  o.shards = 3;
  o.output = tmp / "joining";
  fs::create_directories(tmp / "joining" / "runs");
  EXPECT_NO_THROW(run_experiment(spec, o));
  o.output = tmp / "foreign";
  test::write_text(tmp / "foreign" / "notes.txt", "mine");
  EXPECT_THROW(run_experiment(spec, o), std::invalid_argument);
  EXPECT_FALSE(fs::exists(tmp / "foreign" / "runs"));
  o.output = tmp / "sharded";
  // The aggregate: --resume without a shard writes the report, equal to the serial run's.
  o.shard = o.shards = 0;
  o.resume = true;
  EXPECT_EQ(run_experiment(spec, o).skipped, 24);
  EXPECT_TRUE(fs::exists(tmp / "sharded" / "timing.json"));
  // Its metrics: every method's accuracies and confusion as the serial run's (times differ).
  auto metrics = [](const fs::path& dir) {
    const json m = json::parse(test::read_text(dir / "metrics.json"));
    json kept = json::array();
    for (const auto& c : m["conditions"])
      for (const auto& [name, method] : c["methods"].items())
        kept.push_back({c["label"], name, method["test_accuracy"], method["confusion"]});
    return std::pair{m["finished"], kept};
  };
  EXPECT_EQ(metrics(tmp / "sharded"), metrics(tmp / "serial"));
  EXPECT_EQ(metrics(tmp / "sharded").first, true);
}

// Processes sharing one experiment, played by threads of this one: what tools/mpi_dealer.cpp
// carries over MPI, carried through memory, so that run_experiment's side of it is tested
// without MPI (and under the sanitizers).
struct SharedDeal {
  explicit SharedDeal(int n) : ranks(n), dealt_to(static_cast<std::size_t>(n), 0) {}
  const int ranks;
  std::mutex mutex;
  std::condition_variable changed;
  bool set_up = false, dealt = false;
  std::string setup_error;
  std::vector<std::size_t> jobs;
  std::size_t next = 0;
  int finished = 0;
  long failures = 0;
  std::vector<int> dealt_to;
};

class InMemoryDealer final : public JobDealer {
 public:
  InMemoryDealer(SharedDeal& shared, int rank) : s_(shared), rank_(rank) {}
  int rank() const override { return rank_; }
  int ranks() const override { return s_.ranks; }
  std::string share_setup(const std::string& leader_error) override {
    std::unique_lock<std::mutex> lock(s_.mutex);
    if (rank_ == 0) {
      s_.setup_error = leader_error;
      s_.set_up = true;
      s_.changed.notify_all();
    }
    s_.changed.wait(lock, [&] { return s_.set_up; });
    return s_.setup_error;
  }
  void deal(std::vector<std::size_t> jobs) override {
    EXPECT_EQ(rank_, 0);
    std::lock_guard<std::mutex> lock(s_.mutex);
    s_.jobs = std::move(jobs);
    s_.dealt = true;
    s_.changed.notify_all();
  }
  std::optional<std::size_t> next() override {
    std::unique_lock<std::mutex> lock(s_.mutex);
    s_.changed.wait(lock, [&] { return s_.dealt; });
    if (s_.next == s_.jobs.size()) return std::nullopt;
    ++s_.dealt_to[static_cast<std::size_t>(rank_)];
    return s_.jobs[s_.next++];
  }
  long finish(long failures) override {
    std::unique_lock<std::mutex> lock(s_.mutex);
    s_.failures += failures;
    ++s_.finished;
    s_.changed.notify_all();
    s_.changed.wait(lock, [&] { return s_.finished == s_.ranks; });
    return s_.failures;
  }

 private:
  SharedDeal& s_;
  int rank_;
};

// Runs `options` as `ranks` processes sharing one dealer; returns each one's error ("" if it
// returned), "LeaderFailed: ..." for a follower told of the leader's.
std::vector<std::string> run_shared(const ExperimentSpec& spec, int ranks,
                                    const std::function<ExperimentOptions(int)>& options,
                                    SharedDeal& shared) {
  std::vector<std::string> errors(static_cast<std::size_t>(ranks));
  std::vector<std::unique_ptr<InMemoryDealer>> dealers;
  for (int r = 0; r < ranks; ++r) dealers.push_back(std::make_unique<InMemoryDealer>(shared, r));
  std::vector<std::thread> processes;
  for (int r = 0; r < ranks; ++r)
    processes.emplace_back([&, r] {
      ExperimentOptions o = options(r);
      o.dealer = dealers[static_cast<std::size_t>(r)].get();
      try {
        run_experiment(spec, o);
      } catch (const LeaderFailed& e) {
        errors[static_cast<std::size_t>(r)] = std::string("LeaderFailed: ") + e.what();
      } catch (const std::exception& e) {
        errors[static_cast<std::size_t>(r)] = e.what();
      }
    });
  for (auto& p : processes) p.join();
  return errors;
}

// Three processes dealt the jobs one at a time write what one process writes, file for file
// (timings aside), and the leader alone the report; a follower that cannot run its jobs fails
// them without holding the others, the leader says so and writes no timing.json, and --resume
// completes the run; a leader that cannot prepare the directory stops every process.
TEST(Experiment, ProcessesSharingADealerWriteWhatOneProcessWrites) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json file = small_experiment();
  file["methods"] = {"gg", "som", "dtw-1nn", "linear"};
  const ExperimentSpec spec = parse_experiment(file, "unit.json");
  ExperimentOptions serial;
  serial.data_root = data;
  serial.output = tmp / "serial";
  run_experiment(spec, serial);
  auto options = [&](const fs::path& output) {
    return [&, output](int) {
      ExperimentOptions o;
      o.data_root = data;
      o.output = output;
      return o;
    };
  };
  {
    SharedDeal shared(3);
    const auto errors = run_shared(spec, 3, options(tmp / "shared"), shared);
    EXPECT_EQ(errors, std::vector<std::string>(3));
    EXPECT_EQ(shared.next, 24u);  // every job dealt once
    EXPECT_GT(shared.dealt_to[1] + shared.dealt_to[2], 0);
    EXPECT_EQ(results_without_time(tmp / "shared"), results_without_time(tmp / "serial"));
    EXPECT_TRUE(fs::exists(tmp / "shared" / "report.html"));
    EXPECT_EQ(json::parse(test::read_text(tmp / "shared" / "timing.json"))["processes"], 3);
    EXPECT_EQ(test::read_text(tmp / "shared" / "splits" / "synth-rand25" / "seed001.json"),
              test::read_text(tmp / "serial" / "splits" / "synth-rand25" / "seed001.json"));
  }
  {  // A follower without the data fails what it is dealt; --resume runs those jobs again.
    SharedDeal shared(3);
    const auto errors = run_shared(
        spec, 3,
        [&](int r) {
          ExperimentOptions o = options(tmp / "broken")(r);
          if (r == 2) o.data_root = tmp / "nowhere";
          return o;
        },
        shared);
    EXPECT_NE(errors[0].find("failed in other processes"), std::string::npos) << errors[0];
    EXPECT_EQ(errors[1], "");
    EXPECT_NE(errors[2].find("process 2/3: cannot run jobs"), std::string::npos) << errors[2];
    EXPECT_FALSE(fs::exists(tmp / "broken" / "timing.json"));
    EXPECT_EQ(shared.next, 24u);
    EXPECT_LT(results_without_time(tmp / "broken").size(), 24u);
    ExperimentOptions resume = options(tmp / "broken")(0);
    resume.resume = true;
    EXPECT_EQ(run_experiment(spec, resume).skipped, static_cast<int>(24 - shared.dealt_to[2]));
    EXPECT_EQ(results_without_time(tmp / "broken"), results_without_time(tmp / "serial"));
  }
  {  // The leader refuses a directory that is not empty: every process stops, nothing is run.
    test::write_text(tmp / "taken" / "notes.txt", "mine");
    SharedDeal shared(3);
    const auto errors = run_shared(spec, 3, options(tmp / "taken"), shared);
    EXPECT_NE(errors[0].find("is not empty"), std::string::npos) << errors[0];
    for (int r : {1, 2})
      EXPECT_EQ(errors[static_cast<std::size_t>(r)], "LeaderFailed: " + errors[0]);
    EXPECT_FALSE(fs::exists(tmp / "taken" / "runs"));
    EXPECT_EQ(test::read_text(tmp / "taken" / "notes.txt"), "mine");
  }
  // Shards and a dealer are two ways of splitting one experiment: refused together.
  SharedDeal shared(1);
  InMemoryDealer alone(shared, 0);
  ExperimentOptions both = options(tmp / "both")(0);
  both.dealer = &alone;
  both.shard = 1;
  both.shards = 2;
  EXPECT_THROW(run_experiment(spec, both), std::invalid_argument);
}

TEST(Experiment, ParallelEqualsSerialResumesAndNeverOverwritesUnasked) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  const ExperimentSpec spec = parse_experiment(small_experiment(), "unit.json");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "serial";
  const ExperimentSummary serial = run_experiment(spec, o);
  // 2 seeds + 2 folds + 2 seeds, five methods each (gg, som, pyramid and both baselines).
  EXPECT_EQ(serial.jobs, 30);
  EXPECT_EQ(serial.skipped, 0);
  o.output = tmp / "parallel";
  o.jobs = 3;
  run_experiment(spec, o);
  const auto a = results_without_time(tmp / "serial"), b = results_without_time(tmp / "parallel");
  ASSERT_EQ(a.size(), 30u);
  EXPECT_EQ(a, b);

  // An existing results directory is refused unless asked.
  EXPECT_THROW(run_experiment(spec, o), std::invalid_argument);
  // Resume: only the missing run is redone, with the same result.
  fs::path removed;
  for (const auto& e : fs::directory_iterator(tmp / "parallel" / "runs" / "synth-loso"))
    if (e.path().filename().string().rfind("gg-", 0) == 0) removed = e.path();
  ASSERT_FALSE(removed.empty());
  fs::remove(removed);
  o.resume = true;
  const ExperimentSummary resumed = run_experiment(spec, o);
  EXPECT_EQ(resumed.skipped, 29);
  EXPECT_EQ(results_without_time(tmp / "parallel"), a);
  // Resuming a different experiment into it is refused; --force starts afresh and keeps
  // files the experiment did not write.
  ExperimentSpec other = spec;
  other.source["seeds"] = 3;
  EXPECT_THROW(run_experiment(other, o), std::invalid_argument);
  test::write_text(tmp / "parallel" / "notes.txt", "mine");
  o.resume = false;
  o.force = true;
  EXPECT_EQ(run_experiment(spec, o).skipped, 0);
  EXPECT_EQ(test::read_text(tmp / "parallel" / "notes.txt"), "mine");

  // The report: metrics, both tables, confusion matrices, figures, one page.
  const json m = json::parse(test::read_text(tmp / "serial" / "metrics.json"));
  ASSERT_EQ(m["conditions"].size(), 3u);
  const json& gg = m["conditions"][0]["methods"]["gg"];
  EXPECT_EQ(gg["runs"], 2);
  EXPECT_EQ(gg["test_accuracy"]["values"].size(), 2u);
  const double rt = gg["relative_time"].get<double>() +
                    m["conditions"][0]["methods"]["som"]["relative_time"].get<double>();
  EXPECT_NEAR(rt, 1.0, 1e-12);
  // The synthetic actions are easy: DTW separates them, and so must the model.
  EXPECT_GE(m["conditions"][0]["methods"]["dtw-1nn"]["test_accuracy"]["mean"].get<double>(), 0.9);
  EXPECT_GE(gg["train_accuracy"]["mean"].get<double>(), 0.6);
  // rand25-cv10 runs record the fold each model was chosen on.
  const json cv =
      json::parse(test::read_text(tmp / "serial" / "runs" / "synth-cv10" / "gg-run000.json"));
  EXPECT_EQ(cv["validation"]["accuracy"].size(), 10u);
  for (const char* f :
       {"table3.md", "table3.csv", "table4.md", "table4.csv", "report.html",
        "confusion/synth-rand25-gg.csv", "confusion/synth-loso-linear.svg",
        "figures/synth-rand25-gg-growth.svg", "figures/synth-loso-som-layer2-umatrix.svg",
        "splits/synth-rand25/seed001.json", "models/synth-rand25/gg-run001.hgg",
        "figures/synth-loso-per-class.svg", "figures/synth-loso-per-run.svg",
        "figures/synth-rand25-gg-growth-layer2.svg", "figures/synth-loso-gg-qe.svg",
        "figures/synth-loso-som-te.svg", "figures/synth-loso-som-trajectory.svg",
        "figures/synth-loso-skeletons.svg"})
    EXPECT_TRUE(fs::exists(tmp / "serial" / f)) << f;
  // Every figure has something drawn, and no coordinate or label is NaN or infinite.
  const std::regex not_a_number(R"([^a-z](-?nan|-?inf)[^a-z])");
  int figures = 0;
  for (const char* sub : {"figures", "confusion"})
    for (const auto& e : fs::directory_iterator(tmp / "serial" / sub)) {
      if (e.path().extension() != ".svg") continue;
      ++figures;
      std::string svg = test::read_text(e.path());
      EXPECT_TRUE(svg.find("<rect") != std::string::npos ||
                  svg.find("<polyline") != std::string::npos ||
                  svg.find("<circle") != std::string::npos)
          << e.path();
      std::transform(svg.begin(), svg.end(), svg.begin(),
                     [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
      EXPECT_FALSE(std::regex_search(svg, not_a_number)) << e.path();
    }
  EXPECT_GT(figures, 40);
  const std::string html = test::read_text(tmp / "serial" / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  // Nothing to fetch: the only URL is the SVG namespace.
  for (const char* fetch : {"src=", "href=", "url(", "<link", "<img", "@import"})
    EXPECT_EQ(html.find(fetch), std::string::npos) << fetch;
  // The Markdown for docs/RESULTS.md comes from the same metrics.
  const std::string md = results_markdown({tmp / "serial"});
  EXPECT_NE(md.find("| synth-rand25 | rand25 | 2 | GG |"), std::string::npos);
}

// --methods / --conditions run part of an experiment: the rest is left for --resume, the
// directory holds the whole experiment (so the resume is accepted), nothing marks it finished
// until then, and the results are those of one whole run. Unknown names are refused before
// anything is written.
TEST(Experiment, PartOfAnExperimentRunsFirstAndResumeRunsTheRest) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"gg", "dtw-1nn", "linear"};
  const ExperimentSpec spec = parse_experiment(doc, "unit.json");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "whole";
  o.jobs = 2;
  run_experiment(spec, o);

  o.output = tmp / "part";
  o.only_methods = {"dtw-1nn", "gg"};
  o.only_conditions = {"synth-loso"};
  ExperimentSummary part = run_experiment(spec, o);
  EXPECT_EQ(part.jobs, 18);  // 6 runs x 3 methods
  EXPECT_EQ(part.left, 14);  // 2 folds x 2 methods ran
  const auto first = results_without_time(tmp / "part");
  ASSERT_EQ(first.size(), 4u);
  for (const auto& [file, r] : first) {
    EXPECT_EQ(r["condition"], "synth-loso") << file;
    EXPECT_TRUE(r["method"] == "gg" || r["method"] == "dtw-1nn") << file;
  }
  EXPECT_FALSE(fs::exists(tmp / "part" / "timing.json"));
  EXPECT_NE(results_markdown({tmp / "part"}).find("**Unfinished**: 4 runs"), std::string::npos);

  o.only_methods = {"linear"};
  o.only_conditions.clear();
  o.resume = true;
  part = run_experiment(spec, o);
  EXPECT_EQ(part.skipped, 4);
  EXPECT_EQ(part.left, 8);
  o.only_methods.clear();
  part = run_experiment(spec, o);
  EXPECT_EQ(part.skipped, 10);
  EXPECT_EQ(part.left, 0);
  EXPECT_TRUE(fs::exists(tmp / "part" / "timing.json"));
  EXPECT_EQ(results_without_time(tmp / "part"), results_without_time(tmp / "whole"));

  for (const auto& [methods, conditions, says] :
       {std::tuple<std::vector<std::string>, std::vector<std::string>, std::string>{
            {"pyramid"}, {}, "no method 'pyramid'"},
        {{}, {"synth-lso"}, "no condition 'synth-lso'"}}) {
    ExperimentOptions bad;
    bad.data_root = data;
    bad.output = tmp / "refused";
    bad.only_methods = methods;
    bad.only_conditions = conditions;
    try {
      run_experiment(spec, bad);
      ADD_FAILURE() << says;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(tmp / "refused"));
  }
}

// A job that runs for longer than the heartbeat leaves a line saying what is running, so that a
// long SOM does not look like a hang (the CLI's heartbeat is a minute).
TEST(Experiment, AHeartbeatSaysWhatIsRunning) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"som"};
  // 100 epochs: 20 took 0.05 s on a quiet AMD EPYC with AVX-512, too close to the floor below.
  doc["set"]["som"] = {"layer1_som.epochs=100", "layer2_som.epochs=100", "labeller.epochs=100"};
  doc["conditions"] = json::parse(
      R"([{"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 1}])");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "out";
  o.heartbeat_seconds = 0.005;
  std::vector<std::string> lines;
  o.log = [&](const std::string& line) { lines.push_back(line); };
  const auto t0 = std::chrono::steady_clock::now();
  run_experiment(parse_experiment(doc, "unit.json"), o);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::size_t beats = 0;
  for (const auto& l : lines)
    if (l.find("still running: synth-loso som run ") != std::string::npos) ++beats;
  ASSERT_GT(seconds, 0.05) << "the job was too quick to test a heartbeat";
  EXPECT_GE(beats, 1u);
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.back().rfind("[1/1] synth-loso som run", 0), 0u) << lines.back();
}

// hgg report --markdown --update: the given experiment's section replaces its own in place,
// the other sections stay word for word, the closing section is rewritten; a table of the
// pyramid against the baselines that draws on an experiment not given is kept when untouched and
// refused when the update would rebuild it without that experiment.
// --set and --folds cut an experiment without a JSON file of its own: every condition takes the
// sets (each method those of its sections), cs-all/loso conditions the fold count; the cut is
// what the directory records, so resuming it uncut is refused. A set no method takes is refused.
TEST(Experiment, CutFromTheCommandLineRecordsTheCut) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"dtw-1nn", "linear"};
  const ExperimentCut cut{{"preprocess.dynamics_order=0", "dtw.band=0.2"}, 1};
  const json cut_doc = cut_experiment(doc, cut, "unit.json");
  for (const auto& c : cut_doc["conditions"]) {
    const auto sets = c["set"].get<std::vector<std::string>>();
    ASSERT_GE(sets.size(), 2u) << c.dump();
    EXPECT_EQ(sets[sets.size() - 2], "preprocess.dynamics_order=0");
    EXPECT_EQ(sets.back(), "dtw.band=0.2");
    EXPECT_EQ(c.contains("folds"), c["protocol"] == "loso") << c.dump();
  }
  const ExperimentSpec spec = parse_experiment(cut_doc, "unit.json");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "cut";
  const ExperimentSummary s = run_experiment(spec, o);
  EXPECT_EQ(s.jobs, 10);  // 2 seeds + 1 fold + 2 seeds, two methods
  int loso_runs = 0;
  for (const auto& e : fs::directory_iterator(tmp / "cut" / "runs" / "synth-loso"))
    loso_runs += e.path().extension() == ".json";
  EXPECT_EQ(loso_runs, 2);
  o.resume = true;
  EXPECT_THROW(run_experiment(parse_experiment(doc, "unit.json"), o), std::invalid_argument);
  EXPECT_EQ(run_experiment(spec, o).skipped, 10);

  auto refused = [&](const json& d, const ExperimentCut& c, const std::string& says) {
    try {
      (void)cut_experiment(d, c, "unit.json");
      ADD_FAILURE() << says;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
    }
  };
  json models = small_experiment();
  models["methods"] = {"gg"};
  refused(models, {{"dtw.band=0.2"}, 0}, "no method of condition 'synth-rand25'");
  refused(doc, {{"layer1_gg.epochs=3"}, 0}, "has a 'layer1_gg' section");
  refused(doc, {{"epochs=3"}, 0}, "expected section.key=value");
  refused(doc, {{}, -1}, "--folds -1");
  EXPECT_NO_THROW((void)cut_experiment(
      models, {{"layer1_gg.epochs=3", "preprocess.dynamics_order=1"}, 0}, "unit.json"));
}

TEST(Experiment, UpdatingAResultsPageReplacesOnlyTheGivenExperiments) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"dtw-1nn"};
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "unit";
  run_experiment(parse_experiment(doc, "unit.json"), o);
  const std::string fresh = results_markdown({tmp / "unit"});
  const std::string unit_section =
      fresh.substr(fresh.find("## unit\n"), fresh.find("\n## Why") + 1 - fresh.find("## unit\n"));
  const std::string bar = "## The bar: the baselines against the reference\n\nold bar rows\n\n";
  const std::string versus =
      "## The pyramid against the strongest baseline\n\n| experiment | condition |\n|---|---|\n"
      "| honest | x |\n\n";
  const std::string before = "## first\n\nkept, word for word\n\n";
  const std::string after = "## last\n\nalso kept\n\n";
  const std::string page = "# Results\n\nold intro\n\n" + bar + versus + before +
                           "## unit\n\nold numbers\n\n" + after +
                           "## Why our numbers differ from the paper's\n\nold why\n";
  const std::string updated = update_results_markdown(page, "RESULTS.md", {tmp / "unit"});
  EXPECT_EQ(updated.find("old numbers"), std::string::npos);
  EXPECT_EQ(updated.find("old why"), std::string::npos);
  EXPECT_EQ(updated.find("old intro"), std::string::npos);  // the preamble is the current one
  const std::size_t at = updated.find(bar + versus + before + unit_section + after);
  EXPECT_NE(at, std::string::npos) << updated;
  EXPECT_NE(updated.find("## Why our numbers differ"), std::string::npos);
  // A new experiment goes after the last one; updating with the same data twice changes nothing.
  const std::string without =
      "# Results\n\n" + bar + before + "## Why our numbers differ from the paper's\n\nold why\n";
  const std::string added = update_results_markdown(without, "RESULTS.md", {tmp / "unit"});
  EXPECT_NE(added.find(before + unit_section + "## Why"), std::string::npos) << added;
  EXPECT_EQ(update_results_markdown(added, "RESULTS.md", {tmp / "unit"}), added);
  // The versus table drew on 'unit' as well as 'honest': rebuilding it from 'unit' alone would
  // drop honest's rows.
  const std::string both = "# Results\n\n" +
                           std::string(
                               "## The pyramid against the strongest baseline\n\n|---|\n| honest | "
                               "x |\n| unit | y |\n\n") +
                           "## unit\n\nold\n";
  try {
    update_results_markdown(both, "RESULTS.md", {tmp / "unit"});
    ADD_FAILURE() << "a table without honest's rows";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("RESULTS.md: its table of the pyramid"),
              std::string::npos);
    EXPECT_NE(std::string(e.what()).find("'honest'"), std::string::npos);
  }
  EXPECT_THROW(update_results_markdown("no sections\n", "RESULTS.md", {tmp / "unit"}),
               std::invalid_argument);
}

// The figure of RESULTS.md and the report: one box per stage, every label closed, and the text
// names the gated parts (the hand map, the mirror images) so that the figure says what the
// defaults do.
TEST(Experiment, TheArchitectureFigureDrawsEveryStageAndItsGates) {
  const std::string svg = pyramid_architecture_svg();
  ASSERT_EQ(svg.rfind("<svg ", 0), 0u);
  ASSERT_GE(svg.size(), 7u);
  EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n");
  auto count = [&](const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = svg.find(what); at != std::string::npos; at = svg.find(what, at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(count("<rect "), 13u);
  EXPECT_EQ(count("<text "), count("</text>"));
  for (const char* stage : {"posture map", "motion map", "hand map", "soft activity",
                            "temporal pyramid", "ridge read-out", "trajectory layer",
                            "An ensemble of seven", "mirror image", "mirror_share"})
    EXPECT_NE(svg.find(stage), std::string::npos) << stage;
  // Each line of small print fits the figure's width (about 6 px a character at 11 px).
  const std::regex small(R"(<text x="10" y="\d+" font-size="11"[^>]*>([^<]*)</text>)");
  std::size_t lines = 0;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), small); it != std::sregex_iterator();
       ++it, ++lines)
    EXPECT_LE((*it)[1].length() * 6 + 10, 1100u) << (*it)[1];
  EXPECT_GE(lines, 3u);
}

TEST(Experiment, NestedSelectionChoosesOnTrainingSubjectsAndRecordsIt) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"pyramid", "dtw-1nn"};
  doc["set"]["pyramid"] = {"pyramid_map.max_neurons=12", "pyramid_map.epochs=5",
                           "motion_map.max_neurons=12", "motion_map.epochs=5",
                           "pyramid.choose_levels=false"};  // the levels are the variants here
  doc["conditions"] = json::parse(
      R"([{"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 2}])");
  doc["select"] = json::parse(R"({"pyramid": {"folds": 3, "variants": [
      {"name": "four-levels", "set": ["pyramid.levels=4"]},
      {"name": "one-level", "set": ["pyramid.levels=1"]}]}})");
  const ExperimentSpec spec = parse_experiment(doc, "unit.json");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "out";
  run_experiment(spec, o);
  int runs = 0;
  for (const auto& e : fs::directory_iterator(tmp / "out" / "runs" / "synth-loso")) {
    if (e.path().filename().string().rfind("pyramid-", 0) != 0) continue;
    const json r = json::parse(test::read_text(e.path()));
    ASSERT_TRUE(r.contains("selection")) << e.path();
    const json& sel = r["selection"];
    EXPECT_EQ(sel["variants"], json({"four-levels", "one-level"}));
    ASSERT_EQ(sel["inner_accuracy"].size(), 2u);
    // The larger inner accuracy wins, ties the earlier variant; the run's model is the choice.
    const double a = sel["inner_accuracy"][0], b = sel["inner_accuracy"][1];
    EXPECT_GT(a + b, 0.0);
    const std::string chosen = b > a ? "one-level" : "four-levels";
    EXPECT_EQ(sel["chosen"], chosen);
    const Model m = load_model(tmp / "out" / r["model"].get<std::string>());
    EXPECT_EQ(m.params.pyramid.levels, chosen == "one-level" ? 1 : 4);
    // The inner folds hold the training subjects only: the test subject is never among them.
    EXPECT_GE(sel["folds"].get<int>(), 2);
    ++runs;
  }
  EXPECT_EQ(runs, 2);
  // The report aggregates the inner accuracies per variant and counts the choices.
  {
    const json agg = aggregate_results(tmp / "out");
    const json& sel = agg["conditions"][0]["methods"]["pyramid"]["selection"];
    ASSERT_EQ(sel["variants"].size(), 2u);
    double inner = 0;
    int chosen = 0;
    for (const auto& e : fs::directory_iterator(tmp / "out" / "runs" / "synth-loso")) {
      if (e.path().filename().string().rfind("pyramid-", 0) != 0) continue;
      const json r = json::parse(test::read_text(e.path()));
      inner += r["selection"]["inner_accuracy"][1].get<double>() / 2;
      chosen += r["selection"]["chosen"] == "one-level";
    }
    EXPECT_DOUBLE_EQ(sel["variants"][1]["inner_accuracy"]["mean"].get<double>(), inner);
    EXPECT_EQ(sel["variants"][1]["chosen"].get<int>(), chosen);
    EXPECT_EQ(sel["variants"][0]["chosen"].get<int>() + chosen, 2);
    const std::string md = results_markdown({tmp / "out"});
    EXPECT_NE(md.find("| condition | four-levels | one-level |"), std::string::npos) << md;
    EXPECT_NE(
        md.find(fmt::format("| synth-loso | {:.1f} (",
                            100 * sel["variants"][0]["inner_accuracy"]["mean"].get<double>())),
        std::string::npos)
        << md;
  }
  // The pyramid against the strongest baseline, in the report and in the Markdown, with the
  // difference of the two means and which one is ahead.
  const json agg = aggregate_results(tmp / "out");
  const json& ms = agg["conditions"][0]["methods"];
  const double diff = 100 * (ms["pyramid"]["test_accuracy"]["mean"].get<double>() -
                             ms["dtw-1nn"]["test_accuracy"]["mean"].get<double>());
  auto pct = [](const json& a) {  // two runs: mean ± std
    return fmt::format("{:.2f} ± {:.2f}", 100 * a["mean"].get<double>(),
                       100 * a["std"].get<double>());
  };
  // The standard error of the two runs' differences (run by run, the same split): |d0 - d1| / 2.
  const json& pv = ms["pyramid"]["test_accuracy"]["values"];
  const json& dv = ms["dtw-1nn"]["test_accuracy"]["values"];
  ASSERT_EQ(ms["pyramid"]["run_ids"], ms["dtw-1nn"]["run_ids"]);
  double d[2];
  for (int i = 0; i < 2; ++i) d[i] = 100 * (pv[i].get<double>() - dv[i].get<double>());
  EXPECT_NEAR((d[0] + d[1]) / 2, diff, 1e-9);
  const auto count = [&](auto pred) { return int(pred(d[0])) + int(pred(d[1])); };
  const std::string paired = fmt::format(
      "{:.2f} ({} / {} / {})", std::abs(d[0] - d[1]) / 2, count([](double x) { return x > 0; }),
      count([](double x) { return x == 0; }), count([](double x) { return x < 0; }));
  const std::string md = results_markdown({tmp / "out"});
  EXPECT_NE(md.find("## The pyramid against the strongest baseline"), std::string::npos);
  EXPECT_NE(md.find(fmt::format(
                "| unit | synth-loso | loso | 2 | {} | DTW 1-NN | {} | {:+.2f} | {} | {} |",
                pct(ms["pyramid"]["test_accuracy"]), pct(ms["dtw-1nn"]["test_accuracy"]), diff,
                paired, diff >= 0 ? "**pyramid**" : "DTW 1-NN")),
            std::string::npos)
      << md;
  EXPECT_NE(md.find(fmt::format("Ahead on **{} of 1** honest conditions", diff >= 0 ? 1 : 0)),
            std::string::npos);
  // A second experiment measuring the same condition adds a row, not a condition; the condition
  // counts as ahead only if the pyramid is ahead in both.
  {
    fs::copy(tmp / "out", tmp / "again", fs::copy_options::recursive);
    json manifest = json::parse(test::read_text(tmp / "again" / "experiment.json"));
    manifest["spec"]["name"] = "unit-again";
    test::write_text(tmp / "again" / "experiment.json", manifest.dump(1) + "\n");
    const std::string both = results_markdown({tmp / "out", tmp / "again"});
    EXPECT_NE(both.find("| unit-again | synth-loso | loso | 2 |"), std::string::npos) << both;
    EXPECT_NE(both.find(fmt::format("Ahead on **{} of 1** honest conditions", diff >= 0 ? 1 : 0)),
              std::string::npos)
        << both;
    // The copy's pyramid put behind its baseline: the condition is no longer ahead.
    for (const auto& e : fs::directory_iterator(tmp / "again" / "runs" / "synth-loso")) {
      json run = json::parse(test::read_text(e.path()));
      if (run["method"] != "pyramid") continue;
      run["test"]["accuracy"] = -1.0;
      test::write_text(e.path(), run.dump(1) + "\n");
    }
    const std::string behind = results_markdown({tmp / "out", tmp / "again"});
    EXPECT_NE(behind.find("Ahead on **0 of 1** honest conditions"), std::string::npos) << behind;
  }
  write_report(tmp / "out");
  const std::string html = test::read_text(tmp / "out" / "report.html");
  EXPECT_NE(html.find("The pyramid against the strongest baseline"), std::string::npos);
  EXPECT_NE(html.find("posture map"), std::string::npos);  // the architecture's figure
  EXPECT_EQ(html.find("url("), std::string::npos);
  // Bad selections are refused by name.
  auto refused = [&](const char* select, const char* what) {
    json bad = doc;
    bad["select"] = json::parse(select);
    try {
      (void)parse_experiment(bad, "unit.json");
      ADD_FAILURE() << select;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  refused(R"({"dtw-1nn": {"variants": [{"name": "a"}]}})", "only gg, som and pyramid");
  refused(R"({"pyramid": {"variants": []}})", "non-empty list");
  refused(R"({"pyramid": {"folds": 1, "variants": [{"name": "a"}]}})", "folds = 1");
  refused(R"({"pyramid": {"folds": 4294967298, "variants": [{"name": "a"}]}})",
          "select.pyramid.folds = 4294967298");
  refused(R"({"pyramid": {"variants": [{"name": "a"}, {"name": "a"}]}})", "distinct");
  refused(R"({"pyramid": {"seeds": 0, "variants": [{"name": "a"}]}})", "seeds = 0");
  refused(R"({"pyramid": {"first_seed": -1, "variants": [{"name": "a"}]}})", "first_seed = -1");
  refused(R"({"pyramid": {"first_seed": 1.5, "variants": [{"name": "a"}]}})", "first_seed");
  refused(R"({"pyramid": {"variants": [{"name": "a", "set": ["pyramid.levels=0"]}]}})",
          "variant 'a'");
}

namespace {
// The pyramid alone on small maps, one loso fold of the synthetic dataset: what the selection
// tests below vary their `select` over.
json small_pyramid_loso_experiment() {
  json doc = small_experiment();
  doc["methods"] = {"pyramid"};
  doc["set"]["pyramid"] = {"pyramid_map.max_neurons=12", "pyramid_map.epochs=5",
                           "motion_map.max_neurons=12", "motion_map.epochs=5"};
  doc["conditions"] = json::parse(
      R"([{"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 1}])");
  return doc;
}

// The `selection` record of the pyramid's run in a results directory of that experiment.
json pyramid_selection(const fs::path& out) {
  for (const auto& e : fs::directory_iterator(out / "runs" / "synth-loso"))
    if (e.path().filename().string().rfind("pyramid-", 0) == 0)
      return json::parse(test::read_text(e.path()))["selection"];
  return json();
}
}  // namespace

// select.seeds = K: each variant's inner accuracy is the mean over K models per inner fold, the
// first with the run's seed; each seed's accuracy is recorded, and the first is what a
// selection without seeds gives.
TEST(Experiment, NestedSelectionOverSeedsRecordsEachSeedsInnerAccuracy) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_pyramid_loso_experiment();
  auto inner = [&](int seeds, const fs::path& out) {
    json d = doc;
    d["select"] = json::parse(fmt::format(R"({{"pyramid": {{"folds": 3, "seeds": {}, "variants": [
        {{"name": "tau-0.5", "set": ["pyramid.temperature=0.5"]}},
        {{"name": "tau-0.1", "set": ["pyramid.temperature=0.1"]}}]}}}})",
                                          seeds));
    ExperimentOptions o;
    o.data_root = data;
    o.output = out;
    run_experiment(parse_experiment(d, "unit.json"), o);
    return pyramid_selection(out);
  };
  const json one = inner(1, tmp / "one"), three = inner(3, tmp / "three");
  EXPECT_FALSE(one.contains("inner_seed_accuracy"));
  ASSERT_EQ(three["inner_seed_accuracy"].size(), 2u);
  // (The synthetic classes are apart at any seed, so every seed may score the same here.)
  for (int v = 0; v < 2; ++v) {
    const json& by_seed = three["inner_seed_accuracy"][v];
    ASSERT_EQ(by_seed.size(), 3u);
    EXPECT_DOUBLE_EQ(by_seed[0].get<double>(), one["inner_accuracy"][v].get<double>());
    double mean = 0;
    for (const auto& a : by_seed) mean += a.get<double>() / 3;
    EXPECT_NEAR(three["inner_accuracy"][v].get<double>(), mean, 1e-12);
  }
  // The choice follows the mean over the seeds (ties: the earlier variant).
  EXPECT_EQ(three["chosen"],
            three["inner_accuracy"][1].get<double>() > three["inner_accuracy"][0].get<double>()
                ? "tau-0.1"
                : "tau-0.5");
  EXPECT_FALSE(three.contains("inner_seeds"));  // seeds 0 .. 2, the plain block
}

// select.first_seed K: the inner seeds K .. K+seeds-1, each the model seed inner_dtw --seed
// gives; seed 0 is the run's own and the others are derived from it, none equal.
TEST(Experiment, NestedSelectionFromALaterFirstSeedRecordsItsSeeds) {
  EXPECT_EQ(inner_selection_seed(42, 0), 42u);
  EXPECT_EQ(inner_selection_seed(42, 1), derive_seed(42, 7001));
  EXPECT_EQ(inner_selection_seed(42, 3), derive_seed(42, 7003));
  std::set<std::uint64_t> seen;
  for (int k = 0; k < 50; ++k) seen.insert(inner_selection_seed(42, k));
  EXPECT_EQ(seen.size(), 50u);
  EXPECT_THROW((void)inner_selection_seed(42, -1), std::invalid_argument);

  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_pyramid_loso_experiment();
  doc["select"] = json::parse(R"({"pyramid": {"folds": 2, "seeds": 2, "first_seed": 3,
      "variants": [{"name": "tau-0.5", "set": ["pyramid.temperature=0.5"]}]}})");
  const ExperimentSpec spec = parse_experiment(doc, "unit.json");
  EXPECT_EQ(spec.selections.at("pyramid").first_seed, 3);
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "out";
  run_experiment(spec, o);
  const json selection = pyramid_selection(o.output);
  ASSERT_TRUE(selection.is_object());
  EXPECT_EQ(selection["inner_seeds"], json::parse("[3, 4]"));
  ASSERT_EQ(selection["inner_seed_accuracy"].size(), 1u);
  EXPECT_EQ(selection["inner_seed_accuracy"][0].size(), 2u);
  // The report's selection table names the block that decided it.
  EXPECT_EQ(aggregate_results(
                o.output)["conditions"][0]["methods"]["pyramid"]["selection"]["inner_seeds"],
            json::parse("[3, 4]"));
  EXPECT_NE(
      results_markdown({o.output}).find("folds of each run's training subjects, inner seeds 3–4"),
      std::string::npos);
}

// model_seeds: a fold-based run trains k models on its split, seeds 0 .. k-1, the first the
// model (and file) a run of one gives; the report counts the run once, at its models' mean
// accuracy, pairs it with the baselines' run, and keeps what the seed moved. The rand25
// protocols, which draw a seed per run already, run one model a run.
TEST(Experiment, ModelSeedsTrainSeveralModelsARunAndTheReportAveragesThem) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"pyramid", "dtw-1nn"};
  doc["conditions"] = json::parse(R"([
    {"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 2},
    {"label": "synth-rand25", "dataset": "generic", "protocol": "rand25"}])");
  json seeded = doc;
  seeded["model_seeds"] = {{"pyramid", 3}};
  const ExperimentSpec spec = parse_experiment(seeded, "unit.json");
  const auto jobs = plan_experiment(spec, 0, data);
  std::map<std::string, int> count;  // "method condition" -> jobs
  for (const auto& j : jobs) ++count[fmt::format("{} {}", j.method, j.condition)];
  EXPECT_EQ(count["pyramid 0"], 2 * 3);
  EXPECT_EQ(count["dtw-1nn 0"], 2);
  EXPECT_EQ(count["pyramid 1"], 2);  // rand25: one model a run
  for (const auto& j : jobs) {
    EXPECT_EQ(j.model_seed, j.model_seed_index == 0
                                ? j.split_seed
                                : static_cast<std::uint64_t>(j.model_seed_index));
    EXPECT_TRUE(j.model_seed_index == 0 || (j.condition == 0 && j.method == "pyramid"));
  }
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "seeded";
  o.jobs = 2;
  std::vector<std::string> lines;  // (the harness logs one line at a time)
  o.log = [&](const std::string& line) { lines.push_back(line); };
  run_experiment(spec, o);
  // The log names each model: "run N" for the first, "run N seed I" for the others.
  const std::regex seeded_line(R"(\] synth-loso pyramid run \d+ seed 2: test )");
  const std::regex first_line(R"(\] synth-loso pyramid run \d+: test )");
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(),
                          [&](const std::string& l) { return std::regex_search(l, seeded_line); }),
            2);
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(),
                          [&](const std::string& l) { return std::regex_search(l, first_line); }),
            2);
  ExperimentOptions plain = o;
  plain.output = tmp / "plain";
  json one = doc;
  one["conditions"] = json::array({doc["conditions"][0]});
  run_experiment(parse_experiment(one, "unit.json"), plain);
  const fs::path runs = tmp / "seeded" / "runs" / "synth-loso";
  auto run = [&](const fs::path& dir, const std::string& stem) {
    return json::parse(test::read_text(dir / (stem + ".json")));
  };
  // The first model of each run is the run of one model, to the bit; the others their seeds'.
  for (const auto& e : fs::directory_iterator(tmp / "plain" / "runs" / "synth-loso")) {
    const std::string stem = e.path().stem().string();
    if (stem.rfind("pyramid-", 0) != 0) continue;
    const json a = run(runs, stem), b = run(e.path().parent_path(), stem);
    EXPECT_EQ(a["test"], b["test"]) << stem;
    EXPECT_EQ(a["model_seed_index"], 0);
    EXPECT_EQ(test::read_text(tmp / "seeded" / a["model"].get<std::string>()),
              test::read_text(tmp / "plain" / b["model"].get<std::string>()))
        << stem;
    for (int i = 1; i < 3; ++i) {
      const json r = run(runs, fmt::format("{}-seed{:02d}", stem, i));
      EXPECT_EQ(r["run"], a["run"]);
      EXPECT_EQ(r["model_seed"], i);
      EXPECT_EQ(r["model_seed_index"], i);
      EXPECT_EQ(load_model(tmp / "seeded" / r["model"].get<std::string>()).params.seed,
                static_cast<std::uint64_t>(i));
    }
  }
  // The report's arithmetic, on accuracies set by hand: a run is its models' mean.
  const std::vector<std::vector<double>> acc = {{0.5, 0.75, 1.0}, {0.25, 0.25, 0.5}};
  json run_ids = json::array();
  for (const auto& e : fs::directory_iterator(runs))
    if (e.path().stem().string().rfind("dtw-1nn-", 0) == 0)
      run_ids.push_back(run(runs, e.path().stem().string())["run"]);
  ASSERT_EQ(run_ids.size(), 2u);
  std::sort(run_ids.begin(), run_ids.end());
  for (int r = 0; r < 2; ++r)
    for (int i = 0; i < 3; ++i) {
      std::string stem = fmt::format("pyramid-run{:03d}", run_ids[r].get<int>());
      if (i > 0) stem += fmt::format("-seed{:02d}", i);
      json x = run(runs, stem);
      x["test"]["accuracy"] = acc[r][i];
      std::ofstream(runs / (stem + ".json")) << x.dump();
    }
  const json agg = aggregate_results(tmp / "seeded");
  const json& c = agg["conditions"][0];
  ASSERT_EQ(c["label"], "synth-loso");
  const json& m = c["methods"]["pyramid"];
  EXPECT_EQ(m["runs"], 2);
  EXPECT_EQ(m["model_seeds"], 3);
  EXPECT_EQ(m["models"], 6);
  EXPECT_EQ(m["run_ids"], run_ids);
  EXPECT_DOUBLE_EQ(m["test_accuracy"]["values"][0].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(m["test_accuracy"]["values"][1].get<double>(), 1.0 / 3);
  EXPECT_DOUBLE_EQ(m["test_accuracy"]["mean"].get<double>(), (0.75 + 1.0 / 3) / 2);
  // Each run's standard deviation over its seeds (0.25 and 0.1443...), their mean.
  EXPECT_NEAR(m["seed_spread"].get<double>(), (0.25 + std::sqrt(1.0 / 48)) / 2, 1e-12);
  EXPECT_FALSE(c["methods"]["dtw-1nn"].contains("model_seeds"));
  EXPECT_FALSE(agg["conditions"][1]["methods"]["pyramid"].contains("model_seeds"));
  // The confusion counts each test sequence once, as the baseline's does.
  long ours = 0, theirs = 0;
  for (const auto& row : m["confusion"])
    for (const auto& v : row) ours += v.get<long>();
  for (const auto& row : c["methods"]["dtw-1nn"]["confusion"])
    for (const auto& v : row) theirs += v.get<long>();
  EXPECT_EQ(ours, theirs);
  const std::string md = results_markdown({tmp / "seeded"});
  EXPECT_NE(md.find(fmt::format("| synth-loso | loso | 2 × 3 seeds | pyramid | heading, body size, "
                                "p | {:.2f} ± {:.2f} (seed sd {:.2f}) |",
                                100 * m["test_accuracy"]["mean"].get<double>(),
                                100 * m["test_accuracy"]["std"].get<double>(),
                                100 * m["seed_spread"].get<double>())),
            std::string::npos)
      << md;
}

TEST(Experiment, ConditionMethodsInputsAndTheBaselineBar) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["conditions"] = json::parse(R"([
    {"label": "synth-loso", "dataset": "generic", "protocol": "loso", "folds": 2},
    {"label": "synth-loso-heading", "dataset": "generic", "protocol": "loso", "folds": 2,
     "set": ["preprocess.frame=heading", "preprocess.scale=body"], "methods": ["gg"]}])");
  doc["set"]["linear"] = {"linear.c=0.01"};
  doc["baseline_reference"] = {{"synth-loso", {{"dtw-1nn", 50.0}, {"linear", 101.0}}}};
  const ExperimentSpec spec = parse_experiment(doc, "unit.json");
  const auto jobs = plan_experiment(spec, 0, data);
  EXPECT_EQ(jobs.size(), 2u * 5 + 2u * 1);  // the heading condition runs GG alone
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "out";
  o.jobs = 2;
  run_experiment(spec, o);
  auto run = [&](const std::string& cond, const std::string& stem) {
    return json::parse(test::read_text(tmp / "out" / "runs" / cond / (stem + ".json")));
  };
  // Every run says what its method saw; the baselines their own frame, the models theirs.
  EXPECT_EQ(run("synth-loso", "gg-run000")["input"], "ego, links, p");
  EXPECT_EQ(run("synth-loso-heading", "gg-run000")["input"], "heading, body size, p");
  const json dtw = run("synth-loso", "dtw-1nn-run000");
  EXPECT_EQ(dtw["input"], "heading, body size, p, joint weights 1");
  EXPECT_EQ(dtw["params"]["preprocess"]["frame"], "heading");
  EXPECT_EQ(dtw["params"]["preprocess"]["joint_weight_power"], 1.0);
  EXPECT_TRUE(dtw["band"].is_null());
  const json linear = run("synth-loso", "linear-run000");
  EXPECT_EQ(linear["c"], 0.01);  // the experiment's override
  EXPECT_EQ(linear["input"], "heading, body size, p, 16 frames");
  EXPECT_FALSE(fs::exists(tmp / "out" / "runs" / "synth-loso-heading" / "som-run000.json"));
  // The bar: ours beside the reference, and a shortfall flagged.
  const std::string md = results_markdown({tmp / "out"});
  EXPECT_NE(md.find("## The bar"), std::string::npos);
  EXPECT_NE(md.find("| 101.0 |"), std::string::npos);
  EXPECT_NE(md.find("**below**"), std::string::npos);
  EXPECT_NE(
      md.find("| synth-loso | loso | 2 | DTW 1-NN | heading, body size, p, joint weights 1 |"),
      std::string::npos)
      << md;
}

// stream-loso: each subject's sequences streamed one after another (a dataset of segmented
// sequences gives synthetic recordings), by the recogniser, the same model over fixed windows
// and DTW 1-NN over windows; every frame scored, the segmentation metrics in the run and the
// report; methods that classify whole sequences only are refused.
TEST(Experiment, StreamConditionsDecideEveryFrameOfTheHeldOutSubject) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"pyramid", "pyramid-window", "dtw-1nn"};
  doc["set"] = {{"pyramid",
                 {"pyramid_map.max_neurons=20", "pyramid_map.epochs=4", "motion_map.max_neurons=12",
                  "motion_map.epochs=4"}}};
  doc["conditions"] =
      json::parse(R"([{"label": "synth-stream", "dataset": "generic", "protocol": "stream-loso",
                       "folds": 2}])");
  const ExperimentSpec spec = parse_experiment(doc, "unit.json");
  EXPECT_EQ(plan_experiment(spec, 0, data).size(), 2u * 3);
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "out";
  o.jobs = 2;
  run_experiment(spec, o);
  double pyramid_f1 = 0;
  for (const char* method : {"pyramid", "pyramid-window", "dtw-1nn"}) {
    const std::string stem = std::string(method) + "-run";
    std::size_t found = 0;
    for (const auto& e : fs::directory_iterator(tmp / "out" / "runs" / "synth-stream")) {
      const fs::path& f = e.path();
      if (f.filename().string().rfind(stem, 0) != 0) continue;
      ++found;
      const json r = json::parse(test::read_text(f));
      const json& st = r.at("stream");
      EXPECT_TRUE(st.at("synthetic").get<bool>());
      const double acc = r.at("test").at("accuracy").get<double>();
      EXPECT_GE(acc, 0.0);
      EXPECT_LE(acc, 1.0);
      EXPECT_EQ(st.at("frame_accuracy").get<double>(), acc);
      for (const char* k : {"f1_10", "f1_25", "f1_50"}) {
        const json& f1 = st.at(k);
        EXPECT_GE(f1.at("f1").get<double>(), 0.0);
        EXPECT_LE(f1.at("f1").get<double>(), 100.0);
      }
      // Each held-out recording: its frames, its true actions (the subject's sequences).
      long frames = 0;
      for (const auto& rec : st.at("recordings")) {
        frames += rec.at("frames").get<long>();
        EXPECT_FALSE(rec.at("truth").empty());
      }
      long counted = 0;
      for (const auto& row : r.at("test").at("confusion"))
        for (const auto& v : row) counted += v.get<long>();
      EXPECT_EQ(counted, frames);  // every frame decided and scored
      EXPECT_EQ(r.at("class_names").back(), "none");
      if (stem == "pyramid-run") pyramid_f1 += st.at("f1_10").at("f1").get<double>() / 2;
    }
    EXPECT_EQ(found, 2u) << method;
  }
  // A learnable stream: the recogniser finds a good part of the actions.
  EXPECT_GT(pyramid_f1, 30.0);
  // The report draws the first fold's recordings as timelines: true, then each method.
  const std::string html = test::read_text(tmp / "out" / "report.html");
  EXPECT_NE(html.find("Timelines (the first fold's recordings)"), std::string::npos);
  EXPECT_NE(html.find("true and decided actions"), std::string::npos);
  bool timeline_file = false;
  for (const auto& e : fs::directory_iterator(tmp / "out" / "figures"))
    timeline_file =
        timeline_file || e.path().filename().string().rfind("synth-stream-timeline-", 0) == 0;
  EXPECT_TRUE(timeline_file);
  const std::string md = results_markdown({tmp / "out"});
  EXPECT_NE(md.find("| synth-stream (synthetic) | pyramid | 2 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| synth-stream (synthetic) | pyramid, fixed windows | 2 |"),
            std::string::npos);
  EXPECT_EQ(md.find("## The pyramid against the strongest baseline"), std::string::npos);
  // Whole-sequence methods have no place in a stream condition. The experiment's gg is simply
  // not run there; a condition asking for it is refused.
  json gg = doc;
  gg["methods"] = {"pyramid", "gg"};
  EXPECT_EQ(plan_experiment(parse_experiment(gg, "gg.json"), 0, data).size(), 2u);
  gg["conditions"][0]["methods"] = {"pyramid", "gg"};
  EXPECT_THROW(parse_experiment(gg, "gg.json"), std::invalid_argument);
  gg["methods"] = {"gg"};
  gg["conditions"][0].erase("methods");
  EXPECT_THROW(parse_experiment(gg, "gg.json"), std::invalid_argument);  // nothing left to run
}

// The recogniser's settings in experiment files: stream.* keys of a stream condition reach the
// pyramid's recogniser (and are recorded in its runs); nested selection among variants of them
// (and of model keys) runs each on the inner folds' held-out subjects' recordings and records
// the inner criterion; stream.* keys where no recogniser runs, or unknown ones, are refused.
TEST(Experiment, StreamSettingsAreSetAndSelectedOnTheTrainingSubjects) {
  TempDir tmp;
  const fs::path data = write_synthetic_dataset(tmp / "synthetic");
  json doc = small_experiment();
  doc["methods"] = {"pyramid"};
  doc["set"] = {{"pyramid",
                 {"pyramid_map.max_neurons=20", "pyramid_map.epochs=4", "motion_map.max_neurons=12",
                  "motion_map.epochs=4", "stream.size_horizon=200"}}};
  doc["conditions"] =
      json::parse(R"([{"label": "synth-stream", "dataset": "generic", "protocol": "stream-loso",
                       "folds": 1, "set": ["stream.min_frames=2", "stream.windows=[6,12]"]}])");
  ExperimentOptions o;
  o.data_root = data;
  o.output = tmp / "set";
  run_experiment(parse_experiment(doc, "unit.json"), o);
  auto run_of = [](const fs::path& dir) {
    for (const auto& e : fs::directory_iterator(dir / "runs" / "synth-stream"))
      return json::parse(test::read_text(e.path()));
    return json();
  };
  const json set = run_of(tmp / "set");
  EXPECT_EQ(set["stream_settings"]["min_frames"], 2);
  EXPECT_EQ(set["stream_settings"]["size_horizon"], 200);
  EXPECT_EQ(set["windows"], json::array({6, 12}));
  EXPECT_FALSE(set.contains("selection"));

  // Selection: a recogniser that can never open a segment (the synthetic actions are 14-18
  // frames long) scores nothing on the inner folds and is never chosen.
  doc["select"] = json::parse(R"({"pyramid": {"folds": 3, "variants": [
      {"name": "never", "set": ["stream.min_frames=100"]},
      {"name": "as set"},
      {"name": "eager", "set": ["stream.min_frames=1", "stream.none_threshold=0"]},
      {"name": "other maps", "set": ["pyramid_map.max_neurons=12"]}]}})");
  o.output = tmp / "selected";
  run_experiment(parse_experiment(doc, "unit.json"), o);
  const json selected = run_of(tmp / "selected");
  const json& sel = selected.at("selection");
  EXPECT_EQ(sel["variants"].size(), 4u);
  EXPECT_EQ(sel["folds"], 3);
  EXPECT_EQ(sel["criterion"], "mean of closed-segment frame accuracy and F1@50");
  EXPECT_EQ(sel["inner_f1_50"][0], 0.0);  // "never" closes no segment
  for (std::size_t v = 0; v < 4; ++v) {
    const double frames = sel["inner_segment_frame_accuracy"][v].get<double>();
    const double f1 = sel["inner_f1_50"][v].get<double>();
    EXPECT_NEAR(sel["inner_accuracy"][v].get<double>(), 0.5 * (frames + f1 / 100), 1e-12) << v;
  }
  EXPECT_GT(sel["inner_accuracy"][1].get<double>(), sel["inner_accuracy"][0].get<double>());
  EXPECT_NE(sel["chosen"], "never");
  const int chosen_min_frames = sel["chosen"] == "eager" ? 1 : 2;
  EXPECT_EQ(selected["stream_settings"]["min_frames"], chosen_min_frames);
  const std::string md = results_markdown({tmp / "selected"});
  EXPECT_NE(md.find("inner mean of closed-segment frame accuracy and F1@50 %"), std::string::npos)
      << md;

  // Refused, naming the problem: stream.* keys where no recogniser runs, unknown keys, bad
  // values.
  auto refused = [&](json bad, const std::string& expect) {
    try {
      parse_experiment(bad, "bad.json");
      ADD_FAILURE() << bad.dump() << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  };
  json plain = small_experiment();
  plain["conditions"][0]["set"] = {"stream.min_frames=2"};
  refused(plain, "stream.* keys set the recogniser");
  plain = small_experiment();
  plain["set"]["gg"].push_back("stream.min_frames=2");
  refused(plain, "set.gg");
  json bad = doc;
  bad["conditions"][0]["set"] = {"stream.min_frame=2"};
  refused(bad, "unknown key 'stream.min_frame'");
  bad["conditions"][0]["set"] = {"stream.none_threshold=1.5"};
  refused(bad, "none_threshold");
  bad["conditions"][0]["set"] = {"stream.windows=[0]"};
  refused(bad, "window");
  bad = doc;
  bad["select"]["pyramid"]["variants"][0]["set"] = {"stream.stride=0"};
  refused(bad, "variant 'never'");
  // --set stream.* reaches the recogniser, and only where one runs.
  EXPECT_NO_THROW(cut_experiment(doc, {{"stream.min_frames=3"}}, "x.json"));
  EXPECT_THROW(cut_experiment(small_experiment(), {{"stream.min_frames=3"}}, "x.json"),
               std::invalid_argument);
}

TEST(Experiment, RejectsBadFilesNamingTheProblem) {
  auto bad = [](const std::string& patch_key, const json& value, const std::string& expect) {
    json doc = small_experiment();
    if (patch_key.rfind("condition.", 0) == 0)
      doc["conditions"][0][patch_key.substr(10)] = value;
    else
      doc[patch_key] = value;
    try {
      parse_experiment(doc, "bad.json");
      ADD_FAILURE() << patch_key << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  };
  bad("methods", json::array({"gg", "knn"}), "knn");
  bad("seeds", 0, "seeds");
  // Not wrapped: 4294967297 seeds or folds were once 1.
  bad("seeds", 4294967297LL, "seeds = 4294967297: expected an integer in 1..");
  bad("seeds", -1, "seeds = -1");
  bad("seeds", 2.5, "seeds = 2.5");
  bad("condition.folds", 4294967297LL, "folds = 4294967297");
  bad("colour", "red", "colour");
  bad("condition.protocol", "kfold", "kfold");
  bad("condition.dataset", "kinetics", "kinetics");
  bad("condition.set", json::array({"layer1_gg.epochs=many"}), "synth-rand25");
  bad("condition.label", "a b", "label");
  bad("condition.label", "..", "not . or ..");
  bad("condition.label", ".", "not . or ..");
  bad("conditions", json::array(), "conditions");
  bad("condition.methods", json::array({"gg", "kmeans"}), "kmeans");
  bad("condition.methods", json::array(), "'methods' is empty");
  bad("condition.methods", json::array({"pyramid-window"}), "stream-loso conditions only");
  bad("condition.set", json::array({"dtw.band=wide"}), "synth-rand25");
  bad("set", json{{"dtw-1nn", {"dtw.bands=0.1"}}}, "bands");
  bad("set", json{{"knn", {"dtw.band=0.1"}}}, "knn");
  bad("baseline_reference", json{{"nowhere", {{"dtw-1nn", 90}}}}, "nowhere");
  bad("baseline_reference", json{{"synth-rand25", {{"gg", 90}}}}, "gg");
  bad("baseline_reference", json{{"synth-rand25", {{"linear", "high"}}}}, "linear");
  bad("model_seeds", 3, "'model_seeds' must map");
  bad("model_seeds", json{{"dtw-1nn", 3}}, "model_seeds.dtw-1nn: only gg, som and pyramid");
  bad("model_seeds", json{{"pyramid", 0}}, "model_seeds.pyramid = 0");
  bad("model_seeds", json{{"pyramid", 101}}, "model_seeds.pyramid = 101");
  json twice = small_experiment();
  twice["conditions"][1]["label"] = "synth-rand25";
  EXPECT_THROW(parse_experiment(twice, "x.json"), std::invalid_argument);
}

TEST(Experiment, CliRunsTheShippedSmokeExperimentAndRejectsBadUse) {
  TempDir tmp;
  EXPECT_EQ(test::hgg_run({"experiment"}).status, 2);
  EXPECT_EQ(test::hgg_run({"experiment", "no-such-experiment", "-o", (tmp / "r").string()}).status,
            2);
  const auto list = test::hgg_run({"experiment", "--list"});
  EXPECT_EQ(list.status, 0);
  for (const char* name :
       {"smoke", "paper-msr-p1", "paper-msr-p2", "paper-utkinect", "paper-florence", "msr-cs",
        "msr-cs-all", "florence-loso", "utkinect-loso", "ablation"})
    EXPECT_NE(list.out.find(name), std::string::npos) << name;
  EXPECT_EQ(
      test::hgg_run({"experiment", "smoke", "-o", (tmp / "r").string(), "--jobs", "0"}).status, 2);
  EXPECT_EQ(test::hgg_run({"report", (tmp / "nothing").string()}).status, 2);
  // Cutting flags: bad values are refused before anything is written.
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"--folds", "0"},
                                              {"--set", "epochs=3"},
                                              {"--methods", "kohonen"},
                                              {"--conditions", "no-such-condition"}}) {
    std::vector<std::string> args{"experiment", "smoke", "-o", (tmp / "cut").string()};
    args.insert(args.end(), bad.begin(), bad.end());
    const auto r = test::hgg_run(args);
    EXPECT_EQ(r.status, 2) << bad[0] << " " << bad[1] << ": " << r.err;
    EXPECT_FALSE(fs::exists(tmp / "cut")) << bad[0];
  }
  EXPECT_EQ(test::hgg_run({"report", (tmp / "r").string(), "--update"}).status, 2);
}

// Part of the shipped smoke experiment through the CLI: what ran, what is left, how to finish.
TEST(Experiment, CliRunsPartOfAnExperimentAndSaysWhatIsLeft) {
  HGG_REQUIRE_REAL_DATA();
  TempDir tmp;
  const std::string out = (tmp / "part").string();
  const auto r = test::hgg_run({"experiment", "smoke", "--data", test::data_root().string(), "-o",
                                out, "--methods", "dtw-1nn", "--folds", "1", "-q"});
  ASSERT_EQ(r.status, 0) << r.err;
  // 2 rand25 seeds + 1 loso fold, four methods; dtw-1nn's three ran.
  EXPECT_NE(r.out.find("smoke: 12 jobs (0 already done, 9 left)"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("unfinished until: hgg experiment smoke -o " + out +
                       " --resume --jobs 1 --folds 1\n"),
            std::string::npos)
      << r.out;  // the cut is part of the experiment: the resume must repeat it
  EXPECT_FALSE(fs::exists(tmp / "part" / "timing.json"));
  const std::vector<std::string> resume{
      "experiment", "smoke", "--data", test::data_root().string(), "-o", out, "--resume", "-q"};
  std::vector<std::string> uncut = resume;
  EXPECT_EQ(test::hgg_run(uncut).status, 2);  // not the same experiment without --folds 1
  std::vector<std::string> cut = resume;
  cut.insert(cut.end(), {"--folds", "1"});
  const auto done = test::hgg_run(cut);
  ASSERT_EQ(done.status, 0) << done.err;
  EXPECT_NE(done.out.find("smoke: 12 jobs (3 already done)"), std::string::npos) << done.out;
  EXPECT_TRUE(fs::exists(tmp / "part" / "timing.json"));
}

// hgg experiment --shard K/N: bad shards are usage errors; a shard says what is left and how
// the report will be written.
TEST(Experiment, CliShardSaysWhatIsLeftAndRefusesBadShards) {
  HGG_REQUIRE_REAL_DATA();
  TempDir tmp;
  const std::string out = (tmp / "sharded").string();
  auto run = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> args{"experiment", "smoke",   "--data",  test::data_root().string(),
                                  "-o",         out,       "--folds", "1",
                                  "--methods",  "dtw-1nn", "-q"};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::hgg_run(args);
  };
  for (const char* bad : {"3", "0/2", "3/2", "a/b", "1/0", "-1/2", "1/2/3"}) {
    const auto r = run({"--shard", bad});
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.err.find("--shard"), std::string::npos) << bad << ": " << r.err;
  }
  EXPECT_EQ(run({"--shard", "1/2", "--force"}).status, 2);
  EXPECT_FALSE(fs::exists(tmp / "sharded" / "runs"));  // nothing ran for a refused command
  const auto first = run({"--shard", "1/2"});
  ASSERT_EQ(first.status, 0) << first.err;
  EXPECT_NE(first.out.find("smoke shard 1/2: "), std::string::npos) << first.out;
  EXPECT_NE(first.out.find("left (other shards', or failed)"), std::string::npos) << first.out;
  EXPECT_NE(first.out.find("--resume --jobs 1 --folds 1"), std::string::npos) << first.out;
  EXPECT_FALSE(fs::exists(tmp / "sharded" / "report.html"));
}

// Which launcher started hgg, from the environment; under one, --shard is refused (the
// processes share the jobs already) before anything is written, and so is a build without MPI.
TEST(Experiment, CliTellsAnMpiLauncherAndRefusesShardsUnderIt) {
  const char* names[] = {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "SLURM_STEP_NUM_TASKS",
                         "SLURM_NTASKS"};
  std::map<std::string, std::string> saved;
  for (const char* n : names)
    if (const char* v = std::getenv(n)) saved[n] = v;
  auto clear = [&] {
    for (const char* n : names) ::unsetenv(n);
  };
  clear();
  EXPECT_EQ(cli::launched_processes(), 1);
  ::setenv("SLURM_NTASKS", "4", 1);  // srun without PMIx: not an MPI launch
  EXPECT_EQ(cli::launched_processes(), 1);
  ::setenv("PMIX_RANK", "0", 1);
  EXPECT_EQ(cli::launched_processes(), 4);
  ::setenv("PMI_SIZE", "2", 1);
  EXPECT_EQ(cli::launched_processes(), 2);
  ::setenv("OMPI_COMM_WORLD_SIZE", "3", 1);
  EXPECT_EQ(cli::launched_processes(), 3);
  ::setenv("OMPI_COMM_WORLD_SIZE", "three", 1);  // unreadable: the next launcher's
  EXPECT_EQ(cli::launched_processes(), 2);
  clear();
  ::setenv("OMPI_COMM_WORLD_SIZE", "3", 1);
  TempDir tmp;
  const auto r =
      test::hgg_run({"experiment", "smoke", "-o", (tmp / "out").string(), "--shard", "1/2", "-q"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(
      r.err.find(cli::mpi_available() ? "--shard under an MPI launcher" : "built without MPI"),
      std::string::npos)
      << r.err;
  EXPECT_FALSE(fs::exists(tmp / "out"));
  clear();
  for (const auto& [n, v] : saved) ::setenv(n.c_str(), v.c_str(), 1);
}

// report.html opens in a real browser without errors: headless Chromium loads it, and the page
// it renders holds every figure. Skips without Chromium, unless CI requires it.
TEST(Experiment, ReportRendersInHeadlessChromium) {
  const char* candidates[] = {"/usr/bin/chromium", "/usr/bin/chromium-browser",
                              "/usr/bin/google-chrome"};
  std::string browser;
  for (const char* c : candidates)
    if (fs::exists(c)) browser = c;
  if (browser.empty()) {
    if (const char* r = std::getenv("HGG_REQUIRE_DATA"); r && *r) FAIL() << "no chromium";
    GTEST_SKIP() << "no chromium (scripts/install-deps.sh installs it)";
  }
  TempDir tmp;
  ExperimentOptions o;
  o.data_root = write_synthetic_dataset(tmp / "synthetic");
  o.output = tmp / "results";
  json doc = small_experiment();
  doc["conditions"].erase(2);  // two conditions suffice here
  run_experiment(parse_experiment(doc, "unit.json"), o);
  const fs::path page = tmp / "results" / "report.html", dom = tmp / "dom.html",
                 log = tmp / "log.txt";
  const std::string command = fmt::format(
      "'{}' --headless --no-sandbox --disable-gpu --user-data-dir='{}' --enable-logging=stderr "
      "--v=0 --dump-dom 'file://{}' > '{}' 2> '{}'",
      browser, (tmp / "profile").string(), page.string(), dom.string(), log.string());
  ASSERT_EQ(std::system(command.c_str()), 0) << test::read_text(log);
  const std::string rendered = test::read_text(dom), source = test::read_text(page);
  auto count = [](const std::string& text, const std::string& what) {
    std::size_t n = 0;
    for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1))
      ++n;
    return n;
  };
  EXPECT_GT(count(source, "<svg"), 20u);
  EXPECT_EQ(count(rendered, "<svg"), count(source, "<svg"));  // every figure parsed into the page
  EXPECT_NE(rendered.find("synth-loso"), std::string::npos);
  const std::string messages = test::read_text(log);
  for (const char* error : {"CONSOLE", "Uncaught", "Failed to load", "ERR_FILE_NOT_FOUND"})
    EXPECT_EQ(messages.find(error), std::string::npos) << messages;

  // Every figure as laid out: a page of the test's own (the report has no scripts) loads the
  // report in a frame and measures each SVG's box and how many of its elements have a drawn box.
  const fs::path probe = tmp / "probe.html", measured = tmp / "measured.html";
  test::write_text(probe, R"(<html><body><iframe id="f" src="results/report.html" width="1600"
height="1000"></iframe><pre id="out">NOT RUN</pre><script>
document.getElementById('f').onload = function () {
  const out = [];
  this.contentDocument.querySelectorAll('svg').forEach(function (s) {
    const b = s.getBoundingClientRect();
    let drawn = 0;
    s.querySelectorAll('rect,line,polyline,circle,text').forEach(function (e) {
      const bb = e.getBBox();
      if (bb.width > 0 || bb.height > 0) drawn++;
    });
    out.push(Math.round(b.width) + ' ' + Math.round(b.height) + ' ' + drawn);
  });
  document.getElementById('out').textContent = 'FIGURES\n' + out.join('\n') + '\nEND';
};
</script></body></html>)");
  const std::string measure = fmt::format(
      "'{}' --headless --no-sandbox --disable-gpu --allow-file-access-from-files "
      "--user-data-dir='{}' --dump-dom 'file://{}' > '{}' 2> '{}'",
      browser, (tmp / "profile2").string(), probe.string(), measured.string(), log.string());
  ASSERT_EQ(std::system(measure.c_str()), 0) << test::read_text(log);
  const std::string boxes = test::read_text(measured);
  const auto begin = boxes.find("FIGURES\n"), end = boxes.find("\nEND");
  ASSERT_TRUE(begin != std::string::npos && end != std::string::npos) << boxes.substr(0, 2000);
  std::istringstream lines(boxes.substr(begin + 8, end - begin - 8));
  std::size_t figures = 0;
  for (double w, h, drawn; lines >> w >> h >> drawn; ++figures) {
    EXPECT_GT(w, 50) << "figure " << figures;
    EXPECT_GT(h, 50) << "figure " << figures;
    EXPECT_GE(drawn, 3) << "figure " << figures;  // not a blank box
  }
  EXPECT_EQ(figures, count(source, "<svg"));
}

// The shipped smoke experiment on real Florence3D data, end to end, as CI runs it.
TEST(RealExperiment, SmokeOnFlorence) {
  HGG_REQUIRE_REAL_DATA();
  TempDir tmp;
  const auto r = test::hgg_run({"experiment", "smoke", "--data", test::data_root().string(), "-o",
                                (tmp / "smoke").string(), "--jobs", "2", "-q"});
  ASSERT_EQ(r.status, 0) << r.err;
  const json m = json::parse(test::read_text(tmp / "smoke" / "metrics.json"));
  const json& c = m["conditions"][0]["methods"];
  // Floors the real pipeline has to earn (chance is 1/9): DTW 1-NN measured 0.81, and even with
  // its epochs cut the model has to beat chance by far.
  EXPECT_GE(c["dtw-1nn"]["test_accuracy"]["mean"].get<double>(), 0.7);
  EXPECT_GE(c["gg"]["test_accuracy"]["mean"].get<double>(), 0.35);
  EXPECT_GE(c["som"]["test_accuracy"]["mean"].get<double>(), 0.35);
  EXPECT_TRUE(fs::exists(tmp / "smoke" / "report.html"));
}

}  // namespace
}  // namespace hgg
