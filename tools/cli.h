// The `hgg` command line, as a library so tests run every subcommand in-process.
#pragma once

#include <filesystem>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/pipeline.h"
#include "hgg/skeleton.h"

namespace CLI {
class App;
}

namespace hgg::cli {

// Runs `hgg` with argv (argv[0] is the program name). Returns the exit status: 0 success,
// 1 an error in the data or a failed operation, 2 a usage error. Never calls exit().
// `err_is_terminal` enables live progress lines on `err` (main passes isatty(stderr)).
int run(int argc, const char* const* argv, std::ostream& out, std::ostream& err,
        bool err_is_terminal = false);
int run(const std::vector<std::string>& args, std::ostream& out, std::ostream& err);

// A usage error: bad or conflicting parameters (exit status 2).
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Where the data is: --data, else $HGG_DATA, else ../shared/datasets (from the working
// directory, then from the source tree). Throws UsageError saying where it looked.
std::filesystem::path resolve_data_root(const std::string& flag);

// Options shared by subcommands that read a dataset.
struct DatasetOptions {
  std::string dataset;
  std::string data;
  std::string subset = "all";
  std::string labels;  // UTKinect label file
  void add_to(CLI::App& app, bool dataset_required = true);
  Dataset load() const;  // resolves the root, loads, applies the subset
  std::filesystem::path directory() const;
};

// Which sequences train and test: a split file, or a protocol with a seed, and a fold.
struct SplitOptions {
  std::string file;
  std::string protocol;
  std::uint64_t seed = 0;
  int fold = 0;
  void add_to(CLI::App& app, bool with_protocol = true);
  // The split to use, or nothing when neither a file nor a protocol was given. Checks that the
  // split belongs to this dataset and that the fold exists.
  std::optional<Split> resolve(const Dataset& dataset, const std::string& subset) const;
};

// Progress lines for training: live on a terminal, silent otherwise.
ProgressCallback progress_printer(std::ostream& err, bool enabled);
bool err_is_terminal();
// HGG_QUICK=N, for quick checks that the docs' commands run (tests/doc_commands.py): train and
// experiment divide every epoch count by N (experiments also run one seed and two folds unless
// told). 0 when unset or empty; a UsageError when it is not a positive integer.
int quick_divisor();

// Throws UsageError when `topology` (of the data named by `what`) is not the model's.
void check_topology(const Model& model, const Topology& topology, const std::string& what);

// Refuses to replace an existing output file unless `force` (nothing the user had is lost),
// refuses a path that names a directory, and makes the file's missing parent directories.
void check_output_free(const std::filesystem::path& path, bool force);

// Subcommands. Each adds itself to `app`; the callback runs it with the streams given.
void add_inspect(CLI::App& app, std::ostream& out, std::ostream& err);
void add_convert(CLI::App& app, std::ostream& out, std::ostream& err);
void add_preprocess(CLI::App& app, std::ostream& out, std::ostream& err);
void add_split(CLI::App& app, std::ostream& out, std::ostream& err);
void add_train(CLI::App& app, std::ostream& out, std::ostream& err);
void add_predict(CLI::App& app, std::ostream& out, std::ostream& err);
void add_eval(CLI::App& app, std::ostream& out, std::ostream& err);
void add_stream(CLI::App& app, std::ostream& out, std::ostream& err);
// Where `hgg stream -` reads frames: standard input unless a test gives another stream
// (nullptr: standard input again).
void set_standard_input(std::istream* in);
void add_experiment(CLI::App& app, std::ostream& out, std::ostream& err);
void add_report(CLI::App& app, std::ostream& out, std::ostream& err);

}  // namespace hgg::cli
