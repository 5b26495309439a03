// Ordered vectors, the labeller, and the whole model: fit, predict, save, load, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <numeric>
#include <random>
#include <set>

#include "hgg/config.h"
#include "hgg/eval.h"
#include "hgg/growing_grid.h"
#include "hgg/io.h"
#include "hgg/labeller.h"
#include "hgg/model_io.h"
#include "hgg/ordered_vector.h"
#include "hgg/pipeline.h"
#include "hgg/random.h"
#include "hgg/stream.h"
#include "test_support.h"

namespace hgg {
namespace {

TEST(OrderedVector, CollapsesRepeatsAndLearnsKMaxFromTraining) {
  const std::vector<Activation> w{{0, 0}, {0, 0}, {0, 1}, {0, 1}, {1, 1}, {0, 0}};
  EXPECT_EQ(collapse_repeats(w), (std::vector<Activation>{{0, 0}, {0, 1}, {1, 1}, {0, 0}}));
  OrderedVector ov;
  ov.fit({w, {{2, 2}}, {{1, 0}, {1, 1}}});
  EXPECT_EQ(ov.k_max(), 4);
  EXPECT_EQ(ov.transform({{3, 3}, {3, 3}, {4, 4}}).size(), 8u);
}

TEST(OrderedVector, EqualArcSpacingWithEndpointsKept) {
  // An L-shaped path of length 4 + 2 = 6, resampled to 7 points: one unit apart.
  const std::vector<Activation> a{{0, 0}, {0, 4}, {2, 4}};
  const auto v = resample_pattern(a, 7);
  ASSERT_EQ(v.size(), 14u);
  const std::vector<float> expected{0, 0, 0, 1, 0, 2, 0, 3, 0, 4, 1, 4, 2, 4};
  for (std::size_t i = 0; i < v.size(); ++i) EXPECT_NEAR(v[i], expected[i], 1e-6) << i;
  // Spacing along the path is equal for an uneven polyline too.
  const std::vector<Activation> b{{0, 0}, {3, 4}, {3, 5}, {10, 5}};
  const auto u = resample_pattern(b, 11);
  EXPECT_EQ(u[0], 0);
  EXPECT_EQ(u[1], 0);
  EXPECT_EQ(u[20], 10);
  EXPECT_EQ(u[21], 5);
}

TEST(OrderedVector, DownsamplesLongerAndRepeatsSingle) {
  std::vector<Activation> line;
  for (int i = 0; i <= 10; ++i) line.emplace_back(i, 0);
  const auto v = resample_pattern(line, 3);  // 11 activations -> 3 points: ends and middle
  EXPECT_EQ(v, (std::vector<float>{0, 0, 5, 0, 10, 0}));
  EXPECT_EQ(resample_pattern({{4, 7}}, 3), (std::vector<float>{4, 7, 4, 7, 4, 7}));
  EXPECT_EQ(resample_pattern(line, 1), (std::vector<float>{0, 0}));
  EXPECT_THROW(resample_pattern({}, 3), std::invalid_argument);
}

TEST(Labeller, ThreadCountDoesNotChangeTheResult) {
  // Overlapping classes, so that training accuracy moves from epoch to epoch.
  Random rng(4);
  std::vector<double> x;
  std::vector<int> y;
  for (int i = 0; i < 120; ++i) {
    const int c = i % 7;
    for (int k = 0; k < 25; ++k) x.push_back(rng.uniform() + (k % 7 == c ? 0.3 : 0.0));
    y.push_back(c);
  }
  LabellerParams p;
  p.epochs = 12;
  p.threads = 1;
  Labeller serial(p);
  serial.fit(x, 25, y, 7);
  for (int threads : {2, 3, 7, 16}) {
    p.threads = threads;
    Labeller l(p);
    l.fit(x, 25, y, 7);
    EXPECT_EQ(l.weights(), serial.weights()) << threads << " threads";
    EXPECT_EQ(l.epoch_accuracy(), serial.epoch_accuracy()) << threads << " threads";
  }
  EXPECT_NE(serial.epoch_accuracy().front(), serial.epoch_accuracy().back());
  p.threads = -1;
  EXPECT_THROW(Labeller{p}.fit(x, 25, y, 7), std::invalid_argument);
}

TEST(Labeller, LearnsASeparableToyProblem) {
  // Three classes, each a bump on a different block of a 30-dim positive input.
  Random rng(3);
  std::vector<double> x;
  std::vector<int> y;
  for (int i = 0; i < 90; ++i) {
    const int c = i % 3;
    for (int k = 0; k < 30; ++k) x.push_back(0.2 * rng.uniform() + (k / 10 == c ? 1.0 : 0.0));
    y.push_back(c);
  }
  LabellerParams p;
  p.epochs = 30;
  Labeller l(p);
  l.fit(x, 30, y, 3);
  EXPECT_EQ(l.epoch_accuracy().back(), 1.0);
  for (int i = 0; i < 90; ++i) EXPECT_EQ(l.predict(&x[i * 30]), y[i]);
  for (int c = 0; c < 3; ++c) {
    double n = 0;
    for (int k = 0; k < 30; ++k) n += l.weights()[c * 30 + k] * l.weights()[c * 30 + k];
    EXPECT_NEAR(n, 1.0, 1e-12);  // renormalised
  }
  // The sign of the delta rule matters: a class's own bump must score highest.
  std::vector<double> probe(30, 0.0);
  for (int k = 20; k < 30; ++k) probe[k] = 1.0;
  EXPECT_EQ(l.predict(probe.data()), 2);
}

// A small synthetic action set: three classes moving different parts.
struct Toy {
  Topology topology = msr_topology();
  std::vector<Frames> frames;
  std::vector<int> labels;
  std::vector<std::string> names{"left arm", "right arm", "legs"};
  std::vector<LabelledFrames> training() const {
    std::vector<LabelledFrames> t;
    for (std::size_t i = 0; i < frames.size(); ++i) t.push_back({&frames[i], labels[i]});
    return t;
  }
};
Toy make_toy() {
  Toy toy;
  for (int i = 0; i < 18; ++i) {
    const int c = i % 3;
    Frames f = test::msr_pose_sequence(25, 50 + i, 0.005);
    const std::vector<int> joints = c == 0   ? std::vector<int>{7, 9, 11}
                                    : c == 1 ? std::vector<int>{8, 10, 12}
                                             : std::vector<int>{13, 15, 17};
    for (int t = 0; t < 25; ++t)
      for (int j : joints) f(t, 3 * j + 1) += 0.3 * std::sin(0.25 * t + 0.1 * i);
    toy.frames.push_back(f);
    toy.labels.push_back(c);
  }
  return toy;
}
PipelineParams small_params(Architecture arch) {
  PipelineParams p;
  p.architecture = arch;
  p.layer1_gg.max_neurons = 64;
  p.layer1_gg.epochs = 15;
  p.layer2_gg.max_neurons = 36;
  p.layer2_gg.epochs = 30;
  p.layer1_som.rows = p.layer1_som.cols = 6;
  p.layer1_som.epochs = 10;
  p.layer2_som.rows = p.layer2_som.cols = 5;
  p.layer2_som.epochs = 20;
  p.labeller.epochs = 50;
  p.seed = 1;
  return p;
}

TEST(Model, LearnsTheToyActionsWithBothArchitectures) {
  const Toy toy = make_toy();
  for (Architecture arch : {Architecture::gg, Architecture::som}) {
    TrainingReport report;
    const Model m =
        fit_model(small_params(arch), toy.topology, toy.training(), toy.names, {}, &report);
    EXPECT_EQ(m.class_labels, (std::vector<int>{0, 1, 2}));
    EXPECT_LE(m.layer1.size(), 64);
    EXPECT_GE(m.k_max, 2);
    EXPECT_EQ(report.k_max, m.k_max);
    int correct = 0;
    for (std::size_t i = 0; i < toy.frames.size(); ++i)
      correct += m.predict(toy.frames[i]).label == toy.labels[i];
    EXPECT_GE(correct, 16) << architecture_name(arch);
  }
}

TEST(Model, ReportedTrainingAccuracyIsWhatPredictGives) {
  const Toy toy = make_toy();
  for (Architecture arch : {Architecture::gg, Architecture::som})
    for (int labeller_epochs : {1, 50}) {  // 1 epoch leaves some training sequences wrong
      PipelineParams p = small_params(arch);
      p.labeller.epochs = labeller_epochs;
      TrainingReport report;
      const Model m = fit_model(p, toy.topology, toy.training(), toy.names, {}, &report);
      std::size_t correct = 0;
      for (std::size_t i = 0; i < toy.frames.size(); ++i)
        correct += m.predict(toy.frames[i]).label == toy.labels[i];
      EXPECT_EQ(report.training_sequences, toy.frames.size());
      EXPECT_EQ(report.training_correct, correct) << architecture_name(arch) << labeller_epochs;
    }
}

TEST(Model, TheConsumingFitGivesTheSameModelAndReleasesTheFrames) {
  const Toy toy = make_toy();
  for (Architecture arch : {Architecture::gg, Architecture::som}) {
    TrainingReport borrowed_report, owned_report;
    const std::string borrowed = serialise_model(fit_model(
        small_params(arch), toy.topology, toy.training(), toy.names, {}, &borrowed_report));
    std::vector<OwnedLabelledFrames> owned;
    for (std::size_t i = 0; i < toy.frames.size(); ++i)
      owned.push_back({toy.frames[i], toy.labels[i]});
    const std::string consumed = serialise_model(fit_model(
        small_params(arch), toy.topology, std::move(owned), toy.names, {}, &owned_report));
    EXPECT_EQ(consumed, borrowed) << architecture_name(arch);
    EXPECT_EQ(owned_report.training_correct, borrowed_report.training_correct);
    EXPECT_EQ(owned_report.training_frames, borrowed_report.training_frames);
  }
  // What the fit left in the caller's vector: the same sequences, their frames released.
  std::vector<OwnedLabelledFrames> owned;
  for (std::size_t i = 0; i < toy.frames.size(); ++i)
    owned.push_back({toy.frames[i], toy.labels[i]});
  (void)fit_model(small_params(Architecture::gg), toy.topology, std::move(owned), toy.names);
  // fit_model takes the vector by rvalue reference and documents what it leaves in it.
  ASSERT_EQ(owned.size(), toy.frames.size());  // NOLINT(bugprone-use-after-move)
  for (const auto& t : owned) EXPECT_EQ(t.frames.size(), 0);
}

TEST(Model, SaveLoadGivesIdenticalPredictionsAndBytes) {
  const Toy toy = make_toy();
  const Model m =
      fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names);
  test::TempDir dir;
  save_model(m, dir / "m.hgg", {"toy", "all", "rand25", "", 0, 0, {"x"}});
  ModelInfo info;
  const Model back = load_model(dir / "m.hgg", &info);
  EXPECT_EQ(info.dataset, "toy");
  EXPECT_EQ(info.test_ids, std::vector<std::string>{"x"});
  for (const auto& f : toy.frames) {
    const Prediction a = m.predict(f), b = back.predict(f);
    EXPECT_EQ(a.label, b.label);
    EXPECT_EQ(a.scores, b.scores);
  }
  EXPECT_EQ(serialise_model(back, info), serialise_model(m, info));
}

TEST(Model, TwoSeededRunsGiveByteIdenticalModels) {
  const Toy toy = make_toy();
  for (Architecture arch : {Architecture::gg, Architecture::som}) {
    const std::string a =
        serialise_model(fit_model(small_params(arch), toy.topology, toy.training(), toy.names));
    const std::string b =
        serialise_model(fit_model(small_params(arch), toy.topology, toy.training(), toy.names));
    EXPECT_EQ(a, b);
    PipelineParams other = small_params(arch);
    other.seed = 2;
    EXPECT_NE(serialise_model(fit_model(other, toy.topology, toy.training(), toy.names)), a);
  }
}

// ---- The pyramid architecture ----------------------------------------------------------------

TEST(ActivityPyramid, SegmentsCoverEachLevelAndActivitiesSumToOne) {
  PyramidParams p;  // 3 levels: whole, halves, quarters
  EXPECT_EQ(pyramid_segments(p), 7);
  p.pool_max = false;   // the means alone here; the maxima below
  p.pool_time = false;  // the layout of before the time moments
  using Range = std::pair<std::size_t, std::size_t>;
  EXPECT_EQ(pyramid_segment(10, 0, p), (Range{0, 10}));
  EXPECT_EQ(pyramid_segment(10, 1, p), (Range{0, 5}));
  EXPECT_EQ(pyramid_segment(10, 2, p), (Range{5, 10}));
  EXPECT_EQ(pyramid_segment(10, 3, p), (Range{0, 2}));
  EXPECT_EQ(pyramid_segment(10, 6, p), (Range{7, 10}));
  // Shorter than a level's segment count: each empty segment is its middle frame.
  EXPECT_EQ(pyramid_segment(2, 3, p), (Range{0, 1}));
  EXPECT_EQ(pyramid_segment(2, 4, p), (Range{0, 1}));
  EXPECT_EQ(pyramid_segment(2, 5, p), (Range{1, 2}));
  EXPECT_EQ(pyramid_segment(1, 6, p), (Range{0, 1}));
  EXPECT_THROW(pyramid_segment(10, 7, p), std::invalid_argument);
  EXPECT_THROW(pyramid_segment(0, 0, p), std::invalid_argument);

  // Two neurons at 0 and 1 on a line; frames at 0, 0, 1, 1: the first half holds the first
  // neuron's posture, the second half the other's.
  NeuronGrid g(1, 2, 1);
  const float w0 = 0, w1 = 1;
  g.set(0, &w0);
  g.set(1, &w1);
  const std::vector<float> x{0, 0, 1, 1};
  p.levels = 2;
  p.temperature = 0.1;
  const auto v = activity_pyramid(g, x.data(), 4, p);
  ASSERT_EQ(v.size(), 6u);
  const double a = 1 / (1 + std::exp(-10.0));  // the near neuron's share at distance^2 1 / 0.1
  EXPECT_NEAR(v[0], 0.5, 1e-12);               // the whole sequence: half each
  EXPECT_NEAR(v[2], a, 1e-12);                 // first half: neuron 0
  EXPECT_NEAR(v[5], a, 1e-12);                 // second half: neuron 1
  for (int s = 0; s < 3; ++s) EXPECT_NEAR(v[2 * s] + v[2 * s + 1], 1.0, 1e-12);
  // pool_max: each segment's means, then its maxima over the frames, neuron by neuron.
  p.pool_max = true;
  EXPECT_EQ(pyramid_values_per_neuron(p), 2);
  const std::vector<float> brief{0, 0, 0, 1};  // neuron 1's posture in one frame of four
  const auto m = activity_pyramid(g, brief.data(), 4, p);
  ASSERT_EQ(m.size(), 12u);
  const auto mean = activity_pyramid(g, brief.data(), 4, [&] {
    PyramidParams q = p;
    q.pool_max = false;
    q.pool_time = false;  // the layout of before the time moments
    return q;
  }());
  for (int seg = 0; seg < 3; ++seg)
    for (int k = 0; k < 2; ++k) EXPECT_EQ(m[4 * seg + k], mean[2 * seg + k]) << seg << k;
  EXPECT_NEAR(m[0 + 3], a, 1e-12);  // the whole sequence: neuron 1 won one frame outright
  EXPECT_NEAR(m[0 + 1], 0.25 * a + 0.75 * (1 - a), 1e-12);  // ... which its mean dilutes
  EXPECT_NEAR(m[4 + 3], 1 - a, 1e-12);  // first half: never nearer than neuron 0
  EXPECT_NEAR(m[8 + 2], a, 1e-12);      // second half: neuron 0 at its best frame
  p.pool_max = false;
  p.pool_time = false;  // the layout of before the time moments
  p.levels = 0;
  EXPECT_THROW(validate(p), std::invalid_argument);
  p.levels = 3;
  p.temperature = 0;
  EXPECT_THROW(validate(p), std::invalid_argument);
}

// pool_time: after the means (and maxima) each neuron's first moment in time, mean over the
// segment of a_k(t) x (t's place in it, -1/2 .. +1/2): a sequence and its reverse share their
// means and maxima and have opposite moments.
TEST(ActivityPyramid, TheFirstMomentInTimeTellsASequenceFromItsReverse) {
  NeuronGrid g(1, 2, 1);
  const float w0 = 0, w1 = 1;
  g.set(0, &w0);
  g.set(1, &w1);
  PyramidParams p;
  p.levels = 1;
  p.temperature = 0.1;
  p.pool_time = true;
  EXPECT_EQ(pyramid_values_per_neuron(p), 3);
  const std::vector<float> rise{0, 0, 1, 1}, fall{1, 1, 0, 0};
  const auto up = activity_pyramid(g, rise.data(), 4, p);
  const auto down = activity_pyramid(g, fall.data(), 4, p);
  ASSERT_EQ(up.size(), 6u);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(up[k], down[k], 1e-15) << k;  // means, maxima
  const double a = 1 / (1 + std::exp(-10.0));                           // the near neuron's share
  // Neuron 0 near in frames 0, 1 (places -3/8, -1/8), far in 2, 3 (+1/8, +3/8).
  EXPECT_NEAR(up[4], (a * (-0.375 - 0.125) + (1 - a) * (0.125 + 0.375)) / 4, 1e-12);
  EXPECT_NEAR(up[4], -down[4], 1e-12);
  EXPECT_NEAR(up[5], -down[5], 1e-12);
  EXPECT_LT(up[4], 0);  // neuron 0's posture comes first when rising
  p.pool_max = false;
  const auto no_max = activity_pyramid(g, rise.data(), 4, p);
  ASSERT_EQ(no_max.size(), 4u);
  EXPECT_EQ(no_max[2], up[4]);
  EXPECT_EQ(no_max[3], up[5]);
}

// The pyramid computes all frames' distances with the many-input kernel; its whole-sequence
// means and maxima are exactly those of soft_activity taken one frame at a time.
TEST(ActivityPyramid, TheSameActivitiesAsOneFrameAtATime) {
  const int dim = 13, frames = 37;  // frames past four passes of eight; 7 x 9 = 63 neurons
  NeuronGrid g(7, 9, dim);
  std::mt19937 rng(5);
  std::normal_distribution<float> normal;
  std::vector<float> w(dim);
  for (int i = 0; i < g.size(); ++i) {
    for (float& v : w) v = normal(rng);
    g.set(i, w.data());
  }
  std::vector<float> x(static_cast<std::size_t>(frames) * dim);
  for (float& v : x) v = normal(rng);
  PyramidParams p;
  p.levels = 1;
  p.temperature = 0.7;
  p.pool_time = false;  // means and maxima: TheFirstMomentInTime... checks the moments
  const auto v = activity_pyramid(g, x.data(), frames, p);
  ASSERT_EQ(v.size(), 2u * g.size());
  std::vector<double> sum(g.size(), 0.0), mx(g.size(), 0.0), a(g.size());
  for (int t = 0; t < frames; ++t) {
    soft_activity(g, x.data() + static_cast<std::size_t>(t) * dim, p.temperature, a.data());
    for (int k = 0; k < g.size(); ++k) sum[k] += a[k], mx[k] = std::max(mx[k], a[k]);
  }
  for (int k = 0; k < g.size(); ++k) {
    EXPECT_EQ(v[k], sum[k] * (1.0 / frames)) << k;
    EXPECT_EQ(v[g.size() + k], mx[k]) << k;
  }
}

TEST(ActivityPyramid, MotionIsTheCentredDifferenceWithRepeatedEnds) {
  // One feature: 0, 1, 3, 6. Lag 1, gain 2: (x[t+1] - x[t-1]) * 2 with the ends repeated.
  const std::vector<float> x{0, 1, 3, 6};
  EXPECT_EQ(motion_frames(x.data(), 4, 1, 1, 2.0), (std::vector<float>{2, 6, 10, 6}));
  // Lag 2 reaches past both ends from the middle frames.
  EXPECT_EQ(motion_frames(x.data(), 4, 1, 2, 1.0), (std::vector<float>{3, 6, 6, 5}));
  // Two features per frame stay apart; one frame has no motion.
  const std::vector<float> y{1, 10, 2, 30};
  EXPECT_EQ(motion_frames(y.data(), 2, 2, 1, 1.0), (std::vector<float>{1, 20, 1, 20}));
  EXPECT_EQ(motion_frames(y.data(), 1, 2, 1, 1.0), (std::vector<float>{0, 0}));
  EXPECT_THROW(motion_frames(y.data(), 0, 2, 1, 1.0), std::invalid_argument);
  EXPECT_THROW(motion_frames(y.data(), 2, 2, 0, 1.0), std::invalid_argument);

  NeuronGrid g(1, 2, 1);
  const float w0 = 0, w1 = 4;
  g.set(0, &w0);
  g.set(1, &w1);
  EXPECT_DOUBLE_EQ(mean_quantisation_error(g, x.data(), 4), (0.0 + 1 + 1 + 4) / 4);
  // An explicit temperature replaces the parameters' (the motion map's absolute tau).
  PyramidParams p;
  p.levels = 1;
  p.temperature = 1e-6;
  const std::vector<float> mid{2};
  EXPECT_NEAR(activity_pyramid(g, mid.data(), 1, p, 5.0)[0], 0.5, 1e-12);
  EXPECT_THROW(activity_pyramid(g, mid.data(), 1, p, -1.0), std::invalid_argument);
  for (const char* bad : {"motion_lag", "motion_gain", "motion_temperature"}) {
    PyramidParams q;
    if (std::string(bad) == "motion_lag") q.motion_lag = 0;
    if (std::string(bad) == "motion_gain") q.motion_gain = 0;
    if (std::string(bad) == "motion_temperature") q.motion_temperature = -1;
    try {
      validate(q);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
    }
  }
}

PipelineParams small_pyramid_params() {
  PipelineParams p = paper_params("toy", "all", Architecture::pyramid);
  p.pyramid.ensemble = 1;  // one model (PyramidModel.AnEnsembleAveragesItsMembersScores: more)
  // and no trajectory layer (Trajectories.*: with one)
  p.pyramid.trajectories = p.pyramid.shared_trajectories = false;
  p.pyramid.trajectory_stride = 1;
  p.pyramid.hand_map = 0;  // and no hand map (PyramidModel.*HandMap*: with one)
  p.pyramid.hand_map_share = 0;
  p.pyramid.mirror = false;  // and no mirror images (PyramidModel.MirrorImages*: with them)
  p.pyramid.mirror_share = 0;
  p.pyramid_map.max_neurons = 30;
  p.pyramid_map.epochs = 10;
  p.motion_map.max_neurons = 20;
  p.motion_map.epochs = 10;
  p.seed = 1;
  return p;
}
// The toy set with subjects of `per_subject` sequences each (six for the toy actions), so that
// the read-out chooses C on grouped folds.
std::vector<LabelledFrames> toy_with_subjects(const Toy& toy, std::size_t per_subject = 3) {
  std::vector<LabelledFrames> t = toy.training();
  for (std::size_t i = 0; i < t.size(); ++i) t[i].subject = static_cast<int>(i / per_subject) + 1;
  return t;
}

TEST(PyramidModel, LearnsIsDeterministicThreadIndependentAndRoundTrips) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  TrainingReport report;
  const Model m = fit_model(small_pyramid_params(), toy.topology, training, toy.names, {}, &report);
  EXPECT_EQ(m.params.preprocess.frame, BodyFrame::heading);  // the pyramid's own defaults
  EXPECT_LE(m.layer1.size(), 30);
  EXPECT_EQ(m.layer2.size(), 0);
  EXPECT_TRUE(m.params.pyramid.motion);  // the motion pathway is on by default
  EXPECT_GE(m.motion_map.size(), 4);
  EXPECT_LE(m.motion_map.size(), 20);
  EXPECT_EQ(m.motion_map.dim(), m.layer1.dim());
  EXPECT_GT(m.motion_temperature, 0);
  EXPECT_EQ(report.layer2.epochs.size(), 10u);  // the motion map's epochs
  // The read-out kept the cut of the pyramid (1 to 3 levels) that its grouped folds preferred.
  EXPECT_GE(m.params.pyramid.levels, 1);
  EXPECT_LE(m.params.pyramid.levels, 3);
  EXPECT_EQ(m.readout.state().features, pyramid_segments(m.params.pyramid) *
                                            pyramid_values_per_neuron(m.params.pyramid) *
                                            (m.layer1.size() + m.motion_map.size()));
  EXPECT_EQ(m.pyramid_pattern(toy.frames[0]).size(),
            static_cast<std::size_t>(m.readout.state().features));
  EXPECT_EQ(m.readout.c_accuracy().size(), penalty_candidates().size());  // C was chosen
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i)
    correct += m.predict(toy.frames[i]).label == toy.labels[i];
  EXPECT_GE(correct, 16u);
  EXPECT_EQ(report.training_correct, correct);
  EXPECT_EQ(report.training_sequences, toy.frames.size());

  // Byte strings compared as booleans: a failure should not print two model files.
  const std::string bytes = serialise_model(m);
  EXPECT_TRUE(serialise_model(
                  fit_model(small_pyramid_params(), toy.topology, training, toy.names)) == bytes);
  for (int threads : {1, 2, 3}) {  // the thread count is a parameter too: compare the contents
    PipelineParams p = small_pyramid_params();
    p.pyramid_map.threads = threads;
    p.motion_map.threads = threads;
    const Model t = fit_model(p, toy.topology, training, toy.names);
    EXPECT_EQ(t.layer1.weights(), m.layer1.weights()) << threads;
    EXPECT_EQ(t.motion_map.weights(), m.motion_map.weights()) << threads;
    EXPECT_EQ(t.motion_temperature, m.motion_temperature) << threads;
    EXPECT_EQ(t.readout.state().weights, m.readout.state().weights) << threads;
    EXPECT_EQ(t.readout.state().bias, m.readout.state().bias) << threads;
  }
  PipelineParams other = small_pyramid_params();
  other.seed = 2;
  EXPECT_NE(fit_model(other, toy.topology, training, toy.names).layer1.weights(),
            m.layer1.weights());

  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.params.architecture, Architecture::pyramid);
  for (const auto& f : toy.frames) {
    const Prediction a = m.predict(f), b = back.predict(f);
    EXPECT_EQ(a.label, b.label);
    EXPECT_EQ(a.scores, b.scores);
    EXPECT_EQ(a.frames_used, 25u);
  }
  EXPECT_TRUE(serialise_model(back) == bytes);
  EXPECT_EQ(back.motion_map.weights(), m.motion_map.weights());
  EXPECT_EQ(back.motion_temperature, m.motion_temperature);
}

