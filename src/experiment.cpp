#include "hgg/experiment.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <tuple>
#include <utility>

#include "hgg/baselines.h"
#include "hgg/config.h"
#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/ordered_vector.h"
#include "hgg/pipeline.h"
#include "hgg/random.h"
#include "hgg/report.h"
#include "hgg/skeleton.h"
#include "hgg/stream.h"

namespace hgg {
namespace fs = std::filesystem;
using nlohmann::json;

std::uint64_t inner_selection_seed(std::uint64_t run_seed, int k) {
  if (k < 0) throw std::invalid_argument("nested selection: an inner seed must be >= 0");
  return k == 0 ? run_seed : derive_seed(run_seed, 7000 + static_cast<std::uint64_t>(k));
}

std::vector<std::string> experiment_method_names() {
  return {"gg", "som", "pyramid", "pyramid-window", "dtw-1nn", "linear"};
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

[[noreturn]] void bad_spec(const std::string& source, const std::string& what) {
  throw std::invalid_argument(fmt::format("experiment {}: {}", source, what));
}

std::vector<std::string> string_list(const json& j, const std::string& source,
                                     const std::string& key) {
  if (!j.is_array()) bad_spec(source, fmt::format("'{}' must be a list of strings", key));
  std::vector<std::string> out;
  for (const auto& v : j) {
    if (!v.is_string()) bad_spec(source, fmt::format("'{}' must be a list of strings", key));
    out.push_back(v.get<std::string>());
  }
  return out;
}

void check_keys(const json& j, const std::set<std::string>& known, const std::string& source,
                const std::string& where) {
  for (const auto& [key, value] : j.items())
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      bad_spec(source, fmt::format("unknown key '{}'{} (known: {})", key, where, list));
    }
}

bool has_validation(const std::string& protocol) { return protocol == "rand25-cv10"; }
// Online recognition (stream.h): one fold per subject, whose recordings are streamed.
bool is_stream(const std::string& protocol) { return protocol == "stream-loso"; }
// The methods a stream condition runs: the recogniser, the same model over fixed windows, and
// DTW 1-NN over fixed windows.
bool stream_method(const std::string& m) {
  return m == "pyramid" || m == "pyramid-window" || m == "dtw-1nn";
}
// What a condition runs: its own methods, else those of the experiment's that apply to its
// protocol (a stream condition the ones that stream; any other all but pyramid-window).
std::vector<std::string> condition_methods(const ExperimentSpec& spec,
                                           const ExperimentCondition& c) {
  if (!c.methods.empty()) return c.methods;
  std::vector<std::string> out;
  for (const auto& m : spec.methods)
    if (is_stream(c.protocol) ? stream_method(m) : m != "pyramid-window") out.push_back(m);
  return out;
}
bool is_seeded(const std::string& protocol) {
  return protocol == "rand25" || protocol == "rand25-cv10";
}

Dataset load_condition_data(const ExperimentCondition& c, const fs::path& root) {
  return load_dataset({c.dataset, root, c.subset, c.labels});
}

// The folds of a fold-based protocol that an experiment runs: all, or a seeded choice.
std::vector<int> chosen_folds(const ExperimentCondition& c, int fold_count) {
  std::vector<int> folds(static_cast<std::size_t>(fold_count));
  for (int i = 0; i < fold_count; ++i) folds[static_cast<std::size_t>(i)] = i;
  if (c.max_folds > 0 && c.max_folds < fold_count) {
    Random rng(derive_seed(0, 200));
    rng.shuffle(folds);
    folds.resize(static_cast<std::size_t>(c.max_folds));
    std::sort(folds.begin(), folds.end());
  }
  return folds;
}

// "run N", and the model seed's index when a run trains several (log lines, errors).
std::string run_name(const ExperimentJob& job) {
  return job.model_seed_index == 0 ? fmt::format("run {}", job.run)
                                   : fmt::format("run {} seed {}", job.run, job.model_seed_index);
}

// A run's first model keeps the name a run of one model has; its other model seeds add theirs.
std::string run_stem(const ExperimentJob& job) {
  return job.model_seed_index == 0
             ? fmt::format("{}-run{:03d}", job.method, job.run)
             : fmt::format("{}-run{:03d}-seed{:02d}", job.method, job.run, job.model_seed_index);
}

// Scores where a sequence may get no prediction (nothing survived preprocessing): it counts as
// wrong and is left out of the confusion matrix, which `unpredicted` records.
json score_json(const std::vector<int>& truth, const std::vector<int>& predicted,
                const std::vector<int>& labels) {
  std::map<int, std::size_t> index;
  for (std::size_t i = 0; i < labels.size(); ++i) index[labels[i]] = i;
  std::vector<std::vector<long>> confusion(labels.size(), std::vector<long>(labels.size(), 0));
  long correct = 0, unpredicted = 0;
  std::vector<long> per_total(labels.size(), 0), per_correct(labels.size(), 0);
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const std::size_t t = index.at(truth[i]);
    ++per_total[t];
    auto p = index.find(predicted[i]);
    if (p == index.end()) {
      ++unpredicted;
      continue;
    }
    ++confusion[t][p->second];
    if (predicted[i] == truth[i]) ++correct, ++per_correct[t];
  }
  json per_class = json::array();
  for (std::size_t i = 0; i < labels.size(); ++i)
    per_class.push_back(
        per_total[i] ? json(static_cast<double>(per_correct[i]) / static_cast<double>(per_total[i]))
                     : json(nullptr));
  const auto total = static_cast<long>(truth.size());
  return {{"accuracy", total ? static_cast<double>(correct) / static_cast<double>(total) : 0.0},
          {"correct", correct},
          {"total", total},
          {"unpredicted", unpredicted},
          {"per_class", per_class},
          {"per_class_count", per_total},
          {"confusion", confusion}};
}

bool is_baseline(const std::string& method) { return method == "dtw-1nn" || method == "linear"; }

// A condition's overrides reach every method whose parameters have the section they name:
// preprocess.* all of them, layer and labeller keys the models, dtw.* and linear.* the baselines,
// stream.* the recogniser (the pyramid method of stream conditions).
bool model_section(const std::string& section) {
  return section != "dtw" && section != "linear" && section != "stream";
}
bool is_stream_set(const std::string& set) { return override_section(set) == "stream"; }
bool baseline_section(const std::string& section) {
  return section == "preprocess" || section == "dtw" || section == "linear";
}

PipelineParams method_params(const ExperimentSpec& spec, const ExperimentCondition& c,
                             const std::string& requested, std::uint64_t seed, int threads) {
  const std::string method = requested == "pyramid-window" ? "pyramid" : requested;
  const Architecture arch = parse_architecture(method);
  PipelineParams p = paper_params(c.dataset, c.subset, arch);
  p.seed = seed;
  auto apply = [&](const std::vector<std::string>& sets) {
    for (const auto& s : sets)
      if (!is_stream_set(s)) p = apply_override(p, s);  // the recogniser's: stream_params
  };
  if (auto it = spec.method_sets.find("all"); it != spec.method_sets.end()) apply(it->second);
  if (auto it = spec.method_sets.find(method); it != spec.method_sets.end()) apply(it->second);
  for (const auto& s : c.sets)
    if (model_section(override_section(s))) p = apply_override(p, s);
  if (spec.epoch_divisor > 1) p = divide_epochs(p, spec.epoch_divisor);
  p.layer1_gg.threads = p.layer2_gg.threads = threads;
  p.pyramid_map.threads = p.motion_map.threads = p.readout.threads = threads;
  p.layer1_som.threads = p.layer2_som.threads = threads;
  p.labeller.threads = threads;
  validate(p);
  return p;
}

// The recogniser's settings in a stream condition: its defaults, then the stream.* keys of
// set.pyramid and of the condition.
StreamParams stream_params(const ExperimentSpec& spec, const ExperimentCondition& c) {
  StreamParams p;
  if (auto it = spec.method_sets.find("pyramid"); it != spec.method_sets.end())
    for (const auto& s : it->second)
      if (is_stream_set(s)) p = apply_override(p, s);
  for (const auto& s : c.sets)
    if (is_stream_set(s)) p = apply_override(p, s);
  return p;
}

BaselineParams baseline_params(const ExperimentSpec& spec, const ExperimentCondition& c,
                               const std::string& method, int threads) {
  BaselineParams p = default_baseline_params(method);
  if (auto it = spec.method_sets.find(method); it != spec.method_sets.end())
    for (const auto& s : it->second) p = apply_override(p, s);
  for (const auto& s : c.sets)
    if (baseline_section(override_section(s))) p = apply_override(p, s);
  p.dtw.threads = p.linear.readout.threads = threads;
  return p;
}

// What a method's input was, in a few words, for the tables: frame, scaling, features.
std::string input_summary(const PreprocessParams& p) {
  std::string s = body_frame_name(p.frame);
  s += p.scale == ScaleMode::links ? ", links" : p.scale == ScaleMode::body ? ", body size" : "";
  if (p.attention != AttentionMode::none)
    s += fmt::format(", {} attention", attention_mode_name(p.attention));
  s += p.dynamics_order == 0 ? ", p" : p.dynamics_order == 1 ? ", p+v" : ", p+v+a";
  if (p.standardise) s += ", standardised";
  if (p.canonical_side) s += ", canonical side";
  if (p.joint_weight_power > 0) s += fmt::format(", joint weights {:g}", p.joint_weight_power);
  return s;
}

// Mean distance of each neuron's weights to its grid neighbours' (the U-matrix), row-major.
std::vector<double> u_matrix(const NeuronGrid& g) {
  std::vector<double> u(static_cast<std::size_t>(g.size()), 0.0);
  for (int i = 0; i < g.size(); ++i) {
    const int r = i / g.cols(), c = i % g.cols();
    double sum = 0;
    int n = 0;
    for (const auto& [dr, dc] : {std::pair{-1, 0}, {1, 0}, {0, -1}, {0, 1}}) {
      const int rr = r + dr, cc = c + dc;
      if (rr < 0 || cc < 0 || rr >= g.rows() || cc >= g.cols()) continue;
      sum += std::sqrt(static_cast<double>(g.distance_sq_between(i, rr * g.cols() + cc)));
      ++n;
    }
    u[static_cast<std::size_t>(i)] = n ? sum / n : 0.0;
  }
  return u;
}

