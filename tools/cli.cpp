#include "cli.h"

#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "hgg/experiment.h"
#include "hgg/io.h"

namespace hgg::cli {
namespace fs = std::filesystem;

fs::path resolve_data_root(const std::string& flag) {
  try {
    return find_data_root(flag, "--data");
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

void DatasetOptions::add_to(CLI::App& app, bool dataset_required) {
  auto* opt =
      app.add_option("--dataset", dataset, "msr | msr-screen | utkinect | florence | generic")
          ->check(CLI::IsMember(dataset_names()));
  if (dataset_required) opt->required();
  app.add_option("--data", data,
                 "Data directory: the dataset's own folder or one holding msr_action3d/, "
                 "utkinect/, florence3d/ (default: $HGG_DATA, else ../shared/datasets)");
  app.add_option("--subset", subset,
                 "Action subset: all, MSR P1 P2 AS1 AS2 AS3 cvpr12, or action ids like 1,3,5-7")
      ->capture_default_str();
  app.add_option("--labels", labels,
                 "UTKinect label file: actionLabel.txt (default) or actionLabel_modified.txt");
}

fs::path DatasetOptions::directory() const {
  return dataset_directory(dataset, resolve_data_root(data));
}

Dataset DatasetOptions::load() const {
  const fs::path root = resolve_data_root(data);
  if (!labels.empty() && dataset != "utkinect")
    throw UsageError("--labels applies to --dataset utkinect only");
  try {
    return load_dataset({dataset, root, subset, labels});
  } catch (const std::invalid_argument& e) {  // an unknown subset: the user's mistake
    throw UsageError(e.what());
  }
}

void check_output_free(const fs::path& path, bool force) {
  if (!path.has_filename())
    throw UsageError(
        fmt::format("{}: an output file needs a name, not a directory", path.string()));
  std::error_code ec;
  if (fs::is_directory(path, ec))
    throw UsageError(fmt::format("{} is a directory; an output file needs a name", path.string()));
  if (fs::exists(path, ec) && !force)
    throw UsageError(
        fmt::format("{} exists; not overwriting it (use --force to replace it)", path.string()));
  if (path.has_parent_path() && !fs::is_directory(path.parent_path(), ec)) {
    fs::create_directories(path.parent_path(), ec);  // as mkdir -p
    if (ec)
      throw UsageError(
          fmt::format("{}: its directory cannot be made: {}", path.string(), ec.message()));
  }
}

namespace {
bool g_err_is_terminal = false;
}
bool err_is_terminal() { return g_err_is_terminal; }

int quick_divisor() {
  const char* v = std::getenv("HGG_QUICK");
  if (v == nullptr || *v == '\0') return 0;
  char* end = nullptr;
  errno = 0;
  const long n = std::strtol(v, &end, 10);
  if (*end != '\0' || errno != 0 || n < 1 || n > 1000000)
    throw UsageError(fmt::format(
        "HGG_QUICK='{}': expected a positive integer, the number every epoch count is divided by",
        v));
  return static_cast<int>(n);
}

void SplitOptions::add_to(CLI::App& app, bool with_protocol) {
  app.add_option("--split", file, "Split file written by `hgg split` (sequence ids per fold)");
  if (with_protocol) {
    app.add_option(
           "--protocol", protocol,
           "Make the split here: rand25 | rand25-cv10 | cs | cs-all | loso (docs/PROTOCOLS.md)")
        ->check(CLI::IsMember(protocol_names()));
    app.add_option("--seed", seed, "Seed of the split (and, for train, of the model)")
        ->capture_default_str();
  }
  app.add_option("--fold", fold, "Fold of the split (0-based; loso has one per subject)")
      ->capture_default_str();
}

std::optional<Split> SplitOptions::resolve(const Dataset& d, const std::string& subset) const {
  if (!file.empty() && !protocol.empty())
    throw UsageError("give --split FILE or --protocol, not both");
  std::optional<Split> split;
  if (!file.empty()) {
    split = read_split(file);
    if (split->dataset != d.name)
      throw UsageError(
          fmt::format("split {} is for dataset '{}', not '{}'", file, split->dataset, d.name));
    if (split->subset != subset)
      throw UsageError(fmt::format("split {} is for subset '{}', not '{}' (pass --subset {})", file,
                                   split->subset, subset, split->subset));
  } else if (!protocol.empty()) {
    split = make_split(d, subset, protocol, seed);
  }
  if (split && (fold < 0 || fold >= static_cast<int>(split->folds.size())))
    throw UsageError(
        fmt::format("--fold {}: the split has folds 0..{}", fold, split->folds.size() - 1));
  return split;
}

ProgressCallback progress_printer(std::ostream& err, bool enabled) {
  if (!enabled) return {};
  struct State {
    std::string layer;
    std::chrono::steady_clock::time_point start;
  };
  auto state = std::make_shared<State>();
  return [&err, state](const std::string& layer, const EpochStats& s, int total) {
    if (layer != state->layer) {
      state->layer = layer;
      state->start = std::chrono::steady_clock::now();
    }
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - state->start).count();
    const double eta = elapsed / s.epoch * (total - s.epoch);
    fmt::print(
        err, "\r{} epoch {:>4}/{} {:<11} grid {:>2}x{:<2} qe {:.4f} lr {:.4f}  ETA {:>4.0f}s  ",
        layer, s.epoch, total, s.growing ? "growing" : (s.radius > 0 ? "som" : "fine-tuning"),
        s.rows, s.cols, s.quantisation_error, s.learning_rate, eta);
    if (s.epoch == total) fmt::print(err, "\n");
    err.flush();
  };
}

int run(int argc, const char* const* argv, std::ostream& out, std::ostream& err, bool terminal) {
  g_err_is_terminal = terminal;
  CLI::App app{
      "hgg: skeleton-based action recognition with hierarchical growing grid networks "
      "(Gharaee 2020).\nData is read from --data DIR, else $HGG_DATA, else ../shared/datasets.",
      "hgg"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "hgg " HGG_VERSION);  // the CMake project's version
  add_inspect(app, out, err);
  add_convert(app, out, err);
  add_preprocess(app, out, err);
  add_split(app, out, err);
  add_train(app, out, err);
  add_predict(app, out, err);
  add_stream(app, out, err);
  add_eval(app, out, err);
  add_experiment(app, out, err);
  add_report(app, out, err);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e, out, err) == 0 ? 0 : 2;
  } catch (const UsageError& e) {
    fmt::print(err, "hgg: error: {}\n", e.what());
    return 2;
  } catch (const LeaderFailed&) {  // a process of an MPI run: rank 0 has printed why
    fmt::print(err, "hgg: stopped: rank 0 could not start the experiment (its error says why)\n");
    return 1;
  } catch (const DataError& e) {
    fmt::print(err, "hgg: error: {}\n", e.what());
    return 1;
  } catch (const std::invalid_argument& e) {
    fmt::print(err, "hgg: error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(err, "hgg: error: {}\n", e.what());
    return 1;
  }
  return 0;
}

int run(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  std::vector<const char*> argv{"hgg"};
  for (const auto& a : args) argv.push_back(a.c_str());
  return run(static_cast<int>(argv.size()), argv.data(), out, err);
}

}  // namespace hgg::cli