// A pyramid's read-out (with modes, side_modes or map_modes, or a side view) on `training`: the
// same model for the same seed (byte for byte), the same read-out on another thread count, and a
// file that keeps its parameters and targets and predicts as it does.
void expect_reproducible_readout(const PipelineParams& p, const Toy& toy,
                                 const std::vector<LabelledFrames>& training, const Model& m) {
  const std::string bytes = serialise_model(m);
  PipelineParams t = p;
  t.readout.threads = 3;
  t.pyramid_map.threads = t.motion_map.threads = 3;
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) == bytes);
  const Model threaded = fit_model(t, toy.topology, training, toy.names);
  EXPECT_EQ(threaded.readout.state().weights, m.readout.state().weights);
  EXPECT_EQ(threaded.readout.state().bias, m.readout.state().bias);
  EXPECT_EQ(threaded.readout.state().target_class, m.readout.state().target_class);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.params.pyramid.side_modes, p.pyramid.side_modes);
  EXPECT_EQ(back.params.pyramid.map_modes, p.pyramid.map_modes);
  EXPECT_EQ(back.params.pyramid.side_view, p.pyramid.side_view);
  EXPECT_EQ(back.params.pyramid.side_blend, p.pyramid.side_blend);
  EXPECT_EQ(back.params.pyramid.crop_fraction, p.pyramid.crop_fraction);
  EXPECT_EQ(back.params.pyramid.motion_posture, p.pyramid.motion_posture);
  EXPECT_EQ(back.params.pyramid.segment_motion, p.pyramid.segment_motion);
  EXPECT_EQ(back.params.pyramid.hand_map, p.pyramid.hand_map);
  EXPECT_EQ(back.params.pyramid.hand_weight, p.pyramid.hand_weight);
  EXPECT_EQ(back.hand_map.weights(), m.hand_map.weights());
  EXPECT_EQ(back.hand_temperature, m.hand_temperature);
  EXPECT_EQ(back.readout.state().target_class, m.readout.state().target_class);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_TRUE(serialise_model(back) == bytes);
}

// fit_model refuses q with a std::invalid_argument whose message holds `message`.
void expect_fit_refused(const PipelineParams& q, const Toy& toy,
                        const std::vector<LabelledFrames>& training, const std::string& message) {
  try {
    (void)fit_model(q, toy.topology, training, toy.names);
    ADD_FAILURE() << "accepted: " << message;
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find(message), std::string::npos) << error.what();
  }
}
// q (a parameter set that needs no side view) refused with side_view, then with side_blend, as
// "<name> needs side_view off" and "<name> needs side_blend off".
void expect_refused_with_side_views(const PipelineParams& q, const std::string& name,
                                    const Toy& toy, const std::vector<LabelledFrames>& training) {
  for (const bool blend : {false, true}) {
    PipelineParams r = q;
    (blend ? r.pyramid.side_blend : r.pyramid.side_view) = true;
    expect_fit_refused(r, toy, training,
                       name + (blend ? " needs side_blend off" : " needs side_view off"));
  }
}

// pyramid.side_view: beside each segment's values, those of the sequence's canonical-side view
// (its mirror image when its left side leads, else itself) over the same maps. The maps are the
// same models; the view of a right-led sequence repeats it, a left-led one's is its mirror
// image's pattern, segment by segment. pyramid.side_blend: the same view averaged in.
TEST(PyramidModel, TheSideViewSitsBesideEachSegmentOrIsBlendedInAndTheMapsStayTheSame) {
  const Toy toy = make_toy();  // left-led: every sequence but those with i % 3 == 1
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.side_view = true;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), plain.motion_map.weights());
  ASSERT_GT(m.motion_map.size(), 0);
  const auto n1 = static_cast<std::size_t>(m.layer1.size()),
             n2 = static_cast<std::size_t>(m.motion_map.size());
  const auto segments = static_cast<std::size_t>(pyramid_segments(m.params.pyramid));
  const auto one_view = static_cast<std::size_t>(pyramid_values_per_neuron(plain.params.pyramid));
  EXPECT_EQ(pyramid_values_per_neuron(m.params.pyramid), 2 * static_cast<int>(one_view));
  EXPECT_EQ(m.readout.state().features, static_cast<int>(segments * 2 * one_view * (n1 + n2)));
  // The same model reading one view: the reference patterns.
  Model single = m;
  single.params.pyramid.side_view = false;
  const auto& v = m.preprocess_stats.vertical;
  ASSERT_EQ(v.size(), 3u);
  const std::vector<int> partners = mirror_partners(toy.topology);
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const bool left_led = i % 3 != 1;
    const auto own = single.pyramid_pattern(toy.frames[i]);
    const auto seen = left_led ? single.pyramid_pattern(mirror_frames(
                                     toy.frames[i], partners, Eigen::Vector3d(v[0], v[1], v[2])))
                               : own;
    const auto both = m.pyramid_pattern(toy.frames[i]);
    ASSERT_EQ(both.size(), 2 * own.size()) << i;
    // Each map's block, segment by segment: the sequence's values, then the view's.
    std::size_t at = 0, from = 0;
    for (const std::size_t n : {n1, n2}) {
      const std::size_t width = one_view * n;
      for (std::size_t s = 0; s < segments; ++s, from += width) {
        for (std::size_t k = 0; k < width; ++k) ASSERT_EQ(both[at + k], own[from + k]) << i;
        for (std::size_t k = 0; k < width; ++k)
          ASSERT_EQ(both[at + width + k], seen[from + k]) << i;
        at += 2 * width;
      }
    }
    if (left_led) EXPECT_NE(own, seen) << i;  // the arm moved is the other one
  }
  // Deterministic, thread-count independent, and the file keeps it.
  expect_reproducible_readout(p, toy, training, m);
  // Files written before it load without it.
  EXPECT_FALSE(deserialise_model(serialise_model(plain), "memory").params.pyramid.side_view);
  // Bad combinations are refused by name.
  auto refused = [&](PipelineParams q, const std::string& message) {
    try {
      (void)fit_model(q, toy.topology, training, toy.names);
      ADD_FAILURE() << "accepted: " << message;
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(message), std::string::npos) << error.what();
    }
  };
  // Neither view with the frames already on one side, nor with the mirror images in the maps.
  for (const std::string which : {"side_view", "side_blend"}) {
    PipelineParams q = small_pyramid_params();
    (which == "side_view" ? q.pyramid.side_view : q.pyramid.side_blend) = true;
    PipelineParams canonical = q;
    canonical.preprocess.canonical_side = true;
    refused(canonical, which + " needs preprocess.canonical_side off");
    PipelineParams mirrored = q;
    mirrored.pyramid.mirror = true;
    refused(mirrored, which + " needs mirror off");
  }
  PipelineParams two = p;
  two.pyramid.side_blend = true;
  refused(two, "side_view and side_blend are two uses of one view");
  // pyramid.side_blend: the same view blended in, each value the mean of the sequence's and the
  // view's; a right-led sequence's pattern is its own, bit for bit, and the columns are one
  // view's.
  PipelineParams b = small_pyramid_params();
  b.pyramid.side_blend = true;
  const Model blend = fit_model(b, toy.topology, training, toy.names);
  EXPECT_EQ(blend.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(pyramid_values_per_neuron(blend.params.pyramid), static_cast<int>(one_view));
  Model blend_single = blend;
  blend_single.params.pyramid.side_blend = false;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const auto own = blend_single.pyramid_pattern(toy.frames[i]);
    const auto seen = i % 3 != 1 ? blend_single.pyramid_pattern(mirror_frames(
                                       toy.frames[i], partners, Eigen::Vector3d(v[0], v[1], v[2])))
                                 : own;
    const auto mixed = blend.pyramid_pattern(toy.frames[i]);
    ASSERT_EQ(mixed.size(), own.size()) << i;
    for (std::size_t k = 0; k < own.size(); ++k) ASSERT_EQ(mixed[k], (own[k] + seen[k]) / 2) << i;
    if (i % 3 == 1) EXPECT_EQ(mixed, own) << i;
  }
  expect_reproducible_readout(b, toy, training, blend);
  // The stream recogniser scores windows with one view: it refuses either model by name.
  for (const auto& [model, name] : {std::pair<const Model*, std::string>{&m, "pyramid.side_view"},
                                    {&blend, "pyramid.side_blend"}}) {
    try {
      StreamRecogniser r(*model);
      ADD_FAILURE() << "a stream recogniser took a model with " << name;
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  }
}

// pyramid.motion_posture: the motion map's input is each frame's motion and then its features
// scaled; the posture map is the same model, the motion map twice as wide.
TEST(PyramidModel, TheMotionMapCanSeeStatesAndThePostureMapStaysTheSame) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.motion_posture = 0.5;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  const int dim = plain.layer1.dim();
  EXPECT_EQ(motion_input_dim(plain.params.pyramid, dim), dim);
  EXPECT_EQ(motion_input_dim(m.params.pyramid, dim), 2 * dim);
  EXPECT_EQ(m.motion_map.dim(), 2 * dim);
  EXPECT_NE(m.readout.state().weights, plain.readout.state().weights);
  // The input's layout: a frame's motion, then its features times the weight.
  std::vector<float> x(5 * static_cast<std::size_t>(dim));
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(std::sin(0.37 * i));
  const auto motion = motion_frames(x.data(), 5, dim, p.pyramid.motion_lag, p.pyramid.motion_gain);
  const auto states = motion_inputs(x.data(), 5, dim, m.params.pyramid);
  ASSERT_EQ(states.size(), 2 * x.size());
  const auto d = static_cast<std::size_t>(dim);
  for (std::size_t t = 0; t < 5; ++t)
    for (std::size_t k = 0; k < d; ++k) {
      ASSERT_EQ(states[2 * t * d + k], motion[t * d + k]) << t << " " << k;
      ASSERT_EQ(states[(2 * t + 1) * d + k], static_cast<float>(x[t * d + k] * 0.5))
          << t << " " << k;
    }
  EXPECT_EQ(motion_inputs(x.data(), 5, dim, plain.params.pyramid), motion);
  // Deterministic, thread-count independent, and the file keeps it; older files load without.
  expect_reproducible_readout(p, toy, training, m);
  EXPECT_EQ(deserialise_model(serialise_model(m), "memory").params.pyramid.motion_posture, 0.5);
  EXPECT_EQ(deserialise_model(serialise_model(plain), "memory").params.pyramid.motion_posture, 0);
  // A file whose motion map is not as wide as its setting says is refused.
  Model narrow = m;
  narrow.params.pyramid.motion_posture = 0;
  EXPECT_THROW((void)deserialise_model(serialise_model(narrow), "memory"), DataError);
  // Out of range, and in a stream, refused by name.
  for (const double bad : {-1.0, 17.0, std::nan("")}) {
    PipelineParams q = small_pyramid_params();
    q.pyramid.motion_posture = bad;
    try {
      (void)fit_model(q, toy.topology, training, toy.names);
      ADD_FAILURE() << "accepted motion_posture " << bad;
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find("motion_posture must be in [0, 16]"),
                std::string::npos)
          << error.what();
    }
  }
  try {
    StreamRecogniser r(m);
    ADD_FAILURE() << "a stream recogniser took a model with pyramid.motion_posture";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("pyramid.motion_posture"), std::string::npos)
        << error.what();
  }
}

// pyramid.segment_motion: the halves and quarters cut by where the body moves, not by frames;
// the maps and the whole sequence's values are the same, and a sequence that stands still is cut
// by frames.
TEST(PyramidModel, MotionCanCutTheHalvesAndQuartersAndNothingElse) {
  using Range = std::pair<std::size_t, std::size_t>;
  // One feature, still for four frames and then moving by one a frame: each step's length is
  // shared by its two frames, so the places are 0, 0, 0, 1/8, 1/2, 7/8.
  const std::vector<float> x{0, 0, 0, 0, 1, 2};
  const auto at = segment_places(x.data(), 6, 1, 1.0);
  const std::vector<double> expected{0, 0, 0, 0.125, 0.5, 0.875};
  ASSERT_EQ(at.size(), 6U);
  for (std::size_t t = 0; t < 6; ++t) EXPECT_DOUBLE_EQ(at[t], expected[t]) << t;
  PyramidParams p;  // three levels
  EXPECT_EQ(pyramid_segment(6, 0, p, at.data()), (Range{0, 6}));
  EXPECT_EQ(pyramid_segment(6, 1, p, at.data()), (Range{0, 4}));  // by frames: 0 to 3
  EXPECT_EQ(pyramid_segment(6, 2, p, at.data()), (Range{4, 6}));
  EXPECT_EQ(pyramid_segment(6, 3, p, at.data()), (Range{0, 4}));
  EXPECT_EQ(pyramid_segment(6, 4, p, at.data()), (Range{4, 5}));  // empty: the frame nearest 3/8
  EXPECT_EQ(pyramid_segment(6, 5, p, at.data()), (Range{4, 5}));
  EXPECT_EQ(pyramid_segment(6, 6, p, at.data()), (Range{5, 6}));
  // Halfway between time and motion; a still sequence, and m = 0, have the frames' own places.
  const auto half = segment_places(x.data(), 6, 1, 0.5);
  for (std::size_t t = 0; t < 6; ++t)
    EXPECT_DOUBLE_EQ(half[t], 0.5 * (t + 0.5) / 6 + 0.5 * expected[t]) << t;
  const std::vector<float> still(12, 3.0F);  // six frames of two features
  const auto by_time = segment_places(x.data(), 6, 1, 0.0);
  const auto standing = segment_places(still.data(), 6, 2, 1.0);
  for (std::size_t t = 0; t < 6; ++t) {
    EXPECT_DOUBLE_EQ(by_time[t], (t + 0.5) / 6) << t;
    EXPECT_DOUBLE_EQ(standing[t], (t + 0.5) / 6) << t;
  }
  // Pooling by places: each segment's mean and maximum over its own frames.
  std::vector<double> activity(6 * 2);
  for (std::size_t t = 0; t < 6; ++t) {
    activity[2 * t + 1] = static_cast<double>(t) / 5;
    activity[2 * t] = 1 - activity[2 * t + 1];
  }
  std::vector<double> pooled(pyramid_size(p, 2));
  pool_activities(activity.data(), 6, 2, p, pooled.data(), at.data());
  for (int s = 0; s < pyramid_segments(p); ++s) {
    const auto [b, e] = pyramid_segment(6, s, p, at.data());
    double mean = 0, top = 0;
    for (std::size_t t = b; t < e; ++t) {
      mean += activity[2 * t + 1] / static_cast<double>(e - b);
      top = std::max(top, activity[2 * t + 1]);
    }
    EXPECT_DOUBLE_EQ(pooled[4 * static_cast<std::size_t>(s) + 1], mean) << s;
    EXPECT_DOUBLE_EQ(pooled[4 * static_cast<std::size_t>(s) + 3], top) << s;
  }
  EXPECT_THROW((void)segment_places(x.data(), 6, 1, 1.5), std::invalid_argument);
  EXPECT_THROW((void)segment_places(x.data(), 0, 1, 1.0), std::invalid_argument);

  // A model: the same maps; the whole sequence's values the same, the halves' not all.
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams q = small_pyramid_params();
  q.pyramid.choose_levels = false;  // every level, so that the halves are in the read-out
  const Model plain = fit_model(q, toy.topology, training, toy.names);
  q.pyramid.segment_motion = 1;
  const Model m = fit_model(q, toy.topology, training, toy.names);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), plain.motion_map.weights());
  const auto per_neuron = static_cast<std::size_t>(pyramid_values_per_neuron(m.params.pyramid));
  const auto n1 = static_cast<std::size_t>(m.layer1.size()),
             n2 = static_cast<std::size_t>(m.motion_map.size());
  const auto posture_part =
      static_cast<std::size_t>(pyramid_segments(m.params.pyramid)) * per_neuron * n1;
  bool halves_moved = false;
  for (const auto& f : toy.frames) {
    const auto a = m.pyramid_pattern(f), b = plain.pyramid_pattern(f);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < per_neuron * n1; ++k) ASSERT_EQ(a[k], b[k]) << k;
    for (std::size_t k = 0; k < per_neuron * n2; ++k)
      ASSERT_EQ(a[posture_part + k], b[posture_part + k]) << k;
    halves_moved = halves_moved || a != b;
  }
  EXPECT_TRUE(halves_moved);
  EXPECT_NE(m.readout.state().weights, plain.readout.state().weights);
  expect_reproducible_readout(q, toy, training, m);
  EXPECT_EQ(deserialise_model(serialise_model(m), "memory").params.pyramid.segment_motion, 1);
  EXPECT_EQ(deserialise_model(serialise_model(plain), "memory").params.pyramid.segment_motion, 0);
  // Out of range, with a side view, and in a stream, refused by name.
  for (const double bad : {-0.5, 1.5, std::nan("")}) {
    PipelineParams r = small_pyramid_params();
    r.pyramid.segment_motion = bad;
    expect_fit_refused(r, toy, training, "segment_motion must be in [0, 1]");
  }
  PipelineParams cut = small_pyramid_params();
  cut.pyramid.segment_motion = 0.5;
  expect_refused_with_side_views(cut, "segment_motion", toy, training);
  try {
    StreamRecogniser r(m);
    ADD_FAILURE() << "a stream recogniser took a model with pyramid.segment_motion";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("pyramid.segment_motion"), std::string::npos)
        << error.what();
  }
}

// pyramid.hand_map: a third map over both arms relative to the head, the left one mirrored, so
// that its activity is the same whichever arm does the action; the other maps are untouched.
// The toy whose left elbow is named so that no right joint pairs with it (arm_joints refuses it).
Toy with_unpaired_left_elbow(Toy toy) {
  for (std::string& name : toy.topology.joint_names)
    if (name == "left_elbow") name = "elbow_l";
  return toy;
}

// A small growing grid (6 neurons, 3 epochs) over one frame's two arms, as hand_inputs gives them
// (2 rows of arms.size() / 2 values).
GrowingGrid two_arm_grid(const std::vector<float>& arms) {
  GrowingGridParams gp;
  gp.max_neurons = 6;
  gp.epochs = 3;
  gp.seed = 2;
  GrowingGrid grid(gp);
  grid.fit(rows_as_blocks(arms.data(), 2, static_cast<int>(arms.size() / 2)));
  return grid;
}

// `m` with every read-out weight set to 0 but those of its last `columns` features (the hand
// map's), so that its scores are what the hand map alone says.
Model seeing_only_the_last(const Model& m, std::size_t columns) {
  Model out = m;
  ReadoutState state = m.readout.state();
  const auto features = static_cast<std::size_t>(state.features);
  for (std::size_t t = 0; t < state.weights.size() / features; ++t)
    for (std::size_t k = 0; k + columns < features; ++k) state.weights[t * features + k] = 0;
  out.readout.set_state(state);
  return out;
}

// A switch of the hand map (`option`, named `name`): without a hand map a fit is refused by
// name; where pyramid.hand_map_share builds none it is off in the model and in its file.
// `with_hand_map` has a hand map and the switch on.
void expect_needs_a_hand_map(bool PyramidParams::*option, const std::string& name,
                             const PipelineParams& with_hand_map, const Toy& toy,
                             const std::vector<LabelledFrames>& training) {
  PipelineParams alone = small_pyramid_params();
  alone.pyramid.*option = true;
  expect_fit_refused(alone, toy, training, name);
  PipelineParams gated = with_hand_map;
  gated.pyramid.hand_map_share = 0.4;  // the toy's share is 1/3
  const Model none = fit_model(gated, toy.topology, training, toy.names);
  EXPECT_EQ(none.hand_map.size(), 0) << name;
  EXPECT_FALSE(none.params.pyramid.*option) << name;
  EXPECT_FALSE(deserialise_model(serialise_model(none), "memory").params.pyramid.*option) << name;
}

// The toy's pyramid with a hand map of 9 and every level kept, fitted without and with a
// switch of the hand map (`option`); `params` the fit with it.
struct HandMapFits {
  PipelineParams params;
  Model without, with;
};
HandMapFits fit_with_and_without(bool PyramidParams::*option, const Toy& toy,
                                 const std::vector<LabelledFrames>& training) {
  HandMapFits fits;
  fits.params = small_pyramid_params();
  fits.params.pyramid.choose_levels = false;
  fits.params.pyramid.hand_map = 9;
  fits.without = fit_model(fits.params, toy.topology, training, toy.names);
  fits.params.pyramid.*option = true;
  fits.with = fit_model(fits.params, toy.topology, training, toy.names);
  return fits;
}

// The largest difference, frame by frame, between the scores a stream recogniser of `model`
// gives a stream of the toy's first four sequences (the two arms, each twice) and those it
// gives the stream's mirror image.
double stream_mirror_difference(const Model& model, const Toy& toy) {
  const std::vector<double>& v = model.preprocess_stats.vertical;
  EXPECT_EQ(v.size(), 3u);
  if (v.size() != 3) return 0;
  Frames stream(0, toy.frames[0].cols());
  for (const std::size_t i : {0, 1, 2, 3}) {
    stream.conservativeResize(stream.rows() + toy.frames[i].rows(), Eigen::NoChange);
    stream.bottomRows(toy.frames[i].rows()) = toy.frames[i];
  }
  const Frames mirror =
      mirror_frames(stream, mirror_partners(toy.topology), Eigen::Vector3d(v[0], v[1], v[2]));
  StreamParams sp;
  sp.windows = {6, 12};
  StreamRecogniser a(model, sp), b(model, sp);
  std::vector<StreamDecision> da, db;
  for (Eigen::Index t = 0; t < stream.rows(); ++t) {
    for (const auto& d : a.push(stream.row(t).data(), static_cast<std::size_t>(stream.cols())))
      da.push_back(d);
    for (const auto& d : b.push(mirror.row(t).data(), static_cast<std::size_t>(mirror.cols())))
      db.push_back(d);
  }
  for (const auto& d : a.finish()) da.push_back(d);
  for (const auto& d : b.finish()) db.push_back(d);
  EXPECT_EQ(da.size(), static_cast<std::size_t>(stream.rows()));
  EXPECT_EQ(db.size(), da.size());
  double most = 0;
  for (std::size_t i = 0; i < std::min(da.size(), db.size()); ++i) {
    EXPECT_EQ(da[i].frame, i);
    most = std::max(most, std::abs(da[i].score - db[i].score));
  }
  return most;
}

TEST(PyramidModel, AHandMapSeesEitherArmAlike) {
  // The arms and the head of each built-in topology.
  const auto named = [](const Topology& t, const std::vector<int>& joints) {
    std::vector<std::string> names;
    for (const int j : joints) names.push_back(t.joint_names[static_cast<std::size_t>(j)]);
    return names;
  };
  const Topology msr = msr_topology(), florence = florence_topology();
  const ArmJoints msr_arms = arm_joints(msr);
  EXPECT_EQ(named(msr, {msr_arms.head}), std::vector<std::string>{"head"});
  EXPECT_EQ(named(msr, msr_arms.right), (std::vector<std::string>{"right_shoulder", "right_elbow",
                                                                  "right_wrist", "right_hand"}));
  EXPECT_EQ(named(msr, msr_arms.left),
            (std::vector<std::string>{"left_shoulder", "left_elbow", "left_wrist", "left_hand"}));
  EXPECT_EQ(msr_arms.dim(), 12);
  const ArmJoints fl = arm_joints(florence);
  EXPECT_EQ(named(florence, {fl.head}), std::vector<std::string>{"head"});
  EXPECT_EQ(named(florence, fl.left),
            (std::vector<std::string>{"left_shoulder", "left_elbow", "left_wrist"}));
  EXPECT_EQ(named(utkinect_topology(), {arm_joints(utkinect_topology()).head}),
            std::vector<std::string>{"head"});

  // One frame: the right arm's joints minus the head, then the left's with x negated.
  std::vector<float> frame(static_cast<std::size_t>(msr.feature_count()));
  for (std::size_t k = 0; k < frame.size(); ++k) frame[k] = static_cast<float>(k % 7) - 2.5F;
  const auto arms = hand_inputs(frame.data(), 1, msr.feature_count(), msr_arms);
  ASSERT_EQ(arms.size(), 24U);
  const auto at = [&](int joint, int c) { return frame[3 * static_cast<std::size_t>(joint) + c]; };
  for (std::size_t i = 0; i < 4; ++i)
    for (int c = 0; c < 3; ++c) {
      const float r = at(msr_arms.right[i], c) - at(msr_arms.head, c);
      const float l = at(msr_arms.left[i], c) - at(msr_arms.head, c);
      EXPECT_EQ(arms[3 * i + c], r) << i << " " << c;
      EXPECT_EQ(arms[12 + 3 * i + c], c == 0 ? -l : l) << i << " " << c;
    }
  EXPECT_THROW((void)hand_inputs(frame.data(), 1, 30, msr_arms), std::invalid_argument);
  // A frame's activity is its two arms' mean, rows summing to 1.
  const GrowingGrid grid = two_arm_grid(arms);
  const auto a = hand_activities(grid.grid(), arms.data(), 1, 0.7);
  std::vector<double> right(static_cast<std::size_t>(grid.grid().size())), left(right.size());
  soft_activity(grid.grid(), arms.data(), 0.7, right.data());
  soft_activity(grid.grid(), arms.data() + 12, 0.7, left.data());
  ASSERT_EQ(a.size(), right.size());
  double total = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_DOUBLE_EQ(a[k], (right[k] + left[k]) / 2) << k;
    total += a[k];
  }
  EXPECT_NEAR(total, 1.0, 1e-12);

  // A model: the posture and motion maps as without, the hand map's columns after theirs, and a
  // sequence's mirror image (the left arm doing what the right did) pooling alike on it.
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams q = small_pyramid_params();
  q.pyramid.choose_levels = false;
  const Model plain = fit_model(q, toy.topology, training, toy.names);
  q.pyramid.hand_map = 9;
  const Model m = fit_model(q, toy.topology, training, toy.names);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), plain.motion_map.weights());
  ASSERT_GT(m.hand_map.size(), 1);
  EXPECT_LE(m.hand_map.size(), 9);
  EXPECT_EQ(m.hand_map.dim(), 12);
  EXPECT_GT(m.hand_temperature, 0);
  const std::size_t hand_part = pyramid_size(m.params.pyramid, m.hand_map.size());
  Preprocessor pre(toy.topology, q.preprocess, m.preprocess_stats);
  for (const auto& f : toy.frames) {
    const auto with = m.pyramid_pattern(f), without = plain.pyramid_pattern(f);
    ASSERT_EQ(with.size(), without.size() + hand_part);
    for (std::size_t k = 0; k < without.size(); ++k) ASSERT_EQ(with[k], without[k]) << k;
    const auto mirrored = m.pyramid_pattern(pre.mirrored(f));
    for (std::size_t k = without.size(); k < with.size(); ++k)
      ASSERT_NEAR(mirrored[k], with[k], 1e-9) << k;
  }
  EXPECT_NE(m.readout.state().weights, plain.readout.state().weights);
  expect_reproducible_readout(q, toy, training, m);
  EXPECT_EQ(deserialise_model(serialise_model(plain), "memory").hand_map.size(), 0);
  // The hand map's columns weighed more: the same maps, another read-out (its scale holds the
  // weight, so a file predicts as the model does).
  PipelineParams heavy = q;
  heavy.pyramid.hand_weight = 2;
  const Model h = fit_model(heavy, toy.topology, training, toy.names);
  EXPECT_EQ(h.hand_map.weights(), m.hand_map.weights());
  EXPECT_EQ(h.layer1.weights(), m.layer1.weights());
  EXPECT_NE(h.readout.state().scale, m.readout.state().scale);
  const std::size_t hand_from = static_cast<std::size_t>(m.readout.state().features) - hand_part;
  for (std::size_t k = 0; k < hand_from; ++k)
    ASSERT_EQ(h.readout.state().scale[k], m.readout.state().scale[k]) << k;
  for (std::size_t k = hand_from; k < h.readout.state().scale.size(); ++k)
    ASSERT_DOUBLE_EQ(h.readout.state().scale[k], 2 * m.readout.state().scale[k]) << k;
  expect_reproducible_readout(heavy, toy, training, h);
  // A file whose hand map does not fit its topology's arms is refused.
  Model wrong = m;
  wrong.hand_map = m.layer1;
  try {
    (void)deserialise_model(serialise_model(wrong), "wrong.model");
    ADD_FAILURE() << "loaded a hand map that does not fit the arms";
  } catch (const std::exception& error) {
    EXPECT_NE(std::string(error.what()).find("hand map"), std::string::npos) << error.what();
  }
  // Out of range, with a side view, on another frame or features, and without paired arms,
  // refused by name.
  for (const int bad : {-1, 10001}) {
    PipelineParams r = small_pyramid_params();
    r.pyramid.hand_map = bad;
    expect_fit_refused(r, toy, training, "hand_map must be in [0, 10000]");
  }
  PipelineParams cold = q;
  cold.pyramid.hand_temperature = 0;
  expect_fit_refused(cold, toy, training, "hand_temperature must be positive");
  for (const double bad : {0.0, 17.0}) {
    PipelineParams r = q;
    r.pyramid.hand_weight = bad;
    expect_fit_refused(r, toy, training, "hand_weight must be in (0, 16]");
  }
  expect_refused_with_side_views(q, "hand_map", toy, training);
  for (const auto& change : std::vector<std::function<void(PreprocessParams&)>>{
           [](PreprocessParams& pp) { pp.frame = BodyFrame::ego; },
           [](PreprocessParams& pp) { pp.standardise = true; },
           [](PreprocessParams& pp) { pp.dynamics_order = 1; },
           [](PreprocessParams& pp) { pp.joint_weight_power = 1; }}) {
    PipelineParams r = q;
    change(r.preprocess);
    expect_fit_refused(r, toy, training, "pyramid.hand_map needs preprocess.frame heading");
  }
  const Toy unpaired = with_unpaired_left_elbow(toy);
  expect_fit_refused(q, unpaired, toy_with_subjects(unpaired), "'right_elbow'");
  // A stream scores the hand map as a sequence is scored: a read-out that sees the hand map's
  // columns alone (the others' weights 0) decides a stream and its mirror image alike, frame by
  // frame, where the whole read-out tells them apart.
  EXPECT_LT(stream_mirror_difference(seeing_only_the_last(m, hand_part), toy), 1e-9);
  EXPECT_GT(stream_mirror_difference(m, toy), 1e-3);
}

