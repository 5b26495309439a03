#include <fmt/format.h>

#include <limits>
#include <set>
#include <stdexcept>
#include <utility>

#include "hgg/config.h"
#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
using nlohmann::json;

namespace {

// A field visitor per parameter struct: one list of (name, member) serves both directions.
template <class F>
void fields(PreprocessParams& p, F&& f) {
  f("frame", p.frame);
  f("ego_epsilon", p.ego_params.epsilon);
  f("vertical_snap_deg", p.vertical_snap_deg);
  f("scale", p.scale);
  f("attention", p.attention);
  f("dynamics_order", p.dynamics_order);
  f("velocity_gain", p.velocity_gain);
  f("acceleration_gain", p.acceleration_gain);
  f("standardise", p.standardise);
  f("canonical_side", p.canonical_side);
  f("side_margin", p.side_margin);
  f("joint_weight_power", p.joint_weight_power);
}
template <class F>
void fields(GrowingGridParams& p, F&& f) {
  f("max_neurons", p.max_neurons);
  f("insertion_fraction", p.insertion_fraction);
  f("insertion_interval", p.insertion_interval);
  f("learning_rate", p.learning_rate);
  f("neighbour_factor", p.neighbour_factor);
  f("fine_tune_decay", p.fine_tune_decay);
  f("min_learning_rate", p.min_learning_rate);
  f("epochs", p.epochs);
  f("init", p.init);
  f("threads", p.threads);
  f("lookahead", p.lookahead);
}
template <class F>
void fields(SomParams& p, F&& f) {
  f("rows", p.rows);
  f("cols", p.cols);
  f("initial_learning_rate", p.initial_learning_rate);
  f("final_learning_rate", p.final_learning_rate);
  f("initial_radius", p.initial_radius);
  f("final_radius", p.final_radius);
  f("epochs", p.epochs);
  f("init", p.init);
  f("schedule", p.schedule);
  f("mode", p.mode);
  f("threads", p.threads);
}
template <class F>
void fields(ActivityParams& p, F&& f) {
  f("sigma", p.sigma);
  f("exponent", p.exponent);
  f("squared_distance", p.squared_distance);
}
template <class F>
void fields(LabellerParams& p, F&& f) {
  f("learning_rate", p.learning_rate);
  f("epochs", p.epochs);
  f("threads", p.threads);
}
template <class F>
void fields(PyramidParams& p, F&& f) {
  f("levels", p.levels);
  f("temperature", p.temperature);
  f("motion", p.motion);
  f("motion_lag", p.motion_lag);
  f("motion_gain", p.motion_gain);
  f("motion_temperature", p.motion_temperature);
  f("choose_levels", p.choose_levels);
  f("level_weight", p.level_weight);
  f("pool_max", p.pool_max);
  f("pool_time", p.pool_time);
  f("ensemble", p.ensemble);
  f("ensemble_size_spread", p.ensemble_size_spread);
  f("ensemble_lag_spread", p.ensemble_lag_spread);
  f("trajectory_map_scale", p.trajectory_map_scale);
  f("mirror", p.mirror);
  f("trajectories", p.trajectories);
  f("trajectory_frames", p.trajectory_frames);
  f("shared_trajectories", p.shared_trajectories);
  f("trajectory_stride", p.trajectory_stride);
  f("trajectory_motion_weight", p.trajectory_motion_weight);
  f("trajectory_joint_weights", p.trajectory_joint_weights);
  f("trajectory_neighbours", p.trajectory_neighbours);
  f("trajectory_band", p.trajectory_band);
  f("choose_trajectory_band", p.choose_trajectory_band);
  f("trajectory_radius", p.trajectory_radius);
  f("trajectory_prototypes", p.trajectory_prototypes);
  f("map_frame_spacing", p.map_frame_spacing);
  f("choose_trajectory_neighbours", p.choose_trajectory_neighbours);
  f("trajectory_mirror", p.trajectory_mirror);
  f("mirror_share", p.mirror_share);
  f("trajectory_by_subject", p.trajectory_by_subject);
  f("side_modes", p.side_modes);
  f("side_mode_share", p.side_mode_share);
  f("map_modes", p.map_modes);
  f("map_mode_share", p.map_mode_share);
  f("side_view", p.side_view);
  f("side_blend", p.side_blend);
  f("crop_fraction", p.crop_fraction);
  f("motion_posture", p.motion_posture);
  f("segment_motion", p.segment_motion);
  f("trajectory_weight_loss", p.trajectory_weight_loss);
  f("hand_map", p.hand_map);
  f("hand_temperature", p.hand_temperature);
  f("hand_weight", p.hand_weight);
  f("choose_hand_map", p.choose_hand_map);
  f("hand_map_share", p.hand_map_share);
  f("hand_pairs", p.hand_pairs);
  f("hand_other", p.hand_other);
  f("sequence_folds", p.sequence_folds);
}
template <class F>
void fields(ReadoutParams& p, F&& f) {  // its seed derives from the pipeline's
  f("loss", p.loss);
  f("kernel", p.kernel);
  f("c", p.c);
  f("folds", p.folds);
  f("max_steps", p.max_steps);
  f("threads", p.threads);
}
template <class F>
void fields(DtwParams& p, F&& f) {
  f("band", p.band);
  f("choose_band", p.choose_band);
  f("normalise", p.normalise);
  f("lower_bounds", p.lower_bounds);
  f("threads", p.threads);
}
template <class F>
void fields(LinearParams& p, F&& f) {
  f("length", p.length);
  f("differences", p.differences);
  fields(p.readout, f);  // linear.c, linear.kernel, ...: the read-out's keys, flat
}
template <class F>
void fields(StreamParams& p, F&& f) {
  f("windows", p.windows);
  f("stride", p.stride);
  f("min_frames", p.min_frames);
  f("none_threshold", p.none_threshold);
  f("none_weight", p.none_weight);
  f("confident", p.confident);
  f("none_class", p.none_class);
  f("size_horizon", p.size_horizon);
  f("segment_shift", p.segment_shift);
  f("shift_fraction", p.shift_fraction);
  f("relabel", p.relabel);
}
template <class F>
void sections(BaselineParams& p, F&& f) {
  f("preprocess", p.preprocess);
  f("dtw", p.dtw);
  f("linear", p.linear);
}
template <class F>
void sections(PipelineParams& p, F&& f) {
  f("preprocess", p.preprocess);
  f("layer1_gg", p.layer1_gg);
  f("layer2_gg", p.layer2_gg);
  f("layer1_som", p.layer1_som);
  f("layer2_som", p.layer2_som);
  f("layer2_activity", p.layer2_activity);
  f("labeller", p.labeller);
  f("pyramid_map", p.pyramid_map);
  f("motion_map", p.motion_map);
  f("pyramid", p.pyramid);
  f("readout", p.readout);
}
// The sections an architecture uses: what to_json writes (a model file, --dry-run). apply_config
// reads every section for any architecture.
bool section_used(Architecture a, const std::string& name) {
  const bool pyramid_section =
      name == "pyramid_map" || name == "motion_map" || name == "pyramid" || name == "readout";
  if (name == "preprocess") return true;
  return a == Architecture::pyramid ? pyramid_section : !pyramid_section;
}

json value_json(const AttentionMode& v) { return attention_mode_name(v); }
json value_json(const BodyFrame& v) { return body_frame_name(v); }
json value_json(const ScaleMode& v) { return scale_mode_name(v); }
json value_json(const LinearLoss& v) { return linear_loss_name(v); }
json value_json(const LinearKernel& v) { return linear_kernel_name(v); }
json value_json(const InitMode& v) { return init_mode_name(v); }
json value_json(const SomSchedule& v) { return som_schedule_name(v); }
json value_json(const SomMode& v) { return som_mode_name(v); }
template <class T>
json value_json(const T& v) {
  return v;
}

void read_value(const json& j, AttentionMode& v) { v = parse_attention_mode(j.get<std::string>()); }
void read_value(const json& j, BodyFrame& v) {
  if (!j.is_string()) throw std::invalid_argument("expected ego, heading or camera");
  v = parse_body_frame(j.get<std::string>());
}
void read_value(const json& j, LinearLoss& v) {
  if (!j.is_string()) throw std::invalid_argument("expected squared_hinge or ridge");
  v = parse_linear_loss(j.get<std::string>());
}
void read_value(const json& j, LinearKernel& v) {
  if (!j.is_string()) throw std::invalid_argument("expected linear or rbf");
  v = parse_linear_kernel(j.get<std::string>());
}
// true and false are the names of links and none before scaling had a third mode.
void read_value(const json& j, ScaleMode& v) {
  if (j.is_boolean())
    v = j.get<bool>() ? ScaleMode::links : ScaleMode::none;
  else if (j.is_string())
    v = parse_scale_mode(j.get<std::string>());
  else
    throw std::invalid_argument("expected links, body or none");
}
void read_value(const json& j, InitMode& v) { v = parse_init_mode(j.get<std::string>()); }
void read_value(const json& j, SomSchedule& v) { v = parse_som_schedule(j.get<std::string>()); }
void read_value(const json& j, SomMode& v) { v = parse_som_mode(j.get<std::string>()); }
void read_value(const json& j, bool& v) {
  if (!j.is_boolean()) throw std::invalid_argument("expected true or false");
  v = j.get<bool>();
}
void read_value(const json& j, std::string& v) {
  if (!j.is_string()) throw std::invalid_argument("expected a string");
  v = j.get<std::string>();
}
template <class T>
void read_value(const json& j, T& v);
template <class T>
void read_value(const json& j, std::vector<T>& v) {
  if (!j.is_array()) throw std::invalid_argument("expected a list");
  std::vector<T> out(j.size());
  for (std::size_t i = 0; i < j.size(); ++i) read_value(j[i], out[i]);
  v = std::move(out);
}
template <class T>
void read_value(const json& j, T& v) {
  if (!j.is_number()) throw std::invalid_argument("expected a number");
  if constexpr (std::is_integral_v<T>) {
    if (!j.is_number_integer()) throw std::invalid_argument("expected an integer");
    // In range first: the JSON library converts a number past T's range by wrapping it.
    const bool fits = j.is_number_unsigned() ? std::cmp_less_equal(j.get<std::uint64_t>(),
                                                                   std::numeric_limits<T>::max())
                                             : std::in_range<T>(j.get<std::int64_t>());
    if (!fits)
      throw std::invalid_argument(fmt::format("expected an integer in {}..{}",
                                              std::numeric_limits<T>::min(),
                                              std::numeric_limits<T>::max()));
  }
  v = j.get<T>();
}

template <class S>
json section_json(const S& s) {
  json out = json::object();
  fields(const_cast<S&>(s),
         [&](const char* name, auto& member) { out[name] = value_json(member); });
  return out;
}

template <class S>
void read_section(const std::string& section, const json& j, S& s) {
  if (!j.is_object())
    throw std::invalid_argument(fmt::format("config '{}': expected an object", section));
  std::set<std::string> known;
  fields(s, [&](const char* name, auto&) { known.insert(name); });
  for (const auto& [key, value] : j.items())
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw std::invalid_argument(
          fmt::format("config: unknown key '{}.{}' (known: {})", section, key, list));
    }
  fields(s, [&](const char* name, auto& member) {
    if (!j.contains(name)) return;
    try {
      read_value(j[name], member);
    } catch (const std::exception& e) {
      throw std::invalid_argument(
          fmt::format("config '{}.{}' = {}: {}", section, name, j[name].dump(), e.what()));
    }
  });
}

