// Online recognition: the segmentation metrics, the recogniser's decisions and bounds, the
// stream's training material, and the pieces of the pyramid it is built from.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <streambuf>

#include "hgg/activity_pyramid.h"
#include "hgg/config.h"
#include "hgg/eval.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/stream.h"
#include "test_support.h"

namespace hgg {
namespace {

// ---- metrics -------------------------------------------------------------------------------

TEST(SegmentationMetrics, SegmentsAndFramesAreInverse) {
  const std::vector<int> labels{-1, 2, 2, 0, 0, 0, -1, -1, 2, 1};
  const auto s = segments_of(labels);
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s[0], (LabelledSegment{1, 2, 2}));
  EXPECT_EQ(s[1], (LabelledSegment{3, 5, 0}));
  EXPECT_EQ(s[2], (LabelledSegment{8, 8, 2}));
  EXPECT_EQ(s[3], (LabelledSegment{9, 9, 1}));
  EXPECT_EQ(frames_of(s, labels.size()), labels);
  EXPECT_TRUE(segments_of({}).empty());
  EXPECT_THROW(frames_of({{3, 10, 1}}, 10), std::invalid_argument);
}

TEST(SegmentationMetrics, F1CountsMatchesByIoUOnceEach) {
  // Truth: [0,9] label 1, [10,19] label 2. Predicted: [0,7] label 1 (IoU 0.8), [8,9] label 1
  // (IoU 0.2 with the same true segment), [12,25] label 2 (IoU 8 / 16 = 0.5).
  const std::vector<LabelledSegment> truth{{0, 9, 1}, {10, 19, 2}};
  const std::vector<LabelledSegment> pred{{0, 7, 1}, {8, 9, 1}, {12, 25, 2}};
  const F1Counts at10 = segmental_f1(truth, pred, 0.10);
  EXPECT_EQ(at10.true_positives, 2);  // the second piece of label 1 finds its truth taken
  EXPECT_EQ(at10.false_positives, 1);
  EXPECT_EQ(at10.false_negatives, 0);
  EXPECT_NEAR(at10.f1(), 100.0 * 4 / 5, 1e-12);
  const F1Counts at50 = segmental_f1(truth, pred, 0.50);
  EXPECT_EQ(at50.true_positives, 2);  // 0.5 reaches 0.5
  const F1Counts at75 = segmental_f1(truth, pred, 0.75);
  EXPECT_EQ(at75.true_positives, 1);
  EXPECT_EQ(at75.false_positives, 2);
  EXPECT_EQ(at75.false_negatives, 1);
  // A label that is wrong is never a match, whatever the overlap.
  EXPECT_EQ(segmental_f1(truth, {{0, 9, 2}}, 0.1).true_positives, 0);
  F1Counts sum = at10;
  sum += at75;
  EXPECT_EQ(sum.true_positives, 3);
  EXPECT_EQ(F1Counts{}.f1(), 0.0);
}

TEST(SegmentationMetrics, EditScoreAndDelays) {
  const std::vector<LabelledSegment> truth{{0, 4, 1}, {5, 9, 2}, {10, 14, 3}};
  EXPECT_DOUBLE_EQ(edit_score(truth, truth), 100.0);
  EXPECT_NEAR(edit_score(truth, {{0, 9, 1}, {10, 14, 3}}), 100.0 * 2 / 3, 1e-12);  // one deletion
  EXPECT_NEAR(edit_score(truth, {{0, 2, 1}, {3, 4, 4}, {5, 9, 2}, {10, 14, 3}}), 75.0, 1e-12);
  EXPECT_DOUBLE_EQ(edit_score({}, {}), 100.0);
  EXPECT_DOUBLE_EQ(edit_score(truth, {}), 0.0);
  std::vector<int> decided(15, -1);
  for (int f = 2; f < 7; ++f) decided[static_cast<std::size_t>(f)] = 1;   // label 1 late by 2
  for (int f = 7; f < 10; ++f) decided[static_cast<std::size_t>(f)] = 2;  // label 2 late by 2
  const auto d = detection_delays(truth, decided);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0], 2);
  EXPECT_EQ(d[1], 2);
  EXPECT_EQ(d[2], -1);  // never decided inside its segment
  EXPECT_THROW(detection_delays(truth, std::vector<int>(10, 1)), std::invalid_argument);
}

// ---- the pieces ----------------------------------------------------------------------------

TEST(StreamPieces, PoolingTheActivitiesIsTheActivityPyramid) {
  NeuronGrid g(3, 4, 2);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  for (int i = 0; i < g.size(); ++i) {
    const float w[2] = {u(rng), u(rng)};
    g.set(i, w);
  }
  std::vector<float> x(2 * 23);
  for (float& v : x) v = u(rng);
  PyramidParams p;
  p.pool_time = true;
  const auto a = frame_activities(g, x.data(), 23, 0.7);
  std::vector<double> pooled(pyramid_size(p, 12));
  pool_activities(a.data(), 23, 12, p, pooled.data());
  EXPECT_EQ(pooled, activity_pyramid(g, x.data(), 23, p, 0.7));  // bit for bit
  EXPECT_THROW(frame_activities(g, x.data(), 23, 0.0), std::invalid_argument);
  EXPECT_THROW(pool_activities(a.data(), 0, 12, p, pooled.data()), std::invalid_argument);
}