json grid_figure(const NeuronGrid& g, const std::vector<long>& hits) {
  return {{"rows", g.rows()}, {"cols", g.cols()}, {"u_matrix", u_matrix(g)}, {"hits", hits}};
}

// Each epoch's quantisation and topographic error, for the report's training curves.
json epochs_figure(const std::vector<EpochStats>& epochs) {
  json e = json::array(), q = json::array(), t = json::array();
  for (const auto& s : epochs) {
    e.push_back(s.epoch);
    q.push_back(s.quantisation_error);
    t.push_back(s.topographic_error);
  }
  return {{"epoch", e}, {"quantisation_error", q}, {"topographic_error", t}};
}

json insertions_figure(const std::vector<InsertionEvent>& events) {
  json steps = json::array(), lc = json::array();
  for (const auto& e : events) {
    steps.push_back(e.step);
    lc.push_back(e.max_local_counter);
  }
  return {{"step", steps}, {"max_local_counter", lc}};
}

// A few frames of the first training sequence of each class, as the report's skeleton figure
// draws them: each joint projected onto a frontal plane of the sequence's own (the hip line
// across, the actor's left to the viewer's right as seen from the front; up, the mean direction
// from the hips' midpoint to the upper torso), so that no dataset's axis convention matters.
// Frames with a coordinate that is zero throughout or not finite (MSR's blank frames) are
// skipped.
json skeleton_figure(const Topology& t, const std::vector<const Sequence*>& train) {
  json classes = json::array();
  std::set<int> seen;
  const int J = t.joint_count(), up_joint = upper_reference(t);
  if (t.left_hip < 0 || t.right_hip < 0 || up_joint < 0) return nullptr;
  for (const Sequence* s : train) {
    if (!seen.insert(s->label).second) continue;
    std::vector<Eigen::Index> usable;
    for (Eigen::Index r = 0; r < s->frames.rows(); ++r)
      if (s->frames.row(r).allFinite() && s->frames.row(r).squaredNorm() > 0) usable.push_back(r);
    if (usable.empty()) continue;
    auto joint = [&](Eigen::Index r, int j) {
      return Eigen::Vector3d(s->frames(r, 3 * j), s->frames(r, 3 * j + 1), s->frames(r, 3 * j + 2));
    };
    Eigen::Vector3d across = Eigen::Vector3d::Zero(), up = Eigen::Vector3d::Zero();
    for (Eigen::Index r : usable) {
      const Eigen::Vector3d mid = (joint(r, t.left_hip) + joint(r, t.right_hip)) / 2;
      across += joint(r, t.left_hip) - joint(r, t.right_hip);  // seen from the front
      up += joint(r, up_joint) - mid;
    }
    if (up.norm() == 0) continue;
    up.normalize();
    across -= across.dot(up) * up;
    if (across.norm() == 0) continue;
    across.normalize();
    json frames = json::array();
    const std::size_t shown = std::min<std::size_t>(4, usable.size());
    for (std::size_t k = 0; k < shown; ++k) {
      const Eigen::Index r = usable[shown == 1 ? 0 : k * (usable.size() - 1) / (shown - 1)];
      json xy = json::array();
      for (int j = 0; j < J; ++j) {
        const Eigen::Vector3d p = joint(r, j);
        xy.push_back(std::round(p.dot(across) * 1000) / 1000);
        xy.push_back(std::round(p.dot(up) * 1000) / 1000);
      }
      frames.push_back(xy);
    }
    classes.push_back({{"label", s->label}, {"sequence", s->id}, {"frames", frames}});
  }
  json bones = json::array();
  for (const auto& [a, b] : t.bones) bones.push_back({a, b});
  return {{"bones", bones}, {"classes", classes}};
}

// What the report draws for one run of the hierarchical model: both maps' U-matrix and hits,
// layer 2's class map from training and from test patterns, one class's patterns, and the
// growth of both layers.
json model_figures(const Model& m, const std::vector<const Sequence*>& train,
                   const std::vector<const Sequence*>& test, const TrainingReport& report) {
  std::vector<long> hits1(static_cast<std::size_t>(m.layer1.size()), 0);
  std::vector<long> hits2(static_cast<std::size_t>(m.layer2.size()), 0);
  const int n2 = m.layer2.size();
  // Votes per layer-2 neuron and class, from training and from test patterns.
  std::vector<std::map<int, int>> votes_train(static_cast<std::size_t>(n2)),
      votes_test(static_cast<std::size_t>(n2));
  const int pattern_class = m.class_labels.empty() ? -1 : m.class_labels.front();
  json patterns_train = json::array(), patterns_test = json::array();
  auto visit = [&](const std::vector<const Sequence*>& seqs, bool is_train) {
    for (const Sequence* s : seqs) {
      std::vector<Activation> w;
      try {
        w = m.layer1_winners(s->frames);
      } catch (const std::invalid_argument&) {
        continue;
      }
      if (w.empty()) continue;
      if (is_train)
        for (const auto& [r, c] : w) ++hits1[static_cast<std::size_t>(r * m.layer1.cols() + c)];
      const std::vector<float> pattern = OrderedVector(m.k_max).transform(w);
      const int win = m.layer2.winner(pattern.data()).index;
      if (is_train) ++hits2[static_cast<std::size_t>(win)];
      ++(is_train ? votes_train : votes_test)[static_cast<std::size_t>(win)][s->label];
      auto& list = is_train ? patterns_train : patterns_test;
      if (s->label == pattern_class && list.size() < 8) list.push_back(pattern);
    }
  };
  visit(train, true);
  visit(test, false);
  auto majority = [](const std::vector<std::map<int, int>>& votes) {
    std::vector<int> out;
    for (const auto& v : votes) {
      int best = -1, count = 0;
      for (const auto& [label, n] : v)
        if (n > count) best = label, count = n;
      out.push_back(best);
    }
    return out;
  };
  return {
      {"layer1", grid_figure(m.layer1, hits1)},
      {"layer2", grid_figure(m.layer2, hits2)},
      {"cluster_map", {{"train", majority(votes_train)}, {"test", majority(votes_test)}}},
      {"patterns", {{"label", pattern_class}, {"train", patterns_train}, {"test", patterns_test}}},
      {"growth",
       {{"layer1", insertions_figure(report.layer1.insertions)},
        {"layer2", insertions_figure(report.layer2.insertions)}}},
      {"training",
       {{"layer1", epochs_figure(report.layer1.epochs)},
        {"layer2", epochs_figure(report.layer2.epochs)}}},
      {"skeletons", skeleton_figure(m.topology, train)}};
}

// Everything a job needs that is the same for every job of a condition.
struct ConditionData {
  Dataset dataset;                    // stream conditions: its class names end with "none"
  std::vector<Recording> recordings;  // stream conditions: what is streamed, per subject
  Split split;                        // stream conditions: one fold per subject, of recording ids
  std::vector<int> folds;             // the folds this experiment runs (fold-based protocols)
  std::vector<int> labels;
};

std::vector<int> predict_model(const Model& m, const std::vector<const Sequence*>& seqs) {
  std::vector<int> out;
  for (const Sequence* s : seqs) {
    try {
      out.push_back(m.predict(s->frames).label);
    } catch (const std::invalid_argument&) {
      out.push_back(-1);
    }
  }
  return out;
}

std::vector<int> truth_of(const std::vector<const Sequence*>& seqs) {
  std::vector<int> out;
  for (const Sequence* s : seqs) out.push_back(s->label);
  return out;
}

std::vector<LabelledFrames> labelled(const std::vector<const Sequence*>& seqs) {
  std::vector<LabelledFrames> out;
  for (const Sequence* s : seqs) out.push_back({&s->frames, s->label, s->subject});
  return out;
}

// Nested selection's inner folds: each of `items` (sequences or recordings) dealt to one of
// `folds` subject-grouped folds; returns each one's fold and the number of folds (>= 2).
template <class Item>
std::pair<std::vector<int>, int> inner_folds(const std::vector<const Item*>& items, int folds,
                                             const char* what) {
  std::vector<int> subjects;
  for (const Item* x : items) subjects.push_back(x->subject);
  std::vector<int> fold = grouped_folds(subjects, folds);
  const int count = *std::max_element(fold.begin(), fold.end()) + 1;
  if (count < 2)
    throw std::invalid_argument(fmt::format("select: the training {} have one subject only", what));
  return {std::move(fold), count};
}

// The inner seeds a selection fits (first_seed .. first_seed + seeds - 1), for its record.
json inner_seed_range(const ExperimentSpec::Selection& sel) {
  json seeds = json::array();
  for (int k = sel.first_seed; k < sel.first_seed + sel.seeds; ++k) seeds.push_back(k);
  return seeds;
}

// Nested selection (ExperimentSpec::selections) on one run's training sequences: each variant
// trained on the inner folds' training subjects and scored on their held-out subjects. Returns
// the chosen variant's parameters; `record` gets every variant's inner accuracy and the choice.
PipelineParams select_variant(const PipelineParams& base, const ExperimentSpec::Selection& sel,
                              const ConditionData& data, const ExperimentJob& job, json& record) {
  const Fold& outer = data.split.folds[static_cast<std::size_t>(job.fold)];
  const auto train = select(data.dataset, outer.train);
  const auto [fold, folds] = inner_folds(train, sel.folds, "sequences");
  json names = json::array(), accuracy = json::array(), by_seed = json::array();
  long best_correct = -1;
  PipelineParams best = base;
  std::string chosen;
  for (const auto& v : sel.variants) {
    PipelineParams p = base;
    for (const auto& set : v.sets) p = apply_override(p, set);
    long correct = 0;  // over every seed
    json seed_accuracy = json::array();
    for (int k = sel.first_seed; k < sel.first_seed + sel.seeds; ++k) {
      PipelineParams q = p;
      q.seed = inner_selection_seed(p.seed, k);
      long seed_correct = 0;
      for (int f = 0; f < folds; ++f) {
        std::vector<const Sequence*> in, out;
        for (std::size_t i = 0; i < train.size(); ++i)
          (fold[i] == f ? out : in).push_back(train[i]);
        const Model m = fit_model(q, data.dataset.topology, labelled(in), data.dataset.class_names);
        const auto predicted = predict_model(m, out);
        for (std::size_t i = 0; i < out.size(); ++i) seed_correct += predicted[i] == out[i]->label;
      }
      seed_accuracy.push_back(static_cast<double>(seed_correct) /
                              static_cast<double>(train.size()));
      correct += seed_correct;
    }
    names.push_back(v.name);
    accuracy.push_back(static_cast<double>(correct) /
                       (static_cast<double>(train.size()) * sel.seeds));
    by_seed.push_back(std::move(seed_accuracy));
    if (correct > best_correct) best_correct = correct, best = p, chosen = v.name;
  }
  record = {
      {"variants", names}, {"inner_accuracy", accuracy}, {"chosen", chosen}, {"folds", folds}};
  if (sel.seeds > 1) record["inner_seed_accuracy"] = std::move(by_seed);  // variant x seed
  if (sel.first_seed > 0) record["inner_seeds"] = inner_seed_range(sel);
  return best;
}

