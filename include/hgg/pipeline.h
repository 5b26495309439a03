// The hierarchical model (docs/ALGORITHM.md §7): preprocessing statistics, layer 1, ordered
// vectors, layer 2 and the labelling layer, fitted on training sequences only.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "hgg/activity_pyramid.h"
#include "hgg/growing_grid.h"
#include "hgg/labeller.h"
#include "hgg/map.h"
#include "hgg/ordered_vector.h"
#include "hgg/preprocess.h"
#include "hgg/readout.h"
#include "hgg/skeleton.h"
#include "hgg/som.h"
#include "hgg/trajectory.h"

namespace hgg {

// gg and som: the paper's hierarchy (layer 1, ordered vectors, layer 2, labeller), with growing
// grids or fixed SOMs. pyramid: a growing grid over postures and one over their motion, whose
// soft activities, pooled over a temporal pyramid, feed a linear read-out (docs/MODEL.md).
enum class Architecture { gg, som, pyramid };
const char* architecture_name(Architecture a);
Architecture parse_architecture(const std::string& text);

// The pyramid's read-out: ReadoutParams' defaults with the ridge loss.
inline ReadoutParams pyramid_readout_defaults() {
  ReadoutParams r;
  r.loss = LinearLoss::ridge;
  return r;
}

struct PipelineParams {
  Architecture architecture = Architecture::gg;
  PreprocessParams preprocess;
  // Growing grids (P: gamma 900 / 1600; A: 150 / 300 epochs). Their seed fields are ignored:
  // every seed derives from `seed` below.
  GrowingGridParams layer1_gg = {900, 0.5, 0, 0.1, 1.0, 0.9999, 0.01, 150, InitMode::uniform, 0};
  GrowingGridParams layer2_gg = {1600, 0.5, 0, 0.1, 1.0, 0.9999, 0.01, 300, InitMode::uniform, 0};
  // The SOM baseline: same neuron counts as the grids' gamma, P Table 4 epochs.
  SomParams layer1_som = {30, 30, 0.1, 0.01, 0, 1.0, 1300, InitMode::uniform, 0};
  SomParams layer2_som = {40, 40, 0.1, 0.01, 0, 1.0, 1300, InitMode::uniform, 0};
  // P gives sigma = 10^3 for layer 2; with the paper's distance that leaves the activity map flat
  // (every value within exp(-1) of the max) and the labeller at 46% training accuracy on MSR-P1.
  // sigma = 3 was chosen on a validation split inside MSR-P1's training set (docs/DEVIATIONS.md).
  ActivityParams layer2_activity = {3.0, 10.0, false};
  LabellerParams labeller;
  // The pyramid architecture: its posture map (a growing grid; its seed field is ignored), the
  // pooling and the read-out (C chosen on subject-grouped folds of the training sequences when
  // their subjects are known, else 1). Unused by gg and som.
  GrowingGridParams pyramid_map = {200, 0.5, 0, 0.1, 1.0, 0.9999, 0.01, 40, InitMode::uniform, 0};
  // Its motion map (pyramid.motion), the same kind of grid over the frames' motion.
  GrowingGridParams motion_map = {200, 0.5, 0, 0.1, 1.0, 0.9999, 0.01, 40, InitMode::uniform, 0};
  PyramidParams pyramid;
  // Ridge regression on +-1 targets (its penalty 1 / C chosen as the SVM's C would be): chosen
  // over the squared-hinge SVM by nested selection on the training subjects of six honest
  // conditions (experiments/pyramid-select-combined.json, docs/MODEL.md).
  ReadoutParams readout = pyramid_readout_defaults();
  std::uint64_t seed = 0;
};
void validate(const PipelineParams& params);

// Every map's and the labeller's epoch count divided by `divisor` (rounded up, at least 1): for
// quick checks that a command runs (HGG_QUICK), never for results. Requires divisor >= 1.
PipelineParams divide_epochs(PipelineParams params, int divisor);

// What training went through, for logs and reports.
struct LayerReport {
  std::vector<EpochStats> epochs;
  std::vector<InsertionEvent> insertions;  // growing grid only
  int growth_epochs = 0;
  double seconds = 0;
};
struct TrainingReport {
  LayerReport layer1, layer2;             // pyramid: layer2 is the motion map (empty without one)
  std::vector<double> labeller_accuracy;  // training accuracy per labeller epoch
  double preprocess_seconds = 0, ordered_vector_seconds = 0, labeller_seconds = 0;
  int k_max = 0;
  std::size_t training_frames = 0;
  // The fitted model's own predictions on its training sequences, computed at the end of the fit
  // exactly as Model::predict would (same features, same activities, same scores). A sequence no
  // frame of which survived preprocessing has no prediction and counts as wrong.
  std::size_t training_sequences = 0, training_correct = 0;
  // pyramid.trajectories: the held-out accuracy of each weight the fit chose among
  // (trajectory_weight_candidates() order; empty when nothing was chosen), and the weight kept.
  std::vector<double> trajectory_accuracy;
  // With pyramid.trajectory_weight_loss: each weight's held-out mean log-loss, which chose.
  std::vector<double> trajectory_log_loss;
  double trajectory_weight = 0;
  int trajectory_neighbours = 1;  // the neighbours kept (pyramid.choose_trajectory_neighbours)
  double trajectory_band = 0;     // the band kept (pyramid.choose_trajectory_band)
  // pyramid.hand_map_share: the training sequences' either_side_share, which decided whether the
  // hand map was built (-1: not measured).
  double hand_side_share = -1;
  // With it: why the hand map was not built (empty: it was).
  std::string hand_map_absent;
  // pyramid.mirror_share: the training sequences' either_side_share, which decided whether the
  // mirror images were used (-1: not measured), and whether it turned them off.
  double mirror_side_share = -1;
  bool mirror_off = false;
  // pyramid: the training sequences' subjects were not all known, or were all one (or
  // pyramid.sequence_folds asked for it), so the read-out's folds (its C, its cut, the trajectory
  // layer's weight, the calibration) held out sequences rather than subjects, each sequence its own
  // group. Such folds see the held-out sequence's subject in training and choose somewhat
  // optimistically; without them nothing would be chosen at all (C = 1, every level, no paths).
  bool folds_by_sequence = false;
};

// Progress: which layer ("layer1", "layer2") and the epoch just finished, with the total.
using ProgressCallback =
    std::function<void(const std::string& layer, const EpochStats&, int total_epochs)>;

struct Prediction {
  int label = -1;  // dataset label (index into the dataset's class names)
  std::string name;
  std::vector<double> scores;   // per model class, in Model::class_labels order
  std::size_t frames_used = 0;  // frames that survived preprocessing
  // calibrated_probabilities(scores, Model::calibration()), in the same order: non-negative,
  // summing to 1 (all 0 if no score is finite), ranking the classes as the scores do.
  std::vector<double> probabilities;
};

class Model {
 public:
  PipelineParams params;
  Topology topology;
  std::vector<int> class_labels;         // dataset label of each model class, ascending
  std::vector<std::string> class_names;  // their names
  PreprocessStats preprocess_stats;
  NeuronGrid layer1, layer2;      // pyramid: layer1 is its posture map, layer2 empty
  NeuronGrid motion_map;          // pyramid with motion: the map over the frames' motion
  double motion_temperature = 0;  // ... and its absolute tau (from pyramid.motion_temperature)
  NeuronGrid hand_map;            // pyramid.hand_map: the map over both arms, left mirrored
  double hand_temperature = 0;    // ... and its absolute tau (from pyramid.hand_temperature)
  // pyramid: the training sequences' lengths in frames kept by preprocessing, at the 10th,
  // 25th, 50th, 75th and 90th percentiles (the i-th is the sorted lengths' element
  // floor(n x pct / 100)): the windows a stream is scored over (stream.h). Empty in files
  // written before it was kept.
  std::vector<int> length_percentiles;
  int k_max = 0;          // gg, som
  Labeller labeller;      // gg, som
  LinearReadout readout;  // pyramid
  // pyramid.trajectories: the training sequences' paths and the weight they were given; empty
  // when off, or when the read-out's folds gave them a weight of 0. With
  // pyramid.shared_trajectories and members, the ensemble's one layer (on this model's maps),
  // joined to the members' mean scores; the members then hold none.
  TrajectoryMemory trajectories;
  // pyramid.ensemble = K > 1: the other K - 1 members, each a pyramid model of its own
  // (pyramid.ensemble = 1) fitted on the same sequences with another seed. predict averages
  // their read-out scores with this model's; pyramid_pattern is this model's alone.
  std::vector<Model> members;