TEST(StreamPieces, InStreamIsTransformAtTheSequencesOwnSize) {
  HGG_REQUIRE_REAL_DATA();
  const Dataset d = load_dataset({"utkinect", test::data_root(), "all", ""});
  PreprocessParams params;
  params.frame = BodyFrame::heading;
  params.scale = ScaleMode::body;
  Preprocessor pre(d.topology, params);
  std::vector<const Frames*> training;
  for (const auto& s : d.sequences) training.push_back(&s.frames);
  pre.fit(training);
  const Frames& f = d.sequences[3].frames;
  const EgoResult framed = pre.in_frame(f);
  const double size = body_size(framed.frames, d.topology);
  const Preprocessed a = pre.transform(f), b = pre.in_stream(framed, size);
  EXPECT_EQ(a.kept_rows, b.kept_rows);
  EXPECT_TRUE(a.features.isApprox(b.features, 1e-12));
  EXPECT_EQ(pre.in_stream(framed, 0.0).features.rows(), 0);  // no size: nothing kept
  params.attention = AttentionMode::part;
  Preprocessor attending(d.topology, params);
  attending.fit(training);
  EXPECT_THROW(attending.in_stream(framed, size), std::invalid_argument);
  params.attention = AttentionMode::none;
  params.canonical_side = true;  // one decision for a whole sequence: not a stream's
  Preprocessor siding(d.topology, params);
  siding.fit(training);
  EXPECT_THROW(siding.in_stream(framed, size), std::invalid_argument);
}

TEST(StreamPieces, TrainingSetHasTheActionsAndPiecesOfTheGaps) {
  Recording r;
  r.id = "r";
  r.subject = 4;
  r.frames = Frames::Random(40, 6);
  r.actions = {{5, 14, 0}, {20, 29, 1}};  // median action 10 frames
  const auto set = stream_training_set({&r}, 7);
  // Actions 10 + 10; gaps [0,4] (5 frames: one piece), [15,19] (one), [30,39] (one of 10).
  ASSERT_EQ(set.size(), 5u);
  EXPECT_EQ(set[0].label, 0);
  EXPECT_EQ(set[1].label, 1);
  EXPECT_TRUE(set[0].frames.isApprox(r.frames.middleRows(5, 10)));
  for (std::size_t i = 2; i < set.size(); ++i) {
    EXPECT_EQ(set[i].label, 7);
    EXPECT_EQ(set[i].subject, 4);
  }
  EXPECT_EQ(set[2].frames.rows(), 5);
  EXPECT_EQ(set[4].frames.rows(), 10);
  r.actions.push_back({35, 45, 1});
  EXPECT_THROW(stream_training_set({&r}, 7), std::invalid_argument);
  EXPECT_THROW(stream_training_set({}, -1), std::invalid_argument);

  Sequence a, b;
  a.frames = Frames::Random(3, 6);
  a.label = 2;
  b.frames = Frames::Random(4, 6);
  b.label = 5;
  const Recording c = concatenate_sequences({&a, &b}, "ab");
  EXPECT_EQ(c.frames.rows(), 7);
  ASSERT_EQ(c.actions.size(), 2u);
  EXPECT_EQ(c.actions[1], (LabelledSegment{3, 6, 5}));
  EXPECT_TRUE(c.frames.bottomRows(4).isApprox(b.frames));
}

