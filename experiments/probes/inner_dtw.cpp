// What DTW 1-NN scores on nested selection's inner folds: for each run of the six screening
// conditions (experiments/pyramid-select*.json), its training sequences dealt to the same five
// subject-grouped folds (grouped_folds, as select_variant deals them), the baseline fitted on
// four folds' subjects (its input and settings as in the honest runs) and scored on the fifth.
// The pyramid's inner accuracy on the same folds is each screening's "defaults" column, so the
// two compare on training subjects alone; no test subject is loaded into a fit or scored.
// Prints per condition the mean over runs and the inner recall of each class.
//
//   build/bench/inner_dtw [--data DIR] [--folds 5] [--only LABEL] [--pyramid yes]
//                         [--runs yes] [--sides yes] [--seed K] [--set section.key=value ...]
//                         [--dtw-joint-weights P]
// --pyramid yes also fits the pyramid at its defaults (seed 0) on each inner fold and prints its
// recall beside DTW's, and how many sequences only one of the two gets right; --runs yes each
// run's inner accuracy; --sides yes each class's recall apart for the sequences whose left side
// leads (left_side_dominance past 1/3, as preprocess.canonical_side decides) and the others;
// --set (repeatable) changes the pyramid's parameters from its defaults, as hgg train's; --seed K
// (K >= 1) fits it with the seed nested selection gives its K-th extra model per inner fold
// (select.pyramid.seeds: inner_selection_seed(run seed, K), the run seed 0 on these protocols),
// so that K = 0, 1, 2 are the three seeds of the pyramid-select* screenings' inner accuracies,
// and K = 3, 4, 5 those of a screening with select.pyramid.first_seed 3.
// --dtw-joint-weights P: DTW 1-NN's preprocess.joint_weight_power (default 1, the baseline's
// since 2026-12-25; 0: the recipe before it, which every DTW inner accuracy quoted in
// docs/MODEL.md before that day used). The pyramid's fits do not depend on it.
// experiments/probes/inner_paired.py runs it over seeds and applies the screenings' paired rule.
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "hgg/baselines.h"
#include "hgg/config.h"
#include "hgg/eval.h"
#include "hgg/experiment.h"
#include "hgg/io.h"
#include "hgg/pipeline.h"
#include "hgg/preprocess.h"
#include "hgg/random.h"
#include "hgg/readout.h"

using namespace hgg;