// Keys of earlier versions, still read (model files and experiment files hold them):
// - preprocess.ego = true/false is preprocess.frame = ego/camera;
// - readout.tolerance, readout.max_epochs (and linear.*, linear.seed) configured the read-out's
//   former coordinate-descent solver, which the exact Newton solver replaced: dropped when they
//   hold that solver's defaults (as every file written with them does), an error otherwise,
//   since the setting they asked for no longer exists. linear.seed is dropped whatever it is.
json legacy_keys(const std::string& section, const json& j) {
  if (!j.is_object()) return j;
  if (section == "readout" || section == "linear") {
    json out = j;
    const std::pair<const char*, double> solver_defaults[] = {{"tolerance", 1e-3},
                                                              {"max_epochs", 1000}};
    for (const auto& [key, value] : solver_defaults) {
      if (!out.contains(key)) continue;
      if (!out[key].is_number() || out[key].get<double>() != value)
        throw std::invalid_argument(fmt::format(
            "config '{}.{}' = {}: this setting of the former coordinate-descent solver no longer "
            "exists (the read-out is solved exactly; see {}.max_steps)",
            section, key, out[key].dump(), section));
      out.erase(key);
    }
    if (section == "linear") out.erase("seed");
    return out;
  }
  if (section != "preprocess" || !j.contains("ego")) return j;
  if (j.contains("frame"))
    throw std::invalid_argument(
        "config: 'preprocess.ego' is the old name of 'preprocess.frame': give one of them");
  if (!j["ego"].is_boolean())
    throw std::invalid_argument(fmt::format(
        "config 'preprocess.ego' = {}: expected true or false (or use preprocess.frame)",
        j["ego"].dump()));
  json out = j;
  out["frame"] = j["ego"].get<bool>() ? "ego" : "camera";
  out.erase("ego");
  return out;
}

}  // namespace