  // Requires: frames in the topology's layout (T x 3J, metres). Throws std::invalid_argument if
  // no frame survives preprocessing.
  Prediction predict(const Frames& frames) const;
  // How Prediction::probabilities come from the scores. pyramid: the read-out's calibration,
  // fitted on its subject-grouped folds (ReadoutState::temperature and uniform; an ensemble's is
  // its members' geometric mean temperature and mean uniform share), so that the probabilities
  // are estimates; gg and som: the identity (the plain softmax of the labeller's responses, not
  // calibrated: the paper's model has no held-out data to calibrate on).
  Calibration calibration() const;
  // pyramid: the read-out's own calibration, of its scores alone (what calibration() is
  // without trajectories; the stream recogniser scores windows by the read-out alone).
  Calibration readout_calibration() const;
  // The stages of predict, for reports and tests.
  std::vector<Activation> layer1_winners(const Frames& frames) const;
  std::vector<float> pattern(const Frames& frames) const;
  std::vector<double> layer2_activity(const std::vector<float>& pattern) const;
  // pyramid: the read-out's input (activity_pyramid over layer 1, then, with motion, over the
  // motion map), and how many frames survived preprocessing. Throws std::invalid_argument if
  // none does.
  std::vector<double> pyramid_pattern(const Frames& frames,
                                      std::size_t* frames_used = nullptr) const;
  // pyramid with a trajectory layer kept (trajectories not empty): the sequence as the layer
  // aligns it, its path over the maps (or its frames, pyramid.trajectory_frames). Throws
  // std::invalid_argument without a layer, or if no frame survives preprocessing.
  TrajectoryQuery trajectory_query(const Frames& frames) const;