json run_model_job(const ExperimentSpec& spec, const ExperimentCondition& c,
                   const ConditionData& data, const ExperimentJob& job, int threads,
                   const fs::path& model_file) {
  PipelineParams params = method_params(spec, c, job.method, job.model_seed, threads);
  json selection;
  if (auto it = spec.selections.find(job.method); it != spec.selections.end())
    params = select_variant(params, it->second, data, job, selection);
  std::vector<int> fold_indices;
  if (job.fold >= 0)
    fold_indices.push_back(job.fold);
  else
    for (int i = 0; i < static_cast<int>(data.split.folds.size()); ++i) fold_indices.push_back(i);
  json result;
  json validation = json::array();
  double seconds = 0, best_validation = -1;
  int best_fold = -1;
  Model best;
  TrainingReport best_report;
  double best_fit_seconds = 0;
  for (int f : fold_indices) {
    const Fold& fold = data.split.folds[static_cast<std::size_t>(f)];
    const auto train = select(data.dataset, fold.train);
    const auto t0 = Clock::now();
    TrainingReport report;
    Model m = fit_model(params, data.dataset.topology, labelled(train), data.dataset.class_names,
                        {}, &report);
    const double fit_seconds = since(t0);
    seconds += fit_seconds;
    double v = 0;
    if (!fold.validation.empty()) {
      const auto val = select(data.dataset, fold.validation);
      const json vs = score_json(truth_of(val), predict_model(m, val), data.labels);
      v = vs.at("accuracy").get<double>();
      validation.push_back(v);
    }
    if (best_fold < 0 || v > best_validation) {  // ties: the earliest fold
      best_validation = v;
      best_fold = f;
      best = std::move(m);
      best_report = std::move(report);
      best_fit_seconds = fit_seconds;
    }
  }
  const Fold& fold = data.split.folds[static_cast<std::size_t>(best_fold)];
  const auto train = select(data.dataset, fold.train);
  const auto test = select(data.dataset, fold.test);
  result["test"] = score_json(truth_of(test), predict_model(best, test), data.labels);
  result["train"] = score_json(truth_of(train), predict_model(best, train), data.labels);
  if (!validation.empty())
    result["validation"] = {{"accuracy", validation}, {"selected_fold", best_fold}};
  if (!selection.is_null()) result["selection"] = selection;
  result["input"] = input_summary(params.preprocess);
  const Architecture arch = params.architecture;
  const bool pyramid = arch == Architecture::pyramid;
  const int epochs1 = pyramid                    ? params.pyramid_map.epochs
                      : arch == Architecture::gg ? params.layer1_gg.epochs
                                                 : params.layer1_som.epochs;
  const int epochs2 = pyramid ? (params.pyramid.motion ? params.motion_map.epochs : 0)
                      : arch == Architecture::gg ? params.layer2_gg.epochs
                                                 : params.layer2_som.epochs;
  result["epochs"] = {{"layer1", epochs1},
                      {"layer2", epochs2},
                      {"layer1_growth", best_report.layer1.growth_epochs},
                      {"layer2_growth", best_report.layer2.growth_epochs}};
  result["seconds"] = {{"total", seconds},
                       {"fit", best_fit_seconds},
                       {"layer1", best_report.layer1.seconds},
                       {"layer2", best_report.layer2.seconds},
                       {"preprocess", best_report.preprocess_seconds},
                       {"labeller", best_report.labeller_seconds}};
  result["maps"] = {{"layer1", {best.layer1.rows(), best.layer1.cols()}},
                    {"layer2", {best.layer2.rows(), best.layer2.cols()}},
                    {"k_max", best.k_max}};
  if (pyramid) {
    result["readout"] = {{"c", best.readout.state().c}, {"levels", best.params.pyramid.levels}};
    // The pyramid's second map runs beside layer 1, not above it: its shape under its own name.
    if (params.pyramid.motion)
      result["maps"]["motion"] = {best.motion_map.rows(), best.motion_map.cols()};
  }
  if (job.figures && !pyramid) result["figures"] = model_figures(best, train, test, best_report);
  ModelInfo info;
  info.dataset = c.dataset;
  info.subset = c.subset;
  info.protocol = c.protocol;
  info.split_seed = job.split_seed;
  info.fold = best_fold;
  info.test_ids = fold.test;
  fs::create_directories(model_file.parent_path());
  save_model(best, model_file, info);
  return result;
}

json run_baseline_job(const ExperimentSpec& spec, const ExperimentCondition& c,
                      const ConditionData& data, const ExperimentJob& job, int threads) {
  // The baseline's own preprocessing (default_baseline_params(method)), fitted on the training
  // side.
  const BaselineParams params = baseline_params(spec, c, job.method, threads);
  // Under rand25-cv10 a baseline selects on the training subjects itself (the DTW band, the
  // SVM's C), so it trains on all non-test sequences.
  const Fold& first = data.split.folds[static_cast<std::size_t>(std::max(job.fold, 0))];
  std::vector<std::string> train_ids = first.train;
  if (job.fold < 0)
    train_ids.insert(train_ids.end(), first.validation.begin(), first.validation.end());
  std::sort(train_ids.begin(), train_ids.end());
  const auto train = select(data.dataset, train_ids);
  const auto test = select(data.dataset, first.test);
  const auto t0 = Clock::now();
  Preprocessor pre(data.dataset.topology, params.preprocess);
  std::vector<const Frames*> frames;
  for (const Sequence* s : train) frames.push_back(&s->frames);
  pre.fit(frames);
  auto features = [&](const std::vector<const Sequence*>& seqs) {
    std::vector<Frames> out;
    for (const Sequence* s : seqs) out.push_back(pre.transform(s->frames).features);
    return out;
  };
  const std::vector<Frames> train_features = features(train), test_features = features(test);
  std::vector<Frames> fit_x;
  std::vector<int> fit_y, fit_subject;
  for (std::size_t i = 0; i < train.size(); ++i)
    if (train_features[i].rows() > 0) {
      fit_x.push_back(train_features[i]);
      fit_y.push_back(train[i]->label);
      fit_subject.push_back(train[i]->subject);
    }
  if (fit_x.empty())
    throw std::invalid_argument("baseline: no training sequence survived preprocessing");
  json result;
  // Predictions for the sequences that kept frames; -1 (wrong) for the others.
  auto predictions = [&](const std::vector<Frames>& xs,
                         const std::function<std::vector<int>(const std::vector<Frames>&)>& f) {
    std::vector<Frames> kept;
    for (const auto& x : xs)
      if (x.rows() > 0) kept.push_back(x);
    const std::vector<int> got = f(kept);
    std::vector<int> out;
    std::size_t k = 0;
    for (const auto& x : xs) out.push_back(x.rows() > 0 ? got[k++] : -1);
    return out;
  };
  if (job.method == "dtw-1nn") {
    DtwNearestNeighbour dtw(params.dtw);
    dtw.fit(fit_x, fit_y, fit_subject);
    const double fit_seconds = since(t0);
    result["test"] = score_json(
        truth_of(test),
        predictions(test_features, [&](const std::vector<Frames>& x) { return dtw.predict(x); }),
        data.labels);
    // 1-NN recalls every training sequence by construction; its training accuracy says
    // nothing, and costs as much as a second test run: it is left out.
    result["seconds"] = {{"total", since(t0)}, {"fit", fit_seconds}};
    result["band"] = dtw.band() < 0 ? json(nullptr) : json(dtw.band());
    if (params.dtw.choose_band) result["band_accuracy"] = dtw.band_accuracy();
  } else {
    LinearClassifier linear(params.linear);
    linear.fit(fit_x, fit_y, fit_subject);
    const double fit_seconds = since(t0);
    auto run = [&](const std::vector<Frames>& xs) {
      std::vector<int> out;
      for (const auto& x : xs) out.push_back(linear.predict(x));
      return out;
    };
    result["test"] = score_json(truth_of(test), predictions(test_features, run), data.labels);
    result["train"] = score_json(truth_of(train), predictions(train_features, run), data.labels);
    result["seconds"] = {{"total", since(t0)}, {"fit", fit_seconds}};
    result["c"] = linear.c();
    if (params.linear.readout.c == 0) result["c_accuracy"] = linear.c_accuracy();
  }
  json recorded = to_json(params);
  recorded["dtw"].erase("threads");  // how it ran, not what it computed
  recorded["linear"].erase("threads");
  result["params"] = recorded;
  std::string input = input_summary(params.preprocess);
  if (job.method == "linear")
    input += fmt::format(", {} frames{}{}", params.linear.length,
                         params.linear.differences ? " + differences" : "",
                         params.linear.readout.kernel == LinearKernel::rbf ? ", RBF" : "");
  result["input"] = input;
  return result;
}

// Online recognition on one subject's recordings (stream-loso): a model fitted on the other
// subjects' actions and the stretches between them (stream_training_set, their class "none"),
// then every frame of the held-out recordings decided by the recogniser (pyramid), by the same
// model over fixed windows centred on each frame (pyramid-window: offline, no state), or by
// DTW 1-NN over such windows (dtw-1nn). "test" scores the frames (none a class of its own);
// "stream" holds the segmentation metrics and each recording's true and decided segments.
// The recogniser over whole recordings: every frame's decision (-1: none) and the closed
// segments (the class none's left out).
struct Recognised {
  std::vector<std::vector<int>> decided;
  std::vector<std::vector<LabelledSegment>> segments;
  std::vector<int> windows;
};
Recognised recognise(const Model& m, const StreamParams& params,
                     const std::vector<const Recording*>& recordings, int none) {
  Recognised out;
  out.decided.resize(recordings.size());
  out.segments.resize(recordings.size());
  StreamRecogniser recogniser(m, params);
  for (std::size_t i = 0; i < recordings.size(); ++i) {
    const Frames& f = recordings[i]->frames;
    out.decided[i].assign(static_cast<std::size_t>(f.rows()), -1);
    auto take = [&](const std::vector<StreamDecision>& ds) {
      for (const auto& d : ds) out.decided[i][d.frame] = d.label == none ? -1 : d.label;
    };
    for (Eigen::Index t = 0; t < f.rows(); ++t)
      take(recogniser.push(f.row(t).data(), static_cast<std::size_t>(f.cols())));
    take(recogniser.finish());
    for (const auto& sg : recogniser.take_segments())
      if (sg.label != none && sg.label >= 0)
        out.segments[i].push_back({sg.start, sg.end, sg.label});
  }
  out.windows = recogniser.windows();
  return out;
}

