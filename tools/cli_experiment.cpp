// hgg experiment: run an experiment file's jobs and write its report; hgg report: rebuild the
// report (or docs/RESULTS.md) from results directories.
#include <fmt/format.h>
#include <fmt/ostream.h>
#include <fmt/ranges.h>
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <memory>

#include "cli.h"
#include "hgg/experiment.h"
#include "hgg/io.h"
#include "hgg/report.h"
#include "mpi_dealer.h"

namespace hgg::cli {
namespace fs = std::filesystem;

namespace {

// Where named experiments live: $HGG_EXPERIMENTS, ./experiments, then the source tree's.
std::vector<fs::path> experiment_dirs() {
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("HGG_EXPERIMENTS"); env && *env) dirs.emplace_back(env);
  dirs.emplace_back("experiments");
#ifdef HGG_SOURCE_DIR
  dirs.push_back(fs::path(HGG_SOURCE_DIR) / "experiments");
#endif
  return dirs;
}

fs::path resolve_experiment(const std::string& name) {
  if (fs::is_regular_file(name)) return name;
  std::vector<std::string> known;
  for (const auto& d : experiment_dirs()) {
    const fs::path f = d / (name + ".json");
    if (fs::is_regular_file(f)) return f;
    if (fs::is_directory(d))
      for (const auto& e : fs::directory_iterator(d))
        if (e.path().extension() == ".json") known.push_back(e.path().stem().string());
  }
  std::sort(known.begin(), known.end());
  known.erase(std::unique(known.begin(), known.end()), known.end());
  std::string list;
  for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
  throw UsageError(fmt::format("experiment '{}' is neither a file nor a known name (known: {})",
                               name, list.empty() ? "none found" : list));
}

// Ctrl-C (or SIGTERM) during an experiment: every finished job's result is already on disk
// (written atomically), so the handler only says what finished and how to go on, then ends the
// process with 128 + the signal. Only async-signal-safe calls: write(2), _exit(2).
std::atomic<int> g_finished_jobs{0};
char g_resume_hint[4096];
std::size_t g_resume_hint_size = 0;

void write_all(const char* s, std::size_t n) {
  while (n > 0) {
    const ssize_t w = ::write(2, s, n);
    if (w <= 0) return;
    s += w;
    n -= static_cast<std::size_t>(w);
  }
}

extern "C" void on_interrupt(int signal) {
  char digits[24];
  int n = 0;
  for (int v = std::max(0, g_finished_jobs.load()); n == 0 || v > 0; v /= 10)
    digits[n++] = static_cast<char>('0' + v % 10);
  const char head[] = "\nhgg: interrupted after ";
  write_all(head, sizeof head - 1);
  for (int i = n - 1; i >= 0; --i) write_all(&digits[i], 1);
  write_all(g_resume_hint, g_resume_hint_size);
  ::_exit(128 + signal);
}

// Installs on_interrupt for the lifetime of one experiment, and puts back what was there.
class InterruptMessage {
 public:
  explicit InterruptMessage(const std::string& hint) {
    g_finished_jobs = 0;
    g_resume_hint_size = std::min(hint.size(), sizeof g_resume_hint);
    std::memcpy(g_resume_hint, hint.data(), g_resume_hint_size);
    struct sigaction action {};
    action.sa_handler = on_interrupt;
    sigemptyset(&action.sa_mask);
    ::sigaction(SIGINT, &action, &old_int_);
    ::sigaction(SIGTERM, &action, &old_term_);
  }
  ~InterruptMessage() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }
  InterruptMessage(const InterruptMessage&) = delete;
  InterruptMessage& operator=(const InterruptMessage&) = delete;

 private:
  struct sigaction old_int_ {
  }, old_term_{};
};

}  // namespace

