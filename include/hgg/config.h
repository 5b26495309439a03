// Pipeline parameters as JSON: the config files of `hgg train --config`, `--set key=value`
// overrides, `--dry-run` output, and the parameters stored in a model file; and training
// statistics as JSON, the one form that `hgg train --log`, the experiments and Python share.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "hgg/baselines.h"
#include "hgg/pipeline.h"
#include "hgg/stream.h"

namespace hgg {

// Every parameter, nested by section: architecture, seed, preprocess, layer1_gg, layer2_gg,
// layer1_som, layer2_som, layer2_activity, labeller.
nlohmann::json to_json(const PipelineParams& params);

// Applies the keys present in `config` on top of `base`. Unknown sections or keys, and values of
// the wrong type, throw std::invalid_argument naming the key and listing the known ones.
PipelineParams apply_config(const PipelineParams& base, const nlohmann::json& config);

// Applies one "section.key=value" override. The value is read as JSON when it parses as JSON
// (numbers, true/false), else as a string (gg, part, uniform, ...).
PipelineParams apply_override(const PipelineParams& base, const std::string& assignment);

// One epoch's statistics: every field of EpochStats under its own name.
nlohmann::json to_json(const EpochStats& stats);
// One insertion of a growing grid: step, max_local_counter, inserted ("row" or "column"), rows,
// cols.
nlohmann::json to_json(const InsertionEvent& event);
// A fit's report: per layer its epochs, insertions, growth epochs and seconds; the labeller's
// accuracy per epoch; seconds of the other stages; K_max; training frames, sequences and the
// training sequences the model itself classifies correctly.
nlohmann::json to_json(const TrainingReport& report);

// The section an override names ("preprocess" for "preprocess.frame=heading").
std::string override_section(const std::string& assignment);

// The baselines' parameters (baselines.h) the same way: sections preprocess, dtw, linear.
nlohmann::json to_json(const BaselineParams& params);
BaselineParams apply_config(const BaselineParams& base, const nlohmann::json& config);
BaselineParams apply_override(const BaselineParams& base, const std::string& assignment);

// The streaming recogniser's settings (stream.h) the same way, as the section "stream" (the
// stream.* keys of experiment files and their variants): windows (a list of frame counts, [] for
// the model's length percentiles), stride, min_frames, none_threshold, none_class, size_horizon,
// segment_shift. apply_config takes {"stream": {...}}; unknown keys and values StreamParams'
// validate() refuses throw std::invalid_argument naming the key.
nlohmann::json to_json(const StreamParams& params);
StreamParams apply_config(const StreamParams& base, const nlohmann::json& config);
StreamParams apply_override(const StreamParams& base, const std::string& assignment);

// The paper's parameters for a dataset and architecture (the paper's Tables 1 and 4;
// docs/PROTOCOLS.md §3): gamma 2500/2500 for MSR all 20 classes, else 900/1600; epochs of Table 4
// for the SOM. For the pyramid architecture, which is not the paper's: its own defaults, one set
// for every dataset (PipelineParams' pyramid sections), on the heading-aligned frame with body
// size.
PipelineParams paper_params(const std::string& dataset, const std::string& subset,
                            Architecture arch);

}  // namespace hgg
