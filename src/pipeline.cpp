#include "hgg/pipeline.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <stdexcept>

#include "enum_names.h"
#include "hgg/map_layer.h"
#include "hgg/random.h"

namespace hgg {

namespace {
// choose_trajectory_weight's max_neighbours: 0 (the set neighbours) unless they are chosen.
int chosen_neighbours(const PyramidParams& p) {
  return p.choose_trajectory_neighbours ? p.trajectory_neighbours : 0;
}

constexpr detail::NamedValue<Architecture> kArchitectures[] = {
    {Architecture::gg, "gg"}, {Architecture::som, "som"}, {Architecture::pyramid, "pyramid"}};

// The winners of rows 0, stride, 2 stride, ... of `count` rows on the map, appended to out (the
// trajectory layer's paths, pyramid.trajectory_stride).
void append_winners(const NeuronGrid& map, const float* x, std::size_t count, std::vector<int>& out,
                    int stride) {
  std::vector<Winner> w(count);
  map.winners(x, count, w.data());
  for (std::size_t i = 0; i < count; i += static_cast<std::size_t>(stride))
    out.push_back(w[i].index);
}
}  // namespace

const char* architecture_name(Architecture a) { return detail::name_of(kArchitectures, a); }
Architecture parse_architecture(const std::string& text) {
  return detail::value_named(kArchitectures, text, "architecture");
}

PipelineParams divide_epochs(PipelineParams p, int divisor) {
  if (divisor < 1) throw std::invalid_argument("divide_epochs: the divisor must be at least 1");
  auto cut = [divisor](int& epochs) { epochs = std::max(1, (epochs + divisor - 1) / divisor); };
  cut(p.layer1_gg.epochs);
  cut(p.layer2_gg.epochs);
  cut(p.layer1_som.epochs);
  cut(p.layer2_som.epochs);
  cut(p.pyramid_map.epochs);
  cut(p.motion_map.epochs);
  cut(p.labeller.epochs);
  return p;
}

void validate(const PipelineParams& p) {
  validate(p.preprocess);
  if (p.architecture == Architecture::pyramid) {
    validate(p.pyramid_map);
    if (p.pyramid.motion) validate(p.motion_map);
    validate(p.pyramid);
    validate(p.readout);
    if ((p.pyramid.side_view || p.pyramid.side_blend) && p.preprocess.canonical_side)
      throw std::invalid_argument(fmt::format(
          "pyramid.{} needs preprocess.canonical_side off (its frames are already on one side)",
          p.pyramid.side_view ? "side_view" : "side_blend"));
    if (p.pyramid.trajectory_joint_weights > 0 &&
        (p.preprocess.attention == AttentionMode::part || p.preprocess.dynamics_order != 0))
      throw std::invalid_argument(
          "pyramid.trajectory_joint_weights needs features that are joint positions "
          "(preprocess.attention none or mask, dynamics_order 0)");
    if (p.pyramid.hand_map > 0 && p.pyramid.hand_map_share == 0 &&
        (p.preprocess.frame != BodyFrame::heading || p.preprocess.standardise ||
         p.preprocess.attention != AttentionMode::none || p.preprocess.dynamics_order != 0 ||
         p.preprocess.joint_weight_power > 0))
      throw std::invalid_argument(
          "pyramid.hand_map needs preprocess.frame heading with standardise off, attention none, "
          "dynamics_order 0 and joint_weight_power 0 (it reads the features as joint "
          "coordinates, x lateral)");
    return;  // the paper's layers and labeller play no part
  }
  if (p.architecture == Architecture::gg) {
    validate(p.layer1_gg);
    validate(p.layer2_gg);
  } else {
    validate(p.layer1_som);
    validate(p.layer2_som);
  }
  if (!(p.layer2_activity.sigma > 0))
    throw std::invalid_argument("layer2_activity: sigma must be positive");
  if (!(p.layer2_activity.exponent > 0))
    throw std::invalid_argument("layer2_activity: exponent must be positive");
  validate(p.labeller);
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The map of a layer (1 or 2; the pyramid's 2 is its motion map, its 3 the hand map) under the
// configured architecture, its seed derived from the pipeline's: the one place that knows which
// kind of map each architecture uses.
std::unique_ptr<MapLayer> make_map_layer(const PipelineParams& p, int layer) {
  const std::uint64_t seed = derive_seed(p.seed, 10 + static_cast<std::uint64_t>(layer));
  switch (p.architecture) {
    case Architecture::som: {
      SomParams sp = layer == 1 ? p.layer1_som : p.layer2_som;
      sp.seed = seed;
      return std::make_unique<Som>(sp);
    }
    case Architecture::pyramid:
    case Architecture::gg: {
      const bool pyramid = p.architecture == Architecture::pyramid;
      GrowingGridParams gp = pyramid      ? (layer == 1 ? p.pyramid_map : p.motion_map)
                             : layer == 1 ? p.layer1_gg
                                          : p.layer2_gg;
      if (pyramid && layer == 3) {  // the hand map: the posture map's parameters, its own size
        gp = p.pyramid_map;
        gp.max_neurons = p.pyramid.hand_map;
      }
      gp.seed = seed;
      return std::make_unique<GrowingGrid>(gp);
    }
  }
  throw std::logic_error("pipeline: unknown architecture");
}

// Trains one layer; returns its grid.
NeuronGrid train_layer(const PipelineParams& p, int layer, const TrainingSet& set,
                       const ProgressCallback& progress, LayerReport& report) {
  const std::string name = layer == 1                                ? "layer1"
                           : layer == 3                              ? "hands"
                           : p.architecture == Architecture::pyramid ? "motion"
                                                                     : "layer2";
  const auto start = Clock::now();
  const std::unique_ptr<MapLayer> map = make_map_layer(p, layer);
  const int total = map->planned_epochs();
  map->fit(set, [&](const EpochStats& s) {
    if (progress) progress(name, s, total);
  });
  report.epochs = map->stats();
  report.insertions = map->insertions();
  report.growth_epochs = map->growth_epochs();
  report.seconds = since(start);
  return map->grid();
}

// Preprocessed features as the maps' floats. Every value must be finite and small enough that
// squared distances stay finite in float (an input coordinate of 1e300 once drove the growing
// grid's insertion into an exception inside its parallel region, which ended the process).
constexpr double kLargestFeature = 1e15;
// `what` names the caller in the error; `sequence` >= 0 the training sequence.
std::vector<float> to_float(const Frames& f, const char* what, long sequence = -1) {
  std::vector<float> out(static_cast<std::size_t>(f.size()));
  for (Eigen::Index i = 0; i < f.size(); ++i) {
    const double v = f.data()[i];
    if (!(std::abs(v) <= kLargestFeature))
      throw std::invalid_argument(fmt::format(
          "{}{}: feature {} of preprocessed frame {} is {}: not finite, or too large for the "
          "maps (|x| > {:g}); check the input's units and values",
          what, sequence >= 0 ? fmt::format(": training sequence {}", sequence) : "", i % f.cols(),
          i / f.cols(), v, kLargestFeature));
    out[static_cast<std::size_t>(i)] = static_cast<float>(v);
  }
  return out;
}

// A sequence's read-out input: its activity pyramid over the posture map, then, with `motion`
// (its motion frames; null without a motion map), over the motion map. With pyramid.side_view
// or side_blend each comes with its view's (`view`, view_frames rows; null: the sequence
// itself), the view's motion taken as the sequence's is. With pyramid.segment_motion both
// pyramids are cut by the places of the frames' postures (segment_places). With `hands` (not
// null: pyramid.hand_map) the hand map's pyramid follows, over the frames' arms.
struct HandMap {
  const NeuronGrid& map;
  double temperature;
  const ArmJoints& arms;
};
std::vector<double> sequence_pyramid(const NeuronGrid& posture_map, const NeuronGrid& motion_map,
                                     double motion_temperature, const PyramidParams& p,
                                     const float* x, const float* motion, std::size_t frames,
                                     const float* view, std::size_t view_frames,
                                     const HandMap* hands = nullptr) {
  const auto places = p.segment_motion > 0
                          ? segment_places(x, frames, posture_map.dim(), p.segment_motion)
                          : std::vector<double>{};
  const double* place = places.empty() ? nullptr : places.data();
  auto v = activity_pyramid(posture_map, x, frames, p, 0, view, view_frames, place);
  if (motion != nullptr) {
    const auto view_motion =
        view ? motion_inputs(view, view_frames, posture_map.dim(), p) : std::vector<float>{};
    const auto mv = activity_pyramid(motion_map, motion, frames, p, motion_temperature,
                                     view ? view_motion.data() : nullptr, view_frames, place);
    v.insert(v.end(), mv.begin(), mv.end());
  }
  if (hands != nullptr) {
    const auto arms = hand_inputs(x, frames, posture_map.dim(), hands->arms);
    const auto a = hand_activities(hands->map, arms.data(), frames, hands->temperature,
                                   p.hand_pairs ? &hands->arms : nullptr);
    const std::size_t n = hand_activity_width(p, hands->map);
    const std::size_t at = v.size();
    v.resize(at + pyramid_size(p, n));
    pool_activities(a.data(), frames, n, p, v.data() + at, place);
  }
  return v;
}

std::vector<Activation> winners_of(const NeuronGrid& grid, const std::vector<float>& x, int dim) {
  const std::size_t n = x.size() / dim;
  std::vector<Winner> w(n);
  grid.winners(x.data(), n, w.data());
  std::vector<Activation> out;
  out.reserve(n);
  for (const Winner& a : w) out.emplace_back(a.index / grid.cols(), a.index % grid.cols());
  return out;
}

}  // namespace

namespace {

// Both overloads of fit_model. `release(i)` is called once training[i].frames is no longer
// needed; nothing reads those frames afterwards. `between_phases` (may be empty) is called where
// the fit has just freed large buffers and is about to allocate others.
Model fit_ensemble(const PipelineParams& params, const Topology& topology,
                   const std::vector<LabelledFrames>& training,
                   const std::vector<std::string>& class_names, const ProgressCallback& progress,
                   TrainingReport* report_out, const std::function<void(std::size_t)>& release,
                   const PhaseCallback& between_phases);

// The share of the training sequences the side leading less leads (either_side_share): the
// gate of pyramid.mirror_share and pyramid.hand_map_share alike.
double training_side_share(const PipelineParams& params, const Topology& topology,
                           const std::vector<LabelledFrames>& training) {
  std::vector<const Frames*> sequences;
  for (const auto& t : training) sequences.push_back(t.frames);
  return either_side_share(sequences, topology, params.preprocess.side_margin);
}

// pyramid.hand_map_share: why a fit whose training sequences have either_side_share `share`
// builds no hand map (its features are not the heading frame's joints, a side view is on, the
// arms do not pair, or one side leads less than the share), or "" where it builds one.
std::string why_no_hand_map(const PipelineParams& params, const Topology& topology, double share) {
  const PyramidParams& pp = params.pyramid;
  const PreprocessParams& pre = params.preprocess;
  if (pre.frame != BodyFrame::heading || pre.standardise || pre.attention != AttentionMode::none ||
      pre.dynamics_order != 0 || pre.joint_weight_power > 0)
    return "it reads the heading frame's joint coordinates (preprocess.frame heading, standardise "
           "off, attention none, dynamics_order 0, joint_weight_power 0)";
  if (pp.side_view || pp.side_blend)
    return fmt::format("pyramid.{} is on", pp.side_view ? "side_view" : "side_blend");
  try {
    (void)arm_joints(topology);
  } catch (const std::invalid_argument& e) {
    return fmt::format("the topology's arms do not pair ({})", e.what());
  }
  if (share < pp.hand_map_share)
    return fmt::format(
        "one side leads only {:.1f} % of the training sequences, under pyramid.hand_map_share "
        "{:g} %",
        100 * share, 100 * pp.hand_map_share);
  return "";
}

// `shared_path_folds` (not null: the first member of an ensemble whose trajectory layer is
// shared) keeps every path with no weight chosen, for fit_ensemble to weigh, and receives each
// path's read-out fold; `shared_path_rows` the number of read-out rows with a path, the first
// ones (the rest are pyramid.crop_fraction's).
Model fit_model_releasing(const PipelineParams& params, const Topology& topology,
                          const std::vector<LabelledFrames>& training,
                          const std::vector<std::string>& class_names,
                          const ProgressCallback& progress, TrainingReport* report_out,
                          const std::function<void(std::size_t)>& release,
                          const PhaseCallback& between_phases,
                          std::vector<int>* shared_path_folds = nullptr,
                          std::size_t* shared_path_rows = nullptr) {
  validate(params);
  // The pyramid's choices need groups to hold out. Without the subjects (one unknown, or a single
  // subject), or with pyramid.sequence_folds, each sequence is its own group, so that C, the
  // cut and the paths' weight are still chosen rather than fixed; the sequences' order decides
  // their folds (grouped_folds), with no seed. gg and som do not use subjects.
  if (params.architecture == Architecture::pyramid && training.size() >= 2) {
    const bool unknown = std::any_of(training.begin(), training.end(),
                                     [](const LabelledFrames& t) { return t.subject < 0; });
    const bool one = std::all_of(training.begin(), training.end(), [&](const LabelledFrames& t) {
      return t.subject == training.front().subject;
    });
    if (unknown || one || params.pyramid.sequence_folds) {
      std::vector<LabelledFrames> by_sequence = training;
      for (std::size_t i = 0; i < by_sequence.size(); ++i)
        by_sequence[i].subject = static_cast<int>(i);
      PipelineParams decided = params;
      decided.pyramid.sequence_folds = false;  // decided: the groups are the sequences now
      Model m =
          fit_model_releasing(decided, topology, by_sequence, class_names, progress, report_out,
                              release, between_phases, shared_path_folds, shared_path_rows);
      m.params.pyramid.sequence_folds = params.pyramid.sequence_folds;
      if (report_out) report_out->folds_by_sequence = true;
      return m;
    }
  }
  // The side-share gates, pyramid.mirror_share and pyramid.hand_map_share: decided once, on
  // every training sequence, for a whole ensemble, from one measurement of the share. Under
  // mirror_share the model has no mirror images, as if none had been asked for; where the hand
  // map cannot be built (another frame or features, a side view, arms that do not pair, the
  // share) it is not, and the report says why, rather than the fit being refused.
  const PyramidParams& pp = params.pyramid;
  const bool pyramid = params.architecture == Architecture::pyramid;
  const bool mirror_gate = pyramid && pp.mirror_share > 0 && (pp.mirror || pp.trajectory_mirror);
  const bool hand_gate = pyramid && pp.hand_map > 0 && pp.hand_map_share > 0;
  if (mirror_gate || hand_gate) {
    const double share = training_side_share(params, topology, training);
    PipelineParams decided = params;
    const bool mirror_off = mirror_gate && share < pp.mirror_share;
    if (mirror_gate) decided.pyramid.mirror_share = 0;  // nothing left to decide below
    if (mirror_off) decided.pyramid.mirror = decided.pyramid.trajectory_mirror = false;
    const std::string absent = hand_gate ? why_no_hand_map(params, topology, share) : "";
    if (hand_gate) decided.pyramid.hand_map_share = 0;
    if (!absent.empty()) {
      decided.pyramid.hand_map = 0;  // as if not asked for: the model has none
      decided.pyramid.choose_hand_map = false;
      decided.pyramid.hand_pairs = false;
      decided.pyramid.hand_other = false;
    }
    Model m = fit_model_releasing(decided, topology, training, class_names, progress, report_out,
                                  release, between_phases, shared_path_folds, shared_path_rows);
    m.params.pyramid.mirror_share = pp.mirror_share;
    m.params.pyramid.hand_map_share = pp.hand_map_share;
    if (report_out && mirror_gate) {
      report_out->mirror_side_share = share;
      report_out->mirror_off = mirror_off;
    }
    if (report_out && hand_gate) {
      report_out->hand_side_share = share;
      report_out->hand_map_absent = absent;
    }
    return m;
  }
  if (params.architecture == Architecture::pyramid && params.pyramid.ensemble > 1)
    return fit_ensemble(params, topology, training, class_names, progress, report_out, release,
                        between_phases);
  if (training.empty()) throw std::invalid_argument("fit: no training sequences");
  TrainingReport report;
  Model m;
  m.params = params;
  m.topology = topology;
  // Model classes: the labels present in training, ascending.
  for (const auto& t : training) {
    if (t.label < 0 || t.label >= static_cast<int>(class_names.size()))
      throw std::invalid_argument(fmt::format("fit: label {} has no class name", t.label));
    m.class_labels.push_back(t.label);
  }
  std::sort(m.class_labels.begin(), m.class_labels.end());
  m.class_labels.erase(std::unique(m.class_labels.begin(), m.class_labels.end()),
                       m.class_labels.end());
  std::map<int, int> class_of;
  for (std::size_t i = 0; i < m.class_labels.size(); ++i) {
    class_of[m.class_labels[i]] = static_cast<int>(i);
    m.class_names.push_back(class_names[m.class_labels[i]]);
  }

  // 1. Preprocessing statistics and features, from training data only.
  auto t0 = Clock::now();
  Preprocessor pre(topology, params.preprocess);
  std::vector<const Frames*> frames;
  for (const auto& t : training) frames.push_back(t.frames);
  pre.fit(frames);
  m.preprocess_stats = pre.stats();
  const int dim = pre.feature_count();
  std::vector<float> all;
  std::vector<std::pair<std::size_t, std::size_t>> blocks;
  std::vector<std::size_t> block_of(training.size(), SIZE_MAX);
  // Reserved once: the ego step can only drop frames, and growing by doubling would hold up to
  // twice the training features at the peak.
  std::size_t frame_total = 0;
  for (const auto& t : training) frame_total += static_cast<std::size_t>(t.frames->rows());
  all.reserve(frame_total * static_cast<std::size_t>(dim));
  // pyramid.mirror: each sequence's mirror image follows it as a block of its own, of the same
  // label and subject (mirror_block_of).
  const bool mirror = params.architecture == Architecture::pyramid && params.pyramid.mirror;
  if (mirror) all.reserve(2 * frame_total * static_cast<std::size_t>(dim));
  std::vector<std::size_t> mirror_block_of(training.size(), SIZE_MAX);
  auto add_block = [&](const Frames& feats, std::size_t i) {
    const std::size_t begin = all.size() / dim;
    const auto f = to_float(feats, "fit", static_cast<long>(i));
    all.insert(all.end(), f.begin(), f.end());
    blocks.emplace_back(begin, begin + static_cast<std::size_t>(feats.rows()));
    return blocks.size() - 1;
  };
  // pyramid.trajectory_mirror: the mirror images' features for the trajectory layer alone, kept
  // apart from `all` so that neither map trains on them (twin_blocks[i]: sequence i's, empty
  // when none survived).
  const bool twins = params.architecture == Architecture::pyramid && params.pyramid.trajectories &&
                     params.pyramid.trajectory_mirror;
  std::vector<float> twin_all;
  std::vector<std::pair<std::size_t, std::size_t>> twin_blocks(twins ? training.size() : 0);
  // pyramid.side_view (or side_blend): the features of each left-led sequence's mirror image,
  // apart from `all` as the twins' are (view_blocks[i]: sequence i's; empty: the view is the
  // sequence itself).
  const bool side_view = params.architecture == Architecture::pyramid &&
                         (params.pyramid.side_view || params.pyramid.side_blend) &&
                         has_sides(topology);
  const std::vector<int> view_partners = side_view ? mirror_partners(topology) : std::vector<int>{};
  std::vector<float> view_all;
  std::vector<std::pair<std::size_t, std::size_t>> view_blocks(side_view ? training.size() : 0);
  for (std::size_t i = 0; i < training.size(); ++i) {
    const Frames feats = pre.transform(*training[i].frames).features;
    const bool left_led =
        side_view && left_side_dominance(*training[i].frames, topology, view_partners) >
                         params.preprocess.side_margin;
    const Frames mirrored = mirror || twins || left_led
                                ? pre.transform(pre.mirrored(*training[i].frames)).features
                                : Frames();
    if (release) release(i);
    if (left_led && mirrored.rows() > 0) {
      const std::size_t begin = view_all.size() / dim;
      const auto f = to_float(mirrored, "fit", static_cast<long>(i));
      view_all.insert(view_all.end(), f.begin(), f.end());
      view_blocks[i] = {begin, begin + static_cast<std::size_t>(mirrored.rows())};
    }
    if (feats.rows() > 0) block_of[i] = add_block(feats, i);
    if (mirrored.rows() > 0 && mirror) mirror_block_of[i] = add_block(mirrored, i);
    if (mirrored.rows() > 0 && twins) {
      const std::size_t begin = twin_all.size() / dim;
      const auto f = to_float(mirrored, "fit", static_cast<long>(i));
      twin_all.insert(twin_all.end(), f.begin(), f.end());
      twin_blocks[i] = {begin, begin + static_cast<std::size_t>(mirrored.rows())};
    }
  }
  if (blocks.empty()) throw std::invalid_argument("fit: no training frame survived preprocessing");
  if (between_phases) between_phases();
  report.preprocess_seconds = since(t0);
  report.training_frames = all.size() / dim;

  // 2. Layer 1 over all training frames.
  TrainingSet set1{all.data(), all.size() / dim, dim, blocks};
  std::vector<float> thinned;  // pyramid.map_frame_spacing: the posture map's frames
  if (params.architecture == Architecture::pyramid && params.pyramid.map_frame_spacing > 0) {
    set1 = thinned_frames(set1, params.pyramid.map_frame_spacing, thinned);
  }
  m.layer1 = train_layer(params, 1, set1, progress, report.layer1);
  std::vector<float>().swap(thinned);

  if (params.architecture == Architecture::pyramid) {
    // The training sequences' lengths (frames kept; mirror images are as long as their
    // originals): the windows a stream is scored over.
    {
      std::vector<int> lengths;
      for (const std::size_t block : block_of)
        if (block != SIZE_MAX)
          lengths.push_back(static_cast<int>(blocks[block].second - blocks[block].first));
      std::sort(lengths.begin(), lengths.end());
      for (const int pct : {10, 25, 50, 75, 90})
        m.length_percentiles.push_back(
            lengths[std::min(lengths.size() - 1, lengths.size() * pct / 100)]);
    }
    // 2m. The motion map over every training frame's motion, its tau scaled by its own
    // quantisation error.
    std::vector<float> motion;
    // Values a frame of `motion`: dim, or twice with pyramid.motion_posture.
    const int mdim = motion_input_dim(params.pyramid, dim);
    if (params.pyramid.motion) {
      motion.reserve(all.size() / dim * mdim);
      for (const auto& [b, e] : blocks) {
        const auto v = motion_inputs(all.data() + b * dim, e - b, dim, params.pyramid);
        motion.insert(motion.end(), v.begin(), v.end());
      }
      TrainingSet set_m{motion.data(), motion.size() / mdim, mdim, blocks};
      m.motion_map = train_layer(params, 2, set_m, progress, report.layer2);
      const double q = mean_quantisation_error(m.motion_map, motion.data(), motion.size() / mdim);
      // A sequence set without motion (every sequence one frame) leaves q = 0: any tau will do.
      m.motion_temperature = params.pyramid.motion_temperature * (q > 0 ? q : 1.0);
    }
    // 2h. pyramid.hand_map: the hand map over both arms of every training frame.
    const ArmJoints arms =
        params.pyramid.hand_map > 0 ? arm_joints(topology, params.pyramid) : ArmJoints{};
    if (params.pyramid.hand_map > 0) {
      std::vector<float> arm_rows;
      arm_rows.reserve(2 * (all.size() / dim) * static_cast<std::size_t>(arms.dim()));
      std::vector<std::pair<std::size_t, std::size_t>> arm_blocks;
      for (const auto& [b, e] : blocks) {
        const auto v = hand_inputs(all.data() + b * dim, e - b, dim, arms);
        const std::size_t begin = arm_rows.size() / static_cast<std::size_t>(arms.dim());
        arm_blocks.emplace_back(begin, begin + 2 * (e - b));  // both arms of each frame, in turn
        arm_rows.insert(arm_rows.end(), v.begin(), v.end());
      }
      TrainingSet set_h{arm_rows.data(), arm_rows.size() / arms.dim(), arms.dim(), arm_blocks};
      LayerReport hand_report;
      m.hand_map = train_layer(params, 3, set_h, progress, hand_report);
      const double q =
          mean_quantisation_error(m.hand_map, arm_rows.data(), arm_rows.size() / arms.dim());
      m.hand_temperature = params.pyramid.hand_temperature * (q > 0 ? q : 1.0);
    }
    const HandMap hand_map{m.hand_map, m.hand_temperature, arms};
    const HandMap* hands = params.pyramid.hand_map > 0 ? &hand_map : nullptr;
    // 3p. Each sequence's activity pyramids, then the read-out on them.
    t0 = Clock::now();
    FeatureRows x;
    TrajectoryMemory paths;  // pyramid.trajectories: one per row of x
    paths.starts.push_back(0);
    std::vector<std::size_t> row_block;     // the block of each row of x
    std::vector<std::size_t> row_sequence;  // the training sequence of each row of x
    std::vector<int> labels, subjects;
    // pyramid.side_modes: each row's mode, 1 when its left side leads the frames the maps saw
    // (the sequence as canonical_side left it; a mirror image the other way round).
    std::vector<int> modes;
    std::vector<int> side_partners;
    if (params.pyramid.side_modes && has_sides(topology)) side_partners = mirror_partners(topology);
    bool subjects_known = true;
    std::size_t originals = 0;  // rows of x from the training sequences themselves
    // The rows with a path (pyramid.trajectories): the sequences' and their mirror images';
    // pyramid.crop_fraction's rows after them have none.
    std::size_t path_rows = 0;
    // Passes over the sequences: themselves, their mirror images (pyramid.mirror), then with
    // pyramid.crop_fraction the sequences with their first, then their last frames cut.
    const int passes = params.pyramid.crop_fraction > 0 ? 4 : 2;
    for (int pass = 0; pass < passes; ++pass) {
      const bool mirror_rows = pass == 1;
      const bool crop_rows = pass >= 2;
      for (std::size_t i = 0; i < training.size(); ++i) {
        const std::size_t block = mirror_rows ? mirror_block_of[i] : block_of[i];
        if (block == SIZE_MAX) continue;
        auto [b, e] = blocks[block];
        if (crop_rows) {
          const auto cut = static_cast<std::size_t>(
              std::lround(params.pyramid.crop_fraction * static_cast<double>(e - b)));
          if (cut == 0 || cut >= e - b) continue;
          if (pass == 2)
            b += cut;
          else
            e -= cut;
        }
        // pyramid.side_view: the view's frames and motion (none: the sequence itself).
        const auto [vb, ve] = side_view ? view_blocks[i] : std::pair<std::size_t, std::size_t>{};
        const float* view = ve > vb ? view_all.data() + vb * dim : nullptr;
        const auto v = sequence_pyramid(m.layer1, m.motion_map, m.motion_temperature,
                                        params.pyramid, all.data() + b * dim,
                                        params.pyramid.motion ? motion.data() + b * mdim : nullptr,
                                        e - b, view, ve - vb, hands);
        row_block.push_back(block);
        row_sequence.push_back(i);
        if (params.pyramid.trajectories && !crop_rows) {  // the path, row by row as x
          append_winners(m.layer1, all.data() + b * dim, e - b, paths.posture,
                         params.pyramid.trajectory_stride);
          if (params.pyramid.motion)
            append_winners(m.motion_map, motion.data() + b * mdim, e - b, paths.motion,
                           params.pyramid.trajectory_stride);
          paths.starts.push_back(paths.posture.size());
        }
        x.features = static_cast<int>(v.size());
        x.values.insert(x.values.end(), v.begin(), v.end());
        labels.push_back(training[i].label);
        subjects.push_back(training[i].subject);
        if (!side_partners.empty()) {
          const double margin = params.preprocess.side_margin;
          double lead = left_side_dominance(*training[i].frames, topology, side_partners);
          if (params.preprocess.canonical_side && lead > margin) lead = -lead;
          if (mirror_rows) lead = -lead;
          modes.push_back(lead > margin ? 1 : 0);
        }
        subjects_known = subjects_known && training[i].subject >= 0;
        originals += pass == 0;
      }
      if (pass == 1) path_rows = row_block.size();  // the crops' rows, if any, follow
    }
    // pyramid.trajectory_mirror: after the rows' paths, each row's mirror image's path over
    // the same maps (twin_row: its row), of the row's class and fold.
    std::vector<std::size_t> twin_row;
    if (twins) {
      for (std::size_t r = 0; r < path_rows; ++r) {
        const auto [b, e] = twin_blocks[row_sequence[r]];
        if (e == b) continue;
        append_winners(m.layer1, twin_all.data() + b * dim, e - b, paths.posture,
                       params.pyramid.trajectory_stride);
        if (params.pyramid.motion) {
          const auto mv = motion_inputs(twin_all.data() + b * dim, e - b, dim, params.pyramid);
          append_winners(m.motion_map, mv.data(), e - b, paths.motion,
                         params.pyramid.trajectory_stride);
        }
        paths.starts.push_back(paths.posture.size());
        twin_row.push_back(r);
      }
      std::vector<float>().swap(twin_all);
    }
    // The frames are not needed again, unless the trajectory layer aligns them.
    if (!params.pyramid.trajectories) {
      std::vector<float>().swap(motion);
      std::vector<float>().swap(all);
    }
    // pyramid.side_mode_share: a class whose left-led rows are too few a share of its rows
    // keeps one target.
    if (!modes.empty() && params.pyramid.side_mode_share > 0) {
      std::map<int, std::pair<long, long>> led;  // label: left-led rows, rows
      for (std::size_t r = 0; r < modes.size(); ++r)
        led[labels[r]].first += modes[r], ++led[labels[r]].second;
      for (std::size_t r = 0; r < modes.size(); ++r) {
        const auto [left, rows] = led[labels[r]];
        if (static_cast<double>(left) < params.pyramid.side_mode_share * static_cast<double>(rows))
          modes[r] = 0;
      }
    }
    m.readout = LinearReadout(params.readout);
    const std::vector<int> groups = subjects_known ? subjects : std::vector<int>{};
    const bool choose = params.pyramid.choose_levels && params.pyramid.levels > 1 &&
                        params.readout.c == 0 && subjects_known &&
                        std::set<int>(subjects.begin(), subjects.end()).size() >= 2;
    // Values per segment of each map's pyramid.
    const auto per_neuron = static_cast<std::size_t>(pyramid_values_per_neuron(params.pyramid));
    const auto n1 = per_neuron * static_cast<std::size_t>(m.layer1.size());
    const auto n2 =
        params.pyramid.motion ? per_neuron * static_cast<std::size_t>(m.motion_map.size()) : 0;
    const auto n3 = hands ? per_neuron * hand_activity_width(params.pyramid, m.hand_map) : 0;
    // The read-out's weight of each column of a pyramid of `segments` segments: level_weight^l
    // for the segments of level l, posture columns first, then motion ones, then the hand
    // map's, these times pyramid.hand_weight. Empty when all 1.
    // Without `with_hands` the hand map's columns are left out.
    auto level_weights = [&](std::size_t segments, bool with_hands = true) {
      std::vector<double> w;
      if (params.pyramid.level_weight == 1.0 &&
          (n3 == 0 || !with_hands || params.pyramid.hand_weight == 1.0))
        return w;
      const std::pair<std::size_t, double> maps[] = {
          {n1, 1.0}, {n2, 1.0}, {with_hands ? n3 : 0, params.pyramid.hand_weight}};
      for (const auto& [per_segment, map_weight] : maps)
        for (std::size_t sg = 0; sg < segments; ++sg)
          w.insert(w.end(), per_segment,
                   std::pow(params.pyramid.level_weight, pyramid_level(static_cast<int>(sg))) *
                       map_weight);
      return w;
    };
    // The first `segments` segments of each map's pyramid: posture columns, then motion ones,
    // then the hand map's (none without `with_hands`).
    const auto all_segments = static_cast<std::size_t>(pyramid_segments(params.pyramid));
    const auto first_segments = [&](std::size_t segments, bool with_hands = true) {
      const std::size_t n_hands = with_hands ? n3 : 0;
      FeatureRows xc;
      xc.features = static_cast<int>(segments * (n1 + n2 + n_hands));
      xc.values.reserve(x.rows() * static_cast<std::size_t>(xc.features));
      for (std::size_t r = 0; r < x.rows(); ++r) {
        const double* row = x.row(r);
        xc.values.insert(xc.values.end(), row, row + segments * n1);
        const double* mrow = row + all_segments * n1;
        xc.values.insert(xc.values.end(), mrow, mrow + segments * n2);
        const double* hrow = mrow + all_segments * n2;
        xc.values.insert(xc.values.end(), hrow, hrow + segments * n_hands);
      }
      return xc;
    };
    // pyramid.map_modes: each class's two ways of doing it, as the maps' whole-sequence
    // activity (the first segment of each map's pyramid) tells them apart.
    if (params.pyramid.map_modes)
      modes = activity_modes(first_segments(1), labels, params.pyramid.map_mode_share);
    if (choose) {
      // Each cut's columns: the first segments of the posture pyramid, then of the motion one,
      // then of the hand map's; with pyramid.choose_hand_map every cut without the hand map
      // first, then every cut with it (ties keep the earlier: fewer levels, no hand map).
      const bool choose_hands = hands != nullptr && params.pyramid.choose_hand_map;
      std::vector<FeatureRows> cuts;
      for (int with_hands = choose_hands ? 0 : 1; with_hands <= 1; ++with_hands)
        for (int levels = 1; levels <= params.pyramid.levels; ++levels) {
          PyramidParams cut = params.pyramid;
          cut.levels = levels;
          const auto segments = static_cast<std::size_t>(pyramid_segments(cut));
          FeatureRows xc = first_segments(segments, with_hands == 1);
          xc.weights = level_weights(segments, with_hands == 1);
          cuts.push_back(std::move(xc));
        }
      x = FeatureRows();  // every cut holds its copy: the whole pyramid is not needed again
      const std::size_t kept = m.readout.fit_choosing(cuts, labels, groups, modes);
      const auto per_choice = static_cast<std::size_t>(params.pyramid.levels);
      m.params.pyramid.levels = static_cast<int>(kept % per_choice) + 1;
      if (choose_hands && kept < per_choice) {  // the hand map left out: the model has none
        m.params.pyramid.hand_map = 0;
        m.params.pyramid.choose_hand_map = false;  // a choice made: nothing left to choose
        m.params.pyramid.hand_pairs = false;
        m.params.pyramid.hand_other = false;
        m.hand_map = NeuronGrid();
        m.hand_temperature = 0;
      }
      x = std::move(cuts[kept]);  // the training rows as the kept read-out sees them
    } else {
      x.weights = level_weights(static_cast<std::size_t>(pyramid_segments(params.pyramid)));
      m.readout.fit(x, labels, groups, modes);
    }
    // 3t. The trajectory layer: its weight on the read-out's folds; kept only if not 0. Row r
    // as a query: its own frames (pyramid.trajectory_frames) or its path in `memory`.
    const auto query_of = [&](const TrajectoryMemory& memory, std::size_t r) {
      if (!params.pyramid.trajectory_frames) return query_from_path(memory.view(r), memory.tables);
      const auto be = blocks[row_block[r]];
      return query_from_frames(m.layer1, all.data() + be.first * dim, m.motion_map,
                               motion.empty() ? nullptr : motion.data() + be.first * mdim,
                               be.second - be.first, params.pyramid.trajectory_motion_weight);
    };
    // The held-out scores of the rows with a path (pyramid.crop_fraction's rows come after).
    const auto& classes = m.readout.state().classes;
    std::vector<double> held_out = m.readout.held_out_scores();
    held_out.resize(std::min(held_out.size(), path_rows * classes.size()));
    TrajectoryMemory row_paths;  // with pyramid.trajectory_prototypes: every row's path
    if (params.pyramid.trajectories && !held_out.empty()) {
      paths.class_count = static_cast<int>(classes.size());
      for (std::size_t r = 0; r < path_rows; ++r)
        paths.classes.push_back(static_cast<int>(
            std::lower_bound(classes.begin(), classes.end(), labels[r]) - classes.begin()));
      const std::vector<int> row_classes = paths.classes;
      // Every stored path's fold: the rows' folds (pyramid.trajectory_by_subject: their
      // subjects; folds made over every row, as the read-out's are), then each mirror image's
      // row's.
      std::vector<int> path_folds = params.pyramid.trajectory_by_subject
                                        ? groups
                                        : grouped_folds(groups, params.readout.folds);
      path_folds.resize(path_rows);
      for (const std::size_t r : twin_row) {
        paths.classes.push_back(row_classes[r]);
        path_folds.push_back(path_folds[r]);
      }
      if (params.pyramid.trajectory_joint_weights > 0) {
        // The joints' spread over every frame the maps trained on, as the preprocessing's
        // joint weights measure it (the same function), weighed into the tables alone.
        const Frames every_frame =
            Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
                all.data(), static_cast<Eigen::Index>(all.size() / dim), dim)
                .cast<double>();
        paths.joint_weights = variance_joint_weights({&every_frame}, topology,
                                                     params.pyramid.trajectory_joint_weights);
      }
      paths.tables =
          trajectory_tables(m.layer1, m.motion_map, params.pyramid.trajectory_motion_weight,
                            joint_feature_scale(paths.joint_weights, dim));
      paths.neighbours = params.pyramid.trajectory_neighbours;
      paths.band = params.pyramid.trajectory_band;
      if (shared_path_folds) {  // the ensemble weighs them on its members' mean scores
        *shared_path_folds = std::move(path_folds);
        if (shared_path_rows) *shared_path_rows = path_rows;
        m.trajectories = std::move(paths);
        report.labeller_seconds = since(t0);
        report.training_sequences = training.size();
        if (report_out) *report_out = std::move(report);  // fit_ensemble counts the accuracy
        std::vector<float>().swap(motion);
        std::vector<float>().swap(all);
        return m;
      }
      const ReadoutState& rs = m.readout.state();
      // pyramid.trajectory_prototypes: the choice keeps the prototypes alone, and the training
      // accuracy below still aligns each row's own path.
      if (params.pyramid.trajectory_prototypes > 0 && report_out) row_paths = paths;
      const TrajectoryChoice choice = choose_trajectory_weight(
          paths, [&](std::size_t r) { return query_of(paths, r); }, held_out,
          {rs.temperature, rs.uniform}, row_classes, path_folds, params.readout.threads,
          chosen_neighbours(params.pyramid), params.pyramid.trajectory_weight_loss,
          params.pyramid.choose_trajectory_band, params.pyramid.trajectory_radius,
          params.pyramid.trajectory_prototypes);
      report.trajectory_band = choice.band;
      report.trajectory_accuracy = choice.accuracy;
      report.trajectory_log_loss = choice.log_loss;
      report.trajectory_neighbours = choice.neighbours;
      report.trajectory_weight = choice.weight;
      if (paths.weight > 0) m.trajectories = std::move(paths);
    }
    report.labeller_seconds = since(t0);
    if (report_out) {
      report.training_sequences = training.size();
      if (m.trajectories.empty()) {
        for (std::size_t i = 0; i < originals; ++i)  // the sequences, not their mirror images
          report.training_correct += m.readout.predict(x.row(i)) == labels[i];
      } else {
        // As predict scores them: each path is its own nearest, as a training sequence's is.
        const ReadoutState& rs = m.readout.state();
        for (std::size_t i = 0; i < originals; ++i) {
          const auto f =
              m.trajectories.fused_scores(m.readout.scores(x.row(i)), {rs.temperature, rs.uniform},
                                          m.trajectories.class_distances(query_of(
                                              row_paths.empty() ? m.trajectories : row_paths, i)));
          const auto c = std::max_element(f.begin(), f.end()) - f.begin();
          report.training_correct += rs.classes[static_cast<std::size_t>(c)] == labels[i];
        }
      }
      *report_out = std::move(report);
    }
    std::vector<float>().swap(motion);
    std::vector<float>().swap(all);
    return m;
  }

  // 3. Ordered vectors; K_max from the training sequences only.
  t0 = Clock::now();
  std::vector<std::vector<Activation>> winners;
  std::vector<int> labels;
  for (std::size_t i = 0; i < training.size(); ++i) {
    if (block_of[i] == SIZE_MAX) continue;
    const auto [b, e] = blocks[block_of[i]];
    std::vector<float> x(all.begin() + static_cast<std::ptrdiff_t>(b * dim),
                         all.begin() + static_cast<std::ptrdiff_t>(e * dim));
    winners.push_back(winners_of(m.layer1, x, dim));
    labels.push_back(class_of[training[i].label]);
  }
  OrderedVector ov;
  ov.fit(winners);
  m.k_max = ov.k_max();
  report.k_max = m.k_max;
  std::vector<float> patterns;
  for (const auto& w : winners) {
    const auto v = ov.transform(w);
    patterns.insert(patterns.end(), v.begin(), v.end());
  }
  report.ordered_vector_seconds = since(t0);
  std::vector<float>().swap(all);  // the frames' features are not needed past layer 1

  // 4. Layer 2 over the pattern vectors.
  const TrainingSet set2 = rows_as_blocks(patterns.data(), winners.size(), ov.dim());
  m.layer2 = train_layer(params, 2, set2, progress, report.layer2);

  // 5. Labelling layer on the layer-2 activities of the training patterns.
  t0 = Clock::now();
  if (between_phases) between_phases();  // the activities are the fit's largest buffer
  const int n2 = m.layer2.size();
  std::vector<double> activity(winners.size() * static_cast<std::size_t>(n2));
  for (std::size_t i = 0; i < winners.size(); ++i)
    m.layer2.activity(set2.row(i), params.layer2_activity, &activity[i * n2]);
  LabellerParams lp = params.labeller;
  lp.seed = derive_seed(params.seed, 13);
  m.labeller = Labeller(lp);
  m.labeller.fit(std::move(activity), n2, labels, static_cast<int>(m.class_labels.size()));
  report.labeller_accuracy = m.labeller.epoch_accuracy();
  report.labeller_seconds = since(t0);

  // 6. The model's own accuracy on its training sequences, as Model::predict computes it.
  if (report_out) {
    std::vector<double> a(static_cast<std::size_t>(n2));
    report.training_sequences = training.size();
    for (std::size_t i = 0; i < winners.size(); ++i) {
      m.layer2.activity(set2.row(i), params.layer2_activity, a.data());
      report.training_correct += m.labeller.predict(a.data()) == labels[i];
    }
    *report_out = std::move(report);
  }
  return m;
}

// pyramid.ensemble = K > 1: K single models on the same sequences, the first with the pipeline's
// seed, the others with seeds derived from it. Every member needs the frames, so they are
// released only once the last has been fitted. The report is the first member's, its training
// accuracy the ensemble's.
Model fit_ensemble(const PipelineParams& params, const Topology& topology,
                   const std::vector<LabelledFrames>& training,
                   const std::vector<std::string>& class_names, const ProgressCallback& progress,
                   TrainingReport* report_out, const std::function<void(std::size_t)>& release,
                   const PhaseCallback& between_phases) {
  PipelineParams one = params;
  one.pyramid.ensemble = 1;
  one.pyramid.trajectory_map_scale = 1;  // an ensemble's: sized() applies it to the first member
  one.pyramid.ensemble_lag_spread = 0;   // and this to the others
  TrainingReport report;
  const bool shared = params.pyramid.trajectories && params.pyramid.shared_trajectories;
  std::vector<int> path_folds;
  std::size_t path_rows = 0;  // the read-out's rows with a path (pyramid.crop_fraction)
  // pyramid.ensemble_size_spread: each member's map sizes (the first member's computed the same
  // way, so that an even ensemble's first member is not the set size either).
  // pyramid.trajectory_map_scale: the first member's, which hold the shared layer's paths,
  // that much larger.
  // pyramid.ensemble_lag_spread: each other member's motion lag.
  const auto sized = [&](PipelineParams q, int k) {
    if (k > 0 && params.pyramid.ensemble_lag_spread > 0)
      q.pyramid.motion_lag += static_cast<int>(std::lround(
          params.pyramid.ensemble_lag_spread * ensemble_size_offset(k, params.pyramid.ensemble)));
    const double spread = params.pyramid.ensemble_size_spread;
    const double scale = k == 0 && shared ? params.pyramid.trajectory_map_scale : 1.0;
    if (spread == 0 && scale == 1) return q;
    const double f =
        (spread == 0 ? 1.0 : 1 + spread * ensemble_size_offset(k, params.pyramid.ensemble)) * scale;
    for (GrowingGridParams* g : {&q.pyramid_map, &q.motion_map})
      g->max_neurons = std::max(4, static_cast<int>(std::lround(g->max_neurons * f)));
    return q;
  };
  Model m = fit_model_releasing(sized(one, 0), topology, training, class_names, progress, &report,
                                {}, between_phases, shared ? &path_folds : nullptr,
                                shared ? &path_rows : nullptr);
  if (shared) one.pyramid.trajectories = one.pyramid.shared_trajectories = false;
  for (int k = 1; k < params.pyramid.ensemble; ++k) {
    PipelineParams member = sized(one, k);
    member.seed = derive_seed(params.seed, 400 + static_cast<std::uint64_t>(k));
    m.members.push_back(
        fit_model_releasing(member, topology, training, class_names, progress, nullptr, {}, {}));
  }
  m.params.pyramid.ensemble = params.pyramid.ensemble;
  m.params.pyramid.trajectory_map_scale = params.pyramid.trajectory_map_scale;
  m.params.pyramid.ensemble_lag_spread = params.pyramid.ensemble_lag_spread;
  // The ensemble's parameters are the set ones (its first member's maps may be sized otherwise).
  m.params.pyramid_map.max_neurons = params.pyramid_map.max_neurons;
  m.params.motion_map.max_neurons = params.motion_map.max_neurons;
  if (shared && !m.trajectories.empty()) {
    // The ensemble's held-out scores: the mean of its members' (the same rows and folds).
    std::vector<double> held_out = m.readout.held_out_scores();
    for (const Model& member : m.members) {
      const auto& h = member.readout.held_out_scores();
      if (h.size() != held_out.size() ||
          member.readout.state().classes != m.readout.state().classes)
        throw std::logic_error("fit: ensemble members with different held-out rows");
      for (std::size_t i = 0; i < h.size(); ++i) held_out[i] += h[i];
    }
    for (double& v : held_out) v /= static_cast<double>(m.members.size() + 1);
    TrajectoryMemory& paths = m.trajectories;
    // The rows with a path: pyramid.crop_fraction's rows after them have none.
    const std::size_t k = m.readout.state().classes.size();
    held_out.resize(std::min(held_out.size(), path_rows * k));
    // The rows' classes: the paths after them are mirror images (pyramid.trajectory_mirror).
    const std::vector<int> row_classes(
        paths.classes.begin(),
        paths.classes.begin() + static_cast<std::ptrdiff_t>(held_out.size() / k));
    const TrajectoryChoice choice = choose_trajectory_weight(
        paths, [&](std::size_t r) { return query_from_path(paths.view(r), paths.tables); },
        held_out, m.readout_calibration(), row_classes, path_folds, params.readout.threads,
        chosen_neighbours(params.pyramid), params.pyramid.trajectory_weight_loss,
        params.pyramid.choose_trajectory_band, params.pyramid.trajectory_radius,
        params.pyramid.trajectory_prototypes);
    report.trajectory_band = choice.band;
    report.trajectory_accuracy = choice.accuracy;
    report.trajectory_log_loss = choice.log_loss;
    report.trajectory_neighbours = choice.neighbours;
    report.trajectory_weight = choice.weight;
    if (choice.weight == 0) m.trajectories = TrajectoryMemory();
  }
  if (report_out) {
    report.training_correct = 0;
    for (const auto& t : training) {
      try {
        report.training_correct += m.predict(*t.frames).label == t.label;
      } catch (const std::invalid_argument&) {
        // no frame survived preprocessing: no prediction, counted wrong (as a single model's)
      }
    }
    *report_out = std::move(report);
  }
  if (release)
    for (std::size_t i = 0; i < training.size(); ++i) release(i);
  return m;
}

}  // namespace

Model fit_model(const PipelineParams& params, const Topology& topology,
                const std::vector<LabelledFrames>& training,
                const std::vector<std::string>& class_names, const ProgressCallback& progress,
                TrainingReport* report) {
  return fit_model_releasing(params, topology, training, class_names, progress, report, {}, {});
}

Model fit_model(const PipelineParams& params, const Topology& topology,
                std::vector<OwnedLabelledFrames>&& training,
                const std::vector<std::string>& class_names, const ProgressCallback& progress,
                TrainingReport* report, const PhaseCallback& between_phases) {
  std::vector<LabelledFrames> borrowed;
  borrowed.reserve(training.size());
  for (const auto& t : training) borrowed.push_back({&t.frames, t.label, t.subject});
  return fit_model_releasing(
      params, topology, borrowed, class_names, progress, report,
      [&training](std::size_t i) { Frames().swap(training[i].frames); }, between_phases);
}

namespace {
// A sequence preprocessed with the model's statistics, checked against layer 1's dimension.
Frames layer1_features(const Model& m, const Frames& frames) {
  Preprocessor pre(m.topology, m.params.preprocess, m.preprocess_stats);
  Frames feats = pre.transform(frames).features;
  if (feats.cols() != m.layer1.dim())
    throw std::invalid_argument(fmt::format("model: features have {} columns, layer 1 expects {}",
                                            feats.cols(), m.layer1.dim()));
  return feats;
}
}  // namespace

std::vector<Activation> Model::layer1_winners(const Frames& frames) const {
  const Frames feats = layer1_features(*this, frames);
  return winners_of(layer1, to_float(feats, "predict"), layer1.dim());
}

std::vector<float> Model::pattern(const Frames& frames) const {
  if (params.architecture == Architecture::pyramid)
    throw std::invalid_argument(
        "pattern: a pyramid model has no ordered vectors (pyramid_pattern is its read-out's "
        "input)");
  const auto w = layer1_winners(frames);
  if (w.empty()) throw std::invalid_argument("predict: no frame survived preprocessing");
  return OrderedVector(k_max).transform(w);
}

std::vector<double> Model::layer2_activity(const std::vector<float>& pattern) const {
  if (params.architecture == Architecture::pyramid)
    throw std::invalid_argument("layer2_activity: a pyramid model has no layer 2");
  if (static_cast<int>(pattern.size()) != layer2.dim())
    throw std::invalid_argument("model: pattern does not match layer 2");
  std::vector<double> a(static_cast<std::size_t>(layer2.size()));
  layer2.activity(pattern.data(), params.layer2_activity, a.data());
  return a;
}

std::vector<double> Model::pyramid_pattern(const Frames& frames, std::size_t* frames_used) const {
  return pattern_and_query(frames, frames_used, nullptr);
}

TrajectoryQuery Model::trajectory_query(const Frames& frames) const {
  if (trajectories.empty())
    throw std::invalid_argument("trajectory_query: the model keeps no trajectory layer");
  TrajectoryQuery query;
  pattern_and_query(frames, nullptr, &query);
  return query;
}

std::vector<double> Model::pattern_and_query(const Frames& frames, std::size_t* frames_used,
                                             TrajectoryQuery* query) const {
  if (params.architecture != Architecture::pyramid)
    throw std::invalid_argument("pyramid_pattern: only a pyramid model has one (see pattern)");
  const Frames feats = layer1_features(*this, frames);
  if (feats.rows() == 0) throw std::invalid_argument("predict: no frame survived preprocessing");
  if (frames_used) *frames_used = static_cast<std::size_t>(feats.rows());
  const auto x = to_float(feats, "predict");
  const auto frames_kept = static_cast<std::size_t>(feats.rows());
  // pyramid.side_view (side_blend): a left-led sequence's mirror image, as fit made it (none:
  // the sequence itself).
  std::vector<float> view;
  if ((params.pyramid.side_view || params.pyramid.side_blend) && has_sides(topology) &&
      left_side_dominance(frames, topology, mirror_partners(topology)) >
          params.preprocess.side_margin) {
    const Preprocessor pre(topology, params.preprocess, preprocess_stats);
    const Frames mirrored = pre.transform(pre.mirrored(frames)).features;
    if (mirrored.rows() > 0) view = to_float(mirrored, "predict");
  }
  std::vector<float> motion;
  if (params.pyramid.motion) {
    if (motion_map.dim() != motion_input_dim(params.pyramid, layer1.dim()))
      throw std::invalid_argument("model: the motion map does not match layer 1");
    motion = motion_inputs(x.data(), frames_kept, layer1.dim(), params.pyramid);
  }
  // pyramid.hand_map: the arms the map was trained on, from the model's topology.
  const ArmJoints arms =
      params.pyramid.hand_map > 0 ? arm_joints(topology, params.pyramid) : ArmJoints{};
  if (params.pyramid.hand_map > 0 && hand_map.dim() != arms.dim())
    throw std::invalid_argument("model: the hand map does not match the topology's arms");
  const HandMap hand{hand_map, hand_temperature, arms};
  const auto v = sequence_pyramid(layer1, motion_map, motion_temperature, params.pyramid, x.data(),
                                  motion.empty() ? nullptr : motion.data(), frames_kept,
                                  view.empty() ? nullptr : view.data(),
                                  view.size() / static_cast<std::size_t>(layer1.dim()),
                                  params.pyramid.hand_map > 0 ? &hand : nullptr);
  if (query) {
    if (params.pyramid.trajectory_frames) {
      *query =
          query_from_frames(layer1, x.data(), motion_map, motion.empty() ? nullptr : motion.data(),
                            frames_kept, params.pyramid.trajectory_motion_weight);
    } else {
      std::vector<int> posture, motion_path;
      const int stride = params.pyramid.trajectory_stride;
      append_winners(layer1, x.data(), frames_kept, posture, stride);
      if (!motion.empty())
        append_winners(motion_map, motion.data(), frames_kept, motion_path, stride);
      *query = query_from_path(
          {posture.data(), motion_path.empty() ? nullptr : motion_path.data(), posture.size()},
          trajectories.tables);
    }
  }
  return v;
}

namespace {
// An ensemble's calibration from its members' own: the geometric mean temperature and the mean
// uniform share.
template <class Own>
Calibration ensemble_calibration(const Model& m, Own own_of) {
  if (m.params.architecture != Architecture::pyramid) return {};
  const Calibration own = own_of(m);
  if (m.members.empty()) return own;
  double log_t = std::log(own.temperature), u = own.uniform;
  for (const Model& member : m.members) {
    log_t += std::log(own_of(member).temperature);
    u += own_of(member).uniform;
  }
  const auto k = static_cast<double>(m.members.size() + 1);
  return {std::exp(log_t / k), u / k};
}
Calibration own_readout_calibration(const Model& m) {
  return {m.readout.state().temperature, m.readout.state().uniform};
}
}  // namespace

Model without_trajectories(Model m) {
  m.trajectories = TrajectoryMemory();
  for (Model& member : m.members) member.trajectories = TrajectoryMemory();
  return m;
}

bool Model::shared_layer() const {
  return params.pyramid.shared_trajectories && !members.empty() && !trajectories.empty();
}

namespace {
// Scores in the read-out's class order (the labels of the training sequences that kept a frame,
// a subset of class_labels) as scores in class_labels order, -inf for a class without any.
std::vector<double> in_model_order(const std::vector<double>& own,
                                   const std::vector<int>& own_classes,
                                   const std::vector<int>& class_labels) {
  std::vector<double> scores(class_labels.size(), -std::numeric_limits<double>::infinity());
  for (std::size_t j = 0; j < own_classes.size(); ++j) {
    const auto at = std::lower_bound(class_labels.begin(), class_labels.end(), own_classes[j]);
    scores[static_cast<std::size_t>(at - class_labels.begin())] = own[j];
  }
  return scores;
}
}  // namespace

std::vector<double> Model::own_pyramid_scores(const Frames& frames, std::size_t* frames_used,
                                              TrajectoryQuery* shared_query) const {
  TrajectoryQuery query;
  const bool paths = !trajectories.empty();
  const auto v = pattern_and_query(frames, frames_used, paths ? &query : nullptr);
  std::vector<double> own = readout.scores(v.data());
  if (paths && shared_layer()) {
    if (shared_query) *shared_query = std::move(query);
  } else if (paths) {
    own = trajectories.fused_scores(own, own_readout_calibration(*this),
                                    trajectories.class_distances(query));
  }
  return in_model_order(own, readout.state().classes, class_labels);
}

Calibration Model::readout_calibration() const {
  return ensemble_calibration(*this, own_readout_calibration);
}

Calibration Model::calibration() const {
  if (shared_layer()) return trajectories.calibration;  // fitted on the ensemble's fused scores
  // Each member's own: its fused scores' with trajectories, its read-out's without.
  return ensemble_calibration(*this, [](const Model& m) {
    return m.trajectories.empty() ? own_readout_calibration(m) : m.trajectories.calibration;
  });
}

Prediction Model::predict(const Frames& frames) const {
  Prediction p = predict_scores(frames);
  p.probabilities = calibrated_probabilities(p.scores, calibration());
  return p;
}

Prediction Model::predict_scores(const Frames& frames) const {
  if (params.architecture == Architecture::pyramid) {
    Prediction p;
    TrajectoryQuery query;
    p.scores = own_pyramid_scores(frames, &p.frames_used, &query);
    if (!members.empty()) {  // the ensemble's mean score (members share the classes)
      for (const Model& member : members) {
        const auto s = member.own_pyramid_scores(frames, nullptr);
        for (std::size_t j = 0; j < p.scores.size(); ++j) p.scores[j] += s[j];
      }
      for (double& s : p.scores) s /= static_cast<double>(members.size() + 1);
    }
    if (shared_layer()) {  // the mean scores joined to the ensemble's trajectory layer
      const auto& own_classes = readout.state().classes;
      std::vector<double> mean;
      for (const int c : own_classes)
        mean.push_back(p.scores[static_cast<std::size_t>(
            std::lower_bound(class_labels.begin(), class_labels.end(), c) - class_labels.begin())]);
      p.scores = in_model_order(trajectories.fused_scores(mean, readout_calibration(),
                                                          trajectories.class_distances(query)),
                                own_classes, class_labels);
    }
    const auto c = static_cast<std::size_t>(std::max_element(p.scores.begin(), p.scores.end()) -
                                            p.scores.begin());
    p.label = class_labels[c];
    p.name = class_names[c];
    return p;
  }
  const auto w = layer1_winners(frames);
  if (w.empty()) throw std::invalid_argument("predict: no frame survived preprocessing");
  const auto a = layer2_activity(OrderedVector(k_max).transform(w));
  Prediction p;
  p.scores = labeller.scores(a.data());
  const int c =
      static_cast<int>(std::max_element(p.scores.begin(), p.scores.end()) - p.scores.begin());
  p.label = class_labels[c];
  p.name = class_names[c];
  p.frames_used = w.size();
  return p;
}

}  // namespace hgg