void add_experiment(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    std::string name, data, output, shard;
    std::vector<std::string> methods, conditions, sets;
    int seeds = 0, jobs = 1, folds = 0;
    bool force = false, resume = false, quiet = false, list = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "experiment",
      "Run an experiment (experiments/NAME.json or a file): every condition, run and method, "
      "the pyramid, the paper's GG and SOM, and the baselines (DTW 1-NN, linear) on the same "
      "splits, as the experiment lists them; then write "
      "metrics.json, Tables 3 and 4, confusion matrices, figures and report.html into -o DIR. "
      "Results do not depend on --jobs. Under mpirun or srun the processes share the jobs (rank "
      "0 deals them, longest first, and writes the report): docs/EXPERIMENTS.md, on a "
      "cluster.");
  sub->add_option("name", o->name, "Experiment name (e.g. paper-msr-p1) or JSON file");
  sub->add_option("--data", o->data,
                  "Data directory holding msr_action3d/, utkinect/, florence3d/ (default: "
                  "$HGG_DATA, else ../shared/datasets)");
  sub->add_option("-o,--output", o->output,
                  "Results directory (must not exist or be empty, "
                  "unless --resume or --force)");
  sub->add_option("--seeds", o->seeds,
                  "Runs of seeded protocols (rand25*), overriding the file's (the models a run "
                  "of cs, cs-all or loso trains are the file's model_seeds: docs/EXPERIMENTS.md)")
      ->check(CLI::PositiveNumber);
  sub->add_option("--jobs", o->jobs, "Jobs in parallel (each then trains on one thread)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  sub->add_option("--methods", o->methods,
                  "Run only these methods' jobs (comma-separated, e.g. pyramid,dtw-1nn); the rest "
                  "stay for a later --resume, and until then the report says it is unfinished")
      ->delimiter(',');
  sub->add_option("--conditions", o->conditions,
                  "Run only these conditions (their labels, comma-separated), likewise")
      ->delimiter(',');
  sub->add_option(
         "--folds", o->folds,
         "Every cs-all, loso and stream-loso condition runs a seeded choice of this many folds")
      ->check(CLI::PositiveNumber);
  sub->add_option("--set", o->sets,
                  "section.key=value for every condition (repeatable; each method takes those of "
                  "its sections: preprocess.* all, dtw.*/linear.* the baselines, the rest the "
                  "models). A run cut by --folds/--set resumes only with the same cut");
  sub->add_option("--shard", o->shard,
                  "K/N: run only shard K of N of the jobs (every job is in exactly one shard), "
                  "for N processes sharing -o DIR (a Slurm or PBS job array, a shell loop); "
                  "no report: once every shard is done, --resume without --shard (or hgg report "
                  "DIR) writes it. docs/EXPERIMENTS.md, on a cluster");
  sub->add_flag("--resume", o->resume, "Continue an interrupted run of the same experiment");
  sub->add_flag("--force", o->force, "Start afresh in a non-empty results directory");
  sub->add_flag("--list", o->list, "List the named experiments and exit");
  sub->add_flag("-q,--quiet", o->quiet, "No progress lines");
  sub->callback([o, &out, &err] {
    if (o->list) {
      for (const auto& d : experiment_dirs()) {
        if (!fs::is_directory(d)) continue;
        std::vector<fs::path> files;
        for (const auto& e : fs::directory_iterator(d))
          if (e.path().extension() == ".json") files.push_back(e.path());
        std::sort(files.begin(), files.end());
        for (const auto& f : files) {
          const ExperimentSpec s = read_experiment(f);
          fmt::print(out, "{:<18} {}\n", s.name, s.description);
        }
        return;
      }
      return;
    }
    if (o->name.empty()) throw UsageError("name an experiment (see --list)");
    if (o->output.empty()) throw UsageError("-o RESULTS_DIR is required");
    const int processes = launched_processes();
    if (processes > 1 && !mpi_available())
      throw UsageError(fmt::format(
          "started as one of {} processes by an MPI launcher, but this hgg was built without MPI "
          "(configure with -DHGG_MPI=ON, which needs libopenmpi-dev): every process would run "
          "the whole experiment; run one process, or use --shard K/N",
          processes));
    if (processes > 1 && !o->shard.empty())
      throw UsageError(
          "--shard under an MPI launcher: its processes share the jobs already; give one or the "
          "other");
    ExperimentOptions opts;
    opts.data_root = resolve_data_root(o->data);
    opts.output = o->output;
    opts.jobs = o->jobs;
    opts.seeds = o->seeds;
    opts.force = o->force;
    opts.resume = o->resume;
    opts.heartbeat_seconds = o->quiet ? 0 : 60;  // a line a minute at least, terminal or not
    opts.only_methods = o->methods;
    opts.only_conditions = o->conditions;
    if (!o->shard.empty()) {
      const auto slash = o->shard.find('/');
      auto number = [&](const std::string& text) {
        if (text.empty() || text.size() > 6 ||
            !std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
          throw UsageError(fmt::format("--shard {}: expected K/N, as 2/8", o->shard));
        return std::stoi(text);
      };
      if (slash == std::string::npos)
        throw UsageError(fmt::format("--shard {}: expected K/N, as 2/8", o->shard));
      opts.shard = number(o->shard.substr(0, slash));
      opts.shards = number(o->shard.substr(slash + 1));
      if (opts.shards < 1 || opts.shard < 1 || opts.shard > opts.shards)
        throw UsageError(fmt::format("--shard {}: expected 1 <= K <= N", o->shard));
      if (o->force) throw UsageError("--force with --shard would remove the other shards' runs");
    }
    opts.log = [&err, quiet = o->quiet](const std::string& line) {
      // A job's line, not a failure's nor the heartbeat's.
      if (line.rfind("FAILED", 0) != 0 && line.find("] still running: ") == std::string::npos)
        ++g_finished_jobs;
      if (!quiet) fmt::print(err, "{}\n", line);
    };
    // HGG_QUICK=N (quick checks of the docs' commands): epochs divided by N, one seed and two
    // folds unless given; recorded in the results, whose numbers then mean nothing.
    const int quick = quick_divisor();
    if (quick > 0) {
      if (o->seeds == 0) o->seeds = opts.seeds = 1;
      if (o->folds == 0) o->folds = 2;
      fmt::print(err,
                 "hgg: HGG_QUICK={}: epochs divided by {}, {} seed(s), {} fold(s): a quick check, "
                 "not a result\n",
                 quick, quick, o->seeds, o->folds);
    }
    ExperimentCut cut{o->sets, o->folds};
    cut.epoch_divisor = quick;
    const ExperimentSpec spec = read_experiment(resolve_experiment(o->name), cut);
    // What continues this run: the same experiment, cut the same way (the directory records
    // the seeds, folds and sets, and refuses others).
    std::string resume = fmt::format("{}hgg experiment {} -o {} --resume --jobs {}",
                                     quick > 0 ? fmt::format("HGG_QUICK={} ", quick) : "", o->name,
                                     o->output, o->jobs);
    if (o->seeds > 0) resume += fmt::format(" --seeds {}", o->seeds);
    if (o->folds > 0) resume += fmt::format(" --folds {}", o->folds);
    for (const auto& set : o->sets) resume += " --set " + set;
    const InterruptMessage interrupt(fmt::format(
        " finished jobs this run; every finished job is kept in {}.\nContinue with: {}\n",
        o->output, resume));
    // Started by an MPI launcher: the processes share the jobs (each would otherwise run the
    // whole experiment into the same directory).
    std::unique_ptr<JobDealer> dealer;
    if (processes > 1) {
      dealer = make_mpi_dealer();
      opts.dealer = dealer.get();
    }
    const ExperimentSummary s = run_experiment(spec, opts);
    if (dealer && dealer->rank() > 0) return;  // rank 0 prints the summary
    if (opts.shards > 0) {
      std::string aggregate = resume;
      fmt::print(out, "{} shard {}/{}: {} of the experiment's {} jobs done; ", spec.name,
                 opts.shard, opts.shards, s.jobs - static_cast<int>(s.missing.size()), s.jobs);
      if (s.missing.empty())
        fmt::print(out, "every shard is done: the report comes from: {}\n", aggregate);
      else
        fmt::print(out, "{} left (other shards', or failed): {}{}. Once they are done: {}\n",
                   s.missing.size(),
                   fmt::join(s.missing.begin(),
                             s.missing.begin() + static_cast<std::ptrdiff_t>(
                                                     std::min<std::size_t>(s.missing.size(), 10)),
                             ", "),
                   s.missing.size() > 10 ? fmt::format(" and {} more", s.missing.size() - 10) : "",
                   aggregate);
      return;
    }
    fmt::print(out, "{}: {} jobs ({} already done{}) in {:.1f} s; report: {}\n", spec.name, s.jobs,
               s.skipped, s.left > 0 ? fmt::format(", {} left", s.left) : "", s.seconds,
               (fs::path(o->output) / "report.html").string());
    if (s.left > 0)
      fmt::print(out,
                 "{} jobs outside --methods/--conditions are not run yet; the experiment is "
                 "unfinished until: {}\n",
                 s.left, resume);
  });
}