TEST(StreamParamsCheck, RejectsEachBadField) {
  for (const char* bad : {"window", "stride", "min_frames", "none_threshold", "size_horizon",
                          "segment_shift", "confident", "shift_fraction", "none_weight"}) {
    StreamParams p;
    const std::string b = bad;
    if (b == "window") p.windows = {10, 0};
    if (b == "stride") p.stride = 0;
    if (b == "min_frames") p.min_frames = 0;
    if (b == "none_threshold") p.none_threshold = 1.0;
    if (b == "size_horizon") p.size_horizon = 0;
    if (b == "segment_shift") p.segment_shift = -2;
    if (b == "confident") p.confident = p.none_threshold;  // must exceed it
    if (b == "shift_fraction") p.shift_fraction = 2.5;
    if (b == "none_weight") p.none_weight = -0.5;
    try {
      validate(p);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(b), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(validate(StreamParams{}));
  StreamParams high;
  high.confident = 1.5;
  EXPECT_THROW(validate(high), std::invalid_argument);
  high.confident = 1.0;
  EXPECT_NO_THROW(validate(high));
}

// ---- the recogniser on real recordings -----------------------------------------------------

const std::vector<std::string>& utk_names_with_none() {
  static const std::vector<std::string> names{"walk",      "sitDown",   "standUp", "pickUp",
                                              "carry",     "throw",     "push",    "pull",
                                              "waveHands", "clapHands", "none"};
  return names;
}

// Small pyramid models over UTKinect subjects 1-5's recordings: with their gaps as a class
// "none" (the way utkinect-stream trains), or of their actions alone.
Model small_stream_model(bool with_gaps, double side_margin = -1) {
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  std::vector<const Recording*> training;
  for (const auto& r : recordings)
    if (r.subject <= 5) training.push_back(&r);
  PipelineParams p = paper_params("utkinect", "all", Architecture::pyramid);
  p.pyramid.ensemble = 1;  // one small model; the Python stream test streams the defaults' five
  p.pyramid.trajectories = false;  // a stream is scored by the read-out alone
  p.pyramid_map.max_neurons = 60;
  p.pyramid_map.epochs = 12;
  p.motion_map.max_neurons = 40;
  p.motion_map.epochs = 12;
  p.seed = 3;
  if (side_margin >= 0) {  // canonical_side at that margin
    p.preprocess.canonical_side = true;
    p.preprocess.side_margin = side_margin;
  }
  auto set = stream_training_set(training, 10);
  if (!with_gaps)
    set.erase(std::remove_if(set.begin(), set.end(), [](const auto& s) { return s.label == 10; }),
              set.end());
  return fit_model(p, utkinect_topology(), std::move(set), utk_names_with_none());
}
const Model& stream_model() {
  static const Model model = small_stream_model(true);
  return model;
}

// Every decision of a stream, frame by frame, and its closed segments.
struct StreamRun {
  std::vector<StreamDecision> decisions;
  std::vector<StreamSegment> segments;
};
StreamRun run_stream(StreamRecogniser& r, const Frames& frames) {
  StreamRun out;
  for (Eigen::Index t = 0; t < frames.rows(); ++t) {
    auto d = r.push(frames.row(t).data(), static_cast<std::size_t>(frames.cols()));
    out.decisions.insert(out.decisions.end(), d.begin(), d.end());
  }
  auto d = r.finish();
  out.decisions.insert(out.decisions.end(), d.begin(), d.end());
  out.segments = r.take_segments();
  return out;
}

TEST(StreamRecogniser, RecognisesAStreamOfTrainingActionsSegmentBySegment) {
  HGG_REQUIRE_REAL_DATA();
  // A model of the actions alone (none is then a weak leader): UTKinect's gaps hold walking,
  // so that with them as a class walk and carry look like none part of the way
  // (docs/STREAMING.md).
  const Model m = small_stream_model(false);
  ASSERT_EQ(m.length_percentiles.size(), 5u);
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  // The training recording's actions at least as long as the longest window, one after
  // another, without gaps.
  const Recording& r = recordings[2];  // s02_e01
  ASSERT_LE(r.subject, 5);
  std::vector<Sequence> actions;
  for (const auto& a : r.actions) {
    if (a.end - a.start + 1 < static_cast<std::size_t>(m.length_percentiles[2])) continue;
    Sequence s;
    s.label = a.label;
    s.frames = r.frames.middleRows(static_cast<Eigen::Index>(a.start),
                                   static_cast<Eigen::Index>(a.end - a.start + 1));
    actions.push_back(std::move(s));
  }
  std::vector<const Sequence*> order;
  for (const auto& s : actions) order.push_back(&s);
  const Recording stream = concatenate_sequences(order, "training actions");
  StreamRecogniser rec(m);
  const StreamRun run = run_stream(rec, stream.frames);
  ASSERT_EQ(run.decisions.size(), static_cast<std::size_t>(stream.frames.rows()));
  for (std::size_t t = 0; t < run.decisions.size(); ++t) EXPECT_EQ(run.decisions[t].frame, t);
  std::vector<LabelledSegment> predicted;
  for (const auto& s : run.segments) {
    EXPECT_LE(s.start, s.end);
    EXPECT_LT(s.end, static_cast<std::size_t>(stream.frames.rows()));
    EXPECT_NE(s.name, "none");
    predicted.push_back({s.start, s.end, s.label});
  }
  const double edit = edit_score(stream.actions, predicted);
  const double f1 = segmental_f1(stream.actions, predicted, 0.5).f1();
  EXPECT_GE(edit, 70.0);
  EXPECT_GE(f1, 60.0);
  // The same frames again give the same decisions: finish() started the recogniser afresh.
  const StreamRun again = run_stream(rec, stream.frames);
  ASSERT_EQ(again.decisions.size(), run.decisions.size());
  for (std::size_t t = 0; t < run.decisions.size(); ++t) {
    EXPECT_EQ(again.decisions[t].label, run.decisions[t].label);
    EXPECT_EQ(again.decisions[t].score, run.decisions[t].score);
  }
}

// relabel: each closed segment classified again as a whole sequence; its frame decisions are
// those without it, its segments never name none, never repeat a label back to back (one
// action, not two), and recognise the stream of training actions at least as well.
TEST(StreamRecogniser, RelabelClassifiesEachClosedSegmentAsAWholeSequence) {
  HGG_REQUIRE_REAL_DATA();
  const Model m = small_stream_model(false);
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Recording& r = recordings[2];  // s02_e01, a training recording of the model
  StreamRecogniser plain(m);
  StreamParams p;
  p.relabel = true;
  StreamRecogniser relabelled(m, p);
  const StreamRun a = run_stream(plain, r.frames), b = run_stream(relabelled, r.frames);
  ASSERT_EQ(a.decisions.size(), b.decisions.size());
  for (std::size_t t = 0; t < a.decisions.size(); ++t)
    EXPECT_EQ(a.decisions[t].label, b.decisions[t].label) << t;
  ASSERT_FALSE(b.segments.empty());
  std::vector<LabelledSegment> pa, pb;
  for (const auto& s : a.segments) pa.push_back({s.start, s.end, s.label});
  for (std::size_t i = 0; i < b.segments.size(); ++i) {
    const StreamSegment& s = b.segments[i];
    EXPECT_NE(s.name, "none");
    EXPECT_GE(s.score, 0.0);
    EXPECT_LE(s.score, 1.0);
    if (i > 0) {
      EXPECT_LT(b.segments[i - 1].end, s.start);
      EXPECT_FALSE(b.segments[i - 1].label == s.label && b.segments[i - 1].end + 1 >= s.start)
          << "segments " << i - 1 << " and " << i << " are one action";
    }
    pb.push_back({s.start, s.end, s.label});
  }
  // On a recording the model was trained on, whole segments are classified as they were taught.
  const auto truth = r.actions;
  EXPECT_GE(segmental_f1(truth, pb, 0.5).f1(), segmental_f1(truth, pa, 0.5).f1());
  EXPECT_GE(segmental_f1(truth, pb, 0.5).f1(), 50.0);
}

// A model with a trajectory layer streams by its read-out alone, with the read-out's own
// calibration: the same decisions as without the layer, whose scores a window never sees.
TEST(StreamRecogniser, ATrajectoryLayerIsLeftToSegmentedSequences) {
  HGG_REQUIRE_REAL_DATA();
  const Model& plain = stream_model();
  Model with = plain;
  with.params.pyramid.trajectories = true;
  TrajectoryMemory& t = with.trajectories;
  t.class_count = static_cast<int>(plain.readout.state().classes.size());
  t.starts.push_back(0);
  for (int c = 0; c < t.class_count; ++c) {  // one path of two frames per class
    t.posture.insert(t.posture.end(), {c % plain.layer1.size(), 0});
    t.motion.insert(t.motion.end(), {0, c % plain.motion_map.size()});
    t.starts.push_back(t.posture.size());
    t.classes.push_back(c);
  }
  t.weight = 4;
  t.scale = 1;
  t.calibration = {3.0, 0.2};
  t.tables = trajectory_tables(plain.layer1, plain.motion_map);
  EXPECT_EQ(with.calibration().temperature, 3.0);
  EXPECT_EQ(with.readout_calibration().temperature, plain.calibration().temperature);
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames frames = recordings[1].frames.topRows(150);
  EXPECT_NE(with.predict(frames).scores, plain.predict(frames).scores);
  StreamRecogniser a(plain), b(with);
  const StreamRun ra = run_stream(a, frames), rb = run_stream(b, frames);
  ASSERT_EQ(ra.decisions.size(), rb.decisions.size());
  for (std::size_t i = 0; i < ra.decisions.size(); ++i) {
    EXPECT_EQ(ra.decisions[i].label, rb.decisions[i].label) << i;
    EXPECT_EQ(ra.decisions[i].score, rb.decisions[i].score) << i;
  }
}

// canonical_side, decided window by window: with a margin of 0 every window is scored as its
// more-moving side on the right, so that a recording and its mirror image are one stream to
// the recogniser (up to the rounding of mirroring twice) once a window holds two frames; a
// model without it tells them apart.
TEST(StreamRecogniser, TheCanonicalSideIsDecidedOverEachWindow) {
  HGG_REQUIRE_REAL_DATA();
  const Model sided = small_stream_model(true, 0.0);
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames frames = recordings[12].frames.topRows(400);  // a test subject's
  ASSERT_GT(recordings[12].subject, 5);
  const std::vector<double>& v = sided.preprocess_stats.vertical;
  ASSERT_EQ(v.size(), 3u);
  const Frames mirrored =
      mirror_frames(frames, mirror_partners(sided.topology), Eigen::Vector3d(v[0], v[1], v[2]));
  const auto differing = [&](const Model& m) {
    StreamRecogniser a(m), b(m);
    const StreamRun ra = run_stream(a, frames), rb = run_stream(b, mirrored);
    EXPECT_EQ(ra.decisions.size(), rb.decisions.size());
    std::size_t labels = 0;
    double score = 0;
    // From the second frame on: a window of one frame has no movement, so no side.
    for (std::size_t i = 1; i < std::min(ra.decisions.size(), rb.decisions.size()); ++i) {
      labels += ra.decisions[i].label != rb.decisions[i].label;
      score = std::max(score, std::abs(ra.decisions[i].score - rb.decisions[i].score));
    }
    return std::make_pair(labels, score);
  };
  const auto [labels, score] = differing(sided);
  EXPECT_EQ(labels, 0u);
  EXPECT_LT(score, 1e-6);
  const auto [plain_labels, plain_score] = differing(stream_model());
  EXPECT_GT(plain_score, 1e-3);
  (void)plain_labels;
}

// confident: with a hysteresis no label can pass in one recording, a label becomes current
// only where its probability reaches `confident`, and at once; off, nothing does.
TEST(StreamRecogniser, AConfidentLeaderBecomesCurrentAtOnce) {
  HGG_REQUIRE_REAL_DATA();
  const Model& m = stream_model();
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames& frames = recordings[12].frames;  // a test subject's whole recording
  StreamParams slow;
  slow.min_frames = 100000;
  StreamRecogniser off(m, slow);
  EXPECT_TRUE(run_stream(off, frames).segments.empty());
  for (const double c : {0.4, 0.6}) {
    StreamParams sure = slow;
    sure.confident = c;
    StreamRecogniser on(m, sure);
    const StreamRun run = run_stream(on, frames);
    EXPECT_FALSE(run.segments.empty()) << c;
    std::size_t switches = 0;
    for (std::size_t t = 0; t < run.decisions.size(); ++t) {
      const int before = t > 0 ? run.decisions[t - 1].label : -1;
      if (run.decisions[t].label >= 0 && run.decisions[t].label != before) {
        ++switches;
        EXPECT_GE(run.decisions[t].score, c) << "frame " << t;
      }
    }
    EXPECT_EQ(switches, run.segments.size()) << c;
  }
}

// none_weight: the none class's probability weighted before the leader is found. With a model
// that has the class, the frames decided none fall as the weight falls, and a weight past every
// ratio of probabilities decides every frame none; a model without the class does not change.
TEST(StreamRecogniser, TheNoneWeightMovesFramesBetweenNoneAndTheActions) {
  HGG_REQUIRE_REAL_DATA();
  const Model& m = stream_model();
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames& frames = recordings[12].frames;  // a test subject's whole recording
  const auto nones = [&](const Model& model, double weight) {
    StreamParams p;
    p.none_weight = weight;
    StreamRecogniser r(model, p);
    const StreamRun run = run_stream(r, frames);
    std::vector<int> labels;
    for (const auto& d : run.decisions) labels.push_back(d.label);
    return std::pair{static_cast<std::size_t>(std::count(labels.begin(), labels.end(), -1)),
                     labels};
  };
  const auto [at0, labels0] = nones(m, 0.0);
  const auto [at_half, labels_half] = nones(m, 0.5);
  const auto [at1, labels1] = nones(m, 1.0);
  const auto [at_huge, labels_huge] = nones(m, 1e12);
  EXPECT_LT(at0, at_half);
  EXPECT_LT(at_half, at1);
  EXPECT_EQ(at_huge, labels_huge.size());
  // Below 1, every label the weight changed is an action where none led.
  for (std::size_t t = 0; t < labels1.size(); ++t) {
    if (labels_half[t] != labels1[t] && labels1[t] >= 0) {
      EXPECT_GE(labels_half[t], 0) << t;
    }
  }
  const Model actions = small_stream_model(false);
  EXPECT_EQ(nones(actions, 0.25).second, nones(actions, 1.0).second);
}

// shift_fraction: the closed segments move earlier by that fraction of the median window and
// nothing else changes.
TEST(StreamRecogniser, TheShiftIsAFractionOfTheMedianWindow) {
  HGG_REQUIRE_REAL_DATA();
  const Model& m = stream_model();
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames& frames = recordings[13].frames;
  StreamParams none;
  none.segment_shift = 0;
  StreamParams whole;
  whole.shift_fraction = 1.0;
  StreamRecogniser a(m, none), b(m, whole);
  const StreamRun ra = run_stream(a, frames), rb = run_stream(b, frames);
  ASSERT_EQ(ra.decisions.size(), rb.decisions.size());
  for (std::size_t t = 0; t < ra.decisions.size(); ++t)
    EXPECT_EQ(ra.decisions[t].label, rb.decisions[t].label) << t;
  ASSERT_EQ(ra.segments.size(), rb.segments.size());
  ASSERT_FALSE(ra.segments.empty());
  const auto w = static_cast<std::size_t>(b.windows()[b.windows().size() / 2]);
  EXPECT_EQ(b.params().segment_shift, static_cast<int>(w));
  for (std::size_t i = 0; i < ra.segments.size(); ++i) {
    const StreamSegment &s0 = ra.segments[i], &s1 = rb.segments[i];
    EXPECT_EQ(s1.label, s0.label);
    EXPECT_EQ(s1.start, s0.start > w ? s0.start - w : 0);
    EXPECT_EQ(s1.end, std::max(s1.start, s0.end > w ? s0.end - w : std::size_t{0}));
  }
}

TEST(StreamRecogniser, EdgeCasesHaveTheirDocumentedResults) {
  HGG_REQUIRE_REAL_DATA();
  const Model& m = stream_model();
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames& f = recordings[0].frames;
  const auto cols = static_cast<std::size_t>(f.cols());
  StreamRecogniser r(m);
  // An empty stream: nothing to decide, nothing closed.
  EXPECT_TRUE(r.finish().empty());
  EXPECT_TRUE(r.take_segments().empty());
  // One frame: its decision comes at the end (its motion needs later frames), and it is none.
  EXPECT_TRUE(r.push(f.row(0).data(), cols).empty());
  auto one = r.finish();
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0].frame, 0u);
  EXPECT_EQ(one[0].label, -1);
  EXPECT_EQ(one[0].name, "none");
  EXPECT_FALSE(one[0].dropped);
  // A frame of the wrong size: an error, and the recogniser is unchanged.
  std::vector<double> short_frame(cols - 3, 0.5);
  EXPECT_THROW(r.push(short_frame), std::invalid_argument);
  EXPECT_EQ(r.frames_seen(), 0u);
  // NaN, all-zero and sentinel frames are dropped in place; the stream goes on.
  std::vector<StreamDecision> all;
  auto take = [&](std::vector<StreamDecision> d) { all.insert(all.end(), d.begin(), d.end()); };
  for (Eigen::Index t = 0; t < 20; ++t) take(r.push(f.row(t).data(), cols));
  std::vector<double> nan_frame(cols, std::numeric_limits<double>::quiet_NaN());
  std::vector<double> zero_frame(cols, 0.0);
  std::vector<double> sentinel(f.row(20).data(), f.row(20).data() + cols);
  sentinel[4] = 2.147e9;
  take(r.push(nan_frame));
  take(r.push(zero_frame));
  take(r.push(sentinel));
  for (Eigen::Index t = 21; t < 40; ++t) take(r.push(f.row(t).data(), cols));
  take(r.finish());
  ASSERT_EQ(all.size(), 42u);
  for (std::size_t t = 0; t < all.size(); ++t) {
    EXPECT_EQ(all[t].frame, t);
    EXPECT_EQ(all[t].dropped, t >= 20 && t < 23) << t;
  }
  EXPECT_EQ(all[20].label, all[19].label);  // a dropped frame repeats the decision before it
  // A gg model, and a pyramid file without its training lengths, are refused.
  Model gg = m;
  gg.params.architecture = Architecture::gg;
  EXPECT_THROW(StreamRecogniser{gg}, std::invalid_argument);
  Model old = m;
  old.length_percentiles.clear();
  EXPECT_THROW(StreamRecogniser{old}, std::invalid_argument);
  StreamParams given;
  given.windows = {8, 16};
  EXPECT_EQ(StreamRecogniser(old, given).windows(), (std::vector<int>{8, 16}));
}

