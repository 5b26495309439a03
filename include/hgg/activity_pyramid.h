// Posture content pooled over time (the pyramid architecture, docs/MODEL.md): each frame's soft
// activity over a map of postures, averaged over a temporal pyramid of segments, so that what a
// sequence holds is compared rather than where its winners fall on a folded grid, and so that a
// change of speed or of phase moves the pattern little.
#pragma once

#include <cstddef>
#include <vector>

#include "hgg/map.h"
#include "hgg/readout.h"
#include "hgg/skeleton.h"

namespace hgg {

struct PyramidParams {
  // Levels of the temporal pyramid: level l splits the sequence into 2^l equal segments, so 3
  // levels pool the whole sequence, its halves and its quarters (7 segments).
  int levels = 3;
  // tau of the soft activity a_k = exp(-(d_k^2 - min_j d_j^2) / tau) / sum, on squared distances
  // in the preprocessed features' units (body-size scaled positions for the pyramid's defaults).
  double temperature = 0.5;
  // The motion pathway: a second growing grid (PipelineParams::motion_map) over each frame's
  // motion, (x[t + lag] - x[t - lag]) * motion_gain on the same features (the ends repeat the
  // first and last frames), whose activity pyramid is appended to the postures'. Chosen on
  // MSRAction3D's cross-subject training subjects alone (docs/MODEL.md): +8 points there; the
  // lag of 2 by nested selection on six honest conditions' training subjects (with the ridge
  // read-out, experiments/pyramid-select-combined.json).
  bool motion = true;
  int motion_lag = 2;
  double motion_gain = 3.0;
  // tau of the motion map relative to its mean squared quantisation error over the training
  // frames, so that it needs no units: the model stores the absolute value this gives.
  double motion_temperature = 1.0;
  // With the read-out's C chosen (readout.c = 0) on subject-grouped folds: the read-out is also
  // fitted on the pyramid cut to 1, 2, ..., `levels` levels, and the cut whose best C scores
  // highest on those folds is kept (ties: fewer levels); a trained model's `levels` is the cut
  // kept. Whether order within the sequence helps differs between datasets (docs/MODEL.md).
  bool choose_levels = true;
  // How much each finer level counts in the read-out: the standardised features of level l
  // (0: the whole sequence) are multiplied by level_weight^l, so that with a weight below 1 the
  // halves and quarters can add their order without outweighing the whole sequence by their
  // number (the weighting of spatial pyramid matching). 1: every feature alike.
  double level_weight = 1.0;
  // Beside each segment's mean activity, its maximum over the segment's frames, neuron by
  // neuron: a posture held for two frames of forty (the stretch of a punch) counts as much as
  // one held throughout, where the mean dilutes it. Each segment then gives 2 x neurons values,
  // the means first. On by nested selection (docs/MODEL.md, pyramid-select-maps); model files
  // written before the setting existed have no key for it and load with it off.
  bool pool_max = true;
  // Beside them, each neuron's first moment in time over the segment: the mean over its frames
  // of a_k(t) x (its time in the segment, -1/2 at the start to +1/2 at the end), so that a
  // posture held early and one held late differ without the halves' and quarters' columns
  // (a sequence and its reverse have the same means and maxima). Off: on by one-seed nested
  // selection (pyramid-select-order), then off again by the three-seed one it was
  // re-screened with (pyramid-select-order-seeds: 0.9 points of inner gain, less than one
  // model's spread over its seeds; docs/MODEL.md). Model files written before it have no key
  // for it and load with it off.
  bool pool_time = false;
  // Models in an ensemble: with K > 1 the architecture is fitted K times, with seeds derived from
  // the pipeline's (the first member keeps it), and predicts by the mean of the members' read-out
  // scores. Each member chooses its own C and cut. Training takes K times as long.
  int ensemble = 1;
  // With an ensemble (K > 1): the members' maps of different sizes, so that they quantise the
  // postures and motions at several resolutions rather than one with K seeds. Member j's
  // max_neurons (both maps) is the set one times 1 + ensemble_size_spread x c_j, rounded (and at
  // least 4), with the c_j spaced evenly over [-1, 1] in ascending order: the first member takes
  // place floor((K - 1) / 2) of them (c = 0 for odd K), the others the rest in order (K = 5: 0,
  // -1, -1/2, 1/2, 1; K = 2: -1, 1). For odd K the first member's maps, and with
  // shared_trajectories the trajectory layer's, are the set size's. The ensemble's parameters
  // keep the set sizes, each member's its own. In [0, 0.9]; 0: every member the same size.
  double ensemble_size_spread = 0;
  // With an ensemble (K > 1) and a motion map: the members' motion maps over motions of several
  // lags, so that the members differ in what they see and not only in their seeds. Member k > 0
  // has motion_lag + round(ensemble_lag_spread x c_k), c_k as for ensemble_size_spread
  // (ensemble_size_offset); the first member, which holds a shared trajectory layer's paths,
  // keeps motion_lag (seven members at lag 2 and spread 1: 2, 1, 1, 2, 2, 3, 3). Each member's
  // file holds its own lag. In [0, 8] and below motion_lag; 0: every member at motion_lag. The
  // stream recogniser, which computes one motion per frame, refuses members of other lags.
  int ensemble_lag_spread = 0;
  // With an ensemble's shared trajectory layer (trajectories, shared_trajectories, K > 1): the
  // first member's maps, over which every path runs (and which its read-out also sees), at
  // this times the size the other members' are (both maps' max_neurons, after
  // ensemble_size_spread, rounded), so that the paths quantise postures and motions more
  // finely than the pooled activities need. The ensemble's parameters keep the set sizes. In
  // [0.25, 8]; 1: the first member's maps the others' size.
  double trajectory_map_scale = 1;
  // Train on each training sequence and on its mirror image (Preprocessor::mirrored: left and
  // right swapped), the copy keeping the sequence's label and subject, so that an action done
  // with the other hand is not new to the model. Training only: prediction is unchanged. Needs
  // joints that pair by name (mirror_partners).
  bool mirror = false;
  // The trajectory layer (trajectory.h): keep each training sequence's path over the posture
  // and motion maps, and join to the read-out's calibrated log-probabilities each class's
  // nearest path by dynamic time warping, with a weight chosen on the read-out's
  // subject-grouped folds among trajectory_weight_candidates() (0, the read-out alone, among
  // them: a model whose folds choose 0 keeps no paths). Needs the read-out's C chosen, as
  // choose_levels does (without subjects on folds of single sequences); with C fixed nothing
  // is kept. Prediction then costs one alignment per training sequence (most abandoned early).
  bool trajectories = false;
  // With trajectories: align the sequence's own frames (their distances to every neuron)
  // against the stored paths, so that only the stored side is quantised; otherwise its own path
  // of winners (both sides quantised, two table look-ups a cell either way).
  bool trajectory_frames = false;
  // With trajectories and an ensemble (K > 1): one trajectory layer for the whole ensemble, on
  // the first member's maps, joined to the members' mean read-out scores (calibrated as the
  // ensemble's read-out is) with a weight chosen on the mean of the members' held-out scores,
  // instead of one layer per member joined to its own scores. A prediction then costs one
  // model's alignments, not K models'. The members' read-out folds are the same (grouped by
  // subject, with no seed), so the mean of their held-out scores is held out too. No effect
  // with one model. Not with trajectory_frames.
  bool shared_trajectories = false;
  // With trajectories: a path keeps every trajectory_stride-th frame's winners (frames 0, s,
  // 2s, ...), the stored paths and a new sequence's alike, so that an alignment has about s^2
  // times fewer cells. 1: every frame. Not with trajectory_frames.
  int trajectory_stride = 1;
  // With trajectories and a motion map: a frame's cost against another is the distance between
  // their posture winners plus this times the distance between their motion winners, so that
  // the paths can weigh what a frame moves against what it holds. In [0, 16]; 0: postures alone.
  double trajectory_motion_weight = 1;
  // With trajectories: the frame costs (the distances between winners' weight vectors, both
  // maps') measured with each joint's coordinates weighed as preprocess.joint_weight_power
  // weighs them (variance_joint_weights of the training frames at this power), so that the
  // paths are compared as DTW 1-NN compares frames since 2026-12-25; the maps, the pyramid and
  // the read-out see the features unweighed. Needs features that are joint positions (attention
  // none, dynamics_order 0); not with trajectory_frames. In [0, 4]; 0: unweighed.
  double trajectory_joint_weights = 0;
  // With trajectories: a class's distance is the mean of its this many nearest paths (of all it
  // has, when fewer), not its nearest alone, so that one stray path of another class near the
  // sequence weighs less against several of its own class. In [1, 16]; 1: the nearest.
  int trajectory_neighbours = 1;
  // With trajectories: the alignments keep to a band about the straight line from first frames
  // to last (band_columns: a Sakoe-Chiba window of this share of the longer path), so that a
  // path cannot match a whole stretch of the other to one of its frames, as a speed change
  // cannot; in [0, 1], 0: no band (every alignment).
  double trajectory_band = 0;
  // With trajectories and trajectory_band > 0: choose the band with the weight, between none
  // and trajectory_band, on the same held-out rows (ties: none), so that each fit decides
  // whether its classes are told better with or without it.
  bool choose_trajectory_band = false;
  // With trajectories: each stored path's distances divided by its radius, its distance to the
  // nearest stored path of another class (adaptive nearest neighbour: a path deep inside its
  // class reaches further, one beside another class's paths less far), the radii of the
  // held-out rows' choice from the other folds' paths alone; off: every path's distances as
  // they are.
  bool trajectory_radius = false;
  // With trajectories: the layer keeps, of each class's paths, only the prototypes a median
  // self-organising map over them finds (trajectory_prototypes: this share of the class's paths
  // as its neurons, each neuron a typical execution), so that a class is remembered by how it
  // is usually done rather than by every recording, and a prediction aligns that share of the
  // paths; the held-out rows' choice meets the other folds' prototypes alone. In [0, 1]; 0 (or
  // 1): every path. Not with trajectory_radius.
  double trajectory_prototypes = 0;
  // The posture map trains on each training sequence's frames thinned, a frame kept only where
  // it has moved at least this times the median step between consecutive training frames from
  // the last one kept (the first always kept), so that the still stretches at either end of a
  // recording do not take the map's neurons from the postures that tell actions apart; the
  // pyramid, the paths and the other maps see every frame. In [0, 8]; 0: every frame.
  double map_frame_spacing = 0;
  // With trajectories: choose the neighbours among 1 .. trajectory_neighbours with the weight, on
  // the same held-out rows (the pair of highest accuracy; ties: fewer neighbours), so that each
  // fit decides whether its classes are better told by their nearest path or by several.
  bool choose_trajectory_neighbours = false;
  // With trajectories: choose the weight (and the neighbours) by the held-out rows' least mean
  // log-loss of the fused scores rather than by their accuracy (choose_trajectory_weight's
  // by_log_loss), so that the margins of every row, not a few rows' wins, decide.
  bool trajectory_weight_loss = false;
  // With trajectories: the layer also keeps each training sequence's mirror image's path
  // (Preprocessor::mirrored, left and right swapped) over the same maps, of the sequence's class
  // and read-out fold, so that an action done with the other hand than every training subject's
  // still has a near path. The maps and the read-out never see the mirror images (as with
  // pyramid.mirror they would), so they are the same models as without. Prediction aligns twice
  // as many paths. Needs joints that pair by name (mirror_partners); not with mirror, whose
  // paths already include the mirror images.
  bool trajectory_mirror = false;
  // With mirror or trajectory_mirror: the mirror images are used only where the training
  // subjects do actions with either hand, at least this share of the training sequences led by
  // the left side and at least this share by the right (either_side_share,
  // preprocess.side_margin: the hand map's gate, hand_map_share); elsewhere the model has
  // neither (its mirror and trajectory_mirror false), as if they had not been asked for, so
  // that a dataset done with one hand, where a mirror image is an action nobody does, is left
  // as it was. Label-free, measured once on the training sequences for a whole ensemble. In
  // [0, 0.5]; 0: no gate, the mirror images always used.
  double mirror_share = 0;
  // With trajectories: while the weight is chosen, each held-out row is aligned with the paths
  // of every other subject (leave one subject out) instead of those of the read-out's other
  // folds, so that it meets as many paths as a new subject meets in the trained model: a nearest
  // neighbour gains more than the read-out from more training subjects, and five folds hold
  // back a fifth of them. The read-out's held-out scores stay those of its folds. The same as
  // off when each fold is one subject (MSRAction3D's five cs training subjects). Training only.
  bool trajectory_by_subject = false;
  // The read-out gives each class's sequences led by the left side (left_side_dominance past
  // preprocess.side_margin, over the frames the maps see: after canonical_side, and a mirror
  // image's own) a target of their own beside the others' (ReadoutState::target_class), a
  // class's score the larger of the two, so that a class done with either hand is not one
  // linear model averaged over both ways of doing it. The maps are untouched; prediction costs
  // one more row of weights per split class. On a topology without sides (has_sides false) it
  // does nothing, as canonical_side.
  bool side_modes = false;
  // With side_modes: a class's left-led rows get their target only when they are at least this
  // share of the class's rows, so that a two-sided or whole-body action a few subjects happen to
  // lead with the left (a walk, a clap) stays one target and only a way of doing the action
  // splits it. In [0, 1); 0: any left-led row splits its class (the form first screened).
  double side_mode_share = 0;
  // The read-out gives each class's rows two targets where the maps see two ways of doing it:
  // the class's rows split by two-means over their whole-sequence activity (activity_modes,
  // below), kept only where the smaller group is at least map_mode_share of the class. What
  // side_modes finds by the leading side, found by the maps themselves, whatever tells the two
  // ways apart. The maps are untouched; prediction costs one more row of weights per split
  // class. Not with side_modes.
  bool map_modes = false;
  // With map_modes: the smaller group's least share of its class's rows, in (0, 0.5].
  double map_mode_share = 0.2;
  // Beside each segment's values (mean, max, time) the same values of the sequence's
  // canonical-side view over the same maps: its mirror image (Preprocessor::mirrored) when its
  // left side leads (left_side_dominance past preprocess.side_margin), else the sequence
  // itself, so that an action done with the left hand has, next to what it looks like, what
  // the same action done with the right looks like. The maps never see the mirror images and
  // the view as recorded stays, so two classes that differ by side alone are still apart in
  // it; the read-out weighs the two. Doubles the read-out's columns; on a topology without
  // sides the view is the sequence itself. Not with mirror or preprocess.canonical_side (the
  // frames would already be on one side); the stream recogniser does not score it.
  bool side_view = false;
  // The same view blended in instead of set beside: each segment's values the mean of the
  // sequence's and its view's, so that a right-led sequence's pattern is its own, bit for bit,
  // and only a left-led one's moves, halfway to what the same action done with the right looks
  // like (its own left-side activity stays, so a class done with the left arm alone is still
  // apart from its right-arm twin). The read-out's columns are as without; not with side_view,
  // and under the same conditions.
  bool side_blend = false;
  // Beside each training sequence's read-out row, two more of the same label and subject: its
  // pyramid with the first crop_fraction of its frames cut, and with the last cut (rounded; a
  // cut of no frame adds no row), so that the read-out meets each action started and ended a
  // little earlier or later than it was recorded, where the halves and quarters move most.
  // The maps and the trajectory layer's paths are untouched; prediction is as without. Not with
  // side_view or side_blend. In [0, 0.45]; 0: no crops.
  double crop_fraction = 0;
  // The motion map's input carries each frame's posture too: its motion, then its features times
  // this, so that the map's neurons are states (where the body is and where it is going) and
  // two actions through the same postures and the same motions, paired otherwise (a circle
  // drawn and a cross), pool apart. Twice the motion map's dimension; the posture map is
  // untouched. In [0, 16]; 0: motion alone. The stream recogniser does not score it.
  double motion_posture = 0;
  // Where the halves and quarters are cut: by frames (0), or with m > 0 by each frame's place
  // (1 - m) x its share of the time + m x its share of the sequence's motion, the path length
  // of its features from frame to frame, so that at 1 each half holds half of what the body
  // moves however long it stands still at the start or the end, or lingers on one stroke of a
  // drawing. The whole sequence's values are as without; a sequence that does not move is cut
  // by frames. In [0, 1]; 0: by frames (the cut of pyramid_segment). Not with side_view or
  // side_blend; the stream recogniser does not score it.
  double segment_motion = 0;
  // A third growing grid, of this many neurons at most, over where the arms are relative to the
  // head, fed both arms of every frame with the left one mirrored (its lateral coordinate
  // negated, its joints in its right partners' order), so that its activity says "a hand at the
  // ear" whichever hand it is, beside the whole-body maps that still say which. Each frame's
  // activity over it is the mean of its two arms' (hand_activities); it is pooled as the other
  // maps' are, its columns after theirs. Needs a topology whose arms pair by name (arm_joints),
  // the heading frame without standardisation, attention or dynamics (the features are then
  // the joints' coordinates, x lateral), and side_view and side_blend off. The map's other
  // parameters are the posture map's (ensemble_size_spread does not size it). In [0, 10000];
  // 0: no hand map. The stream recogniser scores it frame by frame, as the other maps.
  int hand_map = 0;
  // tau of the hand map's soft activity relative to its mean squared quantisation error over
  // the training arms, as motion_temperature is the motion map's. > 0 and finite.
  double hand_temperature = 1.0;
  // With hand_map: the read-out multiplies the hand map's standardised columns by this, so that
  // the ridge penalty holds them back less (w > 1) or more (w < 1) than the whole-body maps'.
  // In (0, 16].
  double hand_weight = 1.0;
  // With hand_map and choose_levels: the read-out's subject-grouped folds also choose whether to
  // keep the hand map's columns, each cut of the pyramid with and without them (ties: without).
  // A model that leaves them out has no hand map (its pyramid.hand_map 0 and this false: the
  // choice is made), as one that keeps fewer levels has those; without the folds (C fixed) it
  // is kept. Each member of an ensemble chooses for itself.
  bool choose_hand_map = false;
  // With hand_map: the hand map is built only where the training subjects do actions with
  // either hand, at least this share of the training sequences led by the left side and at
  // least this share by the right (either_side_share, preprocess.side_margin); elsewhere the
  // model has none (its pyramid.hand_map 0), as if it had not been asked for, so that a
  // dataset done with one hand is left as it was. Label-free, measured once on the training
  // sequences for a whole ensemble. With it, a fit where the hand map cannot be built (another
  // frame or features, side_view or side_blend, arms that do not pair) builds none rather
  // than being refused (TrainingReport::hand_map_absent says why). In [0, 0.5]; 0: the hand
  // map is always built, and those fits are refused.
  double hand_map_share = 0;
  // With hand_map: each frame's activity over the hand map is two blocks of its neurons, the
  // higher arm's (the larger sum of its joints' heights above the head, y being the vertical)
  // and then the other's, rather than their mean, so that what one hand does while the other
  // rests (reading a watch) is told from both hands doing it (clapping); a sequence's mirror
  // image gives the same blocks (ties: the right arm first). Twice the hand map's columns.
  // Needs hand_map > 0 (a fit that builds no hand map, by hand_map_share or choose_hand_map,
  // turns it off with it).
  bool hand_pairs = false;
  // With hand_map: each arm's input to the hand map also holds where the other hand is relative
  // to its own (the arms' last joints along the bones: the left hand minus the right one for
  // the right arm, the right minus the left, mirrored, for the left), so that the map sees the
  // hands meet (clapping) or one before the other (reading a watch). The hand map's dimension
  // grows by 3; a mirror image gives the same inputs, the arms swapped. Needs hand_map > 0
  // (turned off with it where none is built).
  bool hand_other = false;
  // The read-out's folds (its C, its cut, the trajectory layer's weight, the calibration,
  // choose_hand_map) hold out single sequences, each its own group (a mirror image and crops
  // with it), even when the subjects are known: folds of all subjects at once rather than of
  // one or two subjects each. What a fit does without subjects (TrainingReport::
  // folds_by_sequence) either way; the held-out sequence's subject is then in training, so the
  // folds' accuracies are optimistic, and only which candidate wins is used.
  bool sequence_folds = false;
};
// Throws std::invalid_argument naming the field: levels in [1, 8], temperature and
// motion_temperature > 0 and finite, motion_lag in [1, 100], motion_gain > 0 and finite,
// level_weight in (0, 1], ensemble in [1, 64], ensemble_size_spread in [0, 0.9],
// side_mode_share in [0, 1), map_mode_share in (0, 0.5], map_modes not with side_modes,
// trajectory_stride in [1, 16] (1 with trajectory_frames), trajectory_motion_weight in [0, 16],
// trajectory_neighbours in [1, 16], shared_trajectories not with trajectory_frames,
// trajectory_mirror not with mirror, mirror_share in [0, 0.5], trajectory_map_scale in [0.25, 8]
// and other than 1 only with an ensemble's shared trajectory layer, side_view and side_blend not
// with mirror nor with each other, crop_fraction in [0, 0.45] and not with side_view or side_blend,
// motion_posture in [0, 16], ensemble_lag_spread in [0, 8], below motion_lag and other than 0
// only with an ensemble of two or more and a motion map, segment_motion in [0, 1] and not with
// side_view or side_blend, hand_map in [0, 10000] and not with side_view or side_blend
// (unless hand_map_share > 0),
// hand_temperature > 0 and finite, hand_weight in (0, 16], choose_hand_map only with hand_map,
// hand_map_share in [0, 0.5], hand_pairs and hand_other only with hand_map.
void validate(const PyramidParams& params);

// The joints the hand map sees (pyramid.hand_map): `right` the right arm's joints in its part's
// order, `left[i]` the mirror partner of right[i] (mirror_partners), and `head` the torso joint
// farthest from the stomach along the bones (ties: the lowest index). Requires:
// validate_topology(topology) passes. Throws std::invalid_argument when the right arm is empty,
// the torso holds no joint but the stomach, or a right-arm joint's partner is not in the left
// arm.
struct ArmJoints {
  std::vector<int> right, left;
  int head = -1;
  // pyramid.hand_other: each arm's input ends with the other hand relative to its own, the
  // hands being right_hand and left_hand (its partner), the right arm's joint farthest from
  // the torso along the bones.
  bool other_hand = false;
  int right_hand = -1, left_hand = -1;
  int dim() const { return 3 * static_cast<int>(right.size() + (other_hand ? 1 : 0)); }
};
ArmJoints arm_joints(const Topology& topology);
// The same, with other_hand set by params.hand_other.
ArmJoints arm_joints(const Topology& topology, const PyramidParams& params);

// The hand map's input for `frames` rows of joint coordinates (dim = 3 x the topology's joints,
// x y z each, x lateral): per frame, the right arm's joints minus the head, then the left arm's
// minus the head with x negated, each arms.dim() values (2 x frames rows); with
// arms.other_hand each row ends with the other hand minus its own (x negated in the left's).
// Requires: frames >= 1, every joint of `arms` below dim / 3.
std::vector<float> hand_inputs(const float* x, std::size_t frames, int dim, const ArmJoints& arms);
// Each frame's activity over the hand map: the mean of its two arms' soft activities at
// `temperature` (frames x map.size() values, each row summing to 1); with `pairs` (not null:
// pyramid.hand_pairs, the arms `arms_input` was made from) the higher arm's activity, then the
// other's (frames x 2 map.size() values, each half summing to 1), the higher the arm whose
// joints' values at y (the second of each joint's three) sum to more (ties: the right arm).
// Requires: `arms_input` from hand_inputs (2 x frames rows of map.dim() values), temperature >
// 0 and finite.
std::vector<double> hand_activities(const NeuronGrid& map, const float* arms_input,
                                    std::size_t frames, double temperature,
                                    const ArmJoints* pairs = nullptr);
// The hand map's activity values per frame: map.size(), twice that with pyramid.hand_pairs.
std::size_t hand_activity_width(const PyramidParams& params, const NeuronGrid& map);

// Segments of the pyramid over all levels: 2^levels - 1.
int pyramid_segments(const PyramidParams& params);
// Values per segment and neuron: 1 (the mean), + 1 with pool_max (the maximum), + 1 with
// pool_time (the first moment in time), in that order; twice as many with side_view (the
// sequence's, then its canonical-side view's).
int pyramid_values_per_neuron(const PyramidParams& params);

// ensemble_size_spread's c_j of member `member` (0 = the first) of an ensemble of K members.
// Requires: K >= 2, 0 <= member < K.
double ensemble_size_offset(int member, int members);

// The level of segment s (0-based, pyramid_segment order): 0 for the whole sequence, 1 for the
// halves, ... Requires: 0 <= s < pyramid_segments.
int pyramid_level(int s);

// The frames [begin, end) of segment s (0-based, level by level: the whole sequence first, then
// the halves, ...) of a sequence of `frames` frames: begin = floor(i T / 2^l), end = floor((i + 1)
// T / 2^l) for the i-th segment of level l. A segment that would be empty (T < 2^l) is the one
// frame at floor((i + 1/2) T / 2^l). Requires: frames >= 1, 0 <= s < pyramid_segments.
std::pair<std::size_t, std::size_t> pyramid_segment(std::size_t frames, int s,
                                                    const PyramidParams& params);
// The same cut by frames' places (pyramid.segment_motion): segment i of level l holds the frames
// whose place is in [i / 2^l, (i + 1) / 2^l) (the last segment also any at 1), `place` a
// non-decreasing array of `frames` values in [0, 1] (segment_places); a segment that would be
// empty is the one frame whose place is nearest its middle (ties: the earlier). Requires as
// pyramid_segment.
std::pair<std::size_t, std::size_t> pyramid_segment(std::size_t frames, int s,
                                                    const PyramidParams& params,
                                                    const double* place);
// Each frame's place for pyramid.segment_motion m: (1 - m) (t + 1/2) / T + m a_t, where a_t is
// the share of the sequence's motion before the frame's middle: each step's length
// |x[t] - x[t - 1]| (Euclidean over the dim features) is shared half and half by its two
// frames, and a_t is the frames' lengths before t plus half of t's, over the total. A
// sequence without motion (or one frame, or a non-finite length) has a_t = (t + 1/2) / T.
// Non-decreasing, in [0, 1]. Requires: frames >= 1, dim >= 1, m in [0, 1].
std::vector<double> segment_places(const float* x, std::size_t frames, int dim, double m);

// One frame's soft activity over the map's neurons (sums to 1), into out[0 .. map.size()).
// Requires: x has map.dim() values, out room for map.size().
void soft_activity(const NeuronGrid& map, const float* x, double temperature, double* out);

// The pyramid pattern of a sequence: for each segment in pyramid_segment order, the mean soft
// activity of its frames (map.size() values summing to 1), followed with pool_max by their
// maximum: pyramid_segments(params) * pyramid_values_per_neuron(params) * map.size() values.
// `temperature` > 0 replaces params.temperature (the motion map's). With side_view each
// segment's values are followed by those of the view (`view`, view_frames rows; null: the
// sequence itself); with side_blend they are the mean of the two. With `place` the segments
// are cut by the frames' places (pool_activities). Requires: frames >= 1 (view_frames >= 1 with
// a view); x holds frames * map.dim() values, row-major, as view does.
std::vector<double> activity_pyramid(const NeuronGrid& map, const float* x, std::size_t frames,
                                     const PyramidParams& params, double temperature = 0,
                                     const float* view = nullptr, std::size_t view_frames = 0,
                                     const double* place = nullptr);

// The two steps of activity_pyramid, apart, for a caller that pools the same frames' activities
// over many windows (StreamRecogniser): each frame's soft activity over the map's neurons,
// frames x map.size() values, row-major (each row sums to 1). Requires: temperature > 0 and
// finite; x holds frames * map.dim() values.
std::vector<double> frame_activities(const NeuronGrid& map, const float* x, std::size_t frames,
                                     double temperature);
// The pyramid pattern of `frames` rows of `n` activities each into out[0 .. pyramid_size(p, n)):
// activity_pyramid's values for the frames those activities came from, bit for bit.
// With `place` (segment_places, frames values; null: pyramid_segment's cut by frames) the
// segments are cut by the frames' places. Requires: frames >= 1; p.side_view and p.side_blend
// off (one view's values).
void pool_activities(const double* activity, std::size_t frames, std::size_t n,
                     const PyramidParams& p, double* out, const double* place = nullptr);
// The length of a pyramid pattern over a map of `neurons` neurons.
std::size_t pyramid_size(const PyramidParams& p, std::size_t neurons);

// The motion of each frame: out[t] = (x[min(t + lag, T - 1)] - x[max(t - lag, 0)]) * gain, for
// T frames of dim values (row-major). Requires: frames >= 1, dim >= 1, lag >= 1.
std::vector<float> motion_frames(const float* x, std::size_t frames, int dim, int lag, double gain);
// The motion map's input: motion_frames with p's lag and gain, each frame followed by its
// features times p.motion_posture when that is not 0 (motion_input_dim values a frame).
// Requires as motion_frames.
std::vector<float> motion_inputs(const float* x, std::size_t frames, int dim,
                                 const PyramidParams& p);
// Values a frame of motion_inputs: dim, or 2 dim with motion_posture.
int motion_input_dim(const PyramidParams& p, int dim);

// pyramid.map_modes: each row's mode, 0 or 1. Every column of x is standardised over all rows
// (a column without spread is left out); then each class's rows (labels, one per row) are
// split in two by Lloyd's two-means from the class's row farthest from its mean and the row
// farthest from that one (ties: the earlier row; a row equally near both centres joins the
// first's group), at most 100 rounds. A class keeps the split only where its smaller group
// holds at least max(2, ceil(share x the class's rows)) rows; otherwise all its rows are mode 0.
// Deterministic; the farthest row's group is mode 0. Requires: labels.size() == x.rows(), values
// finite, share in (0, 0.5]. Throws std::invalid_argument otherwise.
std::vector<int> activity_modes(const FeatureRows& x, const std::vector<int>& labels, double share);

// Mean over the rows of x of the squared distance to the nearest neuron. Requires: rows >= 1.
double mean_quantisation_error(const NeuronGrid& map, const float* x, std::size_t rows);

}  // namespace hgg