 private:
  // pyramid: this model's own scores in class_labels order (no members): its read-out's, joined
  // to its trajectory layer's distances unless that layer is the ensemble's (shared_layer()),
  // whose query is then written to `query` (when not null).
  std::vector<double> own_pyramid_scores(const Frames& frames, std::size_t* frames_used,
                                         TrajectoryQuery* query = nullptr) const;
  // pyramid.shared_trajectories with members and a layer kept: the layer is the ensemble's.
  bool shared_layer() const;
  // pyramid_pattern, and with `query` the sequence as the trajectory layer aligns it.
  std::vector<double> pattern_and_query(const Frames& frames, std::size_t* frames_used,
                                        TrajectoryQuery* query) const;
  // predict without the probabilities.
  Prediction predict_scores(const Frames& frames) const;
};

// The model with its trajectory layer removed (and its members'): what its read-out alone
// predicts, as the stream recogniser scores windows. The same model without a layer.
Model without_trajectories(Model m);

// One labelled training sequence.
struct LabelledFrames {
  const Frames* frames;
  int label;  // dataset label
  // Who performed it (-1: unknown). The pyramid's read-out makes its choices on folds grouped
  // by it; when a sequence's subject is unknown, or every sequence has the same one, each
  // sequence is its own group instead (TrainingReport::folds_by_sequence).
  int subject = -1;
};

// Fits every stage on `training` only. `class_names` are the dataset's (indexed by label).
// Requires: training is not empty; every label indexes class_names; params pass validate().
// Ensures: the returned model was fitted on these frames alone; `report`, if given, holds the
// per-layer statistics and the model's accuracy on `training`.
Model fit_model(const PipelineParams& params, const Topology& topology,
                const std::vector<LabelledFrames>& training,
                const std::vector<std::string>& class_names, const ProgressCallback& progress = {},
                TrainingReport* report = nullptr);

// One labelled training sequence that the fit may consume.
struct OwnedLabelledFrames {
  Frames frames;
  int label;         // dataset label
  int subject = -1;  // as LabelledFrames::subject
};

// Called between a fit's phases, where it has just freed large buffers and will allocate others
// (after preprocessing; before the layer-2 activities): a process that watches its resident
// memory can return freed pages to the system there (hgg train calls malloc_trim). The library
// never does so itself: it would trim a host's whole heap (a Python interpreter's, say).
using PhaseCallback = std::function<void()>;

// The same fit, for a caller that no longer needs the raw frames (hgg train). Requires and
// ensures what the overload above does, and gives a model identical to it, bit for bit; in
// addition each sequence's frames are released (left empty) as soon as its features exist, so
// the raw frames are never held together with the layer-2 activities, which are the other large
// buffer of a fit.
Model fit_model(const PipelineParams& params, const Topology& topology,
                std::vector<OwnedLabelledFrames>&& training,
                const std::vector<std::string>& class_names, const ProgressCallback& progress = {},
                TrainingReport* report = nullptr, const PhaseCallback& between_phases = {});

}  // namespace hgg