// pyramid.hand_pairs: the hand map's activity in two blocks, the higher arm's and the other's,
// so that one hand raised while the other rests is told from both raised; the maps are the
// same models, and a mirror image gives the same blocks.
TEST(PyramidModel, HandPairsKeepTheHigherArmApartFromTheOther) {
  // One frame whose left arm is higher than its right (relative to the head): the left arm's
  // activity first, then the right's; with the arms swapped (the mirror image) the same.
  const Topology msr = msr_topology();
  const ArmJoints arms = arm_joints(msr);
  std::vector<float> frame(static_cast<std::size_t>(msr.feature_count()));
  for (std::size_t k = 0; k < frame.size(); ++k) frame[k] = static_cast<float>(k % 5) * 0.3F;
  for (const int j : arms.left) frame[3 * static_cast<std::size_t>(j) + 1] += 2.0F;
  const auto input = hand_inputs(frame.data(), 1, msr.feature_count(), arms);
  const GrowingGrid grid = two_arm_grid(input);
  const auto n = static_cast<std::size_t>(grid.grid().size());
  std::vector<double> right(n), left(n);
  soft_activity(grid.grid(), input.data(), 0.7, right.data());
  soft_activity(grid.grid(), input.data() + 12, 0.7, left.data());
  const auto pairs = hand_activities(grid.grid(), input.data(), 1, 0.7, &arms);
  ASSERT_EQ(pairs.size(), 2 * n);
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_DOUBLE_EQ(pairs[k], left[k]) << k;
    EXPECT_DOUBLE_EQ(pairs[n + k], right[k]) << k;
  }
  std::vector<float> swapped(input.begin() + 12, input.end());
  swapped.insert(swapped.end(), input.begin(), input.begin() + 12);
  EXPECT_EQ(hand_activities(grid.grid(), swapped.data(), 1, 0.7, &arms), pairs);
  // Arms at the same height: the right arm first.
  std::vector<float> level(input.begin(), input.begin() + 12);
  level.insert(level.end(), input.begin(), input.begin() + 12);
  level[12] += 1;  // a lateral difference only
  const auto tied = hand_activities(grid.grid(), level.data(), 1, 0.7, &arms);
  std::vector<double> first(n);
  soft_activity(grid.grid(), level.data(), 0.7, first.data());
  for (std::size_t k = 0; k < n; ++k) EXPECT_DOUBLE_EQ(tied[k], first[k]) << k;
  PyramidParams pp;
  pp.hand_map = 6;
  EXPECT_EQ(hand_activity_width(pp, grid.grid()), n);
  pp.hand_pairs = true;
  EXPECT_EQ(hand_activity_width(pp, grid.grid()), 2 * n);

  // A model: the same maps as the hand map's mean, twice its columns, alike for a sequence and
  // its mirror image, in a file and in a stream.
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  const HandMapFits fits = fit_with_and_without(&PyramidParams::hand_pairs, toy, training);
  const PipelineParams& q = fits.params;
  const Model &mean = fits.without, &m = fits.with;
  EXPECT_EQ(m.layer1.weights(), mean.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), mean.motion_map.weights());
  EXPECT_EQ(m.hand_map.weights(), mean.hand_map.weights());
  EXPECT_EQ(m.hand_temperature, mean.hand_temperature);
  const std::size_t hand_part = pyramid_size(m.params.pyramid, m.hand_map.size());
  EXPECT_EQ(m.readout.state().features,
            mean.readout.state().features + static_cast<int>(hand_part));
  Preprocessor pre(toy.topology, q.preprocess, m.preprocess_stats);
  bool other_arm_differs = false;
  for (const auto& f : toy.frames) {
    const auto with = m.pyramid_pattern(f), plain = mean.pyramid_pattern(f);
    ASSERT_EQ(with.size(), plain.size() + hand_part);
    const std::size_t from = plain.size() - hand_part;
    for (std::size_t k = 0; k < from; ++k) ASSERT_EQ(with[k], plain[k]) << k;
    const auto mirrored = m.pyramid_pattern(pre.mirrored(f));
    for (std::size_t k = from; k < with.size(); ++k) ASSERT_NEAR(mirrored[k], with[k], 1e-9) << k;
    other_arm_differs =
        other_arm_differs || !std::equal(plain.begin() + static_cast<long>(from), plain.end(),
                                         with.begin() + static_cast<long>(from));
  }
  EXPECT_TRUE(other_arm_differs);
  expect_reproducible_readout(q, toy, training, m);
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.hand_pairs);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_LT(stream_mirror_difference(seeing_only_the_last(m, 2 * hand_part), toy), 1e-9);
  // A file that claims pairs with a read-out of the mean's columns is refused.
  Model wrong = mean;
  wrong.params.pyramid.hand_pairs = true;
  EXPECT_THROW((void)deserialise_model(serialise_model(wrong), "wrong.model"), std::exception);
  expect_needs_a_hand_map(&PyramidParams::hand_pairs, "hand_pairs", q, toy, training);
}

// pyramid.hand_other: each arm's input to the hand map ends with the other hand relative to its
// own, so that the map sees the hands meet; a mirror image gives the same inputs, arms swapped.
TEST(PyramidModel, HandOtherAddsTheOtherHandToEachArm) {
  const Topology msr = msr_topology(), florence = florence_topology();
  PyramidParams pp;
  pp.hand_map = 6;
  pp.hand_other = true;
  const ArmJoints arms = arm_joints(msr, pp);
  EXPECT_EQ(msr.joint_names[static_cast<std::size_t>(arms.right_hand)], "right_hand");
  EXPECT_EQ(msr.joint_names[static_cast<std::size_t>(arms.left_hand)], "left_hand");
  EXPECT_EQ(arms.dim(), 15);
  const ArmJoints fl = arm_joints(florence, pp);
  EXPECT_EQ(florence.joint_names[static_cast<std::size_t>(fl.right_hand)], "right_wrist");
  EXPECT_EQ(fl.dim(), 12);
  std::vector<float> frame(static_cast<std::size_t>(msr.feature_count()));
  for (std::size_t k = 0; k < frame.size(); ++k) frame[k] = static_cast<float>(k % 7) - 2.5F;
  const auto input = hand_inputs(frame.data(), 1, msr.feature_count(), arms);
  const auto plain = hand_inputs(frame.data(), 1, msr.feature_count(), arm_joints(msr));
  ASSERT_EQ(input.size(), 30U);
  const auto at = [&](int joint, int c) { return frame[3 * static_cast<std::size_t>(joint) + c]; };
  for (int c = 0; c < 3; ++c) {
    for (std::size_t i = 0; i < 4; ++i) {  // the arms as without
      EXPECT_EQ(input[3 * i + c], plain[3 * i + c]);
      EXPECT_EQ(input[15 + 3 * i + c], plain[12 + 3 * i + c]);
    }
    const float other = at(arms.left_hand, c) - at(arms.right_hand, c);
    EXPECT_EQ(input[12 + c], other) << c;
    EXPECT_EQ(input[27 + c], c == 0 ? other : -other) << c;  // -(R - L) mirrored: x negated
  }
  // With pyramid.hand_pairs too, the higher arm is the one whose joints are higher, whatever the
  // other hand's place: here the right hand alone is raised, which puts the left hand below the
  // right one in the right arm's input and above it in the left's.
  std::vector<float> raised(frame.size(), 0.0F);
  raised[3 * static_cast<std::size_t>(arms.right_hand) + 1] = 1.0F;
  const auto raised_input = hand_inputs(raised.data(), 1, msr.feature_count(), arms);
  const GrowingGrid grid = two_arm_grid(input);
  const auto n = static_cast<std::size_t>(grid.grid().size());
  std::vector<double> right(n);
  soft_activity(grid.grid(), raised_input.data(), 0.7, right.data());
  const auto pairs = hand_activities(grid.grid(), raised_input.data(), 1, 0.7, &arms);
  for (std::size_t k = 0; k < n; ++k) EXPECT_DOUBLE_EQ(pairs[k], right[k]) << k;

  // A model: the posture and motion maps as without, a hand map of dimension 15 on the toy's
  // MSRAction3D topology, alike for a sequence and its mirror image, in a file and a stream.
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  const HandMapFits fits = fit_with_and_without(&PyramidParams::hand_other, toy, training);
  const PipelineParams& q = fits.params;
  const Model &without = fits.without, &m = fits.with;
  EXPECT_EQ(m.layer1.weights(), without.layer1.weights());
  EXPECT_EQ(m.hand_map.dim(), without.hand_map.dim() + 3);
  EXPECT_NE(m.readout.state().weights, without.readout.state().weights);
  const std::size_t hand_part = pyramid_size(m.params.pyramid, m.hand_map.size());
  Preprocessor pre(toy.topology, q.preprocess, m.preprocess_stats);
  for (const auto& f : toy.frames) {
    const auto with = m.pyramid_pattern(f), mirrored = m.pyramid_pattern(pre.mirrored(f));
    for (std::size_t k = with.size() - hand_part; k < with.size(); ++k)
      ASSERT_NEAR(mirrored[k], with[k], 1e-9) << k;
  }
  expect_reproducible_readout(q, toy, training, m);
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.hand_other);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_LT(stream_mirror_difference(seeing_only_the_last(m, hand_part), toy), 1e-9);
  // A file whose hand map lacks the other hand is refused.
  Model wrong = without;
  wrong.params.pyramid.hand_other = true;
  EXPECT_THROW((void)deserialise_model(serialise_model(wrong), "wrong.model"), std::exception);
  expect_needs_a_hand_map(&PyramidParams::hand_other, "hand_other", q, toy, training);
}

// pyramid.side_modes: one action done with either arm. The read-out gives its left-led
// sequences a target of their own (the legs, one way, keep one); the maps are the same models.
// The side is the one the maps see: after canonical_side nothing leads with the left, and a
// mirror image (pyramid.mirror) leads with the other side.
TEST(PyramidModel, SideModesSplitAClassByItsLeadingSideAndNothingElse) {
  // Class 0 moves the left arm, class 1 the right one, class 2 the legs (the left leg leads).
  Toy toy = make_toy();
  for (int& l : toy.labels) l = l == 2 ? 1 : 0;
  toy.names = {"an arm", "legs"};
  const auto training = toy_with_subjects(toy);
  const std::vector<int> partners = mirror_partners(toy.topology);
  for (std::size_t i = 0; i < toy.frames.size(); ++i)
    ASSERT_EQ(left_side_dominance(toy.frames[i], toy.topology, partners) > 1.0 / 3.0, i % 3 != 1)
        << i;
  PipelineParams p = small_pyramid_params();
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.side_modes = true;
  TrainingReport report;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
  EXPECT_TRUE(plain.readout.state().target_class.empty());
  EXPECT_EQ(m.readout.state().target_class, (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(m.readout.state().classes, plain.readout.state().classes);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), plain.motion_map.weights());
  EXPECT_NE(m.readout.state().weights, plain.readout.state().weights);
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const Prediction pr = m.predict(toy.frames[i]);
    ASSERT_EQ(pr.scores.size(), 2u);
    correct += pr.label == toy.labels[i];
  }
  EXPECT_EQ(report.training_correct, correct);
  EXPECT_GE(correct, 16u);
  // Deterministic, thread-count independent, and the file keeps the targets.
  expect_reproducible_readout(p, toy, training, m);
  // pyramid.side_mode_share: "an arm" is left-led in half its rows, so a share up to a half keeps
  // the split (the same model), past it the class keeps one target (the model without modes).
  PipelineParams half = p;
  half.pyramid.side_mode_share = 0.5;
  const Model split = fit_model(half, toy.topology, training, toy.names);
  EXPECT_TRUE(serialise_model(split).find("target_class") != std::string::npos);
  EXPECT_EQ(split.readout.state().weights, m.readout.state().weights);
  PipelineParams more = p;
  more.pyramid.side_mode_share = 0.51;
  const Model unsplit = fit_model(more, toy.topology, training, toy.names);
  EXPECT_TRUE(unsplit.readout.state().target_class.empty());
  EXPECT_EQ(unsplit.readout.state().weights, plain.readout.state().weights);
  // canonical_side mirrors the left-led sequences first: no class has two modes left.
  PipelineParams canon = p;
  canon.preprocess.canonical_side = true;
  EXPECT_TRUE(
      fit_model(canon, toy.topology, training, toy.names).readout.state().target_class.empty());
  // With mirror images beside the sequences, both classes are done both ways.
  PipelineParams mirrored = p;
  mirrored.pyramid.mirror = true;
  EXPECT_EQ(fit_model(mirrored, toy.topology, training, toy.names).readout.state().target_class,
            (std::vector<int>{0, 0, 1, 1}));
  // An ensemble's members each split the class.
  PipelineParams e = p;
  e.pyramid.ensemble = 2;
  const Model ensemble = fit_model(e, toy.topology, training, toy.names);
  ASSERT_EQ(ensemble.members.size(), 1u);
  EXPECT_EQ(ensemble.readout.state().target_class, (std::vector<int>{0, 0, 1}));
  EXPECT_EQ(ensemble.members[0].readout.state().target_class, (std::vector<int>{0, 0, 1}));
  // A file whose targets do not cover the classes is refused by name.
  Model broken = m;
  ReadoutState st = m.readout.state();
  st.target_class = {0, 0, 0};
  EXPECT_THROW(broken.readout.set_state(st), std::invalid_argument);
}

// activity_modes: a class of two groups splits along them (the group of the row farthest from
// the class's mean is mode 0), whatever each column's scale; a class too small to hold two
// groups of the least size, or whose second group would be one outlier, stays one mode.
TEST(ActivityModes, TwoMeansSplitsAClassAlongItsGroupsAndNothingSmaller) {
  // Columns: two that tell class 0's groups apart, one without spread (left out), one noise.
  FeatureRows x;
  x.features = 4;
  std::vector<int> labels;
  auto row = [&](int label, double a, double b, double noise) {
    x.values.insert(x.values.end(), {a, b, 7.0, noise});
    labels.push_back(label);
  };
  // Class 0: five rows near (0, 0), three near (5, 5); class 1: three rows; class 2: nine rows
  // near 1 and one outlier at 9.
  const double jitter[] = {0.1, -0.2, 0.05, 0.15, -0.1, 0.0, 0.2, -0.05, 0.1, -0.15};
  for (int i = 0; i < 5; ++i) row(0, jitter[i], -jitter[i], jitter[9 - i]);
  for (int i = 0; i < 3; ++i) row(0, 5 + jitter[i], 5 - jitter[i + 1], jitter[i]);
  for (int i = 0; i < 3; ++i) row(1, 2 + jitter[i], 2, jitter[i + 2]);
  for (int i = 0; i < 9; ++i) row(2, 1 + jitter[i], 1 - jitter[i], jitter[i]);
  row(2, 9, 9, 0);
  const std::vector<int> modes = activity_modes(x, labels, 0.2);
  const std::vector<int> expected = {1, 1, 1, 1, 1, 0, 0, 0,         // class 0, the far group first
                                     0, 0, 0,                        // class 1: 3 rows < 2 x 2
                                     0, 0, 0, 0, 0, 0, 0, 0, 0, 0};  // class 2: 1 < 2
  EXPECT_EQ(modes, expected);
  // A column's scale, and the rows' order within other classes, change nothing.
  FeatureRows scaled = x;
  for (std::size_t r = 0; r < scaled.rows(); ++r) scaled.values[r * 4 + 1] *= 1000;
  EXPECT_EQ(activity_modes(scaled, labels, 0.2), expected);
  // A share past the smaller group (3 of 8 < 0.4 x 8 rounded up) keeps class 0 whole.
  EXPECT_EQ(activity_modes(x, labels, 0.4), std::vector<int>(labels.size(), 0));
  EXPECT_EQ(activity_modes(x, labels, 0.375), expected);
  // Bad input is refused.
  EXPECT_THROW(activity_modes(x, std::vector<int>(3, 0), 0.2), std::invalid_argument);
  EXPECT_THROW(activity_modes(x, labels, 0), std::invalid_argument);
  EXPECT_THROW(activity_modes(x, labels, 0.51), std::invalid_argument);
  FeatureRows bad = x;
  bad.values[5] = std::nan("");
  EXPECT_THROW(activity_modes(bad, labels, 0.2), std::invalid_argument);
}

// pyramid.map_modes on the either-arm toy: the arm, done two ways, gets two targets from the
// maps' own activity, without being told about sides; the maps are the same models, training
// is deterministic and thread-count independent, and the file keeps the targets.
TEST(PyramidModel, MapModesFindTheArmsTwoWaysFromTheMapsAlone) {
  Toy toy = make_toy();
  for (int& l : toy.labels) l = l == 2 ? 1 : 0;
  toy.names = {"an arm", "legs"};
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.map_modes = true;
  TrainingReport report;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
  const auto& targets = m.readout.state().target_class;
  ASSERT_GE(targets.size(), 3u);
  EXPECT_EQ(std::count(targets.begin(), targets.end(), 0), 2);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), plain.motion_map.weights());
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const Prediction pr = m.predict(toy.frames[i]);
    correct += pr.label == toy.labels[i];
  }
  EXPECT_EQ(report.training_correct, correct);
  EXPECT_GE(correct, 16u);
  expect_reproducible_readout(p, toy, training, m);
}

// Switched off, the motion pathway leaves the posture pyramid exactly as it was before it
// existed, and a model file without the motion keys (one written before them) loads as such.
TEST(PyramidModel, WithoutMotionTheReadoutSeesPosturesAlone) {
  const Toy toy = make_toy();
  PipelineParams p = small_pyramid_params();
  p.pyramid.motion = false;
  p.pyramid.choose_levels = false;  // all three levels, as before the choice existed
  p.pyramid.pool_max = false;       // and means alone, as before max pooling
  p.pyramid.pool_time = false;      // the layout of before the time moments
  const Model m = fit_model(p, toy.topology, toy_with_subjects(toy), toy.names);
  EXPECT_EQ(m.motion_map.size(), 0);
  EXPECT_EQ(m.params.pyramid.levels, 3);
  EXPECT_EQ(m.readout.state().features, 7 * m.layer1.size());
  PipelineParams q = small_pyramid_params();
  q.pyramid.choose_levels = false;
  q.pyramid.pool_max = false;
  q.pyramid.pool_time = false;  // the layout of before the time moments
  const Model with = fit_model(q, toy.topology, toy_with_subjects(toy), toy.names);
  EXPECT_EQ(with.layer1.weights(), m.layer1.weights());  // the same posture map either way
  const auto pattern = m.pyramid_pattern(toy.frames[0]);
  EXPECT_EQ(pattern.size(), 7u * m.layer1.size());
  EXPECT_EQ(with.pyramid_pattern(toy.frames[0]).size(),
            7u * (with.layer1.size() + with.motion_map.size()));
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_FALSE(back.params.pyramid.motion);
  EXPECT_EQ(back.predict(toy.frames[0]).scores, m.predict(toy.frames[0]).scores);
}

// The cut of the pyramid is chosen by the read-out's grouped folds: among the cuts 1..levels the
// kept one scores highest (fewest levels on ties). With C fixed nothing is chosen and every
// level is kept; without subjects each sequence is its own fold
// (PyramidModel.WithoutSubjectsEachSequenceIsItsOwnGroup).
TEST(PyramidModel, TheLevelsKeptAreTheGroupedFoldsBest) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  const Model m = fit_model(small_pyramid_params(), toy.topology, training, toy.names);
  const auto& kept = m.readout.c_accuracy();
  const double kept_best = *std::max_element(kept.begin(), kept.end());
  for (int levels = 1; levels <= 3; ++levels) {
    PipelineParams p = small_pyramid_params();
    p.pyramid.choose_levels = false;
    p.pyramid.levels = levels;
    const Model fixed = fit_model(p, toy.topology, training, toy.names);
    EXPECT_EQ(fixed.layer1.weights(), m.layer1.weights());
    const auto& a = fixed.readout.c_accuracy();
    const double best = *std::max_element(a.begin(), a.end());
    if (levels < m.params.pyramid.levels) {
      EXPECT_LT(best, kept_best) << levels;
    }
    if (levels > m.params.pyramid.levels) {
      EXPECT_LE(best, kept_best) << levels;
    }
    if (levels == m.params.pyramid.levels) {
      EXPECT_EQ(best, kept_best);
      EXPECT_EQ(fixed.readout.state().weights, m.readout.state().weights);
    }
  }
  PipelineParams c_fixed = small_pyramid_params();
  c_fixed.readout.c = 1;
  EXPECT_EQ(fit_model(c_fixed, toy.topology, training, toy.names).params.pyramid.levels, 3);
}

// Without the training subjects (one unknown, or every sequence the same subject) the pyramid
// still chooses C, its cut and its paths' weight and calibrates, on folds of single sequences:
// the model of each sequence its own subject, bit for bit, and the report says so. With
// subjects nothing changes, and gg, which does not use them, is the same either way.
TEST(PyramidModel, WithoutSubjectsEachSequenceIsItsOwnGroup) {
  const Toy toy = make_toy();
  PipelineParams p = small_pyramid_params();
  p.pyramid.trajectories = true;
  const auto fit = [&](const PipelineParams& q, const std::vector<LabelledFrames>& training,
                       TrainingReport* report) {
    return serialise_model(fit_model(q, toy.topology, training, toy.names, {}, report));
  };
  std::vector<LabelledFrames> own = toy.training(), one = toy.training(),
                              some = toy_with_subjects(toy);
  for (std::size_t i = 0; i < own.size(); ++i) {
    own[i].subject = static_cast<int>(i);
    one[i].subject = 7;
  }
  some[2].subject = -1;
  TrainingReport r_own, r_none, r_one, r_some, r_subjects;
  const std::string by_sequence = fit(p, own, &r_own);
  EXPECT_FALSE(r_own.folds_by_sequence);
  EXPECT_TRUE(fit(p, toy.training(), &r_none) == by_sequence);  // bytes: no dump on failure
  EXPECT_TRUE(fit(p, one, &r_one) == by_sequence);
  EXPECT_TRUE(fit(p, some, &r_some) == by_sequence);
  for (const TrainingReport* r : {&r_none, &r_one, &r_some}) {
    EXPECT_TRUE(r->folds_by_sequence);
    EXPECT_EQ(r->trajectory_accuracy, r_own.trajectory_accuracy);
    EXPECT_EQ(r->training_correct, r_own.training_correct);
  }
  const Model m = fit_model(p, toy.topology, toy.training(), toy.names);
  EXPECT_EQ(m.readout.c_accuracy().size(), penalty_candidates().size());  // C was chosen
  EXPECT_NE(m.calibration().temperature, 1.0);
  EXPECT_EQ(r_own.trajectory_accuracy.size(), trajectory_weight_candidates().size());
  // With subjects: their folds, not the sequences'.
  EXPECT_FALSE(fit(p, toy_with_subjects(toy), &r_subjects) == by_sequence);
  EXPECT_FALSE(r_subjects.folds_by_sequence);
  // pyramid.sequence_folds: the sequences' folds even with subjects known.
  PipelineParams q = p;
  q.pyramid.sequence_folds = true;
  TrainingReport r_q;
  const std::string asked = fit(q, toy_with_subjects(toy), &r_q);
  EXPECT_TRUE(asked == fit(q, own, nullptr));
  EXPECT_TRUE(r_q.folds_by_sequence);
  EXPECT_EQ(r_q.trajectory_accuracy, r_own.trajectory_accuracy);
  const Model asked_model = deserialise_model(asked, "memory");
  EXPECT_TRUE(asked_model.params.pyramid.sequence_folds);
  EXPECT_EQ(asked_model.readout.state().weights,
            deserialise_model(by_sequence, "memory").readout.state().weights);
  // An ensemble decides once, for every member.
  PipelineParams k = p;
  k.pyramid.ensemble = 3;
  k.pyramid.shared_trajectories = true;
  TrainingReport r_k;
  EXPECT_TRUE(fit(k, toy.training(), &r_k) == fit(k, own, nullptr));
  EXPECT_TRUE(r_k.folds_by_sequence);
  // gg does not use subjects.
  TrainingReport r_gg;
  EXPECT_TRUE(fit(small_params(Architecture::gg), toy.training(), &r_gg) ==
              fit(small_params(Architecture::gg), own, nullptr));
  EXPECT_FALSE(r_gg.folds_by_sequence);
}