// How well closed segments cover recordings, pooled over them: frames whose painted label
// (none between segments) is the true one, and segmental F1 at IoU 0.50.
struct SegmentScore {
  long right = 0, frames = 0;
  F1Counts f50;
  double frame_accuracy() const {
    return frames > 0 ? static_cast<double>(right) / static_cast<double>(frames) : 0.0;
  }
  // What nested selection of the recogniser's settings maximises: both of the issue's
  // targets, equally (F1 is in %).
  double criterion() const { return 0.5 * (frame_accuracy() + f50.f1() / 100); }
  SegmentScore& operator+=(const SegmentScore& o) {
    right += o.right, frames += o.frames, f50 += o.f50;
    return *this;
  }
};
SegmentScore segment_score(const std::vector<const Recording*>& recordings,
                           const std::vector<std::vector<LabelledSegment>>& segments) {
  SegmentScore score;
  for (std::size_t i = 0; i < recordings.size(); ++i) {
    const auto rows = static_cast<std::size_t>(recordings[i]->frames.rows());
    const std::vector<int> truth = frames_of(recordings[i]->actions, rows);
    const std::vector<int> painted = frames_of(segments[i], rows);
    for (std::size_t t = 0; t < rows; ++t) score.right += painted[t] == truth[t];
    score.frames += static_cast<long>(rows);
    score.f50 += segmental_f1(segments_of(truth), segments[i], 0.50);
  }
  return score;
}

// Nested selection in a stream condition: each variant (model keys and stream.* keys) trained
// on the inner folds' training subjects' recordings, as the job trains, and its recogniser run
// over the held-out subjects' whole recordings; the variant with the highest criterion
// (SegmentScore, pooled over the inner folds and seeds; ties: the earlier listed) is chosen.
// Variants that differ in stream.* keys alone share their models.
std::pair<PipelineParams, StreamParams> select_stream_variant(
    const PipelineParams& base, const StreamParams& base_stream,
    const ExperimentSpec::Selection& sel, const std::vector<const Recording*>& train,
    const Dataset& dataset, int none, json& record) {
  const auto [fold, folds] = inner_folds(train, sel.folds, "recordings");
  struct Candidate {
    PipelineParams model;
    StreamParams stream;
    std::string model_key;
  };
  std::vector<Candidate> candidates;
  for (const auto& v : sel.variants) {
    Candidate x{base, base_stream, ""};
    for (const auto& set : v.sets) {
      if (is_stream_set(set))
        x.stream = apply_override(x.stream, set);
      else
        x.model = apply_override(x.model, set);
    }
    x.model_key = to_json(x.model).dump();
    candidates.push_back(std::move(x));
  }
  std::vector<SegmentScore> total(candidates.size());
  std::vector<std::vector<double>> by_seed(candidates.size());
  for (int k = sel.first_seed; k < sel.first_seed + sel.seeds; ++k) {
    std::vector<SegmentScore> seed_total(candidates.size());
    for (int f = 0; f < folds; ++f) {
      std::vector<const Recording*> in, out;
      for (std::size_t i = 0; i < train.size(); ++i) (fold[i] == f ? out : in).push_back(train[i]);
      std::map<std::string, Model> models;  // this fold's, by model parameters
      for (std::size_t v = 0; v < candidates.size(); ++v) {
        const Candidate& x = candidates[v];
        auto it = models.find(x.model_key);
        if (it == models.end()) {
          PipelineParams q = x.model;
          q.seed = inner_selection_seed(q.seed, k);
          it = models
                   .emplace(x.model_key,
                            fit_model(q, dataset.topology, stream_training_set(in, none),
                                      dataset.class_names))
                   .first;
        }
        seed_total[v] += segment_score(out, recognise(it->second, x.stream, out, none).segments);
      }
    }
    for (std::size_t v = 0; v < candidates.size(); ++v) {
      by_seed[v].push_back(seed_total[v].criterion());
      total[v] += seed_total[v];
    }
  }
  json names = json::array(), criterion = json::array(), frames = json::array(),
       f50 = json::array();
  std::size_t best = 0;
  for (std::size_t v = 0; v < candidates.size(); ++v) {
    names.push_back(sel.variants[v].name);
    criterion.push_back(total[v].criterion());
    frames.push_back(total[v].frame_accuracy());
    f50.push_back(total[v].f50.f1());
    if (total[v].criterion() > total[best].criterion()) best = v;
  }
  record = {{"variants", names},
            {"inner_accuracy", criterion},
            {"criterion", "mean of closed-segment frame accuracy and F1@50"},
            {"inner_segment_frame_accuracy", frames},
            {"inner_f1_50", f50},
            {"chosen", names[best]},
            {"folds", folds}};
  if (sel.seeds > 1) record["inner_seed_accuracy"] = by_seed;
  if (sel.first_seed > 0) record["inner_seeds"] = inner_seed_range(sel);
  return {candidates[best].model, candidates[best].stream};
}