void add_report(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    std::vector<std::string> dirs;
    std::string markdown;
    bool force = false, update = false;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "report",
      "Rebuild an experiment's report from its results directory, or with --markdown write one "
      "Markdown page (docs/RESULTS.md) from several.");
  sub->add_option("dirs", o->dirs, "Results directories written by hgg experiment")->required();
  sub->add_option("--markdown", o->markdown, "Write the combined Markdown here instead");
  sub->add_flag("--force", o->force, "Replace an existing --markdown file");
  sub->add_flag("--update", o->update,
                "Merge into the existing --markdown page: the given experiments' sections replace "
                "theirs, every other section stays as it is (the pyramid-against-baseline table "
                "needs every experiment it draws on)");
  sub->callback([o, &out, &err] {
    for (const auto& d : o->dirs) {
      if (!fs::is_regular_file(fs::path(d) / "experiment.json"))
        throw UsageError(fmt::format(
            "{} is not a results directory (no experiment.json): give one that hgg experiment "
            "wrote",
            d));
      // run_experiment writes timing.json only once every job has finished.
      if (!fs::exists(fs::path(d) / "timing.json"))
        fmt::print(err,
                   "hgg: warning: {} holds an unfinished experiment (interrupted, or a job "
                   "failed): its report covers the finished runs alone, and says so; --resume "
                   "completes it\n",
                   d);
    }
    if (o->update && o->markdown.empty()) throw UsageError("--update needs --markdown FILE");
    if (!o->markdown.empty()) {
      std::vector<fs::path> dirs(o->dirs.begin(), o->dirs.end());
      std::string md;
      if (o->update) {
        if (!fs::is_regular_file(o->markdown))
          throw UsageError(fmt::format(
              "--update merges into an existing page, and {} is not one (without --update the "
              "page is written afresh)",
              o->markdown));
        std::ifstream in(o->markdown, std::ios::binary);
        std::string page((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        if (in.bad()) throw UsageError(fmt::format("cannot read {}", o->markdown));
        md = update_results_markdown(page, o->markdown, dirs);
      } else {
        check_output_free(o->markdown, o->force);
        md = results_markdown(dirs);
      }
      if (md.find("pyramid-architecture.svg") != std::string::npos)
        write_file_atomically(fs::path(o->markdown).parent_path() / "pyramid-architecture.svg",
                              pyramid_architecture_svg());
      write_file_atomically(o->markdown, md);
      fmt::print(out, "wrote {}\n", o->markdown);
      return;
    }
    for (const auto& d : o->dirs) {
      write_report(d);
      fmt::print(out, "wrote {}\n", (fs::path(d) / "report.html").string());
    }
  });
}

}  // namespace hgg::cli