long peak_rss_kb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

TEST(StreamRecogniser, MemoryStaysBoundedOverAMillionFrames) {
  HGG_REQUIRE_REAL_DATA();
  const Model& m = stream_model();
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  const Frames& f = recordings[7].frames;
  const auto cols = static_cast<std::size_t>(f.cols());
  // Short windows scored every 50th frame, so that a million frames take seconds; every frame
  // still passes through preprocessing, both maps and the buffers whose size is at stake.
  StreamParams p;
  p.windows = {4, 8};
  p.stride = 50;
  p.relabel = true;  // its frames kept for the segments are bounded too
  StreamRecogniser r(m, p);
  std::size_t decided = 0, segments = 0;
  auto feed = [&](std::size_t frames) {
    for (std::size_t i = 0; i < frames; ++i) {
      const auto t =
          static_cast<Eigen::Index>((r.frames_seen()) % static_cast<std::size_t>(f.rows()));
      decided += r.push(f.row(t).data(), cols).size();
      segments += r.take_segments().size();
    }
  };
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer holds freed memory in quarantine (up to 256 MB), so that the peak grows
  // whatever the recogniser keeps, and every frame costs far more: a tenth of the frames, no
  // peak to compare (the release build's run checks it).
  const std::size_t total = 100000;
  const bool check_peak = false;
#else
  const std::size_t total = 1000000;
  const bool check_peak = true;
#endif
  feed(20000);
  const long warm = peak_rss_kb();
  feed(total - 20000);
  const long after = peak_rss_kb();
  decided += r.finish().size();
  EXPECT_EQ(decided, total);
  EXPECT_EQ(r.frames_seen(), 0u);  // finish() reset it
  // The recogniser holds a window of activities and a few frames; a leak of even one byte a
  // frame would show as 1 MB here.
  if (check_peak) {
    EXPECT_LT(after - warm, 1024) << "peak RSS " << warm << " kB -> " << after << " kB";
  }
}

