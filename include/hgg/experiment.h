// Experiments (the `hgg experiment` harness): a file names datasets, subsets, protocols, seeds,
// methods and parameters; every (condition, run, method) is one job, run serially or in
// parallel with the same results, each writing one result file so that an interrupted run can
// be resumed. The report (report.h) is built from those files alone.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace hgg {

// Methods an experiment can run: the hierarchical model with growing grids or SOMs, and the
// baselines (baselines.h).
std::vector<std::string> experiment_method_names();  // gg, som, pyramid, dtw-1nn, linear

// One dataset/subset/protocol, optionally with parameter overrides (an ablation variant).
struct ExperimentCondition {
  std::string label;    // unique within the experiment, used in file names and tables
  std::string dataset;  // msr, msr-screen, utkinect, florence
  std::string subset = "all";
  std::string labels;                // UTKinect label file ("" = default)
  std::string protocol;              // rand25, rand25-cv10, cs, cs-all, loso
  int max_folds = 0;                 // cs-all / loso: a seeded choice of this many folds (0: all)
  std::vector<std::string> sets;     // section.key=value for every method (preprocess.* etc.)
  std::vector<std::string> methods;  // the methods of this condition (empty: the experiment's)
};

struct ExperimentSpec {
  std::string name, description;
  std::vector<std::string> methods;
  int seeds = 10;  // runs of rand25 / rand25-cv10 (seeds 0 .. seeds-1)
  std::vector<ExperimentCondition> conditions;
  // Overrides by method ("gg", "som"; "all" for both), after the paper's parameters.
  std::map<std::string, std::vector<std::string>> method_sets;
  nlohmann::json reference;  // published numbers to show beside ours (free-form, by condition)
  // Accuracies (%) the baselines must reach, by condition and method (dtw-1nn, linear):
  // the report sets ours beside them.
  nlohmann::json baseline_reference;
  // Nested selection, by model method ("gg", "som", "pyramid"): on each run's training
  // sequences alone, every listed variant (a name and its --set overrides, applied after the
  // method's own) is trained on `folds` subject-grouped inner folds and scored on the held-out
  // subjects; the variant with the most inner-fold correct predictions (ties: the earlier listed)
  // is then trained on all the training sequences and tested. The run records every variant's
  // inner accuracy and the choice; the test sequences play no part in it.
  struct Variant {
    std::string name;
    std::vector<std::string> sets;
  };
  struct Selection {
    int folds = 5;
    // Models per inner fold and variant, with seeds derived from the run's (the first keeps
    // it): a variant's inner accuracy is their mean, and its spread over the seeds is recorded
    // (`inner_seed_accuracy`), so that a difference between variants can be read against how
    // much one model moves with its seed. 1: the run's seed alone (the files before it).
    int seeds = 1;
    // The first of the `seeds` inner seeds (inner_selection_seed): 0, the run's own seed, and
    // the derived ones after it. A later block (first_seed K: seeds K .. K+seeds-1) judges a
    // variant on draws of the seed that earlier decisions have not seen, for the defaults and
    // the variant alike (docs/EXPERIMENTS.md, "Fresh seeds"). Recorded as `inner_seeds` when
    // not 0.
    int first_seed = 0;
    std::vector<Variant> variants;
  };
  std::map<std::string, Selection> selections;
  // > 1: every model method's epochs divided by it (divide_epochs; hgg experiment under
  // HGG_QUICK), for checking that an experiment runs; recorded like any other key.
  int epoch_divisor = 1;
  // Models per run, by model method ("gg", "som", "pyramid"; JSON "model_seeds"): on the
  // fold-based protocols (cs, cs-all, loso) a run is one split of the subjects, and its model
  // one draw of the seed; with k > 1 the run trains k models on the same split, with model
  // seeds 0 .. k-1 (seed 0, the run's file of before, is the model a run of one trains), and
  // the report takes a run's accuracy as the mean of its k models' (what a seed moves, beside
  // it). The rand25 protocols draw a seed per run already, and stream conditions run one: for
  // them k is 1. Methods without a seed (dtw-1nn, linear) are refused. Absent: 1.
  std::map<std::string, int> model_seeds;
  nlohmann::json source;  // the file's JSON, kept in the results for --resume checks
};

// Parses and validates an experiment file's JSON. Throws std::invalid_argument naming `source`
// and the offending key.
ExperimentSpec parse_experiment(const nlohmann::json& doc, const std::string& source);

// An experiment cut from the command line (hgg experiment --set, --folds), so that a smaller or
// changed run needs no JSON file of its own.
struct ExperimentCut {
  // section.key=value, appended to every condition's own overrides: each method takes those of
  // its sections, as it takes a condition's (preprocess.* reaches every method, dtw.* and
  // linear.* the baselines, the rest the models).
  std::vector<std::string> sets;
  int folds = 0;  // > 0: every cs-all, loso and stream-loso condition runs a seeded choice of
                  // this many folds
  int epoch_divisor = 0;  // > 0: the experiment's epoch_divisor (quick checks)
  bool empty() const { return sets.empty() && folds == 0 && epoch_divisor == 0; }
};
// The experiment file's JSON `doc` with the cut applied. What it returns is what a results
// directory records, so --resume refuses a run cut differently. Throws std::invalid_argument
// naming `source` for folds < 0 or a set that is not section.key=value or that no method of
// some condition would take (a dtw.* set where only models run).
nlohmann::json cut_experiment(nlohmann::json doc, const ExperimentCut& cut,
                              const std::string& source);