// pyramid.choose_hand_map: the grouped folds choose among every cut without the hand map, then
// every cut with it; a model that leaves it out has none, and without folds it is kept.
TEST(PyramidModel, TheHandMapIsKeptWhereTheGroupedFoldsScoreItBest) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model without = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.hand_map = 9;
  const Model with = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.choose_hand_map = true;
  const Model chosen = fit_model(p, toy.topology, training, toy.names);
  const auto best = [](const Model& m) {
    const auto& a = m.readout.c_accuracy();
    return *std::max_element(a.begin(), a.end());
  };
  EXPECT_EQ(chosen.layer1.weights(), with.layer1.weights());
  EXPECT_EQ(best(chosen), std::max(best(without), best(with)));
  const bool kept = best(with) > best(without);  // ties: without
  EXPECT_EQ(chosen.hand_map.size() > 0, kept);
  EXPECT_EQ(chosen.params.pyramid.hand_map, kept ? 9 : 0);
  EXPECT_EQ(chosen.params.pyramid.choose_hand_map, kept);
  const Model& same = kept ? with : without;
  EXPECT_EQ(chosen.params.pyramid.levels, same.params.pyramid.levels);
  EXPECT_EQ(chosen.readout.state().weights, same.readout.state().weights);
  for (const auto& f : toy.frames) EXPECT_EQ(chosen.predict(f).scores, same.predict(f).scores);
  const Model back = deserialise_model(serialise_model(chosen), "memory");
  EXPECT_EQ(back.hand_map.size(), chosen.hand_map.size());
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, chosen.predict(f).scores);
  // No folds to choose on (C fixed): the hand map is kept.
  PipelineParams c_fixed = p;
  c_fixed.readout.c = 1;
  EXPECT_GT(fit_model(c_fixed, toy.topology, training, toy.names).hand_map.size(), 0);
  PipelineParams none = small_pyramid_params();
  none.pyramid.choose_hand_map = true;
  expect_fit_refused(none, toy, training, "choose_hand_map");
}

// A model fitted where a gate (pyramid.hand_map_share, mirror_share) decided, and its file read
// back, score every toy sequence as `same`, the model fitted as the gate decided.
void expect_scores_as(const Model& m, const Model& back, const Model& same, const Toy& toy,
                      double share) {
  for (const auto& f : toy.frames) {
    EXPECT_EQ(m.predict(f).scores, same.predict(f).scores) << share;
    EXPECT_EQ(back.predict(f).scores, m.predict(f).scores) << share;
  }
}

// pyramid.hand_map_share: the hand map only where a share of the training sequences is led by
// each side (either_side_share, label-free); elsewhere the model is the one without, bit for
// bit; an ensemble decides once for every member.
TEST(PyramidModel, TheHandMapIsBuiltOnlyWhereEitherSideLeadsItsShare) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  // The toy's left arm and legs lead with the left (i % 3 != 1), its right arm with the right.
  std::vector<const Frames*> every, right_arm;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    every.push_back(&toy.frames[i]);
    if (i % 3 == 1) right_arm.push_back(&toy.frames[i]);
  }
  EXPECT_NEAR(either_side_share(every, toy.topology, 1.0 / 3.0), 1.0 / 3.0, 1e-12);
  EXPECT_EQ(either_side_share(right_arm, toy.topology, 1.0 / 3.0), 0.0);
  EXPECT_EQ(either_side_share({}, toy.topology, 1.0 / 3.0), 0.0);
  PipelineParams p = small_pyramid_params();
  const Model without = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.hand_map = 9;
  const Model with = fit_model(p, toy.topology, training, toy.names);
  ASSERT_GT(with.hand_map.size(), 0);
  for (const double share : {0.3, 0.34}) {
    PipelineParams q = p;
    q.pyramid.hand_map_share = share;
    TrainingReport report;
    const Model m = fit_model(q, toy.topology, training, toy.names, {}, &report);
    EXPECT_NEAR(report.hand_side_share, 1.0 / 3.0, 1e-12);
    const bool built = share < 1.0 / 3.0;
    const Model& same = built ? with : without;
    EXPECT_EQ(m.hand_map.weights(), same.hand_map.weights()) << share;
    EXPECT_EQ(m.params.pyramid.hand_map, built ? 9 : 0) << share;
    EXPECT_EQ(m.params.pyramid.hand_map_share, share);
    EXPECT_EQ(m.layer1.weights(), same.layer1.weights());
    EXPECT_EQ(m.readout.state().weights, same.readout.state().weights) << share;
    const Model back = deserialise_model(serialise_model(m), "memory");
    EXPECT_EQ(back.params.pyramid.hand_map_share, share);
    EXPECT_EQ(back.params.pyramid.hand_map, m.params.pyramid.hand_map);
    expect_scores_as(m, back, same, toy, share);
  }
  // An ensemble decides once, for every member.
  for (const double share : {0.3, 0.34}) {
    PipelineParams e = p;
    e.pyramid.ensemble = 3;
    e.pyramid.hand_map_share = share;
    const Model m = fit_model(e, toy.topology, training, toy.names);
    ASSERT_EQ(m.members.size(), 2u);
    EXPECT_EQ(m.hand_map.size() > 0, share < 1.0 / 3.0);
    for (const Model& k : m.members) EXPECT_EQ(k.hand_map.size(), m.hand_map.size()) << share;
  }
  // With a share, a fit where the hand map cannot be built builds none and says why, where
  // without one it is refused (PyramidModel.AHandMapSeesEitherArmAlike).
  {
    PipelineParams q = p;
    q.pyramid.hand_map_share = 0.1;
    TrainingReport report;
    const Model m = fit_model(q, toy.topology, training, toy.names, {}, &report);
    EXPECT_GT(m.hand_map.size(), 0);
    EXPECT_EQ(report.hand_map_absent, "");
    const auto not_built = [&](const PipelineParams& r, const Toy& t,
                               const std::vector<LabelledFrames>& set, const std::string& why) {
      TrainingReport rr;
      const Model k = fit_model(r, t.topology, set, t.names, {}, &rr);
      EXPECT_EQ(k.hand_map.size(), 0) << why;
      EXPECT_EQ(k.params.pyramid.hand_map, 0) << why;
      EXPECT_NE(rr.hand_map_absent.find(why), std::string::npos) << rr.hand_map_absent;
    };
    PipelineParams standardised = q;
    standardised.preprocess.standardise = true;
    not_built(standardised, toy, training, "preprocess.frame heading");
    PipelineParams weighed = q;
    weighed.preprocess.joint_weight_power = 1;
    not_built(weighed, toy, training, "joint_weight_power 0");
    PipelineParams viewed = q;
    viewed.pyramid.side_view = true;
    not_built(viewed, toy, training, "pyramid.side_view is on");
    const Toy unpaired = with_unpaired_left_elbow(toy);
    not_built(q, unpaired, toy_with_subjects(unpaired), "arms do not pair");
    PipelineParams high = q;
    high.pyramid.hand_map_share = 0.4;
    not_built(high, toy, training, "one side leads only 33.3 % of the training sequences");
  }
  // Without a hand map the share does nothing; out of [0, 0.5] it is refused.
  PipelineParams none = small_pyramid_params();
  none.pyramid.hand_map_share = 0.2;
  const Model plain = fit_model(none, toy.topology, training, toy.names);
  for (const auto& f : toy.frames) EXPECT_EQ(plain.predict(f).scores, without.predict(f).scores);
  for (const double bad : {-0.1, 0.6, std::nan("")}) {
    PipelineParams r = p;
    r.pyramid.hand_map_share = bad;
    expect_fit_refused(r, toy, training, "hand_map_share must be in [0, 0.5]");
  }
}

// level_weight w scales the read-out's standardised columns of level l by w^l (the model's
// scale holds it), in the posture and the motion pyramid alike; the maps are untouched, and a
// saved model scores the same after loading.
TEST(PyramidModel, FinerLevelsCountLessByTheLevelWeight) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.choose_levels = false;
  p.readout.c = 1;
  p.pyramid.pool_max = false;   // one value per segment and neuron: the layout read below
  p.pyramid.pool_time = false;  // the layout of before the time moments
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.level_weight = 0.5;
  const Model weighted = fit_model(p, toy.topology, training, toy.names);
  EXPECT_EQ(weighted.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(weighted.motion_map.weights(), plain.motion_map.weights());
  const auto n1 = static_cast<std::size_t>(plain.layer1.size());
  const auto n2 = static_cast<std::size_t>(plain.motion_map.size());
  const auto& a = plain.readout.state().scale;
  const auto& b = weighted.readout.state().scale;
  ASSERT_EQ(a.size(), 7 * (n1 + n2));
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    const std::size_t segment = k < 7 * n1 ? k / n1 : (k - 7 * n1) / n2;
    const double w = segment == 0 ? 1 : segment < 3 ? 0.5 : 0.25;
    EXPECT_DOUBLE_EQ(b[k], a[k] * w) << k;
  }
  EXPECT_NE(weighted.readout.state().weights, plain.readout.state().weights);
  const Model back = deserialise_model(serialise_model(weighted), "memory");
  EXPECT_EQ(back.params.pyramid.level_weight, 0.5);
  EXPECT_EQ(back.predict(toy.frames[0]).scores, weighted.predict(toy.frames[0]).scores);
}

// pool_max doubles each segment's values in the read-out (means, then maxima, per map); the maps
// are untouched, and a saved model keeps the setting and scores the same after loading.
TEST(PyramidModel, MaxPoolingAddsEachSegmentsMaximaAndRoundTrips) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.choose_levels = false;
  p.readout.c = 1;
  p.pyramid.pool_max = false;
  p.pyramid.pool_time = false;  // the layout of before the time moments
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.pool_max = true;
  const Model pooled = fit_model(p, toy.topology, training, toy.names);
  EXPECT_EQ(pooled.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(pooled.motion_map.weights(), plain.motion_map.weights());
  EXPECT_EQ(pooled.readout.state().features, 2 * plain.readout.state().features);
  const auto v = pooled.pyramid_pattern(toy.frames[0]);
  ASSERT_EQ(static_cast<long>(v.size()), pooled.readout.state().features);
  const Model back = deserialise_model(serialise_model(pooled), "memory");
  EXPECT_TRUE(back.params.pyramid.pool_max);
  EXPECT_EQ(back.predict(toy.frames[0]).scores, pooled.predict(toy.frames[0]).scores);
  EXPECT_FALSE(deserialise_model(serialise_model(plain), "memory").params.pyramid.pool_max);
  EXPECT_TRUE(PipelineParams{}.pyramid.pool_max);  // the default since pyramid-select-maps
  // On by pyramid-select-order, off again by pyramid-select-order-seeds.
  EXPECT_FALSE(PipelineParams{}.pyramid.pool_time);
}

// The overload that takes the frames over (hgg train's) passes the subjects on as well: the
// read-out chooses on them, and the model is the one the borrowing overload gives.
// pyramid.mirror trains on every sequence and its mirror image: both maps see twice the
// frames, the read-out twice the rows; the training report counts the sequences themselves.
// The toy's class 0 moves the left arm and class 1 the right one, so mirror images of the one
// look like the other: what mirroring does to a model shows on it.
TEST(PyramidModel, MirrorImagesDoubleTheTrainingSet) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  TrainingReport plain_report, mirror_report;
  const Model plain = fit_model(p, toy.topology, training, toy.names, {}, &plain_report);
  p.pyramid.mirror = true;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &mirror_report);
  EXPECT_EQ(mirror_report.training_frames, 2 * plain_report.training_frames);
  EXPECT_EQ(mirror_report.training_sequences, toy.frames.size());
  EXPECT_NE(m.layer1.weights(), plain.layer1.weights());
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) ==
              serialise_model(m));  // deterministic
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.mirror);
  // The mirror images of the arm classes' sequences: the plain model takes most for the other
  // arm's class, the mirroring one has learnt them as what they are.
  const auto& v = m.preprocess_stats.vertical;
  ASSERT_EQ(v.size(), 3u);
  const std::vector<int> partners = mirror_partners(toy.topology);
  int plain_right = 0, plain_swapped = 0, mirror_right = 0, arm_sequences = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    if (toy.labels[i] == 2) continue;
    const Frames mirrored =
        mirror_frames(toy.frames[i], partners, Eigen::Vector3d(v[0], v[1], v[2]));
    const int plain_label = plain.predict(mirrored).label;
    plain_right += plain_label == toy.labels[i];
    plain_swapped += plain_label == 1 - toy.labels[i];
    mirror_right += m.predict(mirrored).label == toy.labels[i];
    ++arm_sequences;
  }
  EXPECT_EQ(arm_sequences, 12);
  EXPECT_GE(plain_swapped, 8) << plain_right;
  EXPECT_GE(mirror_right, 10);
  // Mirroring needs joints that pair by name.
  Topology unnamed = toy.topology;
  for (int j = 0; j < unnamed.joint_count(); ++j) unnamed.joint_names[j] = "j" + std::to_string(j);
  EXPECT_THROW(fit_model(p, unnamed, training, toy.names), std::invalid_argument);
}

TEST(PyramidModel, OwnedFramesKeepTheirSubjects) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  std::vector<OwnedLabelledFrames> owned;
  for (const auto& t : training) owned.push_back({*t.frames, t.label, t.subject});
  const Model borrowed = fit_model(small_pyramid_params(), toy.topology, training, toy.names);
  const Model taken = fit_model(small_pyramid_params(), toy.topology, std::move(owned), toy.names);
  EXPECT_EQ(taken.readout.c_accuracy().size(), penalty_candidates().size());
  EXPECT_TRUE(serialise_model(taken) == serialise_model(borrowed));
}

TEST(PyramidModel, BadParametersAreRejectedByName) {
  const Toy toy = make_toy();
  auto rejects = [&](const std::string& set, const std::string& field) {
    PipelineParams p = apply_override(small_pyramid_params(), set);
    try {
      (void)fit_model(p, toy.topology, toy.training(), toy.names);
      ADD_FAILURE() << set << " was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  rejects("pyramid.levels=0", "levels");
  rejects("pyramid.temperature=-1", "temperature");
  rejects("readout.folds=1", "folds");
  rejects("readout.c=-2", "c must");
  rejects("pyramid_map.max_neurons=2", "max_neurons");
  rejects("motion_map.epochs=0", "epochs");
  rejects("pyramid.motion_lag=0", "motion_lag");
  rejects("pyramid.motion_temperature=0", "motion_temperature");
  rejects("pyramid.level_weight=0", "level_weight");
  rejects("pyramid.level_weight=1.5", "level_weight");
  rejects("pyramid.side_mode_share=1", "side_mode_share");
  rejects("pyramid.side_mode_share=-0.1", "side_mode_share");
  rejects("pyramid.map_mode_share=0", "map_mode_share");
  rejects("pyramid.map_mode_share=0.6", "map_mode_share");
  {
    PipelineParams both = small_pyramid_params();
    both.pyramid.side_modes = both.pyramid.map_modes = true;
    EXPECT_THROW(validate(both.pyramid), std::invalid_argument);
  }
  EXPECT_THROW(apply_override(small_pyramid_params(), "pyramid.depth=2"), std::invalid_argument);
  // The paper's sections are not a pyramid model's: its parameters do not list them.
  const auto j = to_json(small_pyramid_params());
  EXPECT_TRUE(j.contains("pyramid_map"));
  EXPECT_FALSE(j.contains("layer1_gg"));
  EXPECT_FALSE(to_json(small_params(Architecture::gg)).contains("pyramid"));
}

TEST(PyramidModel, AModelFileWhoseReadoutDoesNotFitIsRejected) {
  const Toy toy = make_toy();
  Model m = fit_model(small_pyramid_params(), toy.topology, toy_with_subjects(toy), toy.names);
  const int kept = m.params.pyramid.levels;
  m.params.pyramid.levels = kept == 2 ? 3 : 2;  // the read-out was fitted on another cut
  EXPECT_THROW(deserialise_model(serialise_model(m), "memory"), DataError);
  m.params.pyramid.levels = kept;
  EXPECT_NO_THROW(deserialise_model(serialise_model(m), "memory"));
  m.motion_map = NeuronGrid(2, 2, m.layer1.dim());  // nor on this motion map's
  EXPECT_THROW(deserialise_model(serialise_model(m), "memory"), DataError);
  m.motion_map = NeuronGrid(2, 2, m.layer1.dim() + 1);
  EXPECT_THROW(deserialise_model(serialise_model(m), "memory"), DataError);
}

// Loading `bytes` as "m.hgg" fails with a DataError that names the file and says `needle`.
void rejects(const std::string& bytes, const std::string& needle) {
  try {
    deserialise_model(bytes, "m.hgg");
    ADD_FAILURE() << "accepted; expected " << needle;
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("m.hgg"), std::string::npos) << e.what();
  }
}

TEST(ModelFile, CorruptedTruncatedAndWrongVersionAreRejected) {
  const Toy toy = make_toy();
  const std::string bytes = serialise_model(
      fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names));
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  rejects(flipped, "checksum");
  rejects(bytes.substr(0, bytes.size() - 100), "truncated");
  rejects(bytes.substr(0, 12), "truncated");
  std::string version = bytes;
  version[8] = 7;
  rejects(version, "version 7");
  rejects("PK\x03\x04 not a model", "bad magic");
  rejects(bytes + "x", "trailing");
  EXPECT_NO_THROW(deserialise_model(bytes, "m.hgg"));
}

// A file whose checksum is valid but whose contents are not a sound model: the payload is
// re-encoded with a fresh checksum (FNV-1a 64 over the CBOR payload, as the writer does).
std::string with_payload(const std::string& file, const std::vector<std::uint8_t>& cbor) {
  std::string out = file.substr(0, 16);
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((cbor.size() >> (8 * i)) & 0xff));
  out.append(cbor.begin(), cbor.end());
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::uint8_t b : cbor) h = (h ^ b) * 0x100000001b3ull;
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((h >> (8 * i)) & 0xff));
  return out;
}
std::string with_payload(const std::string& file, const nlohmann::json& doc) {
  std::vector<std::uint8_t> cbor;
  nlohmann::json::to_cbor(doc, cbor);
  return with_payload(file, cbor);
}
nlohmann::json payload(const std::string& file) {
  return nlohmann::json::from_cbor(file.begin() + 24, file.end() - 8);
}

// Statistics a parameter asks for must be in the file, and only then: `bytes` with
// doc[section][key] taken out is refused naming `missing`, and with the parameter
// params[group][param] set to 0 (off) naming `unasked`.
void expect_stored_only_when_asked(const std::string& bytes, const std::string& section,
                                   const std::string& key, const std::string& group,
                                   const std::string& param, const std::string& missing,
                                   const std::string& unasked) {
  nlohmann::json doc = payload(bytes);
  doc[section].erase(key);
  rejects(with_payload(bytes, doc), missing);
  doc = payload(bytes);
  doc["params"][group][param] = 0;
  rejects(with_payload(bytes, doc), unasked);
}

// A pyramid file written before the setting `flag` (the key `key`) existed has no such key:
// with the setting off the model loads so and predicts as it did; with the key removed from a
// model that has it on, the read-out no longer fits and the file is refused.
void check_files_written_before(PipelineParams p, bool PyramidParams::*flag, const char* key) {
  const Toy toy = make_toy();
  p.pyramid.*flag = false;
  const Model plain = fit_model(p, toy.topology, toy_with_subjects(toy), toy.names);
  const std::string bytes = serialise_model(plain);
  nlohmann::json doc = payload(bytes);
  ASSERT_TRUE(doc["params"]["pyramid"].contains(key));
  doc["params"]["pyramid"].erase(key);
  const Model old = deserialise_model(with_payload(bytes, doc), "old.hgg");
  EXPECT_FALSE(old.params.pyramid.*flag) << key;
  EXPECT_EQ(old.predict(toy.frames[0]).scores, plain.predict(toy.frames[0]).scores) << key;
  p.pyramid.*flag = true;
  const std::string on =
      serialise_model(fit_model(p, toy.topology, toy_with_subjects(toy), toy.names));
  nlohmann::json odoc = payload(on);
  odoc["params"]["pyramid"].erase(key);
  EXPECT_THROW(deserialise_model(with_payload(on, odoc), "old.hgg"), DataError) << key;
}

// Files written before max pooling pooled means alone (the default is on now).
TEST(PyramidModel, FilesWrittenBeforeMaxPoolingLoadWithoutIt) {
  PipelineParams p = small_pyramid_params();
  p.pyramid.pool_time = false;  // the layout of before the time moments
  check_files_written_before(p, &PyramidParams::pool_max, "pool_max");
}

// pool_time adds one column per neuron and segment to the read-out's input, and round-trips.
TEST(PyramidModel, TheTimeMomentsWidenTheReadoutAndRoundTrip) {
  const Toy toy = make_toy();
  PipelineParams p = small_pyramid_params();
  p.pyramid.pool_time = true;
  const Model m = fit_model(p, toy.topology, toy_with_subjects(toy), toy.names);
  EXPECT_EQ(m.readout.state().features,
            pyramid_segments(m.params.pyramid) * 3 * (m.layer1.size() + m.motion_map.size()));
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.pool_time);
  EXPECT_EQ(back.predict(toy.frames[0]).scores, m.predict(toy.frames[0]).scores);
  check_files_written_before(small_pyramid_params(), &PyramidParams::pool_time, "pool_time");
}

// ---- The trajectory layer (pyramid.trajectories) ----------------------------------------

// DTW by its recurrence, for the kernel to be checked against: D(i, j) = c(i, j) + min of the
// three predecessors, matching first to first and last to last, divided by n + m.
double reference_dtw(const std::vector<int>& a, const std::vector<int>& b,
                     const std::vector<float>& table, int neurons) {
  const std::size_t n = a.size(), m = b.size();
  std::vector<double> d(n * m, 0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < m; ++j) {
      const double c = table[static_cast<std::size_t>(a[i] * neurons + b[j])];
      double best = 0;
      if (i > 0 && j > 0)
        best = std::min({d[(i - 1) * m + j], d[(i - 1) * m + j - 1], d[i * m + j - 1]});
      else if (i > 0)
        best = d[(i - 1) * m];
      else if (j > 0)
        best = d[j - 1];
      d[i * m + j] = best + c;
    }
  return d.back() / static_cast<double>(n + m);
}

TEST(Trajectories, DtwIsTheRecurrenceAndAbandonsOnlyWhatCannotWin) {
  NeuronGrid map(3, 4, 5);
  Random rng(9);
  std::vector<float> w(12 * 5);
  for (float& v : w) v = static_cast<float>(rng.uniform());
  map.set_weights(w);
  const TrajectoryTables t = trajectory_tables(map, NeuronGrid());
  ASSERT_EQ(t.posture_neurons, 12);
  EXPECT_EQ(t.motion_neurons, 0);
  for (int a = 0; a < 12; ++a) {
    EXPECT_EQ(t.posture[static_cast<std::size_t>(a * 12 + a)], 0.0f);
    EXPECT_NEAR(t.posture[static_cast<std::size_t>(a * 12 + 11 - a)],
                std::sqrt(squared_distance(&w[static_cast<std::size_t>(a) * 5],
                                           &w[static_cast<std::size_t>(11 - a) * 5], 5)),
                1e-6);
  }
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<int> a(1 + rng.below(12)), b(1 + rng.below(12));
    for (int& v : a) v = static_cast<int>(rng.below(12));
    for (int& v : b) v = static_cast<int>(rng.below(12));
    const TrajectoryView va{a.data(), nullptr, a.size()}, vb{b.data(), nullptr, b.size()};
    const double d = trajectory_dtw(va, vb, t);
    EXPECT_NEAR(d, reference_dtw(a, b, t.posture, 12), 1e-5) << trial;
    EXPECT_NEAR(trajectory_dtw(vb, va, t), d, 1e-5) << trial;  // symmetric
    EXPECT_EQ(trajectory_dtw(va, va, t), 0.0);
    // A threshold at or above the distance changes nothing; one below it may abandon.
    EXPECT_EQ(trajectory_dtw(va, vb, t, d * 1.001 + 1e-9), d) << trial;
    const double cut = trajectory_dtw(va, vb, t, d * 0.5);
    EXPECT_TRUE(std::isinf(cut) || cut == d) << trial;
  }
  const std::vector<int> one{3};
  EXPECT_THROW(trajectory_dtw({one.data(), nullptr, 0}, {one.data(), nullptr, 1}, t),
               std::invalid_argument);

  // A sequence's own frames as the query: each frame's distance to every neuron, so that a
  // frame lying on a neuron costs what that neuron's path frame does, and any frame costs
  // exactly its distance to the stored path's neurons.
  std::vector<float> x;
  for (const int k : {2, 7, 7, 11}) x.insert(x.end(), w.begin() + k * 5, w.begin() + k * 5 + 5);
  const TrajectoryQuery on_neurons = query_from_frames(map, x.data(), NeuronGrid(), nullptr, 4);
  const std::vector<int> path{2, 7, 7, 11}, other{5, 0, 9};
  EXPECT_EQ(on_neurons.frames, 4u);
  EXPECT_TRUE(on_neurons.motion.empty());
  for (std::size_t i = 0; i < on_neurons.posture.size(); ++i)
    EXPECT_NEAR(on_neurons.posture[i], query_from_path({path.data(), nullptr, 4}, t).posture[i],
                1e-6);
  EXPECT_NEAR(trajectory_dtw(on_neurons, {other.data(), nullptr, 3}),
              reference_dtw(path, other, t.posture, 12), 1e-5);
  for (float& v : x) v += 0.05f;  // off the neurons: the exact distances, not the winners'
  const TrajectoryQuery off = query_from_frames(map, x.data(), NeuronGrid(), nullptr, 4);
  EXPECT_NEAR(off.posture[1 * 12 + 4], std::sqrt(squared_distance(&x[5], &w[4 * 5], 5)), 1e-6);
  EXPECT_THROW(query_from_frames(map, x.data(), NeuronGrid(), nullptr, 0), std::invalid_argument);
}

// Two actions made of the same two postures in opposite orders: a pyramid of one level pooled
// over postures alone cannot tell them apart, their paths can.
Toy make_order_toy() {
  Toy toy;
  toy.names = {"arm then leg", "leg then arm"};
  for (int i = 0; i < 24; ++i) {
    const int c = i % 2;
    Frames f = test::msr_pose_sequence(24, 80 + i, 0.005);
    for (int t = 0; t < 24; ++t) {
      const bool arm = (t < 12) == (c == 0);
      for (int j : arm ? std::vector<int>{7, 9, 11} : std::vector<int>{13, 15, 17})
        f(t, 3 * j + 1) += 0.3;
    }
    toy.frames.push_back(f);
    toy.labels.push_back(c);
  }
  return toy;
}
PipelineParams order_toy_params() {
  PipelineParams p = small_pyramid_params();
  p.pyramid.motion = false;
  p.pyramid.levels = 1;
  p.pyramid.trajectories = true;
  return p;
}

