// hgg train: fit the hierarchical model on the training sequences of a split and save it.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#if defined(__GLIBC__)
#include <malloc.h>
#endif
#include <algorithm>
#include <chrono>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "cli.h"
#include "hgg/config.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/stream.h"

namespace hgg::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string log_csv(const TrainingReport& r) {
  std::string s =
      "layer,epoch,rows,cols,growing,max_local_counter,quantisation_error,topographic_error,"
      "learning_rate,radius,seconds\n";
  // A pyramid's layer2 rows are its motion map's.
  for (const auto& [name, layer] : {std::pair{"layer1", &r.layer1}, std::pair{"layer2", &r.layer2}})
    for (const auto& e : layer->epochs)
      s += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", name, e.epoch, e.rows, e.cols,
                       e.growing ? 1 : 0, e.max_local_counter, e.quantisation_error,
                       e.topographic_error, e.learning_rate, e.radius, e.seconds);
  return s;
}

// A layer's epochs as the user can act on them. A growing grid's growth_epochs is the epoch in
// which growth ended, 0 if it never did: then every epoch grew and fine-tuning never ran, which
// once read "5 epochs (0 growing)".
std::string epochs_text(const LayerReport& layer, bool grows) {
  const std::size_t n = layer.epochs.size();
  if (!grows) return fmt::format("{} epochs", n);
  if (layer.growth_epochs == 0) return fmt::format("{} epochs, all growing (no fine-tuning)", n);
  return fmt::format("{} epochs, growth ended in epoch {}", n, layer.growth_epochs);
}
void warn_unfinished_growth(std::ostream& err, const LayerReport& layer, const char* section,
                            int max_neurons) {
  if (layer.epochs.empty() || layer.growth_epochs != 0) return;
  fmt::print(err,
             "hgg: warning: {} was still growing after its {} epochs (it stops at {} neurons), so "
             "it was never fine-tuned; more epochs ({}.epochs) or fewer neurons "
             "({}.max_neurons) let it settle\n",
             section, layer.epochs.size(), max_neurons, section, section);
}

// The held-out accuracy at the trajectory weight the fit kept (the best accuracy unless the
// log-loss chose).
double chosen_accuracy(const TrainingReport& report) {
  const auto& weights = trajectory_weight_candidates();
  for (std::size_t w = 0; w < report.trajectory_accuracy.size() && w < weights.size(); ++w)
    if (weights[w] == report.trajectory_weight) return report.trajectory_accuracy[w];
  return *std::max_element(report.trajectory_accuracy.begin(), report.trajectory_accuracy.end());
}

}  // namespace