// ---- hgg stream ------------------------------------------------------------------------------

// Standard input that hands out its text a few bytes at a time (1, 2, ... 7, then again), as a
// pipe fed by a slow writer would.
class TrickleBuffer : public std::streambuf {
 public:
  explicit TrickleBuffer(std::string text) : text_(std::move(text)) {}

 protected:
  int_type underflow() override {
    if (at_ >= text_.size()) return traits_type::eof();
    const std::size_t n = std::min(text_.size() - at_, 1 + (calls_++ % 7));
    chunk_ = text_.substr(at_, n);
    at_ += n;
    setg(chunk_.data(), chunk_.data(), chunk_.data() + chunk_.size());
    return traits_type::to_int_type(chunk_[0]);
  }

 private:
  std::string text_, chunk_;
  std::size_t at_ = 0, calls_ = 0;
};

struct StdinRun {
  int status;
  std::string out, err;
};
StdinRun hgg_run_with_input(const std::vector<std::string>& args, std::istream& in) {
  cli::set_standard_input(&in);
  auto r = test::hgg_run(args);
  cli::set_standard_input(nullptr);
  return {r.status, r.out, r.err};
}

std::vector<nlohmann::json> json_lines(const std::string& text) {
  std::vector<nlohmann::json> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) out.push_back(nlohmann::json::parse(line));
  return out;
}