// pyramid.trajectory_joint_weights: the paths' frame costs weigh each joint as the preprocessing's
// joint weights would, measured on the frames the maps trained on; the maps are the unweighed
// model's, bit for bit; the weights are in the file; settings that cannot hold are refused.
TEST(Trajectories, JointWeightsWeighTheTablesAloneAndRoundTrip) {
  const Toy toy = make_order_toy();
  const auto training = toy_with_subjects(toy, 4);
  PipelineParams p = order_toy_params();  // without a motion map: its paths are kept
  const Model plain = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.trajectory_joint_weights = 1;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  ASSERT_FALSE(m.trajectories.empty());
  EXPECT_TRUE(plain.trajectories.joint_weights.empty());
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  // The weights: those of the preprocessed training frames (the maps' input, held as floats).
  Preprocessor pre(toy.topology, p.preprocess);
  std::vector<const Frames*> raw;
  for (const auto& t : training) raw.push_back(t.frames);
  pre.fit(raw);
  std::vector<Frames> features;
  for (const auto& t : training) features.push_back(pre.transform(*t.frames).features);
  std::vector<const Frames*> views;
  for (const Frames& f : features) views.push_back(&f);
  const std::vector<double> w = variance_joint_weights(views, toy.topology, 1);
  ASSERT_EQ(m.trajectories.joint_weights.size(), w.size());
  for (std::size_t j = 0; j < w.size(); ++j)
    EXPECT_NEAR(m.trajectories.joint_weights[j], w[j], 1e-5 * (1 + w[j])) << j;
  const int dim = m.layer1.dim();
  const TrajectoryTables weighed = trajectory_tables(
      m.layer1, m.motion_map, 1, joint_feature_scale(m.trajectories.joint_weights, dim));
  EXPECT_EQ(m.trajectories.tables.posture, weighed.posture);
  EXPECT_EQ(m.trajectories.tables.motion, weighed.motion);
  EXPECT_NE(m.trajectories.tables.posture, trajectory_tables(m.layer1, m.motion_map).posture);
  EXPECT_THROW(joint_feature_scale(w, dim + 1), std::invalid_argument);
  // A motion map's table takes the same factors (twice over for pyramid.motion_posture's
  // input of twice the features): its distances are a map of scaled weights' plain distances.
  for (const bool doubled : {false, true}) {
    const int mdim = doubled ? 2 * dim : dim;
    NeuronGrid motion(2, 3, mdim);
    std::vector<float> mw;
    for (int i = 0; i < 6 * mdim; ++i) mw.push_back(static_cast<float>(std::sin(0.7 * i + 1)));
    motion.set_weights(mw);
    const std::vector<float> scale = joint_feature_scale(w, dim);
    NeuronGrid scaled = motion;
    std::vector<float> sw = motion.weights();
    for (std::size_t i = 0; i < sw.size(); ++i) sw[i] *= scale[i % scale.size()];
    scaled.set_weights(sw);
    const auto a = trajectory_tables(m.layer1, motion, 1, scale).motion;
    const auto b = trajectory_tables(m.layer1, scaled, 1).motion;
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-5f * (1 + b[i])) << i;
  }
  // The file keeps the weights and rebuilds the same tables.
  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.trajectories.joint_weights, m.trajectories.joint_weights);
  EXPECT_EQ(back.trajectories.tables.posture, m.trajectories.tables.posture);
  for (const Frames& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  expect_stored_only_when_asked(bytes, "trajectories", "joint_weights", "pyramid",
                                "trajectory_joint_weights", "joint_weights",
                                "without pyramid.trajectory_joint_weights");
  // Refused: out of [0, 4], with the query's own frames, on features that are not positions.
  for (const double bad : {-1.0, 5.0}) {
    PipelineParams q = p;
    q.pyramid.trajectory_joint_weights = bad;
    expect_fit_refused(q, toy, training, "trajectory_joint_weights must be in [0, 4]");
  }
  PipelineParams frames = p;
  frames.pyramid.trajectory_frames = true;
  frames.pyramid.shared_trajectories = false;
  expect_fit_refused(frames, toy, training, "needs trajectory_frames off");
  PipelineParams moving = p;
  moving.preprocess.dynamics_order = 1;
  expect_fit_refused(moving, toy, training, "needs features that are joint positions");
}

TEST(Trajectories, WeighedOnTheGroupedFoldsKeptWhereTheyHelpAndRoundTrip) {
  const Toy toy = make_order_toy();  // six subjects of four
  TrainingReport report;
  const Model m = fit_model(order_toy_params(), toy.topology, toy_with_subjects(toy, 4), toy.names,
                            {}, &report);
  ASSERT_EQ(report.trajectory_accuracy.size(), trajectory_weight_candidates().size());
  // The read-out alone is near chance on its held-out folds; the paths are not.
  EXPECT_LE(report.trajectory_accuracy.front(), 0.75);
  EXPECT_GE(*std::max_element(report.trajectory_accuracy.begin(), report.trajectory_accuracy.end()),
            0.95);
  EXPECT_GT(report.trajectory_weight, 0);
  ASSERT_FALSE(m.trajectories.empty());
  EXPECT_EQ(m.trajectories.weight, report.trajectory_weight);
  EXPECT_EQ(m.trajectories.sequences(), toy.frames.size());
  EXPECT_GT(m.trajectories.scale, 0);
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const Prediction p = m.predict(toy.frames[i]);
    correct += p.label == toy.labels[i];
    EXPECT_NEAR(std::accumulate(p.probabilities.begin(), p.probabilities.end(), 0.0), 1.0, 1e-9);
  }
  EXPECT_EQ(correct, toy.frames.size());
  EXPECT_EQ(report.training_correct, correct);
  // Prediction uses the fused scores' calibration; the read-out's own stays for the stream.
  EXPECT_EQ(m.calibration().temperature, m.trajectories.calibration.temperature);
  EXPECT_EQ(m.readout_calibration().temperature, m.readout.state().temperature);

  // The file keeps the paths; the same bytes again, the same predictions.
  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_TRUE(serialise_model(back) == bytes);
  EXPECT_EQ(back.trajectories.posture, m.trajectories.posture);
  EXPECT_EQ(back.predict(toy.frames[3]).scores, m.predict(toy.frames[3]).scores);
  // Unsound paths are refused, each naming what is wrong.
  nlohmann::json doc = payload(bytes);
  nlohmann::json bad = doc;
  bad["params"]["pyramid"]["trajectories"] = false;
  rejects(with_payload(bytes, bad), "pyramid.trajectories is off");
  bad = doc;
  bad["trajectories"]["classes"][0] = 7;
  rejects(with_payload(bytes, bad), "class is not the read-out's");
  bad = doc;
  bad["trajectories"]["lengths"][0] = 0;
  rejects(with_payload(bytes, bad), "a path of no frames");
  bad = doc;
  bad["trajectories"]["weight"] = -1.0;
  rejects(with_payload(bytes, bad), "positive and finite");
  bad = doc;
  auto winners = bad["trajectories"]["posture"].get_binary();
  const int off_the_map = m.layer1.size();
  std::memcpy(winners.data(), &off_the_map, sizeof off_the_map);
  bad["trajectories"]["posture"] = nlohmann::json::binary(winners);
  rejects(with_payload(bytes, bad), "off the map");

  // Aligning the sequences' own frames instead of their paths: chosen and kept the same way.
  PipelineParams frames = order_toy_params();
  frames.pyramid.trajectory_frames = true;
  TrainingReport frames_report;
  const Model by_frames =
      fit_model(frames, toy.topology, toy_with_subjects(toy, 4), toy.names, {}, &frames_report);
  EXPECT_GT(frames_report.trajectory_weight, 0);
  EXPECT_EQ(frames_report.training_correct, toy.frames.size());
  const Model frames_back = deserialise_model(serialise_model(by_frames), "memory");
  EXPECT_TRUE(frames_back.params.pyramid.trajectory_frames);
  EXPECT_EQ(frames_back.predict(toy.frames[5]).scores, by_frames.predict(toy.frames[5]).scores);
  EXPECT_NE(by_frames.predict(toy.frames[5]).scores, m.predict(toy.frames[5]).scores);

  // Where the read-out alone is as good (the toy actions differ in what moves), the folds
  // weigh the paths 0 and the model keeps none: it is the model without them, bit for bit.
  const Toy easy = make_toy();
  PipelineParams p = small_pyramid_params();
  p.pyramid.trajectories = true;
  TrainingReport easy_report;
  const Model kept_none =
      fit_model(p, easy.topology, toy_with_subjects(easy), easy.names, {}, &easy_report);
  EXPECT_EQ(easy_report.trajectory_weight, 0);
  EXPECT_TRUE(kept_none.trajectories.empty());
  p.pyramid.trajectories = false;
  const Model without = fit_model(p, easy.topology, toy_with_subjects(easy), easy.names);
  EXPECT_EQ(kept_none.predict(easy.frames[0]).scores, without.predict(easy.frames[0]).scores);
  // With C fixed there are no folds to weigh them on: nothing is kept.
  PipelineParams c_fixed = order_toy_params();
  c_fixed.readout.c = 1;
  TrainingReport no_folds;
  const Model plain =
      fit_model(c_fixed, toy.topology, toy_with_subjects(toy, 4), toy.names, {}, &no_folds);
  EXPECT_TRUE(plain.trajectories.empty());
  EXPECT_TRUE(no_folds.trajectory_accuracy.empty());
  // Without subjects they are weighed on folds of single sequences.
  TrainingReport by_sequence;
  const Model weighed =
      fit_model(order_toy_params(), toy.topology, toy.training(), toy.names, {}, &by_sequence);
  EXPECT_TRUE(by_sequence.folds_by_sequence);
  EXPECT_EQ(by_sequence.trajectory_accuracy.size(), trajectory_weight_candidates().size());
  EXPECT_GT(by_sequence.trajectory_weight, 0);
  EXPECT_FALSE(weighed.trajectories.empty());
}

// pyramid.mirror_share: the mirror images (pyramid.mirror, pyramid.trajectory_mirror) only where
// a share of the training sequences is led by each side, as the hand map's gate; elsewhere the
// model is the one without them, bit for bit; an ensemble decides once for every member.
TEST(PyramidModel, MirrorImagesAreUsedOnlyWhereEitherSideLeadsItsShare) {
  const Toy toy = make_toy();  // either side leads a third of its sequences
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model without = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.mirror = true;
  const Model with = fit_model(p, toy.topology, training, toy.names);
  ASSERT_NE(with.layer1.weights(), without.layer1.weights());
  for (const double share : {0.3, 0.34}) {
    PipelineParams q = p;
    q.pyramid.mirror_share = share;
    TrainingReport report;
    const Model m = fit_model(q, toy.topology, training, toy.names, {}, &report);
    EXPECT_NEAR(report.mirror_side_share, 1.0 / 3.0, 1e-12);
    const bool used = share < 1.0 / 3.0;
    EXPECT_EQ(report.mirror_off, !used);
    const Model& same = used ? with : without;
    EXPECT_EQ(m.layer1.weights(), same.layer1.weights()) << share;
    EXPECT_EQ(m.motion_map.weights(), same.motion_map.weights()) << share;
    EXPECT_EQ(m.readout.state().weights, same.readout.state().weights) << share;
    EXPECT_EQ(m.params.pyramid.mirror, used);
    EXPECT_EQ(m.params.pyramid.mirror_share, share);
    const Model back = deserialise_model(serialise_model(m), "memory");
    EXPECT_EQ(back.params.pyramid.mirror_share, share);
    EXPECT_EQ(back.params.pyramid.mirror, used);
    expect_scores_as(m, back, same, toy, share);
  }
  // An ensemble decides once, for every member.
  for (const double share : {0.3, 0.34}) {
    PipelineParams e = p;
    e.pyramid.ensemble = 3;
    e.pyramid.mirror_share = share;
    const Model m = fit_model(e, toy.topology, training, toy.names);
    ASSERT_EQ(m.members.size(), 2u);
    EXPECT_EQ(m.params.pyramid.mirror, share < 1.0 / 3.0);
    for (const Model& k : m.members) EXPECT_EQ(k.params.pyramid.mirror, share < 1.0 / 3.0);
  }
  // The trajectory layer's mirror images the same way: under the share, the paths are the
  // sequences' own alone.
  {
    const Toy order = make_order_toy();
    const auto sequences = toy_with_subjects(order, 4);
    std::vector<const Frames*> every;
    for (const auto& f : order.frames) every.push_back(&f);
    const double share = either_side_share(every, order.topology, 1.0 / 3.0);
    ASSERT_LT(share, 0.5);
    PipelineParams t = order_toy_params();
    const Model plain = fit_model(t, order.topology, sequences, order.names);
    t.pyramid.trajectory_mirror = true;
    t.pyramid.mirror_share = 0.5;
    TrainingReport report;
    const Model m = fit_model(t, order.topology, sequences, order.names, {}, &report);
    EXPECT_TRUE(report.mirror_off);
    EXPECT_FALSE(m.params.pyramid.trajectory_mirror);
    EXPECT_EQ(m.trajectories.sequences(), plain.trajectories.sequences());
    EXPECT_EQ(m.trajectories.posture, plain.trajectories.posture);
    EXPECT_EQ(m.predict(order.frames[3]).scores, plain.predict(order.frames[3]).scores);
  }
  // Without mirror images asked for the share does nothing and is not measured; out of
  // [0, 0.5] it is refused.
  PipelineParams none = small_pyramid_params();
  none.pyramid.mirror_share = 0.2;
  TrainingReport none_report;
  const Model plain = fit_model(none, toy.topology, training, toy.names, {}, &none_report);
  EXPECT_EQ(none_report.mirror_side_share, -1);
  for (const auto& f : toy.frames) EXPECT_EQ(plain.predict(f).scores, without.predict(f).scores);
  for (const double bad : {-0.1, 0.6, std::nan("")}) {
    PipelineParams r = p;
    r.pyramid.mirror_share = bad;
    expect_fit_refused(r, toy, training, "mirror_share must be in [0, 0.5]");
  }
}

// pyramid.trajectory_mirror: the layer also holds every training sequence's mirror image's path,
// of its class, after the sequences' own; the maps and the read-out are the models without it,
// and each mirror image's path is the one a prediction computes for the mirrored sequence.
TEST(Trajectories, MirrorImagesPathsJoinTheLayerAndNothingElse) {
  const Toy toy = make_order_toy();
  const auto training = toy_with_subjects(toy, 4);
  PipelineParams p = order_toy_params();
  TrainingReport plain_report, report;
  const Model plain = fit_model(p, toy.topology, training, toy.names, {}, &plain_report);
  p.pyramid.trajectory_mirror = true;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
  ASSERT_FALSE(plain.trajectories.empty());
  ASSERT_FALSE(m.trajectories.empty());
  EXPECT_GT(report.trajectory_weight, 0);
  const std::size_t n = toy.frames.size();
  ASSERT_EQ(m.trajectories.sequences(), 2 * n);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.readout.state().weights, plain.readout.state().weights);
  EXPECT_EQ(report.training_frames, plain_report.training_frames);  // the maps' frames
  for (std::size_t i = 0; i < n; ++i) {
    const TrajectoryView own = m.trajectories.view(i), was = plain.trajectories.view(i);
    ASSERT_EQ(own.frames, was.frames);
    EXPECT_TRUE(std::equal(own.posture, own.posture + own.frames, was.posture)) << i;
    EXPECT_EQ(m.trajectories.classes[n + i], m.trajectories.classes[i]) << i;
  }
  const auto& v = m.preprocess_stats.vertical;
  ASSERT_EQ(v.size(), 3u);
  const std::vector<int> partners = mirror_partners(toy.topology);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Frames mirrored =
        mirror_frames(toy.frames[i], partners, Eigen::Vector3d(v[0], v[1], v[2]));
    const TrajectoryQuery q = m.trajectory_query(mirrored);
    const TrajectoryQuery twin = query_from_path(m.trajectories.view(n + i), m.trajectories.tables);
    ASSERT_EQ(q.frames, twin.frames) << i;
    EXPECT_EQ(q.posture, twin.posture) << i;
    const TrajectoryView a = m.trajectories.view(i), b = m.trajectories.view(n + i);
    differ += !std::equal(a.posture, a.posture + a.frames, b.posture);
  }
  EXPECT_GE(differ, n / 2);  // the arm moved is the other one
  EXPECT_THROW((void)without_trajectories(m).trajectory_query(toy.frames[0]),
               std::invalid_argument);
  // Deterministic and thread-count independent; the file keeps the mirror images' paths.
  const std::string bytes = serialise_model(m);
  PipelineParams t = p;
  t.readout.threads = 3;
  t.pyramid_map.threads = 3;
  const Model threaded = fit_model(t, toy.topology, training, toy.names);
  EXPECT_EQ(threaded.trajectories.posture, m.trajectories.posture);
  EXPECT_EQ(threaded.trajectories.weight, m.trajectories.weight);
  EXPECT_EQ(threaded.predict(toy.frames[9]).scores, m.predict(toy.frames[9]).scores);
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) == bytes);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_TRUE(back.params.pyramid.trajectory_mirror);
  EXPECT_EQ(back.trajectories.sequences(), 2 * n);
  EXPECT_EQ(back.predict(toy.frames[4]).scores, m.predict(toy.frames[4]).scores);
  // With an ensemble's shared layer: the first member's mirror images, the same way.
  PipelineParams e = p;
  e.pyramid.ensemble = 2;
  e.pyramid.shared_trajectories = true;
  const Model shared = fit_model(e, toy.topology, training, toy.names);
  if (!shared.trajectories.empty()) EXPECT_EQ(shared.trajectories.sequences(), 2 * n);
  EXPECT_TRUE(shared.members[0].trajectories.empty());
  // Not with pyramid.mirror, whose paths already hold the mirror images.
  PipelineParams both = p;
  both.pyramid.mirror = true;
  try {
    (void)fit_model(both, toy.topology, training, toy.names);
    ADD_FAILURE() << "mirror with trajectory_mirror was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("trajectory_mirror needs mirror off"),
              std::string::npos)
        << error.what();
  }
  // The weight's choice needs a fold for every stored path.
  TrajectoryMemory memory = m.trajectories;
  const std::vector<double> held(n * 2, 0.0);
  std::vector<int> labels(n), folds(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    labels[i] = memory.classes[i], folds[i] = static_cast<int>(i % 4);
  EXPECT_THROW(
      choose_trajectory_weight(
          memory, [&](std::size_t r) { return query_from_path(memory.view(r), memory.tables); },
          held, {}, labels, folds),
      std::invalid_argument);
}

// pyramid.crop_fraction: the read-out also trains on each sequence with its first and with its
// last frames cut; the maps and the trajectory layer's paths are the training sequences' alone,
// and the layer is weighed on the sequences' held-out rows, not the crops'.
TEST(Trajectories, CroppedSequencesJoinTheReadoutAndNothingElse) {
  const Toy toy = make_order_toy();  // 24 sequences of 24 frames
  const auto training = toy_with_subjects(toy, 4);
  const std::size_t n = toy.frames.size();
  for (const int members : {1, 2}) {
    PipelineParams p = order_toy_params();
    p.pyramid.ensemble = members;
    p.pyramid.shared_trajectories = members > 1;
    TrainingReport plain_report, report;
    const Model plain = fit_model(p, toy.topology, training, toy.names, {}, &plain_report);
    p.pyramid.crop_fraction = 0.25;  // six frames of 24, from the start or from the end
    const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
    EXPECT_EQ(m.layer1.weights(), plain.layer1.weights()) << members;
    EXPECT_EQ(report.training_frames, plain_report.training_frames) << members;
    // Three read-out rows a sequence (each member's), the trajectory layer's paths one.
    const std::size_t classes = m.readout.state().classes.size();
    EXPECT_EQ(m.readout.held_out_scores().size(), 3 * n * classes) << members;
    EXPECT_EQ(plain.readout.held_out_scores().size(), n * classes) << members;
    if (members > 1) {
      EXPECT_EQ(m.members[0].readout.held_out_scores().size(), 3 * n * classes) << members;
    }
    EXPECT_NE(m.readout.state().weights, plain.readout.state().weights) << members;
    EXPECT_GT(report.trajectory_weight, 0) << members;
    ASSERT_FALSE(m.trajectories.empty()) << members;
    ASSERT_EQ(m.trajectories.sequences(), n) << members;
    EXPECT_EQ(m.trajectories.posture, plain.trajectories.posture) << members;
    EXPECT_EQ(m.trajectories.classes, plain.trajectories.classes) << members;
    EXPECT_EQ(report.training_sequences, n) << members;
    // Prediction reads the pyramid it always did.
    EXPECT_EQ(m.pyramid_pattern(toy.frames[3]), plain.pyramid_pattern(toy.frames[3])) << members;
    expect_reproducible_readout(p, toy, training, m);
    EXPECT_EQ(deserialise_model(serialise_model(m), "memory").params.pyramid.crop_fraction, 0.25);
  }
  // Files written before it load without crops; a fraction out of range, or crops with a side
  // view (the crops have none), are refused by name.
  const Model plain = fit_model(order_toy_params(), toy.topology, training, toy.names);
  EXPECT_EQ(deserialise_model(serialise_model(plain), "memory").params.pyramid.crop_fraction, 0);
  for (const double bad : {-0.1, 0.5, std::nan("")}) {
    PipelineParams q = order_toy_params();
    q.pyramid.crop_fraction = bad;
    expect_fit_refused(q, toy, training, "crop_fraction must be in [0, 0.45]");
  }
  PipelineParams cropped = order_toy_params();
  cropped.pyramid.crop_fraction = 0.1;
  expect_refused_with_side_views(cropped, "crop_fraction", toy, training);
}

// pyramid.trajectory_by_subject: while the weight is chosen each held-out row meets the paths of
// every other subject, not only those of the read-out's other folds; the maps, the read-out and
// its held-out scores are the same, and with one subject a fold nothing changes at all.
TEST(Trajectories, WeighedLeavingOneSubjectOutWhenAsked) {
  const Toy toy = make_order_toy();
  const auto training = toy_with_subjects(toy, 2);  // twelve subjects in five folds
  std::vector<int> subjects;
  for (const auto& t : training) subjects.push_back(t.subject);
  PipelineParams p = order_toy_params();
  PipelineParams by = p;
  by.pyramid.trajectory_by_subject = true;
  TrainingReport fold_report, subject_report;
  const Model folded = fit_model(p, toy.topology, training, toy.names, {}, &fold_report);
  const Model m = fit_model(by, toy.topology, training, toy.names, {}, &subject_report);
  ASSERT_FALSE(folded.trajectories.empty());
  ASSERT_FALSE(m.trajectories.empty());
  EXPECT_EQ(m.layer1.weights(), folded.layer1.weights());
  EXPECT_EQ(m.readout.state().weights, folded.readout.state().weights);
  EXPECT_EQ(m.readout.held_out_scores(), folded.readout.held_out_scores());
  // Each form's curve is the choice over its own exclusions: subjects, or the read-out's folds.
  const ReadoutState& rs = m.readout.state();
  auto curve = [&](const Model& model, const std::vector<int>& folds) {
    TrajectoryMemory memory = model.trajectories;
    const TrajectoryChoice c = choose_trajectory_weight(
        memory, [&](std::size_t r) { return query_from_path(memory.view(r), memory.tables); },
        model.readout.held_out_scores(), {rs.temperature, rs.uniform}, memory.classes, folds);
    return std::make_pair(c.accuracy, memory.scale);
  };
  const auto [by_subject, subject_scale] = curve(m, subjects);
  EXPECT_EQ(subject_report.trajectory_accuracy, by_subject);
  EXPECT_EQ(m.trajectories.scale, subject_scale);
  const auto [by_fold, fold_scale] = curve(folded, grouped_folds(subjects, p.readout.folds));
  EXPECT_EQ(fold_report.trajectory_accuracy, by_fold);
  EXPECT_EQ(folded.trajectories.scale, fold_scale);
  // More paths for every row: the median nearest distance can only fall, and here it does.
  EXPECT_LT(m.trajectories.scale, folded.trajectories.scale);
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.trajectory_by_subject);
  EXPECT_EQ(back.predict(toy.frames[3]).scores, m.predict(toy.frames[3]).scores);
  // Four subjects in five folds: one subject a fold, the same model to the last bit.
  const auto four = toy_with_subjects(toy, 6);
  const Model a = fit_model(p, toy.topology, four, toy.names);
  const Model b = fit_model(by, toy.topology, four, toy.names);
  EXPECT_EQ(a.trajectories.weight, b.trajectories.weight);
  EXPECT_EQ(a.trajectories.scale, b.trajectories.scale);
  EXPECT_EQ(a.predict(toy.frames[5]).scores, b.predict(toy.frames[5]).scores);
  // The ensemble's shared layer is weighed the same way.
  PipelineParams e = by;
  e.pyramid.ensemble = 2;
  e.pyramid.shared_trajectories = true;
  PipelineParams ef = e;
  ef.pyramid.trajectory_by_subject = false;
  const Model es = fit_model(e, toy.topology, training, toy.names);
  const Model efold = fit_model(ef, toy.topology, training, toy.names);
  ASSERT_FALSE(es.trajectories.empty());
  ASSERT_FALSE(efold.trajectories.empty());
  EXPECT_LT(es.trajectories.scale, efold.trajectories.scale);
}

// An empty trajectory layer of two classes whose paths run over a line of ten neurons, at 0, 1,
// ..., 9 (a frame's cost the distance between two neurons' positions).
TrajectoryMemory two_classes_over_a_line() {
  NeuronGrid line(1, 10, 1);
  std::vector<float> positions(10);
  for (int i = 0; i < 10; ++i) positions[static_cast<std::size_t>(i)] = static_cast<float>(i);
  line.set_weights(positions);
  TrajectoryMemory layer;
  layer.class_count = 2;
  layer.tables = trajectory_tables(line, NeuronGrid());
  layer.starts = {0};
  return layer;
}

// Weak, noisy read-out scores for n rows of k classes, so that the curves differ between
// weights too, and folds of two rows each over four folds.
struct NoisyHeldOut {
  std::vector<double> scores;
  std::vector<int> folds;
};
NoisyHeldOut noisy_held_out(Random& rng, std::size_t n, std::size_t k) {
  NoisyHeldOut h;
  h.scores.resize(n * k);
  for (double& v : h.scores) v = 0.2 * (rng.uniform() - 0.5);
  h.folds.resize(n);
  for (std::size_t i = 0; i < n; ++i) h.folds[i] = static_cast<int>((i / 2) % 4);
  return h;
}

// A path of class c appended to the layer.
void add_path(TrajectoryMemory& layer, const std::vector<int>& winners, int c) {
  layer.posture.insert(layer.posture.end(), winners.begin(), winners.end());
  layer.starts.push_back(layer.posture.size());
  layer.classes.push_back(c);
}

// choose_trajectory_weight with the layer's own paths as the rows' queries and `h`'s scores and
// folds (the read-out calibrated at T = 1 with a uniform share of 0.05).
TrajectoryChoice choose_on_own_paths(TrajectoryMemory& memory, const NoisyHeldOut& h,
                                     int max_neighbours, bool choose_band = false) {
  return choose_trajectory_weight(
      memory, [&](std::size_t r) { return query_from_path(memory.view(r), memory.tables); },
      h.scores, {1.0, 0.05}, memory.classes, h.folds, 0, max_neighbours, false, choose_band);
}

// The order toy fitted with `p` (two subjects), its trajectory layer kept.
Model fit_order_toy_with_layer(const PipelineParams& p, const Toy& toy, TrainingReport& report) {
  Model m = fit_model(p, toy.topology, toy_with_subjects(toy, 2), toy.names, {}, &report);
  EXPECT_FALSE(m.trajectories.empty());
  return m;
}

// Both models' files load with the layer's setting that `setting` reads, and score as they do.
template <class Setting>
void expect_layer_setting_round_trips(const Model& a, const Model& b, const Toy& toy,
                                      Setting setting) {
  for (const Model* model : {&a, &b}) {
    const Model back = deserialise_model(serialise_model(*model), "memory");
    EXPECT_EQ(setting(back.trajectories), setting(model->trajectories));
    EXPECT_EQ(back.predict(toy.frames[2]).scores, model->predict(toy.frames[2]).scores);
  }
}