json run_stream_job(const ExperimentSpec& spec, const ExperimentCondition& c,
                    const ConditionData& data, const ExperimentJob& job, int threads,
                    const fs::path& model_file) {
  const Fold& fold = data.split.folds[static_cast<std::size_t>(job.fold)];
  const std::set<std::string> test_ids(fold.test.begin(), fold.test.end());
  std::vector<const Recording*> train, test;
  for (const auto& r : data.recordings) (test_ids.count(r.id) ? test : train).push_back(&r);
  const std::vector<std::string>& names = data.dataset.class_names;
  const int none = static_cast<int>(names.size()) - 1;
  const Topology& topology = data.dataset.topology;
  const auto t0 = Clock::now();
  std::vector<std::vector<int>> decided(test.size());  // per frame, -1 for none
  std::vector<std::vector<LabelledSegment>> segments(test.size());
  json result;
  double fit_seconds = 0;
  // A window of `length` frames centred on frame t of a recording of `rows` frames.
  auto centred = [](std::size_t t, std::size_t length, std::size_t rows) {
    const std::size_t len = std::min(length, rows);
    std::size_t b = t >= len / 2 ? t - len / 2 : 0;
    b = std::min(b, rows - len);
    return std::pair{b, len};
  };
  auto as_label = [&](int l) { return l == none ? -1 : l; };
  Clock::time_point decide_start;
  if (job.method == "dtw-1nn") {
    const BaselineParams params = baseline_params(spec, c, job.method, threads);
    std::vector<OwnedLabelledFrames> training = stream_training_set(train, none);
    Preprocessor pre(topology, params.preprocess);
    std::vector<const Frames*> frames;
    for (const auto& t : training) frames.push_back(&t.frames);
    pre.fit(frames);
    std::vector<Frames> x;
    std::vector<int> y, subjects;
    std::vector<std::size_t> lengths;
    for (const auto& t : training) {
      Frames f = pre.transform(t.frames).features;
      if (f.rows() == 0) continue;
      lengths.push_back(static_cast<std::size_t>(t.frames.rows()));
      x.push_back(std::move(f));
      y.push_back(t.label);
      subjects.push_back(t.subject);
    }
    if (x.empty())
      throw std::invalid_argument("stream: no training sequence survived preprocessing");
    DtwNearestNeighbour dtw(params.dtw);
    dtw.fit(x, y, subjects);
    fit_seconds = since(t0);
    std::sort(lengths.begin(), lengths.end());
    const std::size_t length = lengths[lengths.size() / 2];
    // Every eighth of a window: DTW against every training sequence at every frame would take
    // an hour a fold; the frames between take the decision of the window before them.
    const std::size_t stride = std::max<std::size_t>(1, length / 8);
    decide_start = Clock::now();
    for (std::size_t i = 0; i < test.size(); ++i) {
      const auto rows = static_cast<std::size_t>(test[i]->frames.rows());
      decided[i].assign(rows, -1);
      for (std::size_t t = 0; t < rows; t += stride) {
        const auto [b, len] = centred(t, length, rows);
        const Frames f = pre.transform(test[i]->frames.middleRows(static_cast<Eigen::Index>(b),
                                                                  static_cast<Eigen::Index>(len)))
                             .features;
        const int label = f.rows() > 0 ? as_label(dtw.predict(f)) : -1;
        for (std::size_t u = t; u < std::min(rows, t + stride); ++u) decided[i][u] = label;
      }
      segments[i] = segments_of(decided[i]);
    }
    result["window"] = {{"length", length}, {"stride", stride}};
    result["input"] = input_summary(params.preprocess);
  } else {
    PipelineParams params = method_params(spec, c, job.method, job.model_seed, threads);
    if (params.architecture != Architecture::pyramid)
      throw std::invalid_argument("stream: only the pyramid architecture streams");
    StreamParams settings = stream_params(spec, c);
    if (auto it = spec.selections.find(job.method); it != spec.selections.end()) {
      json selection;
      std::tie(params, settings) =
          select_stream_variant(params, settings, it->second, train, data.dataset, none, selection);
      result["selection"] = std::move(selection);
    }
    const Model m = fit_model(params, topology, stream_training_set(train, none), names);
    fit_seconds = since(t0);
    decide_start = Clock::now();
    if (job.method == "pyramid") {
      Recognised r = recognise(m, settings, test, none);
      decided = std::move(r.decided);
      segments = std::move(r.segments);
      result["windows"] = r.windows;
      result["stream_settings"] = to_json(settings)["stream"];
    } else {  // pyramid-window
      // The read-out alone, as the recogniser scores its windows: the trajectory layer aligns
      // whole segmented sequences, and the bar should read the recogniser's probabilities.
      const Model windows = without_trajectories(m);
      const std::size_t length = static_cast<std::size_t>(m.length_percentiles.at(2));
      // The fixed windows' own threshold: the recogniser's default when they were first
      // measured, kept when the recogniser's changed, so that the bar it is held to stays put.
      // The none class is weighed as the recogniser weighs it (stream.none_weight): a rule for
      // reading the same model's probabilities, which the windows should have as much as the
      // recogniser does.
      const double threshold = 0.4;
      const double none_weight = stream_params(spec, c).none_weight;
      const auto none_at = std::find(m.class_labels.begin(), m.class_labels.end(), none);
      const int none_index =
          none_at == m.class_labels.end() ? -1 : static_cast<int>(none_at - m.class_labels.begin());
      for (std::size_t i = 0; i < test.size(); ++i) {
        const Frames& f = test[i]->frames;
        const auto rows = static_cast<std::size_t>(f.rows());
        decided[i].assign(rows, -1);
        for (std::size_t t = 0; t < rows; ++t) {
          const auto [b, len] = centred(t, length, rows);
          try {
            const Prediction p = windows.predict(
                f.middleRows(static_cast<Eigen::Index>(b), static_cast<Eigen::Index>(len)));
            const std::size_t top = weighted_leader(p.probabilities, none_index, none_weight);
            decided[i][t] = p.probabilities[top] < threshold ? -1 : as_label(m.class_labels[top]);
          } catch (const std::invalid_argument&) {
            decided[i][t] = -1;  // no frame of the window survived preprocessing
          }
        }
        segments[i] = segments_of(decided[i]);
      }
      result["window"] = {{"length", length}, {"stride", 1}};
    }
    result["input"] = input_summary(params.preprocess);
    ModelInfo info;
    info.dataset = c.dataset;
    info.subset = c.subset;
    info.protocol = c.protocol;
    info.fold = job.fold;
    info.test_ids = fold.test;
    fs::create_directories(model_file.parent_path());
    save_model(m, model_file, info);
  }
  const double decide_seconds = since(decide_start);
  // Frame-wise scores (none as its own class), and the segmentation metrics.
  std::vector<int> truth_all, decided_all;
  F1Counts f10, f25, f50;
  double edit = 0;
  std::vector<long> delays;
  long missed = 0, frames_total = 0, segment_right = 0;
  json recordings = json::array();
  for (std::size_t i = 0; i < test.size(); ++i) {
    const Recording& r = *test[i];
    const auto rows = static_cast<std::size_t>(r.frames.rows());
    const std::vector<int> truth = frames_of(r.actions, rows);
    const std::vector<int> painted = frames_of(segments[i], rows);
    for (std::size_t t = 0; t < rows; ++t) {
      truth_all.push_back(truth[t] < 0 ? none : truth[t]);
      decided_all.push_back(decided[i][t] < 0 ? none : decided[i][t]);
      segment_right += painted[t] == truth[t];
    }
    frames_total += static_cast<long>(rows);
    // The truth as segments (overlapping labels resolved as frames_of paints them).
    const auto true_segments = segments_of(truth);
    f10 += segmental_f1(true_segments, segments[i], 0.10);
    f25 += segmental_f1(true_segments, segments[i], 0.25);
    f50 += segmental_f1(true_segments, segments[i], 0.50);
    edit += edit_score(true_segments, segments[i]);
    for (const long d : detection_delays(true_segments, decided[i])) {
      if (d < 0)
        ++missed;
      else
        delays.push_back(d);
    }
    auto segs_json = [](const std::vector<LabelledSegment>& v) {
      json a = json::array();
      for (const auto& x : v) a.push_back({x.start, x.end, x.label});
      return a;
    };
    recordings.push_back({{"id", r.id},
                          {"frames", rows},
                          {"truth", segs_json(true_segments)},
                          {"decided", segs_json(segments_of(decided[i]))},
                          {"segments", segs_json(segments[i])}});
  }
  std::sort(delays.begin(), delays.end());
  result["test"] = score_json(truth_all, decided_all, data.labels);
  auto f1_json = [](const F1Counts& x) {
    return json{{"f1", x.f1()},
                {"true_positives", x.true_positives},
                {"false_positives", x.false_positives},
                {"false_negatives", x.false_negatives}};
  };
  result["stream"] = {
      {"frame_accuracy", result["test"]["accuracy"]},
      {"segment_frame_accuracy",
       frames_total > 0 ? static_cast<double>(segment_right) / static_cast<double>(frames_total)
                        : 0.0},
      {"f1_10", f1_json(f10)},
      {"f1_25", f1_json(f25)},
      {"f1_50", f1_json(f50)},
      {"edit", test.empty() ? 0.0 : edit / static_cast<double>(test.size())},
      {"delay_median", delays.empty() ? json(nullptr) : json(delays[delays.size() / 2])},
      {"actions", static_cast<long>(delays.size()) + missed},
      {"missed", missed},
      {"ms_per_frame", frames_total > 0 ? 1000.0 * decide_seconds / frames_total : 0.0},
      {"synthetic", c.dataset != "utkinect"},
      {"recordings", recordings}};
  result["seconds"] = {{"total", since(t0)}, {"fit", fit_seconds}, {"decide", decide_seconds}};
  return result;
}

}  // namespace

namespace {
// An integer field of an experiment file, `fallback` if absent: a whole number in [lo, hi], or
// an error naming the field (the JSON library would wrap 4294967297 to 1 in an int).
int integer_field(const json& object, const char* key, int fallback, int lo, int hi,
                  const std::string& source, const std::string& where) {
  if (!object.contains(key)) return fallback;
  const json& v = object.at(key);
  const bool fits = v.is_number_unsigned()  ? std::cmp_less_equal(v.get<std::uint64_t>(), hi)
                    : v.is_number_integer() ? std::in_range<int>(v.get<std::int64_t>())
                                            : false;
  const int x = fits ? v.get<int>() : lo - 1;
  if (x < lo || x > hi)
    bad_spec(source,
             fmt::format("{}{} = {}: expected an integer in {}..{}", where, key, v.dump(), lo, hi));
  return x;
}
}  // namespace

