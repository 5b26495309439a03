// The pyramid architecture's cost on a real split, against the targets: one training
// fold (median wall time over repeats, on the threads given), prediction per test sequence
// (median over the test sequences of the median over repeats), and the process's peak resident
// memory after one fit (and after every repeat); with the paper's GG trained on the same fold
// for the ratio measured in the same run.
//
//   pyramid_bench [--data DIR] [--dataset msr] [--subset cvpr12] [--protocol cs] [--repeats 5]
//                 [--threads 2] [--set section.key=value]... [--gg yes|no]
// Defaults: MSRAction3D's 20 classes on the 557-sequence list, cross-subject (the target
// condition), the pyramid's defaults; --set changes one of them as `hgg train --set` does (e.g.
// pyramid.ensemble=5), --gg no leaves out the paper's GG and its ratio.
#include <fmt/format.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_split.h"
#include "hgg/config.h"
#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/io.h"
#include "hgg/pipeline.h"

namespace {

double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KiB on Linux
}

}  // namespace

using bench::median;
using bench::seconds_since;

int main(int argc, char** argv) {
  bench::SplitOptions o;
  std::vector<std::string> settings;
  bool with_gg = true;
  const auto extra = [&](const std::string& k, const std::string& v) {
    if (k == "--set") {
      settings.push_back(v);
      return true;
    }
    if (k == "--gg" && (v == "yes" || v == "no")) {
      with_gg = v == "yes";
      return true;
    }
    return false;
  };
  if (!bench::parse_options(argc, argv, "pyramid_bench", o, extra)) return 2;
  const int repeats = o.repeats, threads = o.threads;
  const std::string &dataset = o.dataset, &subset = o.subset, &protocol = o.protocol;
  const bench::LoadedSplit loaded = bench::load_split(o);
  const hgg::Dataset& d = loaded.dataset;
  const auto &train = loaded.train, &test = loaded.test;
  std::vector<hgg::LabelledFrames> training;
  for (const auto* s : train) training.push_back({&s->frames, s->label, s->subject});
  const double loaded_mb = peak_mb();
  fmt::print("{} {} {}: {} training, {} test sequences; peak memory after loading {:.1f} MB\n",
             dataset, subset, protocol, train.size(), test.size(), loaded_mb);

  // The peak after the first fit is one fit's (the target's measure); later repeats fit while
  // the first model is still held, and glibc keeps what earlier fits freed, so the peak after
  // every repeat is printed beside it for what it is.
  double one_fit_peak_mb = 0;
  auto fit_seconds = [&](hgg::PipelineParams p, hgg::Model* out) {
    std::vector<double> t;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      hgg::Model m = hgg::fit_model(p, d.topology, training, d.class_names);
      t.push_back(seconds_since(t0));
      if (out && r == 0) {
        *out = std::move(m);
        one_fit_peak_mb = peak_mb();
      }
    }
    return median(t);
  };
  hgg::PipelineParams pyramid = hgg::paper_params(dataset, subset, hgg::Architecture::pyramid);
  for (const std::string& setting : settings) {
    try {
      pyramid = hgg::apply_override(pyramid, setting);
    } catch (const std::exception& e) {
      fmt::print(stderr, "pyramid_bench: --set {}: {}\n", setting, e.what());
      return 2;
    }
  }
  pyramid.pyramid_map.threads = pyramid.motion_map.threads = threads;
  hgg::Model model;
  const double fit_pyramid = fit_seconds(pyramid, &model);
  const double fit_peak_mb = peak_mb();

  // Each test sequence's median prediction time over the repeats, and the correct predictions.
  auto predict_times = [&](const hgg::Model& m, long* correct_out) {
    std::vector<double> per;
    long right = 0;
    for (const auto* s : test) {
      std::vector<double> t;
      int label = -1;
      for (int r = 0; r < repeats; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        label = m.predict(s->frames).label;
        t.push_back(seconds_since(t0));
      }
      per.push_back(median(t));
      right += label == s->label;
    }
    if (correct_out) *correct_out = right;
    return per;
  };
  long correct = 0;
  const std::vector<double> per_sequence = predict_times(model, &correct);
  // With a trajectory layer: the same model without it, interleaved in the same run, so that
  // the layer's share of a prediction is a ratio measured on one machine state.
  bool paths = !model.trajectories.empty();
  for (const auto& member : model.members) paths = paths || !member.trajectories.empty();
  double without_paths = 0;
  if (paths) without_paths = median(predict_times(hgg::without_trajectories(model), nullptr));
  hgg::PipelineParams gg = hgg::paper_params(dataset, subset, hgg::Architecture::gg);
  gg.layer1_gg.threads = gg.layer2_gg.threads = threads;
  const double fit_gg = with_gg ? fit_seconds(gg, nullptr) : 0.0;

  for (const std::string& setting : settings) fmt::print("--set {}\n", setting);
  fmt::print(
      "pyramid: posture map {}x{}, motion map {}x{}, {} levels kept, C = {:g}{}; test "
      "accuracy {:.2f} %\n",
      model.layer1.rows(), model.layer1.cols(), model.motion_map.rows(), model.motion_map.cols(),
      model.params.pyramid.levels, model.readout.state().c,
      model.params.pyramid.ensemble > 1
          ? fmt::format(" (first of {} members)", model.params.pyramid.ensemble)
          : std::string(),
      100.0 * static_cast<double>(correct) / static_cast<double>(test.size()));
  fmt::print("| measure | value | target |\n|---|---|---|\n");
  fmt::print("| one training fold, {} threads (median of {}) | {:.2f} s | <= 10 s |\n", threads,
             repeats, fit_pyramid);
  fmt::print("| prediction per sequence (median over {} sequences) | {:.3f} ms | <= 1 ms |\n",
             test.size(), 1e3 * median(per_sequence));
  if (paths)
    fmt::print(
        "| the same model's prediction without its trajectory layer (median) | {:.3f} ms | |\n",
        1e3 * without_paths);
  fmt::print("| slowest sequence's prediction | {:.3f} ms | |\n",
             1e3 * *std::max_element(per_sequence.begin(), per_sequence.end()));
  fmt::print("| peak resident memory after one fit | {:.1f} MB | <= 100 MB |\n", one_fit_peak_mb);
  if (repeats > 1)
    fmt::print("| peak resident memory after {} fits, the first model held | {:.1f} MB | |\n",
               repeats, fit_peak_mb);
  if (with_gg)
    fmt::print(
        "| the paper's GG on the same fold (median of {}) | {:.2f} s | ratio pyramid / GG "
        "{:.2f} |\n",
        repeats, fit_gg, fit_pyramid / fit_gg);
  return 0;
}