// Each of `values`, set into a copy of `p` by `set`, makes `run` throw invalid_argument naming
// `key`.
template <class Set, class Run>
void expect_values_refused(const PipelineParams& p, std::initializer_list<double> values,
                           const std::string& key, Set set, Run run) {
  for (const double bad : values) {
    PipelineParams wrong = p;
    set(wrong, bad);
    try {
      run(wrong);
      ADD_FAILURE() << key << " = " << bad << " accepted";
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(key), std::string::npos) << error.what();
    }
  }
}

// pyramid.choose_trajectory_neighbours: the neighbours chosen with the weight, the pair of
// highest held-out accuracy over every count's curve (ties: fewer neighbours, then the smaller
// weight), each count's curve, scale and calibration those of a layer fixed at that count; the
// fit keeps the choice, reports it and writes it into the file.
TEST(Trajectories, TheNeighboursAreChosenWithTheWeight) {
  // Two classes of one-frame paths over a line of ten neurons, class 1 on its first half and
  // class 0 on its second, but every fourth path of class 0 a stray on the first half: a
  // class-1 row's nearest path is then often a stray (ties go to class 0), its three nearest
  // are not.
  Random rng(5);
  TrajectoryMemory layer = two_classes_over_a_line();
  const std::size_t n = 48, k = 2;
  for (std::size_t i = 0; i < n; ++i) {
    const int c = static_cast<int>(i % 2);
    const bool stray = c == 0 && i % 8 == 0;
    add_path(layer, {static_cast<int>(rng.below(5)) + (c == 0 && !stray ? 5 : 0)}, c);
  }
  const NoisyHeldOut noisy = noisy_held_out(rng, n, k);
  auto choose = [&](int fixed, int max_neighbours, TrajectoryMemory& memory) {
    memory = layer;
    memory.neighbours = fixed;
    return choose_on_own_paths(memory, noisy, max_neighbours);
  };
  std::vector<TrajectoryChoice> each;
  std::vector<TrajectoryMemory> memories(4);
  for (int kk = 1; kk <= 3; ++kk) each.push_back(choose(kk, 0, memories[kk]));
  double best = -1;
  int best_k = 0;
  double best_w = -1;
  for (int kk = 1; kk <= 3; ++kk) {
    EXPECT_EQ(each[kk - 1].neighbours, kk);
    const auto& acc = each[kk - 1].accuracy;
    for (std::size_t w = 0; w < acc.size(); ++w)
      if (acc[w] > best) best = acc[w], best_k = kk, best_w = trajectory_weight_candidates()[w];
  }
  TrajectoryMemory joint;
  const TrajectoryChoice c = choose(1, 3, joint);
  EXPECT_EQ(c.neighbours, best_k);
  EXPECT_EQ(c.weight, best_w);
  EXPECT_EQ(c.accuracy, each[best_k - 1].accuracy);
  EXPECT_EQ(joint.neighbours, best_k);
  EXPECT_EQ(joint.scale, memories[best_k].scale);
  EXPECT_EQ(joint.calibration.temperature, memories[best_k].calibration.temperature);
  // The curves differ, so that the choice is one; here more than the nearest path wins.
  EXPECT_NE(each[0].accuracy, each[2].accuracy);
  EXPECT_GT(c.neighbours, 1);

  // In a fit: the choice kept and reported, its file the same model.
  const Toy toy = make_order_toy();
  PipelineParams p = order_toy_params();
  p.pyramid.trajectory_neighbours = 3;
  p.pyramid.choose_trajectory_neighbours = true;
  TrainingReport report;
  const Model chosen = fit_order_toy_with_layer(p, toy, report);
  EXPECT_EQ(chosen.trajectories.neighbours, report.trajectory_neighbours);
  EXPECT_GE(report.trajectory_neighbours, 1);
  EXPECT_LE(report.trajectory_neighbours, 3);
  Model other = chosen;  // a count other than the parameters' is written into the file
  other.trajectories.neighbours = 2;
  expect_layer_setting_round_trips(chosen, other, toy,
                                   [](const TrajectoryMemory& t) { return t.neighbours; });
}

// pyramid.trajectory_band with choose_trajectory_band: the band chosen with the weight between
// none and the set one, the pair of highest held-out accuracy (ties: none), each band's curve,
// scale and calibration those of a layer fixed at it; a band that holds every column ties and
// is not kept; the fit keeps the choice, reports it and writes it into the file; out-of-range
// bands are refused, by name.
TEST(Trajectories, TheBandIsChosenWithTheWeight) {
  Random rng(9);
  TrajectoryMemory layer = two_classes_over_a_line();
  const std::size_t n = 40, k = 2;
  // Paths of 12 to 24 frames from one end of the line to the other, class 0 a quarter of the
  // way through and class 1 three quarters: an alignment free to stretch any stretch matches
  // them at no cost, a band cannot.
  for (std::size_t i = 0; i < n; ++i) {
    const int c = static_cast<int>(i % 2);
    const std::size_t frames = 12 + rng.below(13);
    std::vector<int> winners;
    for (std::size_t f = 0; f < frames; ++f) {
      const bool after = 4 * f >= (c == 0 ? 1 : 3) * frames;
      winners.push_back(static_cast<int>(rng.below(2)) + (after ? 8 : 0));
    }
    add_path(layer, winners, c);
  }
  const NoisyHeldOut noisy = noisy_held_out(rng, n, k);
  auto choose = [&](double band, bool choose_band, TrajectoryMemory& memory) {
    memory = layer;
    memory.band = band;
    return choose_on_own_paths(memory, noisy, 0, choose_band);
  };
  for (const double band : {0.05, 0.3}) {
    TrajectoryMemory none, fixed, joint;
    const TrajectoryChoice a = choose(0, false, none), b = choose(band, false, fixed),
                           c = choose(band, true, joint);
    EXPECT_EQ(a.band, 0.0);
    EXPECT_EQ(b.band, band);
    const double best_a = *std::max_element(a.accuracy.begin(), a.accuracy.end());
    const double best_b = *std::max_element(b.accuracy.begin(), b.accuracy.end());
    const bool banded = best_b > best_a;
    EXPECT_TRUE(banded) << band << ": " << best_a << " against " << best_b;
    EXPECT_EQ(c.band, banded ? band : 0.0) << band;
    EXPECT_EQ(joint.band, c.band);
    EXPECT_EQ(c.accuracy, banded ? b.accuracy : a.accuracy);
    EXPECT_EQ(c.weight, banded ? b.weight : a.weight);
    EXPECT_EQ(joint.scale, banded ? fixed.scale : none.scale);
    EXPECT_EQ(joint.calibration.temperature,
              banded ? fixed.calibration.temperature : none.calibration.temperature);
    if (band == 0.05) EXPECT_NE(a.accuracy, b.accuracy) << "the band changes nothing here";
  }
  TrajectoryMemory whole;
  EXPECT_EQ(choose(1.0, true, whole).band, 0.0);  // every column: a tie, and none kept

  // In a fit: the choice kept and reported, its file the same model.
  const Toy toy = make_order_toy();
  PipelineParams p = order_toy_params();
  p.pyramid.trajectory_band = 0.2;
  p.pyramid.choose_trajectory_band = true;
  TrainingReport report;
  const Model chosen = fit_order_toy_with_layer(p, toy, report);
  EXPECT_EQ(chosen.trajectories.band, report.trajectory_band);
  EXPECT_TRUE(report.trajectory_band == 0.0 || report.trajectory_band == 0.2);
  Model other = chosen;  // a band other than the parameters' is written into the file
  other.trajectories.band = chosen.trajectories.band == 0 ? 0.2 : 0.0;
  expect_layer_setting_round_trips(chosen, other, toy,
                                   [](const TrajectoryMemory& t) { return t.band; });
  expect_values_refused(
      p, {-0.1, 1.5, std::nan("")}, "trajectory_band",
      [](PipelineParams& q, double v) { q.pyramid.trajectory_band = v; },
      [&](const PipelineParams& q) {
        (void)fit_model(q, toy.topology, toy_with_subjects(toy, 2), toy.names);
      });
}

// Forty three-frame paths of two classes over two_classes_over_a_line, alternating: class 0's
// winners on the upper seven neurons, class 1's on the lower seven.
TrajectoryMemory three_frame_paths(Random& rng, std::size_t n) {
  TrajectoryMemory many = two_classes_over_a_line();
  for (std::size_t i = 0; i < n; ++i) {
    const int c = static_cast<int>(i % 2);
    std::vector<int> winners;
    for (int f = 0; f < 3; ++f)
      winners.push_back(static_cast<int>(rng.below(7)) + (c == 0 ? 3 : 0));
    add_path(many, winners, c);
  }
  return many;
}

// The held-out accuracy of each weight as choose_trajectory_weight computes it from the rows'
// class distances d (two classes), the scale set to the median nearest distance.
std::vector<double> held_out_curve(TrajectoryMemory& fused, const NoisyHeldOut& noisy,
                                   const std::vector<std::vector<double>>& d) {
  const std::size_t n = d.size(), k = 2;
  std::vector<double> nearest;
  for (const auto& row : d) nearest.push_back(std::min(row[0], row[1]));
  std::nth_element(nearest.begin(), nearest.begin() + static_cast<std::ptrdiff_t>(n / 2),
                   nearest.end());
  fused.scale = nearest[n / 2] > 0 ? nearest[n / 2] : 1;
  std::vector<double> expected;
  for (const double w : trajectory_weight_candidates()) {
    fused.weight = w;
    int correct = 0;
    for (std::size_t r = 0; r < n; ++r) {
      const std::vector<double> s(noisy.scores.begin() + static_cast<std::ptrdiff_t>(r * k),
                                  noisy.scores.begin() + static_cast<std::ptrdiff_t>(r * k + k));
      const auto f = fused.fused_scores(s, {1.0, 0.05}, d[r]);
      correct += (f[1] > f[0] ? 1 : 0) == fused.classes[r];
    }
    expected.push_back(static_cast<double>(correct) / static_cast<double>(n));
  }
  return expected;
}

// pyramid.trajectory_radius: a path's radius is its least alignment to a path of another class
// (among the paths used), 0 becoming the least positive radius and a path with no other class
// the median; the weight is chosen with the other folds' radii among themselves, and the fit
// keeps every path's radius from all the others and writes them into its file.
TEST(Trajectories, EachPathsDistancesAreInUnitsOfItsRadius) {
  TrajectoryMemory layer = two_classes_over_a_line();
  // One-frame paths: an alignment of two is half their neurons' distance.
  const std::vector<int> at{0, 1, 3, 3, 6, 9}, of{0, 0, 1, 0, 1, 1};
  for (std::size_t i = 0; i < at.size(); ++i) add_path(layer, {at[i]}, of[i]);
  // Path 2 (class 1 at 3) and path 3 (class 0 at 3) coincide: radius 0, so the least positive.
  const std::vector<double> all = trajectory_radii(layer, {});
  EXPECT_EQ(all, (std::vector<double>{1.5, 1.0, 1.0, 1.0, 1.5, 3.0}));
  // Without paths 2 and 3, paths 0 and 1 meet class 1 at 6 first; 4 and 5 class 0 at 1.
  const std::vector<double> some = trajectory_radii(layer, {1, 1, 0, 0, 1, 1});
  EXPECT_EQ(some, (std::vector<double>{3.0, 2.5, 1.0, 1.5, 2.5, 4.0}));
  TrajectoryMemory lonely = two_classes_over_a_line();  // no other class: every radius 1
  add_path(lonely, {2}, 0);
  add_path(lonely, {5}, 0);
  EXPECT_EQ(trajectory_radii(lonely, {}), (std::vector<double>{1.0, 1.0}));
  EXPECT_THROW((void)trajectory_radii(layer, {1, 0}), std::invalid_argument);

  // The choice: each row meets the other folds' paths in the units of their radii among
  // themselves, as a model without that fold would have them.
  Random rng(13);
  const std::size_t n = 40, k = 2;
  const TrajectoryMemory many = three_frame_paths(rng, n);
  const NoisyHeldOut noisy = noisy_held_out(rng, n, k);
  std::vector<std::vector<double>> d(n);
  for (int f = 0; f < 4; ++f) {
    std::vector<char> use(n), exclude(n);
    for (std::size_t j = 0; j < n; ++j) use[j] = noisy.folds[j] != f, exclude[j] = !use[j];
    TrajectoryMemory met = many;
    met.radius = trajectory_radii(many, use);
    for (std::size_t r = 0; r < n; ++r)
      if (noisy.folds[r] == f)
        d[r] = met.class_distances(query_from_path(many.view(r), many.tables), exclude);
  }
  TrajectoryMemory fused = many;
  const std::vector<double> expected = held_out_curve(fused, noisy, d);
  TrajectoryMemory chosen = many, plain = many;
  const TrajectoryChoice c = choose_trajectory_weight(
      chosen, [&](std::size_t r) { return query_from_path(chosen.view(r), chosen.tables); },
      noisy.scores, {1.0, 0.05}, many.classes, noisy.folds, 0, 0, false, false, true);
  EXPECT_EQ(c.accuracy, expected);
  EXPECT_EQ(chosen.scale, fused.scale);
  EXPECT_EQ(chosen.radius, trajectory_radii(many, {}));  // the model's: from every path
  EXPECT_NE(c.accuracy, choose_on_own_paths(plain, noisy, 0).accuracy);
  EXPECT_TRUE(plain.radius.empty());

  // In a fit: every kept path has its radius, and the file keeps them; a file without them, or
  // with one that is not positive, is refused.
  const Toy toy = make_order_toy();
  PipelineParams p = order_toy_params();
  p.pyramid.trajectory_radius = true;
  TrainingReport report;
  const Model m = fit_order_toy_with_layer(p, toy, report);
  EXPECT_EQ(m.trajectories.radius.size(), m.trajectories.sequences());
  Model other = m;
  other.trajectories.radius.assign(m.trajectories.sequences(), 2.0);
  expect_layer_setting_round_trips(m, other, toy,
                                   [](const TrajectoryMemory& t) { return t.radius; });
  EXPECT_NE(m.predict(toy.frames[2]).scores, other.predict(toy.frames[2]).scores);
  Model broken = m;
  broken.trajectories.radius.clear();
  EXPECT_THROW((void)deserialise_model(serialise_model(broken), "memory"), std::runtime_error);
  broken.trajectories.radius.assign(m.trajectories.sequences(), 0.0);
  EXPECT_THROW((void)deserialise_model(serialise_model(broken), "memory"), std::runtime_error);
}

// pyramid.trajectory_prototypes: each class keeps the paths a median self-organising map over
// its own paths finds (the medoid first, then the furthest path, then batch epochs); the weight
// is chosen with each fold's rows meeting the other folds' prototypes alone, and the fit keeps
// the prototypes of every path, which its file holds as it holds any layer's paths.
TEST(Trajectories, AClassKeepsThePrototypesOfItsPaths) {
  TrajectoryMemory layer = two_classes_over_a_line();
  // One-frame paths (an alignment of two is half their neurons' distance): class 0 at 0, 1, 2
  // and 8, class 1 at 5 and 6.
  const std::vector<int> at{0, 1, 2, 8, 5, 6}, of{0, 0, 0, 0, 1, 1};
  for (std::size_t i = 0; i < at.size(); ++i) add_path(layer, {at[i]}, of[i]);
  // Half of class 0's four paths: its medoid (1; 2 ties it and comes later) and the path
  // furthest from it (8), which the epochs keep; of class 1's two, one: its medoid, 5 (ties: the
  // first).
  EXPECT_EQ(trajectory_prototypes(layer, {}, 0.5), (std::vector<std::size_t>{1, 3, 4}));
  // Without path 1, class 0's three paths keep round(1.5) = 2: their medoid 2 and then 8.
  EXPECT_EQ(trajectory_prototypes(layer, {1, 0, 1, 1, 1, 1}, 0.5),
            (std::vector<std::size_t>{2, 3, 4}));
  EXPECT_EQ(trajectory_prototypes(layer, {}, 1.0), (std::vector<std::size_t>{0, 1, 2, 3, 4, 5}));
  EXPECT_EQ(trajectory_prototypes(layer, {}, 0.01), (std::vector<std::size_t>{1, 4}));
  EXPECT_THROW((void)trajectory_prototypes(layer, {}, 0.0), std::invalid_argument);
  EXPECT_THROW((void)trajectory_prototypes(layer, {1, 0}, 0.5), std::invalid_argument);
  const TrajectoryMemory kept = memory_subset(layer, {1, 3, 4});
  ASSERT_EQ(kept.sequences(), 3u);
  EXPECT_EQ(kept.posture, (std::vector<int>{1, 8, 5}));
  EXPECT_EQ(kept.classes, (std::vector<int>{0, 0, 1}));
  EXPECT_THROW((void)memory_subset(layer, {6}), std::invalid_argument);

  // The choice: each row meets the prototypes of the other folds' paths, as a model without
  // that fold would keep them.
  Random rng(17);
  const std::size_t n = 40, k = 2;
  const TrajectoryMemory many = three_frame_paths(rng, n);
  const NoisyHeldOut noisy = noisy_held_out(rng, n, k);
  const double share = 0.3;
  std::vector<std::vector<double>> d(n);
  for (int f = 0; f < 4; ++f) {
    std::vector<char> use(n);
    for (std::size_t j = 0; j < n; ++j) use[j] = noisy.folds[j] != f;
    const TrajectoryMemory met = memory_subset(many, trajectory_prototypes(many, use, share));
    EXPECT_LT(met.sequences(), n / 2);
    for (std::size_t r = 0; r < n; ++r)
      if (noisy.folds[r] == f)
        d[r] = met.class_distances(query_from_path(many.view(r), many.tables));
  }
  TrajectoryMemory fused = many;
  const std::vector<double> expected = held_out_curve(fused, noisy, d);
  TrajectoryMemory chosen = many, plain = many;
  const TrajectoryChoice c = choose_trajectory_weight(
      chosen, [&](std::size_t r) { return query_from_path(many.view(r), many.tables); },
      noisy.scores, {1.0, 0.05}, many.classes, noisy.folds, 0, 0, false, false, false, share);
  EXPECT_EQ(c.accuracy, expected);
  EXPECT_EQ(chosen.scale, fused.scale);
  const TrajectoryMemory all = memory_subset(many, trajectory_prototypes(many, {}, share));
  EXPECT_EQ(chosen.posture, all.posture);  // the model's: the prototypes of every path
  EXPECT_EQ(chosen.starts, all.starts);
  EXPECT_EQ(chosen.classes, all.classes);
  EXPECT_NE(c.accuracy, choose_on_own_paths(plain, noisy, 0).accuracy);
  EXPECT_EQ(plain.sequences(), n);
  EXPECT_THROW(
      (void)choose_trajectory_weight(
          plain, [&](std::size_t r) { return query_from_path(many.view(r), many.tables); },
          noisy.scores, {1.0, 0.05}, many.classes, noisy.folds, 0, 0, false, false, true, share),
      std::invalid_argument);

  // In a fit: fewer paths than without, a file that round-trips, and bad settings refused by
  // name.
  const Toy toy = make_order_toy();
  PipelineParams p = order_toy_params();
  TrainingReport report;
  const Model every = fit_order_toy_with_layer(p, toy, report);
  p.pyramid.trajectory_prototypes = 0.5;
  const Model m = fit_order_toy_with_layer(p, toy, report);
  EXPECT_LT(m.trajectories.sequences(), every.trajectories.sequences());
  EXPECT_GT(m.trajectories.sequences(), 0u);
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_EQ(back.params.pyramid.trajectory_prototypes, 0.5);
  EXPECT_EQ(back.trajectories.posture, m.trajectories.posture);
  EXPECT_EQ(back.predict(toy.frames[2]).scores, m.predict(toy.frames[2]).scores);
  expect_values_refused(
      p, {-0.1, 1.5, std::nan("")}, "trajectory_prototypes",
      [](PipelineParams& q, double v) { q.pyramid.trajectory_prototypes = v; },
      [&](const PipelineParams& q) {
        (void)fit_model(q, toy.topology, toy_with_subjects(toy, 2), toy.names);
      });
  PipelineParams both = p;
  both.pyramid.trajectory_radius = true;
  EXPECT_THROW((void)fit_model(both, toy.topology, toy_with_subjects(toy, 2), toy.names),
               std::invalid_argument);
}

// pyramid.trajectory_weight_loss: the weight of least held-out mean log-loss (each candidate's
// fused scores at their own best temperature) in place of the most accurate one; the accuracy
// curve is the same, every loss at most the one at temperature 1, and a fit reports the losses,
// keeps the least one's weight and writes the setting into the file.
TEST(Trajectories, TheWeightCanBeChosenByHeldOutLogLoss) {
  // Two classes of one-frame paths over a line of ten neurons, class 1 on its first half and
  // class 0 on its second; noisy read-out scores that are right a little more often than not.
  Random rng(11);
  TrajectoryMemory layer = two_classes_over_a_line();
  const std::size_t n = 40, k = 2;
  std::vector<double> held(n * k);
  for (std::size_t i = 0; i < n; ++i) {
    const int c = static_cast<int>(i % 2);
    layer.posture.push_back(static_cast<int>(rng.below(5)) + (c == 0 ? 5 : 0));
    layer.starts.push_back(layer.posture.size());
    layer.classes.push_back(c);
    held[i * k + static_cast<std::size_t>(c)] = 0.3 * rng.uniform();
    held[i * k + static_cast<std::size_t>(1 - c)] = 0.4 * rng.uniform();
  }
  std::vector<int> folds(n);
  for (std::size_t i = 0; i < n; ++i) folds[i] = static_cast<int>((i / 2) % 4);
  const Calibration cal{1.0, 0.0};
  auto choose = [&](bool by_loss, TrajectoryMemory& memory) {
    memory = layer;
    return choose_trajectory_weight(
        memory, [&](std::size_t r) { return query_from_path(memory.view(r), memory.tables); }, held,
        cal, memory.classes, folds, 0, 0, by_loss);
  };
  TrajectoryMemory by_accuracy, by_loss;
  const TrajectoryChoice a = choose(false, by_accuracy);
  const TrajectoryChoice c = choose(true, by_loss);
  const auto& weights = trajectory_weight_candidates();
  EXPECT_TRUE(a.log_loss.empty());
  EXPECT_EQ(c.accuracy, a.accuracy);
  ASSERT_EQ(c.log_loss.size(), weights.size());
  const auto least = std::min_element(c.log_loss.begin(), c.log_loss.end()) - c.log_loss.begin();
  EXPECT_EQ(c.weight, weights[static_cast<std::size_t>(least)]);
  EXPECT_GT(c.weight, 0);  // the paths sharpen the right class's lead on most rows
  EXPECT_NE(c.log_loss.front(), c.log_loss.back());
  // Each loss is at most its fused scores' at T = 1, recomputed here.
  for (std::size_t w = 0; w < weights.size(); ++w) {
    TrajectoryMemory memory = by_loss;
    memory.weight = weights[w];
    double at_one = 0;
    for (std::size_t r = 0; r < n; ++r) {
      std::vector<char> exclude(n);
      for (std::size_t j = 0; j < n; ++j) exclude[j] = folds[j] == folds[r];
      const auto d =
          memory.class_distances(query_from_path(memory.view(r), memory.tables), exclude);
      const std::vector<double> s(held.begin() + static_cast<std::ptrdiff_t>(r * k),
                                  held.begin() + static_cast<std::ptrdiff_t>((r + 1) * k));
      const auto f = memory.fused_scores(s, cal, d);
      const double top = std::max(f[0], f[1]);
      at_one += top + std::log(std::exp(f[0] - top) + std::exp(f[1] - top)) -
                f[static_cast<std::size_t>(layer.classes[r])];
    }
    EXPECT_LE(c.log_loss[w], at_one / n + 1e-12) << w;
    EXPECT_GE(c.log_loss[w], 0) << w;
  }
  EXPECT_GT(by_loss.calibration.temperature, 0);
  // A fit: the losses reported, the least one's weight kept, the setting in the file.
  const Toy toy = make_order_toy();
  const auto training = toy_with_subjects(toy, 4);
  PipelineParams p = order_toy_params();
  TrainingReport plain_report, report;
  const Model plain = fit_model(p, toy.topology, training, toy.names, {}, &plain_report);
  p.pyramid.trajectory_weight_loss = true;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
  EXPECT_TRUE(plain_report.trajectory_log_loss.empty());
  ASSERT_EQ(report.trajectory_log_loss.size(), weights.size());
  EXPECT_EQ(report.trajectory_accuracy, plain_report.trajectory_accuracy);
  const auto kept =
      std::min_element(report.trajectory_log_loss.begin(), report.trajectory_log_loss.end()) -
      report.trajectory_log_loss.begin();
  EXPECT_EQ(report.trajectory_weight, weights[static_cast<std::size_t>(kept)]);
  EXPECT_EQ(m.layer1.weights(), plain.layer1.weights());
  EXPECT_EQ(m.readout.state().weights, plain.readout.state().weights);
  const Model back = deserialise_model(serialise_model(m), "memory");
  EXPECT_TRUE(back.params.pyramid.trajectory_weight_loss);
  EXPECT_FALSE(
      deserialise_model(serialise_model(plain), "memory").params.pyramid.trajectory_weight_loss);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) ==
              serialise_model(m));
}