ExperimentSpec parse_experiment(const json& doc, const std::string& source) {
  if (!doc.is_object()) bad_spec(source, "expected a JSON object");
  check_keys(doc,
             {"name", "description", "methods", "seeds", "conditions", "set", "reference",
              "epoch_divisor", "baseline_reference", "select", "model_seeds"},
             source, "");
  ExperimentSpec s;
  s.source = doc;
  try {
    s.name = doc.at("name").get<std::string>();
    s.description = doc.value("description", "");
    s.methods = doc.contains("methods") ? string_list(doc.at("methods"), source, "methods")
                                        : experiment_method_names();
    s.seeds = integer_field(doc, "seeds", 10, 1, 100000, source, "");
    s.epoch_divisor = integer_field(doc, "epoch_divisor", 1, 1, 1000000, source, "");
    if (doc.contains("set"))
      for (const auto& [method, list] : doc.at("set").items())
        s.method_sets[method] = string_list(list, source, "set." + method);
    if (doc.contains("select")) {
      if (!doc.at("select").is_object())
        bad_spec(source, "'select' must map model methods to {folds, variants}");
      for (const auto& [method, sel] : doc.at("select").items()) {
        if (method != "gg" && method != "som" && method != "pyramid")
          bad_spec(source, fmt::format("select.{}: only gg, som and pyramid select", method));
        check_keys(sel, {"folds", "seeds", "first_seed", "variants"}, source,
                   " in select." + method);
        ExperimentSpec::Selection x;
        x.folds = integer_field(sel, "folds", 5, 2, 1000, source, "select." + method + ".");
        x.seeds = integer_field(sel, "seeds", 1, 1, 100, source, "select." + method + ".");
        x.first_seed =
            integer_field(sel, "first_seed", 0, 0, 100000, source, "select." + method + ".");
        if (!sel.contains("variants") || !sel.at("variants").is_array() ||
            sel.at("variants").empty())
          bad_spec(source, fmt::format("select.{}.variants must be a non-empty list", method));
        std::set<std::string> names;
        for (const auto& v : sel.at("variants")) {
          check_keys(v, {"name", "set"}, source, " in a variant of select." + method);
          ExperimentSpec::Variant var;
          var.name = v.at("name").get<std::string>();
          if (var.name.empty() || !names.insert(var.name).second)
            bad_spec(source, fmt::format("select.{}: variant names must be non-empty and "
                                         "distinct ('{}')",
                                         method, var.name));
          if (v.contains("set")) var.sets = string_list(v.at("set"), source, "set");
          x.variants.push_back(std::move(var));
        }
        s.selections[method] = std::move(x);
      }
    }
    if (doc.contains("model_seeds")) {
      if (!doc.at("model_seeds").is_object())
        bad_spec(source, "'model_seeds' must map model methods to a number of models per run");
      for (const auto& [method, v] : doc.at("model_seeds").items()) {
        if (method != "gg" && method != "som" && method != "pyramid")
          bad_spec(source, fmt::format("model_seeds.{}: only gg, som and pyramid have a model "
                                       "seed (dtw-1nn and linear give one result a split)",
                                       method));
        s.model_seeds[method] =
            integer_field(doc.at("model_seeds"), method.c_str(), 1, 1, 100, source, "model_seeds.");
      }
    }
    s.reference = doc.value("reference", json::object());
    s.baseline_reference = doc.value("baseline_reference", json::object());
    if (!doc.contains("conditions") || !doc.at("conditions").is_array() ||
        doc.at("conditions").empty())
      bad_spec(source, "'conditions' must be a non-empty list");
    for (const auto& c : doc.at("conditions")) {
      check_keys(c, {"label", "dataset", "subset", "labels", "protocol", "folds", "set", "methods"},
                 source, " in a condition");
      ExperimentCondition x;
      x.label = c.at("label").get<std::string>();
      x.dataset = c.at("dataset").get<std::string>();
      x.subset = c.value("subset", "all");
      x.labels = c.value("labels", "");
      x.protocol = c.at("protocol").get<std::string>();
      x.max_folds =
          integer_field(c, "folds", 0, 0, 1000000, source, "condition '" + x.label + "': ");
      if (c.contains("set")) x.sets = string_list(c.at("set"), source, "set");
      if (c.contains("methods")) {
        x.methods = string_list(c.at("methods"), source, "methods");
        if (x.methods.empty())
          bad_spec(source, fmt::format("condition '{}': 'methods' is empty", x.label));
      }
      s.conditions.push_back(std::move(x));
    }
  } catch (const json::exception& e) {
    bad_spec(source, fmt::format("malformed: {}", e.what()));
  }
  if (s.name.empty()) bad_spec(source, "'name' is empty");
  if (s.seeds < 1) bad_spec(source, "'seeds' must be at least 1");
  const auto known = experiment_method_names();
  auto check_method = [&](const std::string& m) {
    if (std::find(known.begin(), known.end(), m) == known.end())
      bad_spec(source, fmt::format("unknown method '{}' (known: gg, som, pyramid, pyramid-window, "
                                   "dtw-1nn, linear)",
                                   m));
  };
  for (const auto& m : s.methods) check_method(m);
  for (const auto& c : s.conditions)
    for (const auto& m : c.methods) check_method(m);
  if (!s.baseline_reference.is_object())
    bad_spec(source, "'baseline_reference' must map condition labels to {method: accuracy}");
  for (const auto& item : s.baseline_reference.items()) {
    // Not a structured binding: clang 14 (the fuzz build) cannot capture one in a lambda.
    const std::string& label = item.key();
    const nlohmann::json& methods = item.value();
    if (std::none_of(s.conditions.begin(), s.conditions.end(),
                     [&](const ExperimentCondition& c) { return c.label == label; }))
      bad_spec(source, fmt::format("baseline_reference names no condition '{}'", label));
    if (!methods.is_object())
      bad_spec(source, fmt::format("baseline_reference.{} must map methods to accuracies", label));
    for (const auto& [m, v] : methods.items())
      if (!is_baseline(m) || !v.is_number())
        bad_spec(source, fmt::format("baseline_reference.{}.{}: expected dtw-1nn or linear with "
                                     "an accuracy in %",
                                     label, m));
  }
  for (const auto& [m, sets] : s.method_sets)
    if (m != "all" && m != "gg" && m != "som" && m != "pyramid" && !is_baseline(m))
      bad_spec(source,
               fmt::format("'set' applies to gg, som, all (both), dtw-1nn or linear, not '{}'", m));
  for (const auto& m : {"dtw-1nn", "linear"})
    if (auto it = s.method_sets.find(m); it != s.method_sets.end()) try {
        (void)baseline_params(s, ExperimentCondition{}, m, 1);
      } catch (const std::invalid_argument& e) {
        bad_spec(source, fmt::format("set.{}: {}", m, e.what()));
      }
  // stream.* keys reach the recogniser, which runs in stream conditions alone (as pyramid).
  const bool streams = std::any_of(s.conditions.begin(), s.conditions.end(), [&](const auto& c) {
    const auto ms = condition_methods(s, c);
    return is_stream(c.protocol) && std::find(ms.begin(), ms.end(), "pyramid") != ms.end();
  });
  auto check_stream_sets = [&](const std::vector<std::string>& sets, const std::string& where,
                               bool allowed) {
    for (const auto& set : sets)
      if (is_stream_set(set) && !allowed)
        bad_spec(source, fmt::format("{}: '{}': stream.* keys set the recogniser, which runs in "
                                     "stream conditions (as pyramid) only",
                                     where, set));
  };
  for (const auto& [m, sets] : s.method_sets)
    check_stream_sets(sets, "set." + m, m == "pyramid" && streams);
  for (const auto& [m, sel] : s.selections)
    for (const auto& v : sel.variants) try {
        check_stream_sets(v.sets, fmt::format("select.{} variant '{}'", m, v.name),
                          m == "pyramid" && streams);
        PipelineParams p = method_params(s, ExperimentCondition{}, m, 0, 1);
        StreamParams q;
        for (const auto& set : v.sets) {
          if (is_stream_set(set))
            q = apply_override(q, set);
          else
            p = apply_override(p, set);
        }
        validate(p);
      } catch (const std::invalid_argument& e) {
        bad_spec(source, fmt::format("select.{} variant '{}': {}", m, v.name, e.what()));
      }
  std::set<std::string> labels;
  const auto protocols = protocol_names();
  const auto datasets = dataset_names();
  for (const auto& c : s.conditions) {
    // A label names directories of the results: "." and ".." would name others (".." once
    // ran every job and failed at the end).
    if (c.label.empty() || c.label.find_first_of("/\\ ") != std::string::npos || c.label == "." ||
        c.label == "..")
      bad_spec(source,
               fmt::format("condition label '{}' must be non-empty, without spaces or slashes, "
                           "and not . or ..",
                           c.label));
    if (!labels.insert(c.label).second)
      bad_spec(source, fmt::format("condition label '{}' appears twice", c.label));
    if (std::find(protocols.begin(), protocols.end(), c.protocol) == protocols.end() &&
        !is_stream(c.protocol))
      bad_spec(source, fmt::format("condition '{}': unknown protocol '{}'", c.label, c.protocol));
    if (condition_methods(s, c).empty())
      bad_spec(source, fmt::format("condition '{}': none of the experiment's methods runs on {}",
                                   c.label, c.protocol));
    for (const auto& m : condition_methods(s, c)) {
      if (is_stream(c.protocol) && !stream_method(m))
        bad_spec(source, fmt::format("condition '{}': stream-loso runs pyramid, pyramid-window "
                                     "and dtw-1nn, not {}",
                                     c.label, m));
      if (!is_stream(c.protocol) && m == "pyramid-window")
        bad_spec(source, fmt::format("condition '{}': pyramid-window runs on stream-loso "
                                     "conditions only",
                                     c.label));
    }
    {
      const auto ms = condition_methods(s, c);
      check_stream_sets(
          c.sets, fmt::format("condition '{}'", c.label),
          is_stream(c.protocol) && std::find(ms.begin(), ms.end(), "pyramid") != ms.end());
    }
    if (std::find(datasets.begin(), datasets.end(), c.dataset) == datasets.end())
      bad_spec(source, fmt::format("condition '{}': unknown dataset '{}'", c.label, c.dataset));
    if (c.max_folds < 0)
      bad_spec(source, fmt::format("condition '{}': folds must be >= 0", c.label));
    if (c.protocol == "rand25-cv10" && !s.selections.empty())
      bad_spec(source, fmt::format("condition '{}': rand25-cv10 already selects among its ten "
                                   "folds; 'select' needs one training set per run",
                                   c.label));
    // Every override must parse for every method it reaches.
    for (const auto& m : condition_methods(s, c)) {
      try {
        if (is_baseline(m))
          (void)baseline_params(s, c, m, 1);
        else
          (void)method_params(s, c, m, 0, 1);
        if (is_stream(c.protocol) && m == "pyramid") (void)stream_params(s, c);
      } catch (const std::invalid_argument& e) {
        bad_spec(source, fmt::format("condition '{}': {}", c.label, e.what()));
      }
    }
  }
  return s;
}

json cut_experiment(json doc, const ExperimentCut& cut, const std::string& source) {
  if (cut.folds < 0) bad_spec(source, fmt::format("--folds {}: must be at least 1", cut.folds));
  if (cut.epoch_divisor > 0 && doc.is_object()) doc["epoch_divisor"] = cut.epoch_divisor;
  if (!doc.is_object() || !doc.contains("conditions") || !doc["conditions"].is_array())
    return doc;  // parse_experiment says what is wrong with it
  const json methods = doc.value("methods", json::array());
  for (auto& c : doc["conditions"]) {
    if (!c.is_object()) continue;
    const json& reach = c.contains("methods") ? c["methods"] : methods;
    for (const auto& set : cut.sets) {
      const auto dot = set.find('.');
      if (dot == std::string::npos || dot == 0 || set.find('=') == std::string::npos ||
          set.find('=') < dot)
        bad_spec(source, fmt::format("--set '{}': expected section.key=value", set));
      const std::string section = set.substr(0, dot);
      bool taken = false;
      const bool stream = is_stream(c.value("protocol", ""));
      for (const auto& m : reach)
        if (m.is_string())
          taken = taken || (section == "stream" ? stream && m.get<std::string>() == "pyramid"
                            : is_baseline(m.get<std::string>()) ? baseline_section(section)
                                                                : model_section(section));
      if (!taken)
        bad_spec(source,
                 fmt::format("--set '{}': no method of condition '{}' ({}) has a '{}' section", set,
                             c.value("label", "?"), reach.dump(), section));
      c["set"].push_back(set);
    }
    const std::string protocol = c.value("protocol", "");
    if (cut.folds > 0 && (protocol == "cs-all" || protocol == "loso" || is_stream(protocol)))
      c["folds"] = cut.folds;
  }
  return doc;
}

ExperimentSpec read_experiment(const fs::path& file, const ExperimentCut& cut) {
  json doc = read_json_file(file);
  if (!cut.empty()) doc = cut_experiment(std::move(doc), cut, file.string());
  return parse_experiment(doc, file.string());
}

namespace {

// The recordings a stream condition streams: UTKinect's own (whole joint files, with the gaps
// between actions), or for a dataset of segmented sequences one synthetic recording per subject,
// its sequences one after another in an order seeded by the subject.
std::vector<Recording> stream_recordings(const ExperimentCondition& c, const fs::path& root,
                                         const Dataset& dataset) {
  if (c.dataset == "utkinect") {
    const fs::path dir = dataset_directory(c.dataset, root);
    return read_utkinect_recordings(dir, c.labels.empty() ? "actionLabel.txt" : c.labels);
  }
  std::map<int, std::vector<const Sequence*>> by_subject;
  for (const auto& s : dataset.sequences) by_subject[s.subject].push_back(&s);
  std::vector<Recording> out;
  for (auto& [subject, seqs] : by_subject) {
    Random rng(derive_seed(0, 700 + static_cast<std::uint64_t>(subject)));
    rng.shuffle(seqs);
    Recording r = concatenate_sequences(seqs, fmt::format("s{:02}-synthetic", subject));
    r.subject = subject;
    out.push_back(std::move(r));
  }
  return out;
}

// One fold per subject: its recordings are the test side, everyone else's the training side.
Split stream_split(const std::vector<Recording>& recordings, const std::string& dataset) {
  Split split;
  split.dataset = dataset;
  split.protocol = "stream-loso";
  std::set<int> subjects;
  for (const auto& r : recordings) subjects.insert(r.subject);
  for (const int s : subjects) {
    Fold f;
    for (const auto& r : recordings) (r.subject == s ? f.test : f.train).push_back(r.id);
    split.folds.push_back(std::move(f));
  }
  return split;
}

ConditionData prepare_condition(const ExperimentCondition& c, const fs::path& root,
                                std::uint64_t split_seed) {
  ConditionData d;
  d.dataset = load_condition_data(c, root);
  if (is_stream(c.protocol)) {
    d.recordings = stream_recordings(c, root, d.dataset);
    d.split = stream_split(d.recordings, d.dataset.name);
    d.dataset.class_names.push_back("none");
    d.folds = chosen_folds(c, static_cast<int>(d.split.folds.size()));
    for (int l = 0; l < static_cast<int>(d.dataset.class_names.size()); ++l) d.labels.push_back(l);
    return d;
  }
  d.split = make_split(d.dataset, c.subset, c.protocol, split_seed);
  d.folds = chosen_folds(c, static_cast<int>(d.split.folds.size()));
  std::set<int> labels;
  for (const auto& s : d.dataset.sequences) labels.insert(s.label);
  d.labels.assign(labels.begin(), labels.end());
  return d;
}

}  // namespace