json to_json(const PipelineParams& params) {
  PipelineParams p = params;
  json out;
  out["architecture"] = architecture_name(p.architecture);
  out["seed"] = p.seed;
  sections(p, [&](const char* name, auto& s) {
    if (section_used(p.architecture, name)) out[name] = section_json(s);
  });
  return out;
}

PipelineParams apply_config(const PipelineParams& base, const json& config) {
  if (!config.is_object()) throw std::invalid_argument("config: expected a JSON object");
  PipelineParams p = base;
  std::set<std::string> known{"architecture", "seed"};
  sections(p, [&](const char* name, auto&) { known.insert(name); });
  for (const auto& [key, value] : config.items())
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw std::invalid_argument(
          fmt::format("config: unknown section '{}' (known: {})", key, list));
    }
  if (config.contains("architecture")) {
    if (!config["architecture"].is_string())
      throw std::invalid_argument("config 'architecture': expected \"gg\", \"som\" or \"pyramid\"");
    p.architecture = parse_architecture(config["architecture"].get<std::string>());
  }
  if (config.contains("seed")) {
    if (!config["seed"].is_number_unsigned())
      throw std::invalid_argument("config 'seed': expected a non-negative integer");
    p.seed = config["seed"].get<std::uint64_t>();
  }
  sections(p, [&](const char* name, auto& s) {
    if (config.contains(name)) read_section(name, legacy_keys(name, config[name]), s);
  });
  return p;
}