TEST(StreamCli, DecidesEveryFrameTheSameWhateverTheInputsBuffering) {
  HGG_REQUIRE_REAL_DATA();
  test::TempDir dir;
  save_model(stream_model(), dir / "m.hgg");
  const auto joints = test::data_root() / "utkinect" / "joints" / "joints_s06_e01.txt";
  const auto file = test::hgg_run({"stream", "--model", (dir / "m.hgg").string(), joints.string()});
  ASSERT_EQ(file.status, 0) << file.err;
  const auto lines = json_lines(file.out);
  const auto [frames, numbers] = read_utkinect_recording(joints);
  std::size_t frame_lines = 0, segment_lines = 0;
  for (const auto& j : lines) {
    if (j["type"] == "frame") {
      EXPECT_EQ(j["frame"].get<std::size_t>(), frame_lines);
      EXPECT_EQ(j["source_frame"].get<int>(), numbers[frame_lines]);
      EXPECT_GE(j["score"].get<double>(), 0.0);
      EXPECT_LE(j["score"].get<double>(), 1.0);
      ++frame_lines;
    } else {
      ASSERT_EQ(j["type"], "segment");
      EXPECT_LE(j["start"].get<std::size_t>(), j["end"].get<std::size_t>());
      EXPECT_NE(j["label"], "none");
      ++segment_lines;
    }
  }
  EXPECT_EQ(frame_lines, static_cast<std::size_t>(frames.rows()));  // repeated rows left out
  EXPECT_GE(segment_lines, 3u);
  EXPECT_NE(file.err.find("repeated frame numbers left out"), std::string::npos) << file.err;
  // The frames the library decides are the CLI's, frame for frame.
  StreamRecogniser r(stream_model());
  const StreamRun direct = run_stream(r, frames);
  ASSERT_EQ(direct.decisions.size(), frame_lines);
  std::size_t k = 0;
  for (const auto& j : lines) {
    if (j["type"] != "frame") continue;
    EXPECT_EQ(j["label"].get<std::string>(), direct.decisions[k].name);
    EXPECT_EQ(j["score"].get<double>(), direct.decisions[k].score);
    ++k;
  }
  // Standard input, whole or a few bytes at a time, gives the same output.
  const std::string text = test::read_text(joints);
  std::istringstream whole(text);
  const auto piped =
      hgg_run_with_input({"stream", "--model", (dir / "m.hgg").string(), "-"}, whole);
  EXPECT_EQ(piped.status, 0) << piped.err;
  EXPECT_TRUE(piped.out == file.out);
  TrickleBuffer trickle(text);
  std::istream slow(&trickle);
  const auto trickled =
      hgg_run_with_input({"stream", "--model", (dir / "m.hgg").string(), "-"}, slow);
  EXPECT_EQ(trickled.status, 0) << trickled.err;
  EXPECT_TRUE(trickled.out == file.out);
  // --segments-only: the segment lines alone, the same ones.
  const auto only = test::hgg_run(
      {"stream", "--model", (dir / "m.hgg").string(), joints.string(), "--segments-only"});
  ASSERT_EQ(only.status, 0) << only.err;
  std::string segments;
  for (const auto& j : lines)
    if (j["type"] == "segment") segments += j.dump() + "\n";
  EXPECT_EQ(only.out, segments);
}