ExperimentSpec read_experiment(const std::filesystem::path& file, const ExperimentCut& cut = {});

// One unit of work.
struct ExperimentJob {
  int condition = 0;  // index into spec.conditions
  int run = 0;        // seed (rand25*) or fold (cs, cs-all, loso)
  std::string method;
  std::uint64_t split_seed = 0;
  int fold = -1;         // fold of the split (-1: rand25-cv10, which uses all ten)
  bool figures = false;  // the condition's first run keeps what the report's figures need
  // The model's seed (method_params), and which of the run's model_seeds it is (0: the
  // run's own, split_seed; i > 0: seed i, in a run file of its own).
  std::uint64_t model_seed = 0;
  int model_seed_index = 0;
};

// Processes that share one experiment (hgg experiment under mpirun or srun: tools/mpi_dealer.h
// carries these calls over MPI; the library itself never calls MPI). Process 0 leads: it
// prepares the results directory as a single process would, deals the jobs one at a time to
// whichever process asks first (the longest first, so that slow jobs hold no fast process
// back), and writes metrics.json and the report once every process has stopped. Every process
// writes its own finished jobs' files, atomically, as a single process does.
class JobDealer {
 public:
  virtual ~JobDealer() = default;
  virtual int rank() const = 0;   // this process, 0 .. ranks() - 1; 0 leads
  virtual int ranks() const = 0;  // >= 1
  // Every process calls it once. The leader calls it when the directory is ready, passing ""
  // (or, when preparing it failed, the error's message); every process returns what the
  // leader passed. Followers block until the leader calls it.
  virtual std::string share_setup(const std::string& leader_error) = 0;
  // The leader only, once, before any next(): the jobs (indices into the plan) in the order to
  // deal them.
  virtual void deal(std::vector<std::size_t> jobs) = 0;
  // The next job for this process (any of its threads may ask), or nothing once every job has
  // been dealt.
  virtual std::optional<std::size_t> next() = 0;
  // Every process calls it once, when its jobs are done: blocks until every process has, and
  // returns the sum of their `failures` (jobs that threw).
  virtual long finish(long failures) = 0;
};

// What a follower throws when the leader could not prepare the results directory: the leader
// reports the error itself, so a follower's caller need not report it again.
struct LeaderFailed : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ExperimentOptions {
  std::filesystem::path data_root;
  std::filesystem::path output;
  int jobs = 1;         // jobs in parallel; each job then trains on one thread
  int seeds = 0;        // > 0 overrides spec.seeds
  bool force = false;   // start afresh in an existing results directory
  bool resume = false;  // keep finished jobs of an earlier run of the same experiment
  // Run only the jobs of these methods / condition labels (empty: all). The results directory
  // still records the whole experiment, so that a later --resume without them runs the rest;
  // until then it is unfinished (no timing.json) and its report says so. Names the experiment
  // does not have are refused.
  std::vector<std::string> only_methods, only_conditions;
  // shards = N > 0: run only shard `shard` (1..N) of the jobs, for N processes (a scheduler's
  // job array, a shell loop) sharing one results directory. Every job belongs to exactly one
  // shard, whatever is already done: the jobs, longest first as they are run, are dealt to
  // the shards in turn. A shard continues a directory that holds the same experiment (as
  // --resume does) and creates experiment.json and the split files exclusively (the first
  // shard writes each, the others check theirs is the same), so that no two shards write one
  // file; it never writes the report. `--resume` without a shard, or hgg report, does once all
  // shards are done. force with shards is refused (it would remove other shards' runs).
  int shard = 0, shards = 0;
  // Non-null: this process is one of dealer->ranks() sharing the experiment (JobDealer above).
  // Every process must be given the same experiment and options; which jobs run is the
  // leader's choice (its only_methods, only_conditions and resume), and force is the leader's
  // to carry out. With shards: refused.
  JobDealer* dealer = nullptr;
  std::function<void(const std::string&)> log;  // one line per finished job (may be empty)
  // > 0: when no line has been logged for this long, log one that says which jobs are running
  // and for how long, so that a long job (a SOM's 15 minutes) does not look like a hang.
  double heartbeat_seconds = 0;
};

struct ExperimentSummary {
  int jobs = 0, skipped = 0;  // skipped: finished by an earlier run (--resume)
  int left = 0;               // not run: outside only_methods / only_conditions / the shard
  // With shards: the experiment's jobs not finished when this shard ended (its own and other
  // shards'), as "condition method run N".
  std::vector<std::string> missing;
  double seconds = 0;
};

// The model seed of nested selection's k-th inner seed in a run whose models have `run_seed`:
// the run's seed itself for k = 0, derive_seed(run_seed, 7000 + k) after it. The same seeds as
// experiments/probes/inner_dtw's --seed k, so that a probe and a screening fit the same models.
// Requires k >= 0.
std::uint64_t inner_selection_seed(std::uint64_t run_seed, int k);

// The jobs of an experiment, in a fixed order. Needs the datasets for fold counts.
std::vector<ExperimentJob> plan_experiment(const ExperimentSpec& spec, int seeds_override,
                                           const std::filesystem::path& data_root);

// Runs every job not already finished, then writes the report (report.h); with a dealer, this
// process's share of them, and the leader the report. Requires: the output
// directory does not exist, is empty, or force/resume is set (resume also requires that it
// holds the same experiment). Throws std::invalid_argument for those, and rethrows the first
// job's failure after the other jobs finish (their results stay for --resume).
ExperimentSummary run_experiment(const ExperimentSpec& spec, const ExperimentOptions& options);

}  // namespace hgg
