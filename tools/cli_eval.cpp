// hgg eval: accuracy, per-class accuracy and the confusion matrix of a model on held-out data.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/model_io.h"

namespace hgg::cli {
namespace fs = std::filesystem;
using nlohmann::json;

void check_topology(const Model& m, const Topology& t, const std::string& what) {
  if (m.topology.joint_names != t.joint_names)
    throw UsageError(
        fmt::format("the model was trained on topology '{}' ({} joints) but {} has "
                    "topology '{}' ({} joints)",
                    m.topology.name, m.topology.joint_count(), what, t.name, t.joint_count()));
}

void add_eval(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    std::string model;
    DatasetOptions data;
    SplitOptions split;
    std::string output;
    bool json = false, force = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "eval",
      "Score a model on held-out sequences: the test fold of --split/--protocol, else the "
      "held-out sequences recorded in the model at training time, else every sequence.");
  sub->add_option("--model", o->model, "Model file from hgg train")->required();
  o->data.add_to(*sub);
  o->split.add_to(*sub);
  sub->add_option("-o,--output", o->output,
                  "Directory for confusion.csv and metrics.json (must not exist unless --force)");
  sub->add_flag("--json", o->json, "Machine-readable output");
  sub->add_flag("--force", o->force, "Write into an existing output directory");
  sub->callback([o, &out, &err] {
    if (!o->output.empty() && fs::exists(o->output) && !o->force)
      throw UsageError(fmt::format("{} exists; not writing into it (use --force)", o->output));
    ModelInfo info;
    const Model m = load_model(o->model, &info);
    const Dataset d = o->data.load();
    check_topology(m, d.topology, "the data");
    const auto split = o->split.resolve(d, o->data.subset);
    std::vector<const Sequence*> test;
    std::string which;
    if (split) {
      test = select(d, split->folds[o->split.fold].test);
      which =
          fmt::format("test fold {} of {} (seed {})", o->split.fold, split->protocol, split->seed);
    } else if (!info.test_ids.empty() && info.dataset == d.name) {
      test = select(d, info.test_ids);
      which = fmt::format("the {} sequences held out at training ({} seed {} fold {})", test.size(),
                          info.protocol, info.split_seed, info.fold);
    } else {
      for (const auto& s : d.sequences) test.push_back(&s);
      which = "every sequence of the data";
      fmt::print(err, "note: no split given or recorded in the model: scoring all {} sequences\n",
                 test.size());
    }
    if (test.empty()) throw UsageError("no sequences to evaluate");
    // Classes are matched by name between the model and the data, never by number: a data set
    // whose classes are listed in another order (or hold others) once scored 11.8 % for 67.6 %,
    // and a model with more classes than the data read past the data's list. A model's class
    // that the data lacks gets an id after the data's own.
    std::vector<std::string> names = d.class_names;
    std::map<std::string, int> id_of;
    for (std::size_t i = 0; i < names.size(); ++i) id_of.emplace(names[i], static_cast<int>(i));
    std::vector<int> labels;
    for (const std::string& name : m.class_names) {
      if (!id_of.count(name)) {
        id_of.emplace(name, static_cast<int>(names.size()));
        names.push_back(name);
      }
      labels.push_back(id_of.at(name));
    }
    std::set<std::string> unknown;
    std::vector<int> truth, predicted;
    for (const auto* s : test) {
      truth.push_back(s->label);
      predicted.push_back(id_of.at(m.predict(s->frames).name));
      if (std::find(labels.begin(), labels.end(), s->label) == labels.end()) {
        labels.push_back(s->label);
        unknown.insert(names[static_cast<std::size_t>(s->label)]);
      }
    }
    for (const auto& name : unknown)
      fmt::print(err, "note: the model has no class '{}': its sequences cannot be recognised\n",
                 name);
    std::sort(labels.begin(), labels.end());
    const Scores sc = score(truth, predicted, labels);
    const auto per_class = sc.per_class_accuracy();
    json j;
    j["model"] = o->model;
    j["dataset"] = d.name;
    j["evaluated_on"] = which;
    j["sequences"] = sc.total;
    j["correct"] = sc.correct;
    j["accuracy"] = sc.accuracy();
    json pc = json::array();
    for (std::size_t i = 0; i < labels.size(); ++i) {
      long n = 0;
      for (long v : sc.confusion[i]) n += v;
      pc.push_back({{"id", labels[i] + 1},
                    {"name", names[static_cast<std::size_t>(labels[i])]},
                    {"sequences", n},
                    {"accuracy", per_class[i]}});
    }
    j["per_class"] = pc;
    j["confusion"] = {{"labels", labels}, {"matrix", sc.confusion}};
    std::string csv = "true\\predicted";
    for (int l : labels) csv += "," + names[static_cast<std::size_t>(l)];
    csv += "\n";
    for (std::size_t i = 0; i < labels.size(); ++i) {
      csv += names[static_cast<std::size_t>(labels[i])];
      for (long v : sc.confusion[i]) csv += fmt::format(",{}", v);
      csv += "\n";
    }
    if (!o->output.empty()) {
      // A failed write (a full disk) leaves no directory this run made.
      const bool made = !fs::exists(o->output);
      fs::create_directories(o->output);
      try {
        write_file_atomically(fs::path(o->output) / "confusion.csv", csv);
        write_file_atomically(fs::path(o->output) / "metrics.json", j.dump(2) + "\n");
      } catch (...) {
        std::error_code ec;
        if (made) fs::remove_all(o->output, ec);
        throw;
      }
    }
    if (o->json) {
      out << j.dump(2) << "\n";
      return;
    }
    fmt::print(out, "evaluated on {}\n", which);
    fmt::print(out, "accuracy {:.2f}% ({} of {})\n", 100 * sc.accuracy(), sc.correct, sc.total);
    fmt::print(out, "per class\n");
    for (const auto& c : pc)
      fmt::print(out, "  {:>3}  {:<22} {:>4} seq  {:6.2f}%\n", c["id"].get<int>(),
                 c["name"].get<std::string>(), c["sequences"].get<long>(),
                 100 * c["accuracy"].get<double>());
    fmt::print(out, "confusion (rows: true, columns: predicted; ids)\n      ");
    for (int l : labels) fmt::print(out, "{:>4}", l + 1);
    fmt::print(out, "\n");
    for (std::size_t i = 0; i < labels.size(); ++i) {
      fmt::print(out, "  {:>3} ", labels[i] + 1);
      for (long v : sc.confusion[i]) fmt::print(out, "{:>4}", v);
      fmt::print(out, "\n");
    }
    if (!o->output.empty()) fmt::print(out, "wrote {}/confusion.csv and metrics.json\n", o->output);
  });
}

}  // namespace hgg::cli