namespace {

using PreparedData = std::map<std::pair<int, std::uint64_t>, ConditionData>;

// The plan; a fold-based condition's data, which the plan needs for its folds, is kept in
// `prepared` (when given) so that running the plan does not load it again.
std::vector<ExperimentJob> plan_jobs(const ExperimentSpec& spec, int seeds_override,
                                     const fs::path& root, PreparedData* prepared) {
  const int seeds = seeds_override > 0 ? seeds_override : spec.seeds;
  std::vector<ExperimentJob> jobs;
  for (int ci = 0; ci < static_cast<int>(spec.conditions.size()); ++ci) {
    const auto& c = spec.conditions[static_cast<std::size_t>(ci)];
    std::vector<std::pair<int, int>> runs;  // (run, fold)
    if (is_seeded(c.protocol)) {
      for (int s = 0; s < seeds; ++s) runs.emplace_back(s, has_validation(c.protocol) ? -1 : 0);
    } else {
      ConditionData d = prepare_condition(c, root, 0);
      for (int f : d.folds) runs.emplace_back(f, f);
      if (prepared) prepared->emplace(std::pair{ci, std::uint64_t{0}}, std::move(d));
    }
    for (const auto& [run, fold] : runs)
      for (const auto& m : condition_methods(spec, c)) {
        const auto seed = is_seeded(c.protocol) ? static_cast<std::uint64_t>(run) : 0;
        jobs.push_back({ci, run, m, seed, fold, run == runs.front().first, seed, 0});
        const auto k = spec.model_seeds.find(m);
        if (k == spec.model_seeds.end() || is_seeded(c.protocol) || is_stream(c.protocol)) continue;
        for (int i = 1; i < k->second; ++i)
          jobs.push_back({ci, run, m, seed, fold, false, static_cast<std::uint64_t>(i), i});
      }
  }
  return jobs;
}

}  // namespace

std::vector<ExperimentJob> plan_experiment(const ExperimentSpec& spec, int seeds_override,
                                           const fs::path& root) {
  return plan_jobs(spec, seeds_override, root, nullptr);
}

namespace {
// "42 s", "17 min", "2 h 05 min": for progress lines.
std::string duration_text(double seconds) {
  if (seconds < 90) return fmt::format("{:.0f} s", seconds);
  if (seconds < 90 * 60) return fmt::format("{:.0f} min", seconds / 60);
  const long minutes = std::lround(seconds / 60);
  return fmt::format("{} h {:02} min", minutes / 60, minutes % 60);
}
}  // namespace

namespace {
// --methods and --conditions name what the experiment has, or nothing runs by mistake.
void check_filters(const ExperimentSpec& spec, const ExperimentOptions& o) {
  std::vector<std::string> methods = spec.methods, labels;
  for (const auto& c : spec.conditions) {
    labels.push_back(c.label);
    for (const auto& m : c.methods)
      if (std::find(methods.begin(), methods.end(), m) == methods.end()) methods.push_back(m);
  }
  auto check = [](const std::vector<std::string>& only, const std::vector<std::string>& known,
                  const char* what, const std::string& experiment) {
    for (const auto& name : only)
      if (std::find(known.begin(), known.end(), name) == known.end())
        throw std::invalid_argument(fmt::format("experiment {} has no {} '{}' (it has: {})",
                                                experiment, what, name, fmt::join(known, ", ")));
  };
  check(o.only_methods, methods, "method", spec.name);
  check(o.only_conditions, labels, "condition", spec.name);
}
}  // namespace

namespace {
// Runs `write` (a write_file_atomically with Replace::no) unless another process has written
// the file first: of shards racing for one new file exactly one writes it. Returns false if the
// file was there.
template <class Write>
bool write_unless_written(const fs::path& file, Write write) {
  if (fs::exists(file)) return false;
  try {
    write();
    return true;
  } catch (const DataError&) {
    if (fs::exists(file)) return false;  // another shard's, by a moment
    throw;
  }
}
}  // namespace

