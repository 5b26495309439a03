// hgg predict: the action of each given sequence, with per-class scores.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/model_io.h"

namespace hgg::cli {
namespace fs = std::filesystem;
using nlohmann::json;

void add_predict(CLI::App& app, std::ostream& out, std::ostream&) {
  struct Options {
    std::string model;
    std::vector<std::string> inputs;
    std::string units = "m";
    bool json = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "predict",
      "Predict the action of sequences: MSR files (*_skeleton3D.txt), generic-format sequence "
      "files (a frame per line, x y z of each joint of the model's topology), or generic-format "
      "dataset directories (then the true label is shown too).");
  sub->add_option("--model", o->model, "Model file from hgg train")->required();
  sub->add_option("inputs", o->inputs, "Files or generic-format dataset directories")->required();
  sub->add_option("--units", o->units, "Units of generic sequence files: m, cm or mm")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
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
      const fs::path p = in;
      if (fs::is_directory(p)) {
        const Dataset d = read_generic(p);
        check_topology(m, d.topology, in);
        for (const auto& s : d.sequences)
          items.push_back({in, s.id, s.frames, d.class_names[s.label]});
      } else if (p.filename().string().ends_with("_skeleton3D.txt")) {
        check_topology(m, msr_topology(), in);
        Sequence s = read_msr_sequence(p);
        items.push_back({in, s.id, std::move(s.frames), ""});
      } else {
        items.push_back(
            {in, p.stem().string(), read_frames_file(p, m.topology.joint_count(), factor), ""});
      }
    }
    if (items.empty()) throw std::runtime_error("no sequence to predict: the inputs hold none");
    json results = json::array();
    std::size_t failed = 0;
    for (const auto& it : items) {
      json r{{"input", it.input}, {"id", it.id}};
      try {
        const Prediction pred = m.predict(it.frames);
        json scores = json::object();
        for (std::size_t c = 0; c < m.class_names.size(); ++c)
          scores[m.class_names[c]] = pred.scores[c];
        r["predicted"] = pred.name;
        r["action_id"] = pred.label + 1;
        r["score"] = *std::max_element(pred.scores.begin(), pred.scores.end());
        r["scores"] = scores;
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
      fmt::print(
          out, "{:<28} {:<22} score {:.4f}{}\n", r["id"].get<std::string>(),
          r["predicted"].get<std::string>(), r["score"].get<double>(),
          r.contains("true") ? fmt::format("  (true: {})", r["true"].get<std::string>()) : "");
    }
    check_some_predicted();
  });
}

}  // namespace hgg::cli