// The alignments run sixteen paths at a time, each lane taking the next path as its own ends,
// against a limit of its class's least distance so far: every class's least distance is still
// the least of trajectory_dtw over its paths, bit for bit, however long the paths (some past a
// lane's neighbours, some of one frame), with and without motion, and with paths left out.
TEST(Trajectories, ClassDistancesAreTheLeastAlignmentOfEachClassBitForBit) {
  Random rng(21);
  auto random_map = [&](int rows, int cols, int dim) {
    NeuronGrid map(rows, cols, dim);
    std::vector<float> w(static_cast<std::size_t>(rows * cols * dim));
    for (float& v : w) v = static_cast<float>(rng.uniform());
    map.set_weights(w);
    return map;
  };
  const NeuronGrid posture = random_map(4, 5, 3), motion = random_map(3, 3, 3);
  for (const bool with_motion : {false, true}) {
    TrajectoryMemory memory;
    memory.tables = trajectory_tables(posture, with_motion ? motion : NeuronGrid());
    memory.class_count = 4;  // class 3 has no path
    memory.starts.push_back(0);
    for (int s = 0; s < 53; ++s) {  // more paths than lanes, of 1 to 40 frames
      const std::size_t frames = s % 9 == 0 ? 1 : 1 + rng.below(40);
      for (std::size_t f = 0; f < frames; ++f) {
        memory.posture.push_back(static_cast<int>(rng.below(20)));
        if (with_motion) memory.motion.push_back(static_cast<int>(rng.below(9)));
      }
      memory.starts.push_back(memory.posture.size());
      memory.classes.push_back(static_cast<int>(rng.below(3)));
    }
    for (int trial = 0; trial < 6; ++trial) {
      std::vector<int> qp(1 + rng.below(30)), qm(qp.size());
      for (int& v : qp) v = static_cast<int>(rng.below(20));
      for (int& v : qm) v = static_cast<int>(rng.below(9));
      const TrajectoryQuery q =
          query_from_path({qp.data(), with_motion ? qm.data() : nullptr, qp.size()}, memory.tables);
      std::vector<char> exclude(memory.sequences(), 0);
      if (trial % 2 == 1)
        for (std::size_t i = 0; i < exclude.size(); ++i) exclude[i] = rng.below(3) == 0;
      std::vector<double> expected(4, std::numeric_limits<double>::infinity());
      for (std::size_t i = 0; i < memory.sequences(); ++i)
        if (!exclude[i]) {
          double& e = expected[static_cast<std::size_t>(memory.classes[i])];
          e = std::min(e, trajectory_dtw(q, memory.view(i)));
        }
      EXPECT_EQ(memory.class_distances(q, trial % 2 == 1 ? exclude : std::vector<char>{}), expected)
          << with_motion << " " << trial;
      // pyramid.trajectory_band: each lane keeps to its own row's band, as trajectory_dtw does.
      for (const double band : {0.05, 0.2, 1.0}) {
        std::vector<double> banded(4, std::numeric_limits<double>::infinity());
        for (std::size_t i = 0; i < memory.sequences(); ++i)
          if (!exclude[i]) {
            double& e = banded[static_cast<std::size_t>(memory.classes[i])];
            e = std::min(e, trajectory_dtw(q, memory.view(i), -1, band));
          }
        TrajectoryMemory narrow = memory;
        narrow.band = band;
        EXPECT_EQ(narrow.class_distances(q, trial % 2 == 1 ? exclude : std::vector<char>{}), banded)
            << with_motion << " " << trial << " " << band;
        for (std::size_t c = 0; c < 4; ++c) EXPECT_GE(banded[c], expected[c]);  // fewer alignments
        if (band == 1.0) EXPECT_EQ(banded, expected);  // the band holds every column
      }
      // pyramid.trajectory_radius: each path's distance divided by its own radius, the lanes
      // abandoning against the class's least in the path's units.
      {
        TrajectoryMemory scaled = memory;
        for (std::size_t i = 0; i < memory.sequences(); ++i)
          scaled.radius.push_back(0.25 + rng.uniform());
        std::vector<double> by_radius(4, std::numeric_limits<double>::infinity());
        for (std::size_t i = 0; i < memory.sequences(); ++i)
          if (!exclude[i]) {
            double& e = by_radius[static_cast<std::size_t>(memory.classes[i])];
            e = std::min(e, trajectory_dtw(q, memory.view(i)) / scaled.radius[i]);
          }
        EXPECT_EQ(scaled.class_distances(q, trial % 2 == 1 ? exclude : std::vector<char>{}),
                  by_radius)
            << with_motion << " " << trial << " radius";
      }
      // pyramid.trajectory_neighbours: the mean of each class's k least (of all it has when
      // fewer), each of them trajectory_dtw's bit for bit.
      for (const int k : {2, 3, 40}) {
        std::vector<std::vector<double>> all(4);
        for (std::size_t i = 0; i < memory.sequences(); ++i)
          if (!exclude[i] || trial % 2 == 0)
            all[static_cast<std::size_t>(memory.classes[i])].push_back(
                trajectory_dtw(q, memory.view(i)));
        std::vector<double> mean(4, std::numeric_limits<double>::infinity());
        for (std::size_t c = 0; c < 4; ++c) {
          std::sort(all[c].begin(), all[c].end());
          const std::size_t kept = std::min(all[c].size(), static_cast<std::size_t>(k));
          double sum = 0;
          for (std::size_t j = 0; j < kept; ++j) sum += all[c][j];
          if (kept > 0) mean[c] = sum / static_cast<double>(kept);
        }
        TrajectoryMemory wide = memory;
        wide.neighbours = k;
        EXPECT_EQ(wide.class_distances(q, trial % 2 == 1 ? exclude : std::vector<char>{}), mean)
            << with_motion << " " << trial << " " << k;
      }
    }
  }
}

// pyramid.trajectory_motion_weight: the motion winners' distances times the weight, the
// postures' untouched; 1 is the tables themselves bit for bit, 0 postures alone. A model fitted
// with a weight keeps it in its file and rebuilds the same tables on loading.
TEST(Trajectories, TheMotionWeightScalesOnlyTheMotionCosts) {
  Random rng(21);
  NeuronGrid posture(3, 3, 4), motion(2, 3, 4);
  std::vector<float> wp(9 * 4), wm(6 * 4);
  for (float& v : wp) v = static_cast<float>(rng.uniform());
  for (float& v : wm) v = static_cast<float>(rng.uniform());
  posture.set_weights(wp);
  motion.set_weights(wm);
  const TrajectoryTables one = trajectory_tables(posture, motion);
  EXPECT_EQ(trajectory_tables(posture, motion, 1.0).motion, one.motion);
  const TrajectoryTables two = trajectory_tables(posture, motion, 2.5);
  const TrajectoryTables none = trajectory_tables(posture, motion, 0.0);
  EXPECT_EQ(two.posture, one.posture);
  EXPECT_EQ(none.posture, one.posture);
  ASSERT_EQ(two.motion.size(), 36u);
  for (std::size_t i = 0; i < one.motion.size(); ++i) {
    EXPECT_EQ(two.motion[i], one.motion[i] * 2.5f) << i;
    EXPECT_EQ(none.motion[i], 0.0f) << i;
  }
  EXPECT_GT(*std::max_element(one.motion.begin(), one.motion.end()), 0.0f);
  // A path's cost: the postures' distances plus the weighted motions', so that with weight 0
  // two paths of the same postures and other motions are at distance 0.
  const std::vector<int> pa{0, 4, 8}, ma{0, 1, 2}, mb{5, 4, 3};
  const TrajectoryView a{pa.data(), ma.data(), 3}, b{pa.data(), mb.data(), 3};
  EXPECT_EQ(trajectory_dtw(a, b, none), 0.0);
  EXPECT_NEAR(trajectory_dtw(a, b, two) - trajectory_dtw(a, b, none),
              2.5 * trajectory_dtw(a, b, one), 1e-5);
  // The unquantised query the same way.
  std::vector<float> x(wp.begin(), wp.begin() + 8), m(wm.begin() + 4, wm.begin() + 12);
  const TrajectoryQuery q1 = query_from_frames(posture, x.data(), motion, m.data(), 2);
  const TrajectoryQuery q2 = query_from_frames(posture, x.data(), motion, m.data(), 2, 2.5);
  EXPECT_EQ(q2.posture, q1.posture);
  for (std::size_t i = 0; i < q1.motion.size(); ++i) EXPECT_EQ(q2.motion[i], q1.motion[i] * 2.5f);
  for (const double bad : {-1.0, std::nan("")}) {
    EXPECT_THROW(trajectory_tables(posture, motion, bad), std::invalid_argument) << bad;
    EXPECT_THROW(query_from_frames(posture, x.data(), motion, m.data(), 2, bad),
                 std::invalid_argument)
        << bad;
  }

  // In a model: kept in the file, the tables rebuilt with it on loading (a layer of one path a
  // class, written by hand: on the toy the read-out alone is right and the folds keep no paths).
  const Toy toy = make_order_toy();
  PipelineParams p = small_pyramid_params();
  p.pyramid.levels = 1;
  p.pyramid.trajectories = true;
  p.pyramid.trajectory_motion_weight = 3;
  Model fitted = fit_model(p, toy.topology, toy_with_subjects(toy, 4), toy.names);
  ASSERT_GT(fitted.motion_map.size(), 0);
  const Prediction alone = fitted.predict(toy.frames[3]);
  TrajectoryMemory& t = fitted.trajectories;
  t.class_count = static_cast<int>(fitted.readout.state().classes.size());
  t.starts = {0};
  for (int c = 0; c < t.class_count; ++c) {
    t.posture.insert(t.posture.end(), {c % fitted.layer1.size(), 0});
    t.motion.insert(t.motion.end(), {0, (c + 1) % fitted.motion_map.size()});
    t.starts.push_back(t.posture.size());
    t.classes.push_back(c);
  }
  t.weight = 4;
  t.scale = 1;
  t.calibration = {1.0, 0.1};
  t.tables = trajectory_tables(fitted.layer1, fitted.motion_map, 3.0);
  const Model back = deserialise_model(serialise_model(fitted), "memory");
  EXPECT_EQ(back.params.pyramid.trajectory_motion_weight, 3.0);
  EXPECT_EQ(back.trajectories.tables.motion, fitted.trajectories.tables.motion);
  EXPECT_NE(back.trajectories.tables.motion,
            trajectory_tables(fitted.layer1, fitted.motion_map).motion);
  EXPECT_NE(fitted.predict(toy.frames[3]).scores, alone.scores);
  EXPECT_EQ(back.predict(toy.frames[3]).scores, fitted.predict(toy.frames[3]).scores);
  // Refused out of range, by name.
  const auto expect_refused = [&](const PipelineParams& wrong, const std::string& name) {
    try {
      (void)fit_model(wrong, toy.topology, toy_with_subjects(toy, 4), toy.names);
      ADD_FAILURE() << name << " out of range was accepted";
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  };
  for (const int bad : {0, 17}) {
    PipelineParams wrong = p;
    wrong.pyramid.trajectory_neighbours = bad;
    expect_refused(wrong, "trajectory_neighbours");
  }
  // The neighbours kept in the file and given to the loaded layer.
  fitted.params.pyramid.trajectory_neighbours = 2;
  fitted.trajectories.neighbours = 2;
  const Model two_back = deserialise_model(serialise_model(fitted), "memory");
  EXPECT_EQ(two_back.trajectories.neighbours, 2);
  EXPECT_EQ(two_back.predict(toy.frames[3]).scores, fitted.predict(toy.frames[3]).scores);
  for (const double bad : {-0.5, 16.5, std::nan("")}) {
    PipelineParams wrong = p;
    wrong.pyramid.trajectory_motion_weight = bad;
    expect_refused(wrong, "trajectory_motion_weight");
  }
}

// pyramid.shared_trajectories: an ensemble with one trajectory layer, on its first member's maps,
// weighed on the members' mean held-out scores and joined to their mean scores; the members hold
// no paths. Its fit does not depend on the threads, and its file round-trips.
TEST(Trajectories, AnEnsembleSharesOneLayerJoinedToItsMeanScores) {
  const Toy toy = make_order_toy();
  PipelineParams p = order_toy_params();
  p.pyramid.ensemble = 3;
  p.pyramid.shared_trajectories = true;
  TrainingReport report;
  const Model m = fit_model(p, toy.topology, toy_with_subjects(toy, 4), toy.names, {}, &report);
  ASSERT_EQ(m.members.size(), 2u);
  for (const Model& member : m.members) {
    EXPECT_TRUE(member.trajectories.empty());
    EXPECT_FALSE(member.params.pyramid.trajectories);
  }
  EXPECT_GT(report.trajectory_weight, 0);
  ASSERT_FALSE(m.trajectories.empty());
  EXPECT_EQ(m.trajectories.weight, report.trajectory_weight);
  EXPECT_EQ(m.trajectories.sequences(), toy.frames.size());
  // The read-out alone is near chance on the held-out folds, the ensemble with its paths is not.
  EXPECT_LE(report.trajectory_accuracy.front(), 0.75);
  EXPECT_GE(*std::max_element(report.trajectory_accuracy.begin(), report.trajectory_accuracy.end()),
            0.95);
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i)
    correct += m.predict(toy.frames[i]).label == toy.labels[i];
  EXPECT_EQ(correct, toy.frames.size());
  EXPECT_EQ(report.training_correct, correct);
  EXPECT_EQ(m.calibration().temperature, m.trajectories.calibration.temperature);
  // Without the layer the same members, and the mean of their read-outs' scores.
  PipelineParams plain = p;
  plain.pyramid.trajectories = plain.pyramid.shared_trajectories = false;
  const Model without = fit_model(plain, toy.topology, toy_with_subjects(toy, 4), toy.names);
  EXPECT_EQ(without.readout.state().weights, m.readout.state().weights);
  EXPECT_EQ(without.members[1].readout.state().weights, m.members[1].readout.state().weights);
  EXPECT_NE(without.predict(toy.frames[2]).scores, m.predict(toy.frames[2]).scores);
  // One layer per member is another model.
  PipelineParams each = p;
  each.pyramid.shared_trajectories = false;
  const Model per_member = fit_model(each, toy.topology, toy_with_subjects(toy, 4), toy.names);
  EXPECT_FALSE(per_member.members[0].trajectories.empty());

  const std::string bytes = serialise_model(m);
  for (int threads : {1, 3}) {
    PipelineParams t = p;
    t.readout.threads = threads;
    t.pyramid_map.threads = threads;
    t.motion_map.threads = threads;
    const Model mt = fit_model(t, toy.topology, toy_with_subjects(toy, 4), toy.names);
    EXPECT_EQ(mt.trajectories.weight, m.trajectories.weight) << threads;
    EXPECT_EQ(mt.trajectories.calibration.temperature, m.trajectories.calibration.temperature)
        << threads;
    EXPECT_EQ(mt.predict(toy.frames[7]).scores, m.predict(toy.frames[7]).scores) << threads;
  }
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_TRUE(serialise_model(back) == bytes);
  EXPECT_TRUE(back.params.pyramid.shared_trajectories);
  for (const std::size_t i : {0u, 5u, 11u}) {
    const Prediction a = m.predict(toy.frames[i]), b = back.predict(toy.frames[i]);
    EXPECT_EQ(a.scores, b.scores);
    EXPECT_EQ(a.probabilities, b.probabilities);
  }
  // Shared paths are paths, not frames.
  PipelineParams bad = p;
  bad.pyramid.trajectory_frames = true;
  EXPECT_THROW(fit_model(bad, toy.topology, toy_with_subjects(toy, 4), toy.names),
               std::invalid_argument);

  // pyramid.trajectory_stride: every second frame's winners, of the stored paths and the query.
  PipelineParams thin = p;
  thin.pyramid.trajectory_stride = 2;
  TrainingReport thin_report;
  const Model thinned =
      fit_model(thin, toy.topology, toy_with_subjects(toy, 4), toy.names, {}, &thin_report);
  ASSERT_FALSE(thinned.trajectories.empty());
  for (std::size_t i = 0; i < thinned.trajectories.sequences(); ++i) {
    const TrajectoryView full = m.trajectories.view(i), half = thinned.trajectories.view(i);
    ASSERT_EQ(half.frames, (full.frames + 1) / 2) << i;
    for (std::size_t f = 0; f < half.frames; ++f) EXPECT_EQ(half.posture[f], full.posture[2 * f]);
  }
  EXPECT_EQ(thin_report.training_correct, toy.frames.size());
  EXPECT_NE(thinned.predict(toy.frames[4]).scores, m.predict(toy.frames[4]).scores);
  EXPECT_EQ(deserialise_model(serialise_model(thinned), "memory").predict(toy.frames[4]).scores,
            thinned.predict(toy.frames[4]).scores);
  for (const int stride : {0, 17}) {
    bad = p;
    bad.pyramid.trajectory_stride = stride;
    EXPECT_THROW(fit_model(bad, toy.topology, toy_with_subjects(toy, 4), toy.names),
                 std::invalid_argument)
        << stride;
  }
  bad = thin;
  bad.pyramid.shared_trajectories = false;
  bad.pyramid.trajectory_frames = true;
  EXPECT_THROW(fit_model(bad, toy.topology, toy_with_subjects(toy, 4), toy.names),
               std::invalid_argument);
}

// Calibration finds the known optimum: two classes scored +-a, the right one in a fraction q
// of the rows, are best served by a probability of q; with a few confident mistakes among many
// right rows, a uniform share lowers the loss.
TEST(Calibration, TheTemperatureAndUniformShareOfLeastLogLoss) {
  const double a = 0.5, q = 0.8;
  std::vector<double> scores;
  std::vector<int> labels;
  for (int i = 0; i < 100; ++i) {
    scores.insert(scores.end(), {a, -a});  // class 0 always scores higher
    labels.push_back(i < 80 ? 0 : 1);
  }
  Calibration c = calibrate(scores, 2, labels);
  // Every row alike: the loss depends on the one probability p, and any (T, u) giving p = q is
  // a minimum (u = 0 and T = 2a / logit(q) among them).
  EXPECT_NEAR(calibrated_probabilities({a, -a}, c)[0], q, 1e-6);
  // Ten classes; 95 rows right by a wide margin, 5 wrong with the right class far below.
  scores.clear();
  labels.clear();
  for (int i = 0; i < 100; ++i) {
    for (int j = 0; j < 10; ++j) scores.push_back(j == 0 ? 1.0 : (i < 95 || j < 9 ? 0.0 : -2.0));
    labels.push_back(i < 95 ? 0 : 9);
  }
  c = calibrate(scores, 10, labels);
  EXPECT_GT(c.uniform, 0.0);
  auto loss = [&](const Calibration& k) {
    double sum = 0;
    for (int i = 0; i < 100; ++i) {
      const std::vector<double> row(scores.begin() + 10 * i, scores.begin() + 10 * i + 10);
      sum -= std::log(calibrated_probabilities(row, k)[labels[i]]);
    }
    return sum / 100;
  };
  EXPECT_LT(loss(c), loss({c.temperature, 0.0}));
  EXPECT_LT(loss(c), loss({1.0, 0.0}));
  EXPECT_THROW(calibrate({1, 0}, 2, {2}), std::invalid_argument);
  EXPECT_THROW(calibrate({1, 0, 0}, 2, {0}), std::invalid_argument);
  const std::vector<double> p =
      calibrated_probabilities({1.0, 0.0, -std::numeric_limits<double>::infinity()}, {0.5, 0.1});
  EXPECT_NEAR(p[0], 0.9 / (1 + std::exp(-2.0)) + 0.05, 1e-12);  // two classes with a score
  EXPECT_EQ(p[2], 0.0);
  EXPECT_NEAR(p[0] + p[1] + p[2], 1.0, 1e-12);
  EXPECT_THROW(calibrated_probabilities({1.0}, {0.0, 0.0}), std::invalid_argument);
  EXPECT_THROW(calibrated_probabilities({1.0}, {1.0, 1.0}), std::invalid_argument);
}

// A pyramid model's probabilities are its read-out's calibration of its scores, fitted on the
// grouped folds; it round-trips, and a file written before it loads as the plain softmax.
// With C fixed nothing is calibrated; gg's probabilities are the plain softmax.
TEST(PyramidModel, ProbabilitiesAreCalibratedOnTheGroupedFolds) {
  const Toy toy = make_toy();
  const Model m =
      fit_model(small_pyramid_params(), toy.topology, toy_with_subjects(toy), toy.names);
  const Calibration c = m.calibration();
  EXPECT_EQ(c.temperature, m.readout.state().temperature);
  EXPECT_EQ(c.uniform, m.readout.state().uniform);
  EXPECT_NE(c.temperature, 1.0);
  for (const auto& f : toy.frames) {
    const Prediction p = m.predict(f);
    ASSERT_EQ(p.probabilities.size(), p.scores.size());
    EXPECT_EQ(p.probabilities, calibrated_probabilities(p.scores, c));
    double sum = 0;
    for (double v : p.probabilities) sum += v;
    EXPECT_NEAR(sum, 1.0, 1e-12);
  }
  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.readout.state().temperature, c.temperature);
  EXPECT_EQ(back.readout.state().uniform, c.uniform);
  nlohmann::json doc = payload(bytes);
  doc["readout"].erase("temperature");
  doc["readout"].erase("uniform");
  const Model old = deserialise_model(with_payload(bytes, doc), "old.hgg");
  EXPECT_EQ(old.calibration().temperature, 1.0);
  EXPECT_EQ(old.calibration().uniform, 0.0);
  EXPECT_EQ(old.predict(toy.frames[0]).probabilities,
            calibrated_probabilities(m.predict(toy.frames[0]).scores, {}));
  doc["readout"]["temperature"] = -1.0;
  EXPECT_THROW(deserialise_model(with_payload(bytes, doc), "bad.hgg"), DataError);
  doc["readout"]["temperature"] = 1.0;
  doc["readout"]["uniform"] = 1.0;
  EXPECT_THROW(deserialise_model(with_payload(bytes, doc), "bad.hgg"), DataError);
  PipelineParams c_fixed = small_pyramid_params();
  c_fixed.readout.c = 1;
  const Model no_folds = fit_model(c_fixed, toy.topology, toy_with_subjects(toy), toy.names);
  EXPECT_EQ(no_folds.calibration().temperature, 1.0);  // no folds to calibrate on
  const Model gg =
      fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names);
  EXPECT_EQ(gg.calibration().temperature, 1.0);
  const Prediction g = gg.predict(toy.frames[0]);
  EXPECT_EQ(g.probabilities, calibrated_probabilities(g.scores, {}));
}

// pyramid.ensemble = K: K models on the same sequences, the first the single model of the
// pipeline's seed, the others other seeds; predict gives the mean of their scores. The file
// round-trips, the fit does not depend on the thread count, and a file whose members do not
// match its ensemble size is refused.
TEST(PyramidModel, AnEnsembleAveragesItsMembersScores) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  const Model single = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.ensemble = 3;
  TrainingReport report;
  const Model m = fit_model(p, toy.topology, training, toy.names, {}, &report);
  ASSERT_EQ(m.members.size(), 2u);
  EXPECT_EQ(m.params.pyramid.ensemble, 3);
  EXPECT_EQ(m.layer1.weights(), single.layer1.weights());  // the first member is the single model
  EXPECT_EQ(m.readout.state().weights, single.readout.state().weights);
  for (const Model& member : m.members) {
    EXPECT_EQ(member.params.pyramid.ensemble, 1);
    EXPECT_TRUE(member.members.empty());
    EXPECT_NE(member.layer1.weights(), m.layer1.weights());  // another seed, another map
    EXPECT_EQ(member.class_labels, m.class_labels);
  }
  EXPECT_NE(m.members[0].layer1.weights(), m.members[1].layer1.weights());
  for (std::size_t i = 0; i < toy.frames.size(); ++i) {
    const Prediction e = m.predict(toy.frames[i]);
    const auto a = single.predict(toy.frames[i]).scores;
    const auto b = m.members[0].predict(toy.frames[i]).scores;
    const auto c = m.members[1].predict(toy.frames[i]).scores;
    ASSERT_EQ(e.scores.size(), a.size());
    for (std::size_t j = 0; j < a.size(); ++j)
      EXPECT_NEAR(e.scores[j], (a[j] + b[j] + c[j]) / 3, 1e-12) << i << " " << j;
  }
  EXPECT_EQ(report.training_sequences, training.size());
  EXPECT_LE(report.training_correct, training.size());

  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  ASSERT_EQ(back.members.size(), 2u);
  EXPECT_EQ(back.predict(toy.frames[0]).scores, m.predict(toy.frames[0]).scores);
  EXPECT_EQ(serialise_model(back), bytes);
  PipelineParams two = p;
  two.pyramid_map.threads = two.motion_map.threads = two.readout.threads = 2;
  PipelineParams one_thread = p;
  one_thread.pyramid_map.threads = one_thread.motion_map.threads = one_thread.readout.threads = 1;
  const Model on_two = fit_model(two, toy.topology, training, toy.names);
  const Model on_one = fit_model(one_thread, toy.topology, training, toy.names);
  ASSERT_EQ(on_two.members.size(), on_one.members.size());
  EXPECT_TRUE(on_two.layer1.weights() == on_one.layer1.weights());
  for (std::size_t k = 0; k < on_one.members.size(); ++k) {
    EXPECT_TRUE(on_two.members[k].layer1.weights() == on_one.members[k].layer1.weights()) << k;
    EXPECT_TRUE(on_two.members[k].motion_map.weights() == on_one.members[k].motion_map.weights());
    EXPECT_TRUE(on_two.members[k].readout.state().weights ==
                on_one.members[k].readout.state().weights);
  }

  nlohmann::json doc = payload(bytes);
  doc["ensemble"].erase(doc["ensemble"].begin());
  EXPECT_THROW(deserialise_model(with_payload(bytes, doc), "m.hgg"), DataError);
  nlohmann::json solo = payload(serialise_model(single));
  solo["ensemble"] = payload(bytes)["ensemble"];
  EXPECT_THROW(deserialise_model(with_payload(bytes, solo), "m.hgg"), DataError);
  for (int bad : {0, 65}) {
    PipelineParams q = small_pyramid_params();
    q.pyramid.ensemble = bad;
    EXPECT_THROW(validate(q), std::invalid_argument) << bad;
  }
}

// An ensemble fitted from p: the same file for the same seed, every member's maps the same on
// three threads, and a file that predicts as the model does and writes back the same bytes.
// Returns the model the file loads as.
Model expect_reproducible_ensemble(const PipelineParams& p, const Toy& toy,
                                   const std::vector<LabelledFrames>& training, const Model& m) {
  const std::string bytes = serialise_model(m);
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) == bytes);
  PipelineParams t = p;
  t.pyramid_map.threads = t.motion_map.threads = t.readout.threads = 3;
  const Model threaded = fit_model(t, toy.topology, training, toy.names);
  EXPECT_EQ(threaded.members.size(), m.members.size());
  for (std::size_t k = 0; k < m.members.size() && k < threaded.members.size(); ++k) {
    EXPECT_TRUE(threaded.members[k].layer1.weights() == m.members[k].layer1.weights()) << k;
    EXPECT_TRUE(threaded.members[k].motion_map.weights() == m.members[k].motion_map.weights()) << k;
  }
  Model back = deserialise_model(bytes, "memory");
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_TRUE(serialise_model(back) == bytes);
  return back;
}

// pyramid.ensemble_size_spread: the members' maps at several sizes, spaced evenly around the
// set one, the first member at the middle; the ensemble's parameters stay the set ones, the
// members' their own, and a file keeps both.
TEST(PyramidModel, AnEnsembleSpreadsItsMembersMapSizesAroundTheSetOne) {
  EXPECT_EQ(ensemble_size_offset(0, 5), 0.0);
  EXPECT_EQ(ensemble_size_offset(1, 5), -1.0);
  EXPECT_EQ(ensemble_size_offset(2, 5), -0.5);
  EXPECT_EQ(ensemble_size_offset(3, 5), 0.5);
  EXPECT_EQ(ensemble_size_offset(4, 5), 1.0);
  EXPECT_EQ(ensemble_size_offset(0, 2), -1.0);
  EXPECT_EQ(ensemble_size_offset(1, 2), 1.0);
  EXPECT_THROW(ensemble_size_offset(2, 2), std::invalid_argument);
  EXPECT_THROW(ensemble_size_offset(0, 1), std::invalid_argument);
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.ensemble = 3;
  const Model same = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.ensemble_size_spread = 0.5;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  ASSERT_EQ(m.members.size(), 2u);
  EXPECT_EQ(m.params.pyramid_map.max_neurons, 30);  // the set sizes
  EXPECT_EQ(m.params.motion_map.max_neurons, 20);
  EXPECT_EQ(m.layer1.weights(), same.layer1.weights());  // K odd: the first member's c is 0
  EXPECT_EQ(m.members[0].params.pyramid_map.max_neurons, 15);
  EXPECT_EQ(m.members[0].params.motion_map.max_neurons, 10);
  EXPECT_EQ(m.members[1].params.pyramid_map.max_neurons, 45);
  EXPECT_EQ(m.members[1].params.motion_map.max_neurons, 30);
  for (const Model& member : m.members) {
    EXPECT_LE(member.layer1.size(), member.params.pyramid_map.max_neurons);
    EXPECT_LE(member.motion_map.size(), member.params.motion_map.max_neurons);
  }
  EXPECT_LT(m.members[0].layer1.size(), m.members[1].layer1.size());
  EXPECT_GT(m.members[1].layer1.size(), same.members[1].layer1.size());
  std::size_t correct = 0;
  for (std::size_t i = 0; i < toy.frames.size(); ++i)
    correct += m.predict(toy.frames[i]).label == toy.labels[i];
  EXPECT_GE(correct, 16u);
  const Model back = expect_reproducible_ensemble(p, toy, training, m);
  EXPECT_EQ(back.params.pyramid.ensemble_size_spread, 0.5);
  EXPECT_EQ(back.members[1].params.pyramid_map.max_neurons, 45);
  for (double bad : {-0.1, 0.95}) {
    PipelineParams q = small_pyramid_params();
    q.pyramid.ensemble_size_spread = bad;
    EXPECT_THROW(validate(q), std::invalid_argument) << bad;
  }
}