int main(int argc, char** argv) {
  std::string data, only;
  int folds = 5, seed = 0;
  double dtw_joint_weights = 1;
  bool pyramid = false, runs = false, sides = false;
  std::vector<std::string> overrides;
  if (argc % 2 == 0) {
    fmt::print(stderr, "inner_dtw: {} needs a value\n", argv[argc - 1]);
    return 2;
  }
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--data")
      data = v;
    else if (k == "--folds")
      folds = std::stoi(v);
    else if (k == "--only")
      only = v;
    else if (k == "--pyramid")
      pyramid = v == "yes";
    else if (k == "--runs")
      runs = v == "yes";
    else if (k == "--sides")
      sides = v == "yes";
    else if (k == "--seed")
      seed = std::stoi(v);
    else if (k == "--set")
      overrides.push_back(v);
    else if (k == "--dtw-joint-weights")
      dtw_joint_weights = std::stod(v);
    else {
      fmt::print(stderr, "inner_dtw: unknown option {}\n", k);
      return 2;
    }
  }
  if (seed < 0) {
    fmt::print(stderr, "inner_dtw: --seed must be at least 0\n");
    return 2;
  }
  if (!(dtw_joint_weights >= 0 && dtw_joint_weights <= 4)) {
    fmt::print(stderr, "inner_dtw: --dtw-joint-weights must be in [0, 4]\n");
    return 2;
  }
  try {  // a bad --set is refused before anything runs
    for (const std::string& o : overrides) (void)apply_override(PipelineParams{}, o);
  } catch (const std::exception& e) {
    fmt::print(stderr, "inner_dtw: --set: {}\n", e.what());
    return 2;
  }
  struct Condition {
    std::string label, dataset, subset, protocol;
  };
  const std::vector<Condition> conditions{
      {"florence-loso", "florence", "all", "loso"}, {"utkinect-loso", "utkinect", "all", "loso"},
      {"msr-as1-cs", "msr", "AS1", "cs"},           {"msr-as2-cs", "msr", "AS2", "cs"},
      {"msr-as3-cs", "msr", "AS3", "cs"},           {"msr-all-cs", "msr", "cvpr12", "cs"}};
  if (!only.empty() && std::none_of(conditions.begin(), conditions.end(),
                                    [&](const Condition& c) { return c.label == only; })) {
    fmt::print(stderr, "inner_dtw: --only {}: not one of the six conditions\n", only);
    return 2;
  }
  try {
    const auto root = find_data_root(data);
    double mean = 0;
    int ran = 0;
    for (const auto& c : conditions) {
      if (!only.empty() && c.label != only) continue;
      const Dataset ds = load_dataset({c.dataset, root, c.subset, ""});
      const Split split = make_split(ds, c.subset, c.protocol, 0);
      // The honest runs' baseline input (default_baseline_params("dtw-1nn"): heading frame,
      // body size, the joint weights at --dtw-joint-weights).
      PreprocessParams pp = default_baseline_params("dtw-1nn").preprocess;
      pp.joint_weight_power = dtw_joint_weights;
      double sum = 0;
      std::map<int, std::pair<long, long>> recall;  // class: right, total
      std::map<int, long> pyramid_right;            // class: right
      double pyramid_sum = 0;
      long only_dtw = 0, only_pyramid = 0;
      // --sides: per class and side (left_side_dominance past 1/3 or not), the predictions
      // DTW and the pyramid got right, and how many there were.
      std::map<std::pair<int, bool>, std::array<long, 3>> by_side;
      const std::vector<int> partners = mirror_partners(ds.topology);
      for (const Fold& outer : split.folds) {
        const auto train = select(ds, outer.train);
        std::vector<int> subjects;
        for (const Sequence* s : train) subjects.push_back(s->subject);
        const std::vector<int> fold = grouped_folds(subjects, folds);
        const int count = *std::max_element(fold.begin(), fold.end()) + 1;
        long right = 0, p_right = 0;
        for (int f = 0; f < count; ++f) {
          std::vector<const Frames*> in_frames;
          for (std::size_t i = 0; i < train.size(); ++i)
            if (fold[i] != f) in_frames.push_back(&train[i]->frames);
          Preprocessor pre(ds.topology, pp);
          pre.fit(in_frames);
          std::vector<Frames> x, queries;
          std::vector<int> y, s, truth;
          std::vector<const Sequence*> asked;  // the queries' sequences
          for (std::size_t i = 0; i < train.size(); ++i) {
            Frames t = pre.transform(train[i]->frames).features;
            if (t.rows() == 0) continue;
            if (fold[i] != f) {
              x.push_back(std::move(t));
              y.push_back(train[i]->label);
              s.push_back(train[i]->subject);
            } else {
              queries.push_back(std::move(t));
              truth.push_back(train[i]->label);
              asked.push_back(train[i]);
            }
          }
          DtwNearestNeighbour dtw(DtwParams{.threads = 0});
          dtw.fit(x, y, s);
          const auto got = dtw.predict(queries);
          std::vector<int> p_got;
          if (pyramid) {  // the pyramid at its defaults (seed 0) on the same folds
            std::vector<LabelledFrames> in;
            for (std::size_t i = 0; i < train.size(); ++i)
              if (fold[i] != f)
                in.push_back({&train[i]->frames, train[i]->label, train[i]->subject});
            PipelineParams pp_model = paper_params(c.dataset, c.subset, Architecture::pyramid);
            for (const std::string& o : overrides) pp_model = apply_override(pp_model, o);
            pp_model.seed = inner_selection_seed(pp_model.seed, seed);
            const Model m = fit_model(pp_model, ds.topology, in, ds.class_names);
            for (const Sequence* q : asked) p_got.push_back(m.predict(q->frames).label);
          }
          for (std::size_t i = 0; i < got.size(); ++i) {
            if (pyramid) {
              const bool p = p_got[i] == truth[i], d = got[i] == truth[i];
              p_right += p;
              pyramid_right[truth[i]] += p;
              only_dtw += d && !p;
              only_pyramid += p && !d;
            }
            if (sides) {
              const bool left =
                  left_side_dominance(asked[i]->frames, ds.topology, partners) > 1.0 / 3.0;
              auto& t = by_side[{truth[i], left}];
              t[0] += got[i] == truth[i];
              t[1] += pyramid && p_got[i] == truth[i];
              ++t[2];
            }
            right += got[i] == truth[i];
            recall[truth[i]].first += got[i] == truth[i];
            ++recall[truth[i]].second;
          }
        }
        sum += static_cast<double>(right) / static_cast<double>(train.size());
        if (runs)
          fmt::print("{} run {}: inner DTW 1-NN {:.2f} %{}\n", c.label, &outer - split.folds.data(),
                     100.0 * static_cast<double>(right) / static_cast<double>(train.size()),
                     pyramid
                         ? fmt::format(", pyramid {:.2f} %", 100.0 * static_cast<double>(p_right) /
                                                                 static_cast<double>(train.size()))
                         : std::string());
        pyramid_sum += static_cast<double>(p_right) / static_cast<double>(train.size());
      }
      const double acc = 100 * sum / static_cast<double>(split.folds.size());
      mean += acc;
      ++ran;
      fmt::print("{:<14} {:>2} runs  inner DTW 1-NN {:6.2f} %   per class:", c.label,
                 split.folds.size(), acc);
      for (const auto& [label, rt] : recall)
        fmt::print(" {} {:.0f}", ds.class_names[static_cast<std::size_t>(label)],
                   100.0 * static_cast<double>(rt.first) / static_cast<double>(rt.second));
      fmt::print("\n");
      for (const auto& [key, t] : by_side)
        fmt::print("  {} ({} side leads): {} predictions, DTW {:.0f} %, pyramid {:.0f} %\n",
                   ds.class_names[static_cast<std::size_t>(key.first)],
                   key.second ? "left" : "no left", t[2],
                   100.0 * static_cast<double>(t[0]) / static_cast<double>(t[2]),
                   100.0 * static_cast<double>(t[1]) / static_cast<double>(t[2]));
      if (!pyramid) continue;
      fmt::print("{:<14}          inner pyramid  {:6.2f} %   per class:", "",
                 100 * pyramid_sum / static_cast<double>(split.folds.size()));
      for (const auto& [label, rt] : recall)
        fmt::print(
            " {} {:.0f}", ds.class_names[static_cast<std::size_t>(label)],
            100.0 * static_cast<double>(pyramid_right[label]) / static_cast<double>(rt.second));
      fmt::print("\n{:<14}          right by DTW alone {}, by the pyramid alone {}\n", "", only_dtw,
                 only_pyramid);
    }
    if (ran > 1) fmt::print("mean of the {} conditions: {:.2f} %\n", ran, mean / ran);
  } catch (const std::exception& e) {
    fmt::print(stderr, "inner_dtw: {}\n", e.what());
    return 1;
  }
}