// hgg train --gaps-as-none: the training subjects' stretches between actions become the class
// none, as utkinect-stream trains; the test subjects' recordings give none of them.
TEST(StreamCli, TrainWithGapsAsNoneAddsTheClassFromTrainingSubjectsAlone) {
  HGG_REQUIRE_REAL_DATA();
  test::TempDir dir;
  const std::string data = test::data_root().string(), model = (dir / "g.hgg").string();
  const std::vector<std::string> quick{
      "--set", "pyramid_map.epochs=4",       "--set", "motion_map.epochs=4",
      "--set", "pyramid_map.max_neurons=30", "--set", "motion_map.max_neurons=20"};
  std::vector<std::string> args{"train",      "--dataset", "utkinect", "--data", data,
                                "--protocol", "loso",      "--fold",   "0",      "--gaps-as-none",
                                "-q",         "-o",        model};
  args.insert(args.end(), quick.begin(), quick.end());
  const auto r = test::hgg_run(args);
  ASSERT_EQ(r.status, 0) << r.err;
  // Fold 0 holds subject 1 out: the other nine subjects' 18 recordings.
  EXPECT_NE(r.out.find("unlabelled pieces of 18 recordings, as the class none"), std::string::npos)
      << r.out;
  const Model m = load_model(dir / "g.hgg");
  ASSERT_EQ(m.class_names.size(), 11u);
  EXPECT_EQ(m.class_names.back(), "none");
  // The same pieces as the experiment's: stream_training_set over those recordings.
  const auto recordings = read_utkinect_recordings(test::data_root() / "utkinect");
  std::vector<const Recording*> training;
  for (const auto& rec : recordings)
    if (rec.subject != 1) training.push_back(&rec);
  std::size_t pieces = 0;
  for (const auto& p : stream_training_set(training, 10)) pieces += p.label == 10;
  EXPECT_NE(r.out.find(fmt::format("plus {} unlabelled", pieces)), std::string::npos) << r.out;
  // A protocol with every subject on both sides has no such recording: a warning, no none.
  args = {"train",
          "--dataset",
          "utkinect",
          "--data",
          data,
          "--protocol",
          "rand25",
          "--gaps-as-none",
          "-q",
          "-o",
          (dir / "r.hgg").string()};
  args.insert(args.end(), quick.begin(), quick.end());
  const auto leaky = test::hgg_run(args);
  ASSERT_EQ(leaky.status, 0) << leaky.err;
  EXPECT_NE(leaky.err.find("no none class"), std::string::npos) << leaky.err;
  EXPECT_EQ(load_model(dir / "r.hgg").class_labels.size(), 10u);
  // Other datasets and architectures are refused, and nothing is written.
  const auto florence = test::hgg_run({"train", "--dataset", "florence", "--data", data,
                                       "--gaps-as-none", "-o", (dir / "f.hgg").string()});
  EXPECT_EQ(florence.status, 2);
  EXPECT_NE(florence.err.find("utkinect only"), std::string::npos) << florence.err;
  const auto gg = test::hgg_run({"train", "--dataset", "utkinect", "--data", data, "--arch", "gg",
                                 "--gaps-as-none", "-o", (dir / "gg.hgg").string()});
  EXPECT_EQ(gg.status, 2);
  EXPECT_FALSE(test::fs::exists(dir / "f.hgg") || test::fs::exists(dir / "gg.hgg"));
}

