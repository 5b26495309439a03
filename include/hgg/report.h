// The report of an experiment, built from its results directory alone (runs/*/*.json written by
// run_experiment): metrics.json, the paper's Tables 3 and 4 as Markdown and CSV, confusion
// matrices (CSV and SVG), figures (SVG) and one self-contained report.html.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace hgg {

// Reads every run of the experiment in `dir` and aggregates them: per condition and method the
// mean and standard deviation (n - 1) over runs of test and train accuracy, per-class accuracy,
// the summed confusion matrix, epochs, seconds, and the relative time RT = t / (t_gg + t_som)
// as in the paper's Table 4; "finished" is false, and "run_files" counts what there is, when the
// experiment did not finish (no timing.json: it was interrupted or a job failed). Throws
// std::invalid_argument if `dir` holds no runs.
nlohmann::json aggregate_results(const std::filesystem::path& dir);

// Writes metrics.json, table3.{md,csv}, table4.{md,csv}, confusion/, figures/ and report.html
// into `dir` (each file atomically). Returns the aggregate.
nlohmann::json write_report(const std::filesystem::path& dir);

// docs/RESULTS.md: every experiment's Table 4 beside its references, the protocols, and the wall
// time of each experiment, from the metrics of the given results directories.
// With a section, when an experiment ran the pyramid beside a baseline, of the pyramid against
// the strongest baseline per condition; it shows pyramid_architecture_svg() from a file of that
// name beside the Markdown (pyramid-architecture.svg), which `hgg report --markdown` writes.
std::string results_markdown(const std::vector<std::filesystem::path>& dirs);

// results_markdown for some experiments, merged into an existing page (`existing`, as
// results_markdown wrote it, with the name `source` for errors): each given experiment's section
// replaces the one of the same name where it stood (a new one goes after the last), the other
// experiments' sections stay word for word, and so does "The bar" unless a given experiment
// feeds it. The table of the pyramid against the strongest baseline is rebuilt from the given
// experiments, so it requires that they include every experiment the existing table drew on.
// Throws std::invalid_argument naming `source` if the page has no sections to merge into or the
// given experiments do not cover that table.
std::string update_results_markdown(const std::string& existing, const std::string& source,
                                    const std::vector<std::filesystem::path>& dirs);

// A figure of the pyramid architecture's stages (SVG), for reports.
std::string pyramid_architecture_svg();

}  // namespace hgg