namespace {

json assignment_json(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw std::invalid_argument(fmt::format("--set '{}': expected section.key=value", assignment));
  const std::string path = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  // Both go into JSON, which holds UTF-8 only (its writer throws on anything else).
  if (detail::invalid_utf8_at(assignment) != std::string::npos)
    throw std::invalid_argument(fmt::format("--set {}: not UTF-8 text", path));
  // A value that is not JSON is a string (gg, part, uniform, ...); one nested too deeply for the
  // JSON library is refused.
  json value = text;
  try {
    value = parse_json_text(text, "--set " + path);
  } catch (const DataError& e) {
    if (std::string(e.what()).find("nested more than") != std::string::npos)
      throw std::invalid_argument(e.what());
  }
  json config;
  const auto dot = path.find('.');
  if (dot == std::string::npos)
    config[path] = value;
  else
    config[path.substr(0, dot)][path.substr(dot + 1)] = value;
  return config;
}

}  // namespace

PipelineParams apply_override(const PipelineParams& base, const std::string& assignment) {
  return apply_config(base, assignment_json(assignment));
}

json to_json(const EpochStats& s) {
  return {{"epoch", s.epoch},
          {"rows", s.rows},
          {"cols", s.cols},
          {"growing", s.growing},
          {"max_local_counter", s.max_local_counter},
          {"quantisation_error", s.quantisation_error},
          {"topographic_error", s.topographic_error},
          {"learning_rate", s.learning_rate},
          {"radius", s.radius},
          {"seconds", s.seconds}};
}

json to_json(const InsertionEvent& e) {
  return {{"step", e.step},
          {"max_local_counter", e.max_local_counter},
          {"inserted", e.row ? "row" : "column"},
          {"rows", e.rows},
          {"cols", e.cols}};
}

json to_json(const TrainingReport& r) {
  auto layer = [](const LayerReport& l) {
    json epochs = json::array(), insertions = json::array();
    for (const auto& e : l.epochs) epochs.push_back(to_json(e));
    for (const auto& e : l.insertions) insertions.push_back(to_json(e));
    return json{{"epochs", epochs},
                {"insertions", insertions},
                {"growth_epochs", l.growth_epochs},
                {"seconds", l.seconds}};
  };
  return {{"layer1", layer(r.layer1)},
          {"layer2", layer(r.layer2)},
          {"labeller_accuracy", r.labeller_accuracy},
          {"seconds",
           {{"preprocess", r.preprocess_seconds},
            {"ordered_vector", r.ordered_vector_seconds},
            {"labeller", r.labeller_seconds}}},
          {"k_max", r.k_max},
          {"training_frames", r.training_frames},
          {"training_sequences", r.training_sequences},
          {"training_correct", r.training_correct},
          {"folds_by_sequence", r.folds_by_sequence}};
}

std::string override_section(const std::string& assignment) {
  const auto end = assignment.find_first_of(".=");
  return assignment.substr(0, end);
}

json to_json(const BaselineParams& params) {
  BaselineParams p = params;
  json out;
  sections(p, [&](const char* name, auto& s) { out[name] = section_json(s); });
  return out;
}