// pyramid.ensemble_lag_spread: the other members' motion maps over motions of other lags, the
// first member the model it was; each member's file keeps its lag, and a stream, which
// computes one motion a frame, refuses the ensemble by name.
TEST(PyramidModel, AnEnsembleSpreadsItsMembersMotionLags) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.ensemble = 3;
  ASSERT_EQ(p.pyramid.motion_lag, 2);
  const Model same = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.ensemble_lag_spread = 1;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  ASSERT_EQ(m.members.size(), 2u);
  EXPECT_EQ(m.params.pyramid.motion_lag, 2);
  EXPECT_EQ(m.members[0].params.pyramid.motion_lag, 1);  // c = -1
  EXPECT_EQ(m.members[1].params.pyramid.motion_lag, 3);  // c = +1
  EXPECT_EQ(m.layer1.weights(), same.layer1.weights());
  EXPECT_EQ(m.motion_map.weights(), same.motion_map.weights());
  EXPECT_EQ(m.readout.state().weights, same.readout.state().weights);
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(m.members[k].layer1.weights(), same.members[k].layer1.weights()) << k;
    EXPECT_NE(m.members[k].motion_map.weights(), same.members[k].motion_map.weights()) << k;
  }
  // A member predicts with its own lag: its motion map's pyramid is that of its lag's motions.
  bool scores_moved = false;
  for (const auto& f : toy.frames)
    scores_moved = scores_moved || m.predict(f).scores != same.predict(f).scores;
  EXPECT_TRUE(scores_moved);
  const Model back = expect_reproducible_ensemble(p, toy, training, m);
  EXPECT_EQ(back.params.pyramid.ensemble_lag_spread, 1);
  EXPECT_EQ(back.members[1].params.pyramid.motion_lag, 3);
  EXPECT_EQ(deserialise_model(serialise_model(same), "memory").params.pyramid.ensemble_lag_spread,
            0);
  // Refused by name: out of range, not below the lag, without an ensemble or a motion map.
  const auto refused = [](const PipelineParams& q, const std::string& message) {
    try {
      validate(q);
      ADD_FAILURE() << "accepted: " << message;
    } catch (const std::invalid_argument& error) {
      EXPECT_NE(std::string(error.what()).find(message), std::string::npos) << error.what();
    }
  };
  for (const int bad : {-1, 9}) {
    PipelineParams q = p;
    q.pyramid.ensemble_lag_spread = bad;
    refused(q, "ensemble_lag_spread must be in [0, 8]");
  }
  PipelineParams q = p;
  q.pyramid.ensemble_lag_spread = 2;
  refused(q, "ensemble_lag_spread (2) must be below motion_lag (2)");
  q = p;
  q.pyramid.ensemble = 1;
  refused(q, "needs an ensemble of two or more and the motion map");
  q = p;
  q.pyramid.motion = false;
  refused(q, "needs an ensemble of two or more and the motion map");
  try {
    StreamRecogniser r(m);
    ADD_FAILURE() << "a stream recogniser took members of other motion lags";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("pyramid.ensemble_lag_spread"), std::string::npos)
        << error.what();
  }
  StreamRecogniser plain(same);  // one lag: streamable
}

// pyramid.map_frame_spacing: the posture map trains on thinned frames, and nothing else changes
// what it is given: the motion map is the same model bit for bit, the posture map another; the
// fit is the same on any thread count, its file round-trips and keeps the spacing, and
// spacings out of range are refused by name.
TEST(PyramidModel, TheFrameSpacingThinsOnlyThePostureMapsFrames) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.trajectories = true;
  const Model every = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.map_frame_spacing = 1;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  EXPECT_TRUE(m.motion_map.weights() == every.motion_map.weights());
  EXPECT_FALSE(m.layer1.weights() == every.layer1.weights());
  PipelineParams t = p;
  t.pyramid_map.threads = t.motion_map.threads = t.readout.threads = 3;
  const Model threaded = fit_model(t, toy.topology, training, toy.names);
  EXPECT_TRUE(threaded.layer1.weights() == m.layer1.weights());
  EXPECT_EQ(threaded.predict(toy.frames[5]).scores, m.predict(toy.frames[5]).scores);
  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.params.pyramid.map_frame_spacing, 1.0);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_TRUE(serialise_model(back) == bytes);
  expect_values_refused(
      p, {-0.5, 8.5, std::nan("")}, "map_frame_spacing",
      [](PipelineParams& q, double v) { q.pyramid.map_frame_spacing = v; },
      [](const PipelineParams& q) { validate(q); });
}

// pyramid.trajectory_map_scale: the first member's maps, which hold the shared trajectory
// layer's paths, that much larger than the others'; the other members are the models they were,
// the ensemble's parameters keep the set sizes, and a file keeps the scale.
TEST(PyramidModel, TheSharedLayersMapsAloneAreScaled) {
  const Toy toy = make_toy();
  const auto training = toy_with_subjects(toy);
  PipelineParams p = small_pyramid_params();
  p.pyramid.ensemble = 3;
  p.pyramid.trajectories = p.pyramid.shared_trajectories = true;
  const Model same = fit_model(p, toy.topology, training, toy.names);
  p.pyramid.trajectory_map_scale = 2;
  const Model m = fit_model(p, toy.topology, training, toy.names);
  EXPECT_EQ(m.params.pyramid_map.max_neurons, 30);  // the set sizes
  EXPECT_EQ(m.params.motion_map.max_neurons, 20);
  EXPECT_LE(m.layer1.size(), 60);
  EXPECT_LE(m.motion_map.size(), 40);
  EXPECT_GT(m.layer1.size(), same.layer1.size());
  EXPECT_GT(m.motion_map.size(), same.motion_map.size());
  ASSERT_EQ(m.members.size(), 2u);
  for (std::size_t k = 0; k < m.members.size(); ++k) {
    EXPECT_TRUE(m.members[k].layer1.weights() == same.members[k].layer1.weights()) << k;
    EXPECT_TRUE(m.members[k].motion_map.weights() == same.members[k].motion_map.weights()) << k;
  }
  // The paths are over the first member's maps: their winners index its larger posture map.
  int most = 0;
  for (const int w : m.trajectories.posture) most = std::max(most, w);
  EXPECT_LT(most, m.layer1.size());
  PipelineParams t = p;
  t.pyramid_map.threads = t.motion_map.threads = t.readout.threads = 3;
  const Model threaded = fit_model(t, toy.topology, training, toy.names);
  EXPECT_TRUE(threaded.layer1.weights() == m.layer1.weights());
  EXPECT_TRUE(threaded.motion_map.weights() == m.motion_map.weights());
  EXPECT_EQ(threaded.predict(toy.frames[5]).scores, m.predict(toy.frames[5]).scores);
  const std::string bytes = serialise_model(m);
  EXPECT_TRUE(serialise_model(fit_model(p, toy.topology, training, toy.names)) == bytes);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.params.pyramid.trajectory_map_scale, 2.0);
  for (const auto& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  EXPECT_TRUE(serialise_model(back) == bytes);
  for (double bad : {0.2, 8.5}) {
    PipelineParams q = p;
    q.pyramid.trajectory_map_scale = bad;
    EXPECT_THROW(validate(q), std::invalid_argument) << bad;
  }
  PipelineParams alone = p;  // no ensemble: no first member to scale
  alone.pyramid.ensemble = 1;
  try {
    validate(alone);
    ADD_FAILURE() << "trajectory_map_scale without an ensemble was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("trajectory_map_scale"), std::string::npos) << e.what();
  }
}

// preprocess.joint_weight_power: the weights learned from the training frames are in the file,
// and a model read back predicts as the one written; a file whose weights were taken out, or
// whose parameters do not ask for the weights it holds, is refused.
TEST(ModelFile, JointWeightsRoundTripAndMustFitTheirParameters) {
  const Toy toy = make_toy();
  PipelineParams p = small_params(Architecture::gg);
  p.preprocess.joint_weight_power = 1;
  const Model m = fit_model(p, toy.topology, toy.training(), toy.names);
  ASSERT_EQ(static_cast<int>(m.preprocess_stats.joint_weights.size()), toy.topology.joint_count());
  const std::string bytes = serialise_model(m);
  const Model back = deserialise_model(bytes, "memory");
  EXPECT_EQ(back.preprocess_stats, m.preprocess_stats);
  EXPECT_EQ(back.params.preprocess.joint_weight_power, 1);
  for (const Frames& f : toy.frames) EXPECT_EQ(back.predict(f).scores, m.predict(f).scores);
  // The weights change what the model sees.
  const Model plain =
      fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names);
  EXPECT_TRUE(plain.preprocess_stats.joint_weights.empty());
  EXPECT_NE(plain.layer1.weights(), m.layer1.weights());
  expect_stored_only_when_asked(bytes, "preprocess_stats", "joint_weights", "preprocess",
                                "joint_weight_power", "joint weights do not match",
                                "joint_weight_power");
}

TEST(ModelFile, SoundChecksumButUnsoundContentsAreRejected) {
  const Toy toy = make_toy();
  const Model m =
      fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names);
  const std::string bytes = serialise_model(m);
  EXPECT_NO_THROW(deserialise_model(with_payload(bytes, payload(bytes)), "m.hgg"));
  // NaN and infinite weights.
  for (float bad :
       {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
    Model broken = m;
    std::vector<float> w = broken.layer1.weights();
    w[3] = bad;
    broken.layer1.set_weights(w);
    rejects(serialise_model(broken), "not finite");
  }
  // Parameters that training refuses.
  Model sigma = m;
  sigma.params.layer2_activity.sigma = -1;
  rejects(serialise_model(sigma), "sigma");
  sigma.params.layer2_activity.sigma = std::numeric_limits<double>::quiet_NaN();
  rejects(serialise_model(sigma), "sigma");
  // The reserved header bytes.
  std::string reserved = bytes;
  reserved[13] = 1;
  rejects(reserved, "reserved");
  // A declared grid larger than its weights is refused before it is allocated.
  nlohmann::json doc = payload(bytes);
  doc["layer1"]["rows"] = 5000;
  doc["layer1"]["cols"] = 5000;
  rejects(with_payload(bytes, doc), "does not fit its");
  doc = payload(bytes);
  doc["layer1"]["rows"] = 4294967297ull;
  rejects(with_payload(bytes, doc), "is not a size");
  // A payload nested a million arrays deep (0x81: an array of one) is refused, not recursed
  // into until the stack overflows.
  std::vector<std::uint8_t> deep(1000000, 0x81);
  deep.push_back(0xf6);
  rejects(with_payload(bytes, deep), "nested more than");
}

// pyramid.side_modes' targets in a file: each a class of the read-out's, ascending, every class
// at least once, as many as the weights' rows.
TEST(ModelFile, ReadoutTargetsThatDoNotFitItsClassesAreRejected) {
  Toy toy = make_toy();
  for (int& l : toy.labels) l = l == 2 ? 1 : 0;  // one arm or the other: two modes
  toy.names = {"an arm", "legs"};
  PipelineParams p = small_pyramid_params();
  p.pyramid.side_modes = true;
  const std::string bytes =
      serialise_model(fit_model(p, toy.topology, toy_with_subjects(toy), toy.names));
  nlohmann::json doc = payload(bytes);
  ASSERT_EQ(doc["readout"]["target_class"], nlohmann::json({0, 0, 1}));
  EXPECT_NO_THROW(deserialise_model(with_payload(bytes, doc), "m.hgg"));
  for (const nlohmann::json& bad : {nlohmann::json({0, 1, 0}), nlohmann::json({0, 0, 2}),
                                    nlohmann::json({1, 1, 1}), nlohmann::json::array()}) {
    doc["readout"]["target_class"] = bad;
    rejects(with_payload(bytes, doc), "targets' classes");
  }
  doc["readout"]["target_class"] = {0, 1};  // the weights are three targets'
  rejects(with_payload(bytes, doc), "read-out weights");
}

TEST(ModelFile, ATopologyThatDoesNotFitIsRejected) {
  const Toy toy = make_toy();
  Model m = fit_model(small_params(Architecture::gg), toy.topology, toy.training(), toy.names);
  Model broken = m;
  broken.topology.bones.pop_back();  // no longer a tree
  EXPECT_THROW(deserialise_model(serialise_model(broken), "m.hgg"), DataError);
  Model other = m;
  other.topology = florence_topology();  // a valid tree, but 15 joints for a 20-joint layer 1
  try {
    deserialise_model(serialise_model(other), "m.hgg");
    ADD_FAILURE() << "accepted a model whose topology does not fit layer 1";
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find("bone lengths do not match"), std::string::npos)
        << e.what();
  }
}

TEST(Config, EveryParameterRoundTripsAndUnknownKeysAreRejected) {
  PipelineParams p = small_params(Architecture::som);
  p.preprocess.attention = AttentionMode::mask;
  p.layer2_gg.init = InitMode::samples;
  const PipelineParams back = apply_config(PipelineParams{}, to_json(p));
  EXPECT_EQ(to_json(back), to_json(p));
  EXPECT_EQ(back.layer1_som, p.layer1_som);
  EXPECT_EQ(apply_override(p, "layer1_gg.epochs=7").layer1_gg.epochs, 7);
  EXPECT_EQ(apply_override(p, "preprocess.attention=part").preprocess.attention,
            AttentionMode::part);
  EXPECT_EQ(apply_override(p, "architecture=gg").architecture, Architecture::gg);
  EXPECT_THROW(apply_override(p, "layer1_gg.epoch=7"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "layer3.epochs=7"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "layer1_gg.epochs=many"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "layer1_gg.epochs=1.5"), std::invalid_argument);
  // Integers past their field's range are refused, not wrapped (4294967297 was once 1).
  EXPECT_THROW(apply_override(p, "layer1_gg.epochs=4294967297"), std::invalid_argument);
  // Found by fuzz_set: a value that is not UTF-8 became a JSON string, and the error message's
  // dump of it threw the JSON library's type_error, which nothing caught (std::terminate).
  for (const char* bad : {"layer1_gg.insertion_interval=\x84\x84\x84\x84\x84"
                          "0",
                          "preprocess.frame=heading\xed\xa0\x80", "layer\xff.epochs=3"}) {
    try {
      (void)apply_override(p, bad);
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("not UTF-8 text"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(apply_override(p, "preprocess.frame=heading").preprocess.frame,
            apply_override(p, "preprocess.frame=\"heading\"").preprocess.frame);
  EXPECT_THROW(apply_override(p, "readout.folds=-9999999999"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "layer1_gg.epochs=18446744073709551616"), std::invalid_argument);
  EXPECT_EQ(apply_override(p, "layer1_gg.epochs=2147483647").layer1_gg.epochs, 2147483647);
  EXPECT_THROW(apply_override(p, "preprocess.attention=all"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "noequals"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "layer1_gg.epochs=" + std::string(100000, '[')),
               std::invalid_argument);
  // The body frame and the scaling, with the names of earlier versions still read.
  EXPECT_EQ(apply_override(p, "preprocess.frame=heading").preprocess.frame, BodyFrame::heading);
  EXPECT_EQ(apply_override(p, "preprocess.ego=false").preprocess.frame, BodyFrame::camera);
  EXPECT_EQ(apply_override(p, "preprocess.ego=true").preprocess.frame, BodyFrame::ego);
  EXPECT_EQ(apply_override(p, "preprocess.scale=body").preprocess.scale, ScaleMode::body);
  EXPECT_EQ(apply_override(p, "preprocess.scale=false").preprocess.scale, ScaleMode::none);
  EXPECT_EQ(apply_override(p, "preprocess.scale=true").preprocess.scale, ScaleMode::links);
  EXPECT_THROW(apply_override(p, "preprocess.frame=torso"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "preprocess.ego=heading"), std::invalid_argument);
  EXPECT_THROW(
      apply_config(p, nlohmann::json::parse(R"({"preprocess": {"ego": true, "frame": "ego"}})")),
      std::invalid_argument);
  EXPECT_THROW(validate(apply_override(p, "preprocess.vertical_snap_deg=120")),
               std::invalid_argument);
  EXPECT_EQ(to_json(p)["preprocess"]["frame"], "ego");
  EXPECT_FALSE(to_json(p)["preprocess"].contains("ego"));
  // The baselines' parameters, the same way.
  const BaselineParams b = default_baseline_params();
  EXPECT_EQ(b.preprocess.frame, BodyFrame::heading);
  EXPECT_EQ(b.preprocess.scale, ScaleMode::body);
  EXPECT_EQ(to_json(apply_config(BaselineParams{}, to_json(b))), to_json(b));
  EXPECT_EQ(apply_override(b, "dtw.band=0.1").dtw.band, 0.1);
  EXPECT_EQ(apply_override(b, "linear.kernel=rbf").linear.readout.kernel, LinearKernel::rbf);
  EXPECT_EQ(apply_override(b, "preprocess.frame=camera").preprocess.frame, BodyFrame::camera);
  // Each baseline's own: DTW 1-NN weighs the joints (baseline-variants), the SVM, which
  // standardises every feature, does not; another name is refused.
  EXPECT_EQ(b.preprocess.joint_weight_power, 0);
  EXPECT_EQ(default_baseline_params("dtw-1nn").preprocess.joint_weight_power, 1);
  EXPECT_EQ(to_json(default_baseline_params("linear")), to_json(b));
  EXPECT_THROW(default_baseline_params("svm"), std::invalid_argument);
  EXPECT_EQ(apply_override(b, "preprocess.joint_weight_power=0.5").preprocess.joint_weight_power,
            0.5);
  EXPECT_THROW(validate(apply_override(p, "preprocess.joint_weight_power=5").preprocess),
               std::invalid_argument);
  EXPECT_THROW(apply_override(b, "layer1_gg.epochs=3"), std::invalid_argument);
  EXPECT_THROW(apply_override(b, "dtw.bandwidth=3"), std::invalid_argument);
  EXPECT_THROW(apply_override(b, "linear.c=-1"), std::invalid_argument);
  EXPECT_THROW(apply_override(b, "dtw.threads=-2"), std::invalid_argument);
  // The former read-out solver's keys, as files written with it hold them, still load; asking
  // that solver for anything else is an error, not a setting silently dropped.
  const auto older =
      nlohmann::json::parse(R"({"readout": {"tolerance": 0.001, "max_epochs": 1000, "c": 0.5}})");
  EXPECT_EQ(apply_config(p, older).readout.c, 0.5);
  EXPECT_EQ(apply_config(p, older).readout.max_steps, ReadoutParams{}.max_steps);
  EXPECT_FALSE(
      to_json(apply_config(small_pyramid_params(), older))["readout"].contains("tolerance"));
  EXPECT_THROW(apply_override(p, "readout.tolerance=1e-9"), std::invalid_argument);
  EXPECT_THROW(apply_override(p, "readout.max_epochs=5"), std::invalid_argument);
  EXPECT_THROW(LinearReadout{apply_override(p, "readout.max_steps=0").readout},
               std::invalid_argument);
  EXPECT_EQ(apply_override(b, "linear.seed=7").linear.readout.c, b.linear.readout.c);
  EXPECT_EQ(apply_override(b, "linear.max_epochs=1000").linear.readout.c, b.linear.readout.c);
  EXPECT_THROW(apply_override(b, "linear.tolerance=0.5"), std::invalid_argument);
  EXPECT_THROW(apply_override(b, "linear.loss=hinge"), std::invalid_argument);
  EXPECT_EQ(override_section("dtw.band=0.1"), "dtw");
  const PipelineParams paper = paper_params("msr", "P2", Architecture::gg);
  EXPECT_EQ(paper.layer1_gg.max_neurons, 2500);
  EXPECT_EQ(paper.layer1_som.rows * paper.layer1_som.cols, 2500);
  EXPECT_EQ(paper_params("msr", "P1", Architecture::som).layer1_som.epochs, 1300);
  EXPECT_EQ(paper_params("florence", "all", Architecture::som).layer2_som.epochs, 1600);
}

TEST(Splits, ProtocolsAreStratifiedDisjointAndReproducible) {
  Dataset d;
  d.name = "toy";
  d.class_names = {"a", "b"};
  for (int i = 0; i < 40; ++i) {
    Sequence s;
    s.id = "s" + std::to_string(i);
    s.label = i % 2;
    s.subject = 1 + i % 4;
    d.sequences.push_back(s);
  }
  const Split r = make_split(d, "all", "rand25", 3);
  ASSERT_EQ(r.folds.size(), 1u);
  EXPECT_EQ(r.folds[0].test.size(), 10u);  // 5 of each class
  EXPECT_EQ(r.folds[0].train.size(), 30u);
  EXPECT_EQ(make_split(d, "all", "rand25", 3).folds[0].test, r.folds[0].test);
  EXPECT_NE(make_split(d, "all", "rand25", 4).folds[0].test, r.folds[0].test);
  for (const auto& id : r.folds[0].test)
    EXPECT_EQ(std::count(r.folds[0].train.begin(), r.folds[0].train.end(), id), 0);
  const Split cs = make_split(d, "all", "cs", 0);
  for (const auto* s : select(d, cs.folds[0].test)) EXPECT_EQ(s->subject % 2, 0);
  EXPECT_EQ(make_split(d, "all", "loso", 0).folds.size(), 4u);
  EXPECT_THROW(make_split(d, "all", "kfold", 0), std::invalid_argument);
  // rand25-cv10: the same test set as rand25, and ten disjoint validation parts covering the rest.
  const Split cv = make_split(d, "all", "rand25-cv10", 3);
  ASSERT_EQ(cv.folds.size(), 10u);
  std::vector<std::string> validated;
  for (const auto& f : cv.folds) {
    EXPECT_EQ(f.test, r.folds[0].test);
    EXPECT_EQ(f.validation.size(), 3u);
    EXPECT_EQ(f.train.size(), 27u);
    for (const auto& id : f.validation) {
      EXPECT_EQ(std::count(f.train.begin(), f.train.end(), id), 0);
      validated.push_back(id);
    }
  }
  std::sort(validated.begin(), validated.end());
  EXPECT_EQ(validated, r.folds[0].train);
  // cs-all over 4 subjects: C(4,2) = 6 folds, each training on two subjects.
  const Split all = make_split(d, "all", "cs-all", 0);
  ASSERT_EQ(all.folds.size(), 6u);
  std::set<std::set<int>> seen;
  for (const auto& f : all.folds) {
    std::set<int> subjects;
    for (const auto* q : select(d, f.train)) subjects.insert(q->subject);
    for (const auto* q : select(d, f.test)) EXPECT_EQ(subjects.count(q->subject), 0u);
    EXPECT_EQ(subjects.size(), 2u);
    seen.insert(subjects);
  }
  EXPECT_EQ(seen.size(), 6u);
  EXPECT_EQ(*seen.begin(), (std::set<int>{1, 2}));
  const Scores sc = score({0, 0, 1, 1}, {0, 1, 1, 1}, {0, 1});
  EXPECT_DOUBLE_EQ(sc.accuracy(), 0.75);
  EXPECT_EQ(sc.per_class_accuracy(), (std::vector<double>{0.5, 1.0}));
  EXPECT_EQ(sc.confusion[0][1], 1);
}

// The real pipeline on real data, with epochs cut to keep the suite fast (the full paper
// parameters are measured in the issue notes, not here).
// The pyramid architecture on Florence3D leave-one-subject-out, every other fold (the even
// ones: five subjects held out in turn; half the cost, under the sanitizers too): over all ten
// folds the paper's GG scores 63.1 % (docs/RESULTS.md) and the pyramid 93.2 % (docs/MODEL.md,
// with its hand map since 2026-12-24 and mirror images since 2026-12-25; on these five folds
// pooled 92.7 %, 90.8 before the mirror images, 89.9 before the hand map); the
// floor is far above what the paper's pipeline reaches, so it fails if the pooled activity or
// the read-out is switched off.
TEST(RealAccuracy, PyramidFlorenceLosoAboveWhatThePapersGGReaches) {
  HGG_REQUIRE_REAL_DATA();
  const Dataset d = load_dataset({"florence", test::data_root(), "all", ""});
  const Split split = make_split(d, "all", "loso", 0);
  long correct = 0, total = 0;
  for (std::size_t f = 0; f < split.folds.size(); f += 2) {
    const Fold& fold = split.folds[f];
    std::vector<LabelledFrames> train;
    for (const auto* s : select(d, fold.train)) train.push_back({&s->frames, s->label, s->subject});
    const Model m = fit_model(paper_params("florence", "all", Architecture::pyramid), d.topology,
                              train, d.class_names);
    // The defaults' hand map: each side leads over a tenth of Florence3D's training sequences.
    EXPECT_GT(m.hand_map.size(), 0) << "fold " << f;
    for (const Model& k : m.members) EXPECT_GT(k.hand_map.size(), 0);
    // And the mirror images, behind the same gate.
    EXPECT_TRUE(m.params.pyramid.mirror) << "fold " << f;
    for (const auto* s : select(d, fold.test)) {
      correct += m.predict(s->frames).label == s->label;
      ++total;
    }
  }
  const double accuracy = static_cast<double>(correct) / static_cast<double>(total);
  RecordProperty("accuracy", std::to_string(accuracy));
  std::printf("pyramid, Florence3D loso (even folds pooled): test accuracy %.4f\n", accuracy);
  EXPECT_GE(accuracy, 0.80);  // chance is 0.11; the paper's GG: 0.63
}

TEST(RealAccuracy, MsrP1Rand25Seed0) {
  HGG_REQUIRE_REAL_DATA();
  const Dataset d = select_subset(load_dataset({"msr", test::data_root(), "all", ""}), "P1");
  const Split split = make_split(d, "P1", "rand25", 0);
  PipelineParams p = paper_params("msr", "P1", Architecture::gg);
  p.layer1_gg.epochs = 30;
  p.layer2_gg.epochs = 60;
  std::vector<LabelledFrames> train;
  for (const auto* s : select(d, split.folds[0].train)) train.push_back({&s->frames, s->label});
  const Model m = fit_model(p, d.topology, train, d.class_names);
  long correct = 0;
  const auto test = select(d, split.folds[0].test);
  for (const auto* s : test) correct += m.predict(s->frames).label == s->label;
  const double accuracy = static_cast<double>(correct) / static_cast<double>(test.size());
  RecordProperty("accuracy", std::to_string(accuracy));
  std::printf("MSR-P1 rand25 seed 0 (30/60 epochs): test accuracy %.4f\n", accuracy);
  EXPECT_GE(accuracy, 0.55);  // chance is 0.10
}

}  // namespace
}  // namespace hgg