TEST(StreamCli, BadInputGetsAClearErrorAfterTheFramesBeforeIt) {
  HGG_REQUIRE_REAL_DATA();
  test::TempDir dir;
  save_model(stream_model(), dir / "m.hgg");
  const std::string model = (dir / "m.hgg").string();
  const auto joints = test::data_root() / "utkinect" / "joints" / "joints_s06_e01.txt";
  // A generic-format stream (coordinates only) with a NaN frame, an all-zero frame, then a line
  // cut short (as a stream cut mid-frame ends).
  const auto [frames, numbers] = read_utkinect_recording(joints);
  std::string text;
  for (Eigen::Index t = 0; t < 30; ++t) {
    if (t == 10) {
      for (int c = 0; c < 60; ++c) text += c ? " nan" : "nan";
      text += "\n\n";  // and a blank line, which is no frame
      for (int c = 0; c < 60; ++c) text += c ? " 0" : "0";
      text += "\n";
    }
    for (Eigen::Index c = 0; c < frames.cols(); ++c)
      text += fmt::format("{}{}", c ? " " : "", frames(t, c));
    text += "\n";
  }
  text += "0.1 0.2 0.3";  // cut mid-frame, no newline
  test::write_text(dir / "s.txt", text);
  const auto r = test::hgg_run({"stream", "--model", model, (dir / "s.txt").string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find((dir / "s.txt").string() + ":34: 3 values, expected 60"), std::string::npos)
      << r.err;
  const auto lines = json_lines(r.out);
  std::size_t frame_lines = 0;
  for (const auto& j : lines)
    if (j["type"] == "frame") {
      EXPECT_EQ(j.value("dropped", false), frame_lines == 10 || frame_lines == 11) << frame_lines;
      EXPECT_FALSE(j.contains("source_frame"));  // coordinates only: no frame numbers
      ++frame_lines;
    }
  EXPECT_EQ(frame_lines, 32u);  // every frame before the bad line was decided
  // A gg model: refused, saying what is needed.
  const Dataset d = load_dataset({"utkinect", test::data_root(), "all", ""});
  std::vector<LabelledFrames> few;
  for (std::size_t i = 0; i < 30; ++i)
    few.push_back({&d.sequences[i].frames, d.sequences[i].label});
  PipelineParams gg = divide_epochs(paper_params("utkinect", "all", Architecture::gg), 50);
  save_model(fit_model(gg, d.topology, few, d.class_names), dir / "gg.hgg");
  const auto refused =
      test::hgg_run({"stream", "--model", (dir / "gg.hgg").string(), (dir / "s.txt").string()});
  EXPECT_EQ(refused.status, 2);
  EXPECT_NE(refused.err.find("streaming needs a pyramid model"), std::string::npos) << refused.err;
  EXPECT_EQ(refused.out, "");
  // A directory, a missing file, bad parameters.
  EXPECT_EQ(test::hgg_run({"stream", "--model", model, dir.path().string()}).status, 1);
  EXPECT_EQ(test::hgg_run({"stream", "--model", model, (dir / "none.txt").string()}).status, 1);
  EXPECT_EQ(test::hgg_run({"stream", "--model", model, "--stride", "0", joints.string()}).status,
            2);
  const auto weight =
      test::hgg_run({"stream", "--model", model, "--none-weight", "-1", joints.string()});
  EXPECT_EQ(weight.status, 2);
  EXPECT_NE(weight.err.find("--none-weight"), std::string::npos) << weight.err;
  // An empty stream: nothing decided, said on standard error, exit 0.
  std::istringstream empty("");
  const auto nothing = hgg_run_with_input({"stream", "--model", model, "-"}, empty);
  EXPECT_EQ(nothing.status, 0);
  EXPECT_EQ(nothing.out, "");
  EXPECT_NE(nothing.err.find("holds no frame"), std::string::npos) << nothing.err;
}

}  // namespace
}  // namespace hgg