void add_train(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    DatasetOptions data;
    SplitOptions split;
    std::string arch = "pyramid";
    std::string config;
    std::vector<std::string> sets;
    bool dry_run = false, quiet = false, force = false, gaps_as_none = false;
    std::string log;
    std::string output;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "train",
      "Train a model on the training sequences of a split (or on all sequences) and save it. "
      "The architecture is pyramid unless --arch says gg or som (the paper's, reproduced). "
      "Parameters start from the architecture's defaults for the dataset (pyramid: "
      "docs/MODEL.md; gg and som: the paper's, gamma 2500/2500 for MSR's 20 classes, else "
      "900/1600, SOM epochs of Table 4), then --config, then --set.");
  o->data.add_to(*sub);
  o->split.add_to(*sub);
  sub->add_option("--arch", o->arch,
                  "pyramid (hgg's architecture: growing grids over postures and over motion, "
                  "their soft activity pooled over a temporal pyramid, a linear read-out; "
                  "docs/MODEL.md), gg (the paper's hierarchical growing grids) or som (the "
                  "paper's SOM baseline)")
      ->check(CLI::IsMember({"gg", "som", "pyramid"}))
      ->capture_default_str();
  sub->add_option("--config", o->config, "JSON file of parameters (see --dry-run for every key)");
  sub->add_option("--set", o->sets,
                  "Override one parameter: section.key=value (repeatable), "
                  "e.g. layer1_gg.epochs=50 preprocess.attention=part; preprocess.frame=heading "
                  "preprocess.scale=body for the heading-aligned frame (docs/PREPROCESSING.md)");
  sub->add_flag("--gaps-as-none", o->gaps_as_none,
                "UTKinect only, for a model to stream (hgg stream, docs/STREAMING.md): also train "
                "on the unlabelled stretches between the actions of the training subjects' "
                "recordings, in pieces as long as the recording's median action, as a class named "
                "none; only recordings of subjects with no test sequence are used");
  sub->add_flag("--dry-run", o->dry_run,
                "Print the effective configuration and data, train nothing");
  sub->add_flag("-q,--quiet", o->quiet, "No progress on stderr");
  sub->add_option("--log", o->log, "Write per-epoch statistics of both layers (.json or .csv)");
  sub->add_option("-o,--output", o->output, "Model file to write");
  sub->add_flag("--force", o->force, "Replace an existing model or log file");
  sub->callback([o, &out, &err] {
    if (!o->dry_run && o->output.empty()) throw UsageError("-o MODEL is required (or --dry-run)");
    if (!o->dry_run) check_output_free(o->output, o->force);
    if (!o->log.empty()) {
      const auto ext = fs::path(o->log).extension();
      if (ext != ".json" && ext != ".csv") throw UsageError("--log must end in .json or .csv");
      check_output_free(o->log, o->force);
    }
    PipelineParams params =
        paper_params(o->data.dataset, o->data.subset, parse_architecture(o->arch));
    params.seed = o->split.seed;
    try {
      if (!o->config.empty()) {
        json c;
        try {
          c = read_json_file(o->config);
        } catch (const DataError& e) {
          throw UsageError(fmt::format("--config {}", e.what()));
        }
        params = apply_config(params, c);
      }
      for (const auto& s : o->sets) params = apply_override(params, s);
      if (const int quick = quick_divisor(); quick > 0) {
        params = divide_epochs(params, quick);
        fmt::print(err,
                   "hgg: HGG_QUICK={}: every epoch count divided by {}: a quick check, not a "
                   "result\n",
                   quick, quick);
      }
      validate(params);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    Dataset d = o->data.load();
    const auto split = o->split.resolve(d, o->data.subset);
    std::vector<const Sequence*> train;
    if (split) {
      train = select(d, split->folds[o->split.fold].train);
    } else {
      for (const auto& s : d.sequences) train.push_back(&s);
    }
    // --gaps-as-none: the stretches between the actions, as the utkinect-stream experiment
    // trains on them, from recordings whose subject has no test sequence.
    std::vector<OwnedLabelledFrames> gaps;
    std::vector<std::string> class_names = d.class_names;
    std::size_t gap_recordings = 0;
    if (o->gaps_as_none) {
      if (o->data.dataset != "utkinect")
        throw UsageError(
            "--gaps-as-none applies to --dataset utkinect only (its recordings are "
            "continuous; the other datasets' are one action each)");
      if (params.architecture != Architecture::pyramid)
        throw UsageError("--gaps-as-none trains a model to stream, which only --arch pyramid does");
      if (std::find(class_names.begin(), class_names.end(), "none") != class_names.end())
        throw UsageError("--gaps-as-none: the dataset already has a class named none");
      std::set<int> train_subjects, test_subjects;
      for (const auto* s : train) train_subjects.insert(s->subject);
      if (split)
        for (const auto* s : select(d, split->folds[o->split.fold].test))
          test_subjects.insert(s->subject);
      const auto recordings = read_utkinect_recordings(
          o->data.directory(), o->data.labels.empty() ? "actionLabel.txt" : o->data.labels);
      std::vector<const Recording*> eligible;
      for (const auto& r : recordings)
        if (train_subjects.count(r.subject) && !test_subjects.count(r.subject))
          eligible.push_back(&r);
      gap_recordings = eligible.size();
      const int none = static_cast<int>(class_names.size());
      class_names.push_back("none");
      for (auto& piece : stream_training_set(eligible, none))
        if (piece.label == none) gaps.push_back(std::move(piece));
      if (gaps.empty())
        fmt::print(err,
                   "hgg: warning: --gaps-as-none found no recording whose subject has no test "
                   "sequence (a protocol with subjects on both sides?): no none class\n");
    }
    if (o->dry_run) {
      json j{{"dataset", d.name},
             {"subset", o->data.subset},
             {"training_sequences", train.size()},
             {"gap_pieces", gaps.size()},
             {"split", split ? json{{"protocol", split->protocol},
                                    {"seed", split->seed},
                                    {"fold", o->split.fold},
                                    {"test_sequences", split->folds[o->split.fold].test.size()}}
                             : json(nullptr)},
             {"params", to_json(params)}};
      out << j.dump(2) << "\n";
      return;
    }
    if (!split)
      fmt::print(err,
                 "note: no --split or --protocol: training on all {} sequences, none held out\n",
                 train.size());
    // The fit consumes the training frames, and nothing else of the dataset is needed past this
    // point: hand the training frames over and drop the rest, test sequences included, so that
    // the process never holds the raw dataset and the fit's buffers at once.
    std::vector<OwnedLabelledFrames> owned;
    owned.reserve(train.size());
    for (const auto* s : train) {
      Sequence& mine = d.sequences[static_cast<std::size_t>(s - d.sequences.data())];
      owned.push_back({std::move(mine.frames), mine.label, mine.subject});
    }
    const std::size_t train_count = train.size();
    if (!gaps.empty())
      fmt::print(out, "plus {} unlabelled pieces of {} recordings, as the class none\n",
                 gaps.size(), gap_recordings);
    for (auto& g : gaps) owned.push_back(std::move(g));
    std::vector<OwnedLabelledFrames>().swap(gaps);
    train.clear();
    std::vector<Sequence>().swap(d.sequences);
    TrainingReport report;
    const auto start = std::chrono::steady_clock::now();
    // glibc keeps freed heap pages resident until asked, and a fit's phases free and allocate
    // buffers of very different sizes; trimming between them makes the process's peak the
    // largest phase's rather than the sum of what each left behind (MSR-P2: 31 MB of RSS down
    // to about 22 MB). It changes no result. The CLI owns its process; the library does not.
    auto trim = [] {
#if defined(__GLIBC__)
      malloc_trim(0);
#endif
    };
    const Model m = fit_model(params, d.topology, std::move(owned), class_names,
                              progress_printer(err, !o->quiet && err_is_terminal()), &report, trim);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ModelInfo info{d.name,
                   o->data.subset,
                   split ? split->protocol : "",
                   o->split.file,
                   split ? split->seed : 0,
                   o->split.fold,
                   split ? split->folds[o->split.fold].test : std::vector<std::string>{}};
    // Without --force the file is created, never replaced, even if another run made it since
    // the check above.
    save_model(m, o->output, info, o->force ? Replace::yes : Replace::no);
    if (!o->log.empty()) {
      if (fs::path(o->log).extension() == ".json")
        write_file_atomically(o->log, to_json(report).dump(1) + "\n",
                              o->force ? Replace::yes : Replace::no);
      else
        write_file_atomically(o->log, log_csv(report), o->force ? Replace::yes : Replace::no);
    }
    fmt::print(out, "trained {} on {} {} ({} sequences, {} frames, {} classes) in {:.1f} s\n",
               architecture_name(params.architecture), d.name, o->data.subset, train_count,
               report.training_frames, m.class_labels.size(), seconds);
    const bool pyramid = params.architecture == Architecture::pyramid;
    const bool grows = params.architecture != Architecture::som;
    fmt::print(out, "  layer 1  {}x{} neurons, {}, {:.1f} s\n", m.layer1.rows(), m.layer1.cols(),
               epochs_text(report.layer1, grows), report.layer1.seconds);
    if (grows)
      warn_unfinished_growth(
          err, report.layer1, pyramid ? "pyramid_map" : "layer1_gg",
          pyramid ? params.pyramid_map.max_neurons : params.layer1_gg.max_neurons);
    if (pyramid && params.pyramid.motion)
      warn_unfinished_growth(err, report.layer2, "motion_map", params.motion_map.max_neurons);
    if (params.architecture == Architecture::gg)
      warn_unfinished_growth(err, report.layer2, "layer2_gg", params.layer2_gg.max_neurons);
    if (params.architecture == Architecture::pyramid) {
      if (params.pyramid.motion)
        fmt::print(out, "  motion   {}x{} neurons, {}, tau {:.3g}, {:.1f} s\n", m.motion_map.rows(),
                   m.motion_map.cols(), epochs_text(report.layer2, true), m.motion_temperature,
                   report.layer2.seconds);
      if (params.pyramid.hand_map > 0) {
        // pyramid.choose_hand_map: each model's grouped folds keep its hand map or not.
        const auto kept = (m.hand_map.size() > 0 ? 1 : 0) +
                          std::count_if(m.members.begin(), m.members.end(),
                                        [](const Model& k) { return k.hand_map.size() > 0; });
        const std::string of_models = m.members.empty() ? ""
                                                        : fmt::format(", kept by {} of {} models",
                                                                      kept, m.members.size() + 1);
        // pyramid.hand_map_share: the share of the side leading less decided it.
        const std::string share =
            report.hand_side_share < 0
                ? ""
                : fmt::format(", each side leading {:.1f} % of the training sequences or more",
                              100 * report.hand_side_share);
        if (m.hand_map.size() > 0)
          fmt::print(out, "  hands    {}x{} neurons, tau {:.3g}{}{}{}\n", m.hand_map.rows(),
                     m.hand_map.cols(), m.hand_temperature,
                     m.params.pyramid.hand_pairs ? ", the higher arm apart from the other" : "",
                     of_models, share);
        else if (!report.hand_map_absent.empty())
          fmt::print(out, "  hands    not built: {}\n", report.hand_map_absent);
        else
          fmt::print(out, "  hands    left out by the grouped folds (pyramid.choose_hand_map){}\n",
                     of_models);
      }
      // pyramid.mirror_share: whether the mirror images were used, and the share that decided.
      if (report.mirror_side_share >= 0)
        fmt::print(out,
                   "  mirror   {} (the side leading less leads {:.1f} % of the training "
                   "sequences; pyramid.mirror_share {:g} %)\n",
                   report.mirror_off ? "no mirror images" : "the mirror images used",
                   100 * report.mirror_side_share, 100 * params.pyramid.mirror_share);
      fmt::print(out, "  pyramid  {} segments x {} neurons, read-out C = {:g}, {:.1f} s\n",
                 pyramid_segments(m.params.pyramid),
                 m.layer1.size() + m.motion_map.size() + m.hand_map.size(), m.readout.state().c,
                 report.labeller_seconds);
      if (report.folds_by_sequence)
        fmt::print(out,
                   "  folds    by sequence: {}, so the read-out's choices held out single "
                   "sequences, not subjects (somewhat optimistic)\n",
                   params.pyramid.sequence_folds
                       ? "pyramid.sequence_folds"
                       : "the training sequences' subjects are unknown or all one");
      if (params.pyramid.trajectories) {
        if (report.trajectory_accuracy.empty())
          fmt::print(out, "  trajectories: none kept (C fixed: no folds to weigh them on)\n");
        else {
          fmt::print(out,
                     "  trajectories: weight {:g} ({} paths kept), held-out accuracy {:.2f}% "
                     "against {:.2f}% for the read-out alone\n",
                     report.trajectory_weight, m.trajectories.sequences(),
                     100.0 * chosen_accuracy(report), 100.0 * report.trajectory_accuracy.front());
          std::string curve;  // the whole curve: how much the paths carry
          const auto& weights = trajectory_weight_candidates();
          for (std::size_t w = 0; w < report.trajectory_accuracy.size() && w < weights.size(); ++w)
            curve += fmt::format("{}{:g}: {:.2f}%", w ? ", " : "", weights[w],
                                 100.0 * report.trajectory_accuracy[w]);
          fmt::print(out, "  held-out accuracy by trajectory weight: {}\n", curve);
          if (!report.trajectory_log_loss.empty()) {
            std::string losses;
            for (std::size_t w = 0; w < report.trajectory_log_loss.size() && w < weights.size();
                 ++w)
              losses += fmt::format("{}{:g}: {:.4f}", w ? ", " : "", weights[w],
                                    report.trajectory_log_loss[w]);
            fmt::print(out, "  held-out log-loss by trajectory weight (which chose): {}\n", losses);
          }
          if (params.pyramid.choose_trajectory_neighbours)
            fmt::print(out, "  trajectory neighbours: {} chosen among 1-{} (the curve's)\n",
                       report.trajectory_neighbours, params.pyramid.trajectory_neighbours);
          if (params.pyramid.choose_trajectory_band && params.pyramid.trajectory_band > 0)
            fmt::print(out, "  trajectory band: {:g} chosen between 0 and {:g} (the curve's)\n",
                       report.trajectory_band, params.pyramid.trajectory_band);
        }
      }
      if (!m.members.empty())
        fmt::print(out, "  ensemble {} models (seeds derived from {}), their scores averaged\n",
                   m.members.size() + 1, m.params.seed);
      const Calibration cal = m.calibration();
      if (cal.temperature == 1.0 && cal.uniform == 0.0)
        fmt::print(out,
                   "  probabilities: the plain softmax of the scores (no subject-grouped "
                   "folds to calibrate on)\n");
      else
        fmt::print(out,
                   "  probabilities: calibrated on the grouped folds, softmax(score / {:.3g})"
                   " with a uniform share of {:g}\n",
                   cal.temperature, cal.uniform);
    } else {
      fmt::print(out, "  K_max    {} (pattern vectors of {} values)\n", m.k_max, 2 * m.k_max);
      fmt::print(out, "  layer 2  {}x{} neurons, {}, {:.1f} s\n", m.layer2.rows(), m.layer2.cols(),
                 epochs_text(report.layer2, grows), report.layer2.seconds);
    }
    fmt::print(out, "  training accuracy {:.2f}%\n",
               100.0 * static_cast<double>(report.training_correct) /
                   static_cast<double>(report.training_sequences));
    fmt::print(out, "wrote {} ({} bytes)\n", o->output, fs::file_size(o->output));
    if (split)
      fmt::print(out, "evaluate with: hgg eval --model {} --dataset {}{}\n", o->output, d.name,
                 o->data.data.empty() ? "" : " --data " + o->data.data);
  });
}

}  // namespace hgg::cli