BaselineParams apply_config(const BaselineParams& base, const json& config) {
  if (!config.is_object()) throw std::invalid_argument("config: expected a JSON object");
  BaselineParams p = base;
  std::set<std::string> known;
  sections(p, [&](const char* name, auto&) { known.insert(name); });
  for (const auto& [key, value] : config.items())
    if (!known.count(key)) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw std::invalid_argument(
          fmt::format("baseline config: unknown section '{}' (known: {})", key, list));
    }
  sections(p, [&](const char* name, auto& s) {
    if (config.contains(name)) read_section(name, legacy_keys(name, config[name]), s);
  });
  validate(p.preprocess);
  DtwNearestNeighbour check_dtw(p.dtw);  // the constructors validate
  (void)check_dtw;
  if (p.linear.length < 1)
    throw std::invalid_argument("baseline config: linear.length must be >= 1");
  try {
    validate(p.linear.readout);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(std::string("baseline config: linear ") + e.what());
  }
  return p;
}

BaselineParams apply_override(const BaselineParams& base, const std::string& assignment) {
  return apply_config(base, assignment_json(assignment));
}

json to_json(const StreamParams& params) { return {{"stream", section_json(params)}}; }

StreamParams apply_config(const StreamParams& base, const json& config) {
  if (!config.is_object()) throw std::invalid_argument("config: expected a JSON object");
  for (const auto& [key, value] : config.items())
    if (key != "stream")
      throw std::invalid_argument(
          fmt::format("stream config: unknown section '{}' (known: stream)", key));
  StreamParams p = base;
  if (config.contains("stream")) read_section("stream", config["stream"], p);
  validate(p);
  return p;
}

StreamParams apply_override(const StreamParams& base, const std::string& assignment) {
  return apply_config(base, assignment_json(assignment));
}

PipelineParams paper_params(const std::string& dataset, const std::string& subset,
                            Architecture arch) {
  PipelineParams p;
  p.architecture = arch;
  if (arch == Architecture::pyramid) {  // the same for every dataset: nothing to look up
    p.preprocess.frame = BodyFrame::heading;
    p.preprocess.scale = ScaleMode::body;
    // Seven models with derived seeds, their scores averaged: five adopted by the paired rule of
    // experiments/pyramid-select-ensemble-seeds.json, seven by that of
    // pyramid-select-ensemble-7.json (docs/MODEL.md). PyramidParams{} keeps 1, so that files
    // and code that name no ensemble mean one model.
    p.pyramid.ensemble = 7;
    // One trajectory layer for the ensemble, over every second frame of each path: adopted by
    // the paired rule of experiments/pyramid-select-shared-trajectories.json (docs/MODEL.md).
    // PyramidParams{} keeps none, for the same reason.
    p.pyramid.trajectories = true;
    p.pyramid.shared_trajectories = true;
    p.pyramid.trajectory_stride = 2;
    // A hand map of 400 where each side leads a tenth of the training sequences or more (none
    // elsewhere: MSRAction3D, UTKinect): adopted by the paired rule of
    // experiments/pyramid-select-hand-map.json (docs/MODEL.md). PyramidParams{} keeps none.
    p.pyramid.hand_map = 400;
    p.pyramid.hand_map_share = 0.1;
    // Each training sequence joined by its mirror image (maps, read-out and paths) behind the
    // same gate (Florence3D's folds; none of MSRAction3D's or UTKinect's, where the model is the
    // one without, bit for bit): adopted by the paired rule of the probe on fresh seeds 24-26
    // (experiments/probes/seed_ledger.json, docs/MODEL.md). PyramidParams{} keeps none.
    p.pyramid.mirror = true;
    p.pyramid.mirror_share = 0.1;
    return p;
  }
  const bool msr = dataset == "msr" || dataset == "msr-screen";
  const bool msr_all = msr && (subset == "P2" || subset == "all" || subset == "cvpr12");
  if (msr_all) {  // P: 2500 / 2500 for MSR's 20 classes
    p.layer1_gg.max_neurons = p.layer2_gg.max_neurons = 2500;
    p.layer1_som.rows = p.layer1_som.cols = p.layer2_som.rows = p.layer2_som.cols = 50;
  }
  // P, Table 4: SOM epochs 1300 (MSR-P1) or 1600 (the others).
  const int som_epochs = (msr && subset == "P1") ? 1300 : 1600;
  p.layer1_som.epochs = p.layer2_som.epochs = som_epochs;
  return p;
}

}  // namespace hgg