ExperimentSummary run_experiment(const ExperimentSpec& spec, const ExperimentOptions& o) {
  const auto start = Clock::now();
  if (o.jobs < 1) throw std::invalid_argument("experiment: jobs must be at least 1");
  if (o.force && o.resume)
    throw std::invalid_argument("experiment: give --force or --resume, not both");
  const bool sharded = o.shards > 0;
  if (o.shards < 0 || (sharded && (o.shard < 1 || o.shard > o.shards)) ||
      (!sharded && o.shard != 0))
    throw std::invalid_argument(fmt::format(
        "experiment: shard {} of {}: expected K/N with 1 <= K <= N", o.shard, o.shards));
  if (sharded && o.force)
    throw std::invalid_argument(
        "experiment: --force with --shard would remove the other shards' runs: start afresh in "
        "an empty directory instead");
  JobDealer* const dealer = o.dealer;
  if (dealer && sharded)
    throw std::invalid_argument(
        "experiment: shards and processes that share the jobs (MPI) are two ways of splitting "
        "one experiment: give one");
  if (dealer && (dealer->ranks() < 1 || dealer->rank() < 0 || dealer->rank() >= dealer->ranks()))
    throw std::invalid_argument(
        fmt::format("experiment: process {} of {}", dealer->rank(), dealer->ranks()));
  const bool follower = dealer && dealer->rank() > 0;
  check_filters(spec, o);
  const fs::path out = o.output;
  const fs::path manifest = out / "experiment.json";
  json recorded{{"spec", spec.source}, {"seeds", o.seeds > 0 ? o.seeds : spec.seeds}};
  PreparedData prepared;
  std::vector<ExperimentJob> jobs;
  // Datasets and splits, once per (condition, split seed); jobs only read them. The leader (or
  // a single process) writes the split files, shards the first of them to get there.
  auto prepare = [&](bool write_splits) {
    jobs = plan_jobs(spec, o.seeds, o.data_root, &prepared);
    for (const auto& j : jobs) {
      const auto key = std::pair{j.condition, j.split_seed};
      if (prepared.count(key)) continue;
      const auto& c = spec.conditions[static_cast<std::size_t>(j.condition)];
      prepared.emplace(key, prepare_condition(c, o.data_root, j.split_seed));
      if (!write_splits) continue;
      const fs::path split_file =
          out / "splits" / c.label / fmt::format("seed{:03d}.json", j.split_seed);
      fs::create_directories(split_file.parent_path());
      if (!sharded) {
        write_split(prepared.at(key).split, split_file);
      } else {
        write_unless_written(split_file,
                             [&] { write_split(prepared.at(key).split, split_file, Replace::no); });
      }
    }
  };
  // A follower waits for the leader's directory, then reads what it needs to run jobs. What
  // fails here (the data missing on this machine) fails every job dealt to it, so that the
  // others are not left waiting for it: the leader then reports the jobs as failed.
  std::string unable;
  if (follower) {
    const std::string leader_error = dealer->share_setup("");
    if (!leader_error.empty()) throw LeaderFailed(leader_error);
    try {
      json old;
      try {
        old = read_json_file(manifest);
      } catch (const DataError&) {
        old = nullptr;
      }
      if (old != recorded)
        throw std::invalid_argument(fmt::format(
            "{} holds another experiment than this process was given: every process must run "
            "the same experiment with the same options",
            out.string()));
      prepare(false);
    } catch (const std::exception& e) {
      unable = e.what();
    }
  } else {
    // The leader, or a single process: the directory checked (and cleared for force), the
    // manifest written, the data read and the splits written; the followers wait for it.
    auto prepare_directory = [&] {
      const bool exists = fs::exists(out);
      if (exists && !fs::is_directory(out))
        throw std::invalid_argument(fmt::format("{} exists and is not a directory", out.string()));
      const bool empty = !exists || fs::is_empty(out);
      // A shard may find the directory another shard is just creating (runs/ made, experiment.json
      // not yet): what an experiment writes, and nothing else, is no other experiment's.
      auto only_experiment_files = [&] {
        for (const auto& e : fs::directory_iterator(out)) {
          const std::string name = e.path().filename().string();
          if (name != "runs" && name != "splits" && name != "models" && name.rfind('.', 0) != 0)
            return false;
        }
        return true;
      };
      if (!empty && !(sharded && !fs::exists(manifest) && only_experiment_files())) {
        if (o.resume || sharded) {
          json old;
          try {
            old = read_json_file(manifest);
          } catch (const DataError&) {
            old = nullptr;  // missing or unreadable: not the same experiment
          }
          if (old != recorded)
            throw std::invalid_argument(
                fmt::format("{} holds a different experiment (or other files): --resume "
                            "continues only the same experiment with the same seeds",
                            out.string()));
        } else if (o.force) {
          // Only what an experiment writes is removed; anything else stays.
          for (const char* sub : {"runs", "models", "splits", "confusion", "figures"})
            fs::remove_all(out / sub);
          for (const char* file : {"experiment.json", "metrics.json", "table3.md", "table3.csv",
                                   "table4.md", "table4.csv", "report.html", "timing.json"})
            fs::remove(out / file);
        } else {
          throw std::invalid_argument(fmt::format(
              "{} is not empty: --resume to finish an interrupted run, --force to start afresh",
              out.string()));
        }
      }
      fs::create_directories(out / "runs");
      if (!sharded) {
        write_file_atomically(manifest, recorded.dump(1) + "\n");
      } else if (!write_unless_written(manifest,
                                       [&] {
                                         write_file_atomically(manifest, recorded.dump(1) + "\n",
                                                               Replace::no);
                                       }) &&
                 read_json_file(manifest) != recorded) {
        // Another shard created it first, for another experiment (or other seeds).
        throw std::invalid_argument(
            fmt::format("{} holds a different experiment: every shard must run the same "
                        "experiment with the same seeds, folds and sets",
                        out.string()));
      }
      prepare(true);
    };
    try {
      prepare_directory();
    } catch (const std::exception& e) {
      if (dealer) dealer->share_setup(e.what());
      throw;
    }
    if (dealer) dealer->share_setup("");
  }
  ExperimentSummary summary;
  summary.jobs = static_cast<int>(jobs.size());
  std::vector<std::size_t> todo;
  auto selected = [](const std::vector<std::string>& only, const std::string& name) {
    return only.empty() || std::find(only.begin(), only.end(), name) != only.end();
  };
  // The longest jobs first (the SOM's, then the GG's), so that no core idles at the end waiting
  // for one long job; the order cannot change a result.
  auto cost = [&](std::size_t i) {
    const std::string& m = jobs[i].method;
    return m == "som" ? 0 : m == "gg" ? 1 : m == "pyramid" ? 2 : 3;
  };
  // --shard K/N: the jobs in that order dealt to the shards in turn, whatever is done already.
  std::vector<int> shard_of(jobs.size(), 0);
  if (sharded) {
    std::vector<std::size_t> order(jobs.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t a, std::size_t b) { return cost(a) < cost(b); });
    for (std::size_t p = 0; p < order.size(); ++p)
      shard_of[order[p]] = static_cast<int>(p % static_cast<std::size_t>(o.shards)) + 1;
  }
  auto run_file = [&](std::size_t i) {
    const auto& c = spec.conditions[static_cast<std::size_t>(jobs[i].condition)];
    return out / "runs" / c.label / (run_stem(jobs[i]) + ".json");
  };
  auto finished_file = [&](std::size_t i) {
    if (!fs::exists(run_file(i))) return false;
    try {
      (void)read_json_file(run_file(i));
      return true;
    } catch (const DataError&) {
      return false;  // unreadable: run it again
    }
  };
  for (std::size_t i = 0; i < jobs.size() && !follower; ++i) {
    const auto& c = spec.conditions[static_cast<std::size_t>(jobs[i].condition)];
    const bool done = finished_file(i);
    if (done)
      ++summary.skipped;
    else if (!selected(o.only_methods, jobs[i].method) || !selected(o.only_conditions, c.label) ||
             (sharded && shard_of[i] != o.shard))
      ++summary.left;
    else
      todo.push_back(i);
  }
  std::stable_sort(todo.begin(), todo.end(),
                   [&](std::size_t a, std::size_t b) { return cost(a) < cost(b); });
  const int threads_per_job = o.jobs > 1 ? 1 : 0;
  // The next job: from this process's own list, or from the dealer, which the leader gives its
  // list to.
  std::atomic<std::size_t> next{0};
  if (dealer && !follower) dealer->deal(todo);
  auto take = [&]() -> std::optional<std::size_t> {
    if (dealer) return dealer->next();
    const std::size_t k = next++;
    return k < todo.size() ? std::optional<std::size_t>(todo[k]) : std::nullopt;
  };
  const std::string process =
      dealer ? fmt::format("process {}/{}: ", dealer->rank(), dealer->ranks()) : "";
  std::mutex mutex;
  std::string first_error;
  int finished = 0;
  long failures = 0;
  // What is running (for the heartbeat): job index -> start, and when a line was last logged.
  std::map<std::size_t, Clock::time_point> running;
  auto last_line = Clock::now();
  auto log = [&](const std::string& line) {  // with the mutex held
    last_line = Clock::now();
    if (o.log) o.log(line);
  };
  auto worker = [&] {
    while (const std::optional<std::size_t> index = take()) {
      if (!unable.empty() || *index >= jobs.size()) {  // a follower that cannot run jobs
        std::lock_guard<std::mutex> lock(mutex);
        ++failures;
        if (first_error.empty()) first_error = unable.empty() ? "a job out of the plan" : unable;
        continue;
      }
      const std::size_t i = *index;
      const ExperimentJob& job = jobs[i];
      const auto& c = spec.conditions[static_cast<std::size_t>(job.condition)];
      const ConditionData& data = prepared.at({job.condition, job.split_seed});
      const auto t0 = Clock::now();
      {
        std::lock_guard<std::mutex> lock(mutex);
        running[i] = t0;
      }
      try {
        json r;
        const fs::path model_file = out / "models" / c.label / (run_stem(job) + ".hgg");
        if (is_stream(c.protocol))
          r = run_stream_job(spec, c, data, job, threads_per_job, model_file);
        else if (!is_baseline(job.method))
          r = run_model_job(spec, c, data, job, threads_per_job, model_file);
        else
          r = run_baseline_job(spec, c, data, job, threads_per_job);
        r["condition"] = c.label;
        r["dataset"] = c.dataset;
        r["subset"] = c.subset;
        r["protocol"] = c.protocol;
        r["method"] = job.method;
        r["run"] = job.run;
        r["split_seed"] = job.split_seed;
        r["fold"] = job.fold;
        if (!is_baseline(job.method)) {
          r["model_seed"] = job.model_seed;
          r["model_seed_index"] = job.model_seed_index;
        }
        r["class_labels"] = data.labels;
        json names = json::array();
        for (int l : data.labels)
          names.push_back(data.dataset.class_names[static_cast<std::size_t>(l)]);
        r["class_names"] = names;
        if (!is_baseline(job.method))
          r["model"] = (fs::path("models") / c.label / (run_stem(job) + ".hgg")).string();
        const fs::path file = out / "runs" / c.label / (run_stem(job) + ".json");
        fs::create_directories(file.parent_path());
        write_file_atomically(file, r.dump() + "\n");
        std::lock_guard<std::mutex> lock(mutex);
        running.erase(i);
        ++finished;
        if (o.log && dealer) {
          log(fmt::format("{}{} {} {}: test {:.2f}% ({:.1f} s; {} here, {} elapsed)", process,
                          c.label, job.method, run_name(job),
                          100 * r["test"]["accuracy"].get<double>(), since(t0), finished,
                          duration_text(since(start))));
        } else if (o.log) {
          // The time left at the pace so far: an over-estimate, since the longest jobs run first.
          const double elapsed = since(start);
          const auto left = static_cast<double>(todo.size() - static_cast<std::size_t>(finished));
          log(fmt::format(
              "[{}/{}] {} {} {}: test {:.2f}% ({:.1f} s; {} elapsed, {})",
              finished + summary.skipped, jobs.size(), c.label, job.method, run_name(job),
              100 * r["test"]["accuracy"].get<double>(), since(t0), duration_text(elapsed),
              left > 0 ? "at most about " + duration_text(elapsed / finished * left) + " left"
                       : std::string("done")));
        }
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(mutex);
        running.erase(i);
        ++failures;
        if (first_error.empty())
          first_error = fmt::format("{} {} {}: {}", c.label, job.method, run_name(job), e.what());
        log(fmt::format("FAILED {}{} {} {}: {}", process, c.label, job.method, run_name(job),
                        e.what()));
      }
    }
  };
  // The heartbeat: a line whenever none has come for heartbeat_seconds.
  std::condition_variable stop_heartbeat;
  bool workers_done = false;
  std::thread heartbeat;
  if (o.heartbeat_seconds > 0 && o.log)
    heartbeat = std::thread([&] {
      const auto period = std::chrono::duration_cast<Clock::duration>(
          std::chrono::duration<double>(o.heartbeat_seconds));
      std::unique_lock<std::mutex> lock(mutex);
      while (!workers_done) {
        stop_heartbeat.wait_until(lock, last_line + period, [&] { return workers_done; });
        if (workers_done || Clock::now() < last_line + period || running.empty()) {
          if (Clock::now() >= last_line + period) last_line = Clock::now();  // idle: wait again
          continue;
        }
        std::string jobs_text;
        for (const auto& [i, started] : running) {
          const auto& j = jobs[i];
          jobs_text += fmt::format("{}{} {} {} for {}", jobs_text.empty() ? "" : ", ",
                                   spec.conditions[static_cast<std::size_t>(j.condition)].label,
                                   j.method, run_name(j), duration_text(since(started)));
        }
        if (dealer)
          log(fmt::format("{}[{} done here] still running: {} ({} elapsed)", process, finished,
                          jobs_text, duration_text(since(start))));
        else
          log(fmt::format("[{}/{}] still running: {} ({} elapsed)", finished + summary.skipped,
                          jobs.size(), jobs_text, duration_text(since(start))));
      }
    });
  std::vector<std::thread> pool;
  for (int t = 1; t < o.jobs; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (heartbeat.joinable()) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      workers_done = true;
    }
    stop_heartbeat.notify_all();
    heartbeat.join();
  }
  if (dealer) {  // every process waits for the others, and learns of their failures
    const long all_failures = dealer->finish(failures);
    if (follower && !unable.empty())
      throw std::runtime_error(fmt::format("{}cannot run jobs: {}", process, unable));
    if (!follower && first_error.empty() && all_failures > 0)
      throw std::runtime_error(fmt::format(
          "{} job(s) failed in other processes (their output says which and why); finished runs "
          "are kept: rerun with --resume",
          all_failures));
  }
  if (!first_error.empty())
    throw std::runtime_error(process + first_error +
                             " (finished runs are kept: rerun with --resume)");
  summary.seconds = since(start);
  if (follower) return summary;  // the leader writes the report
  if (sharded) {                 // the report is written once, by whoever runs after every shard
    for (std::size_t i = 0; i < jobs.size(); ++i)
      if (!finished_file(i))
        summary.missing.push_back(fmt::format(
            "{} {} {}", spec.conditions[static_cast<std::size_t>(jobs[i].condition)].label,
            jobs[i].method, run_name(jobs[i])));
    return summary;
  }
  if (summary.left > 0) {  // not every job has run: the experiment is unfinished
    write_report(out);
    return summary;
  }
  write_file_atomically(out / "timing.json", json{{"wall_seconds", summary.seconds},
                                                  {"jobs", o.jobs},
                                                  {"processes", dealer ? dealer->ranks() : 1},
                                                  {"job_count", summary.jobs},
                                                  {"skipped", summary.skipped}}
                                                     .dump(1) +
                                                 "\n");
  write_report(out);
  return summary;
}

}  // namespace hgg
