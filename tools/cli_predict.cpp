// hgg predict: the action of each given sequence, with per-class scores.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/model_io.h"

namespace hgg::cli {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The sequences a path holds: a generic-format directory (with its labels), a built-in dataset's
// native directory (MSRAction3D's *_skeleton3D.txt files, UTKinect's actionLabel.txt and
// joints/) or file (Florence3D's), an MSR file, or a generic sequence file of `joints` joints.
struct Input {
  std::vector<Sequence> sequences;
  std::vector<std::string> class_names;  // empty: no true labels
  Topology topology;
};
Input read_input(const fs::path& p, const Model& m, double factor) {
  Input in;
  auto take = [&](Dataset d) {
    in.topology = d.topology;
    in.class_names = d.class_names;
    in.sequences = std::move(d.sequences);
  };
  const std::string name = p.filename().string();
  if (fs::is_directory(p)) {
    if (fs::exists(p / "manifest.csv")) {
      take(read_generic(p));
    } else if (fs::exists(p / "actionLabel.txt")) {
      take(read_utkinect(p));
    } else {
      bool msr = false;
      for (const auto& e : fs::directory_iterator(p))
        msr = msr || e.path().filename().string().ends_with("_skeleton3D.txt");
      if (!msr)
        throw DataError(p.string(), 0,
                        "neither a generic-format dataset (manifest.csv), a UTKinect directory "
                        "(actionLabel.txt) nor an MSRAction3D one (*_skeleton3D.txt)");
      take(read_msr(p));
    }
  } else if (name.starts_with("Florence_dataset_WorldCoordinates")) {
    take(read_florence(p));
  } else if (name.starts_with("joints_s") && name.ends_with(".txt")) {
    throw DataError(p.string(), 0,
                    "a UTKinect joints file holds several actions: give its directory, with "
                    "actionLabel.txt, to predict each");
  } else if (name.ends_with("_skeleton3D.txt")) {
    in.topology = msr_topology();
    in.sequences.push_back(read_msr_sequence(p));
  } else {
    in.topology = m.topology;
    Sequence s;
    s.id = p.stem().string();
    s.frames = read_frames_file(p, m.topology.joint_count(), factor);
    in.sequences.push_back(std::move(s));
  }
  return in;
}

}  // namespace

void add_predict(CLI::App& app, std::ostream& out, std::ostream&) {
  struct Options {
    std::string model;
    std::vector<std::string> inputs;
    std::string units = "m";
    int top = 1;
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "predict",
      "Predict the action of sequences: MSR files (*_skeleton3D.txt), generic-format sequence "
      "files (a frame per line, x y z of each joint of the model's topology), generic-format "
      "dataset directories, or a built-in dataset's own files (an MSRAction3D or UTKinect "
      "directory, Florence3D's file); with labels the true action is shown too. Each result "
      "has the model's scores and their probabilities (non-negative, summing to 1, ranking as "
      "the scores do): for a pyramid model calibrated on its training subjects' held-out folds "
      "(docs/MODEL.md), so that they are probability estimates; for gg and som the plain "
      "softmax of the scores, not calibrated.");
  sub->add_option("--model", o->model, "Model file from hgg train")->required();
  sub->add_option("inputs", o->inputs, "Files or generic-format dataset directories")->required();
  sub->add_option("--units", o->units, "Units of generic sequence files: m, cm or mm")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  sub->add_option("--top", o->top, "Show the K most likely actions of each sequence")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_flag("--json", o->json, "Machine-readable output");
  sub->callback([o, &out] {
    const Model m = load_model(o->model);
    const double factor = o->units == "m" ? 1.0 : o->units == "cm" ? 0.01 : 0.001;
    struct Item {
      std::string input, id;
      Frames frames;
      std::string truth;
    };
    std::vector<Item> items;
    for (const auto& in : o->inputs) {
      Input input = read_input(in, m, factor);
      check_topology(m, input.topology, in);
      for (auto& s : input.sequences)
        items.push_back({in, s.id, std::move(s.frames),
                         input.class_names.empty() || s.label < 0
                             ? std::string()
                             : input.class_names[static_cast<std::size_t>(s.label)]});
    }
    if (items.empty()) throw std::runtime_error("no sequence to predict: the inputs hold none");
    json results = json::array();
    std::size_t failed = 0;
    for (const auto& it : items) {
      json r{{"input", it.input}, {"id", it.id}};
      try {
        const Prediction pred = m.predict(it.frames);
        const std::vector<double>& probability = pred.probabilities;
        json scores = json::object(), probabilities = json::object();
        for (std::size_t c = 0; c < m.class_names.size(); ++c) {
          // JSON has no -inf: a class the model never saw has no score (null), probability 0.
          scores[m.class_names[c]] = std::isfinite(pred.scores[c]) ? json(pred.scores[c]) : json();
          probabilities[m.class_names[c]] = probability[c];
        }
        std::vector<std::size_t> order(m.class_names.size());
        for (std::size_t c = 0; c < order.size(); ++c) order[c] = c;
        std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
          return probability[a] > probability[b];
        });
        json top = json::array();
        for (std::size_t k = 0; k < std::min<std::size_t>(order.size(), o->top); ++k)
          top.push_back(
              {{"action", m.class_names[order[k]]}, {"probability", probability[order[k]]}});
        r["predicted"] = pred.name;
        r["action_id"] = pred.label + 1;
        r["score"] = *std::max_element(pred.scores.begin(), pred.scores.end());
        r["probability"] = *std::max_element(probability.begin(), probability.end());
        r["scores"] = scores;
        r["probabilities"] = probabilities;
        r["top"] = top;
        r["frames_used"] = pred.frames_used;
      } catch (const std::invalid_argument& e) {
        r["error"] = e.what();
        ++failed;
      }
      if (!it.truth.empty()) r["true"] = it.truth;
      results.push_back(r);
    }
    // Every result is written first; then a run that predicted nothing fails (exit 1), so that
    // a script cannot take an empty answer for a good one.
    auto check_some_predicted = [&] {
      if (failed == items.size())
        throw std::runtime_error(fmt::format(
            "none of the {} sequence(s) could be predicted (each result says why)", failed));
    };
    if (o->json) {
      out << results.dump(2) << "\n";
      check_some_predicted();
      return;
    }
    for (const auto& r : results) {
      if (r.contains("error")) {
        fmt::print(out, "{:<28} error: {}\n", r["id"].get<std::string>(),
                   r["error"].get<std::string>());
        continue;
      }
      std::string line =
          fmt::format("{:<28} {:<22} p {:.3f}", r["id"].get<std::string>(),
                      r["predicted"].get<std::string>(), r["probability"].get<double>());
      for (std::size_t k = 1; k < r["top"].size(); ++k)
        line += fmt::format("  {} {:.3f}", r["top"][k]["action"].get<std::string>(),
                            r["top"][k]["probability"].get<double>());
      if (r.contains("true")) line += fmt::format("  (true: {})", r["true"].get<std::string>());
      fmt::print(out, "{}\n", line);
    }
    check_some_predicted();
  });
}

}  // namespace hgg::cli
