// Label-free preprocessing (docs/ALGORITHM.md §2). Each step is a function on arrays;
// `Preprocessor` chains them and holds the statistics learned from training data.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "hgg/skeleton.h"

namespace hgg {

// ---- Ego-centred frame (eqs 1-5) ------------------------------------------------------------

struct EgoParams {
  // Frames whose hip width or stomach-to-hip-line distance (metres) is below this are
  // degenerate: their axes are undefined and the frame is dropped.
  double epsilon = 1e-3;
};

// Result of an ego transform: the kept frames, and for each kept row its row in the input.
struct EgoResult {
  Frames frames;
  std::vector<int> kept_rows;
  int dropped = 0;
};

// Requires: frames.cols() == topology.feature_count(); validate_topology passes.
// Ensures: every kept frame is expressed in its own ego frame: origin at the stomach J1,
// y_E along the hip line towards the right hip, z_E from the hip line towards the stomach
// (or, with topology.ego_up set, along stomach -> up joint orthogonalised against the hip
// line), x_E = y_E x z_E. The rotation is proper.
EgoResult to_ego_frame(const Frames& frames, const Topology& topology,
                       const EgoParams& params = {});

// Statistics of the ego construction over some frames, to judge degeneracy (docs).
struct EgoDiagnostics {
  std::size_t frames = 0;
  // Length of the vector z_E is normalised from (J1 - Jn, or the orthogonalised J1 -> J_up).
  double median_up_offset = 0, p5_up_offset = 0, min_up_offset = 0;
  double median_hip_width = 0;                                 // ||J3 - J2||
  double median_axis_jitter_deg = 0, p95_axis_jitter_deg = 0;  // angle of z_E, frame to frame
  // Angle between z_E and the sensor's vertical axis (+y in all supported datasets): a z_E
  // dominated by depth noise would stray far from it.
  double median_tilt_deg = 0, p95_tilt_deg = 0;
  std::size_t degenerate = 0;  // frames below epsilon
};
EgoDiagnostics ego_diagnostics(const std::vector<const Frames*>& sequences,
                               const Topology& topology, const EgoParams& params = {});

// ---- Heading-aligned body frame ---------------------------------------------------------------
//
// Not the paper's: a frame that removes where the subject stood and which way it faced, and
// keeps everything else, leaning and bending included (the ego frame turns those into the
// torso's own axes, where they vanish). Origin at the hips' midpoint; a rotation about the
// world's vertical only, so that the left -> right hip vector points along +x; y is the
// vertical, z = x cross y.

// Requires: frames.cols() == topology.feature_count(); `vertical` finite and non-zero.
// Ensures: each kept frame is p -> R^T (p - o) with o the hips' midpoint and R = [x v z], v the
// unit vertical, x the left -> right hip vector with its vertical part removed, normalised,
// z = x cross v; the output's y coordinate is (p - o) . v, unchanged by any rotation of the
// scene about the vertical. A frame whose hip vector lies within `epsilon` (metres) of the
// vertical has no heading: it is dropped and counted.
EgoResult to_heading_frame(const Frames& frames, const Topology& topology,
                           const Eigen::Vector3d& vertical, double epsilon = 1e-3);

// The world's vertical estimated from frames without labels: the normalised mean of the unit
// vectors from the hips' midpoint to upper_reference(topology), over every frame where that
// vector is not zero. Requires: upper_reference(topology) >= 0 and at least one such frame.
Eigen::Vector3d estimate_vertical(const std::vector<const Frames*>& sequences,
                                  const Topology& topology);

// The vertical the heading frame uses when the topology gives none: the sensor axis (+-x,
// +-y, +-z) nearest to `estimate` when it lies within `snap_deg` degrees of it, else the
// estimate itself (snap_deg 0: always the estimate). Cameras are mostly mounted level, and the
// mean trunk direction leans with the actions: on the three shared datasets the estimate is
// 7.6-10.5 deg from the sensor's +y, and +y serves DTW better (docs/PREPROCESSING.md).
// Requires: estimate of unit length.
Eigen::Vector3d snap_vertical(const Eigen::Vector3d& estimate, double snap_deg);

// ---- Mirror images -----------------------------------------------------------------------------
//
// A left-handed execution of an action is the mirror image of a right-handed one. Joints pair
// by name: "left" in a name replaced by "right" (and back) names its partner; a joint without a
// partner (the spine, the head) is its own.

// Requires: validate_topology(topology) passes. Ensures: partner[j] is j's mirror joint, the
// pairing symmetric (partner[partner[j]] == j). Throws std::invalid_argument when no joint has a
// partner (nothing could be mirrored) or when a name pairs ambiguously.
std::vector<int> mirror_partners(const Topology& topology);

// Whether some joint of the topology has a partner by name (mirror_partners has something to
// pair).
bool has_sides(const Topology& topology);

// Requires: frames.cols() == topology.feature_count(), `vertical` finite and non-zero,
// partners from mirror_partners(topology). Ensures: each frame reflected in the vertical plane
// through the origin across the sensor's x axis (its vertical part removed; the z axis when x
// lies along the vertical), with each joint moved to its partner's place: the skeleton a mirror
// beside the subject would show, standing on the same floor. In the heading-aligned frame the
// result is the input's frame with x negated and the partners swapped.
Frames mirror_frames(const Frames& frames, const std::vector<int>& partners,
                     const Eigen::Vector3d& vertical);

// How much more a sequence's left side moves than its right, as a share: (L - R) / (L + R) in
// [-1, 1], L the sum over the left joints with a partner of the trace of the joint's position
// covariance over the frames (positions taken from each frame's hips' midpoint, so that
// walking moves no side), R the same over their right partners (a joint is left when its name
// holds "left"). 1: only the left side moves; 1/3: it moves twice as much as the right.
// Rotation- and translation-invariant; 0 for fewer than two frames or no movement. Frames with
// a value that is not finite are skipped. Requires: frames.cols() == topology.feature_count(),
// partners from mirror_partners(topology).
double left_side_dominance(const Frames& frames, const Topology& topology,
                           const std::vector<int>& partners);

// How far a set of sequences is done with either side: the smaller of the shares of them whose
// left side leads (left_side_dominance > margin) and whose right side does (< -margin), in
// [0, 0.5]. 0 for no sequences or a topology without sides (has_sides false). Label-free.
// Requires: every frames.cols() == topology.feature_count(), margin >= 0.
double either_side_share(const std::vector<const Frames*>& sequences, const Topology& topology,
                         double margin);

// A sequence's size: the mean distance from the hips' midpoint to upper_reference(topology)
// over its frames (0 for no frames). Rotation- and translation-invariant.
double body_size(const Frames& frames, const Topology& topology);

// Statistics of the heading frame over some frames (hgg inspect --ego).
struct HeadingDiagnostics {
  std::size_t frames = 0;
  Eigen::Vector3d vertical = Eigen::Vector3d::Zero();  // the one used (given, or chosen)
  Eigen::Vector3d estimate = Eigen::Vector3d::Zero();  // estimate_vertical (when not given)
  bool estimated = false;                              // true: not given by the topology
  bool snapped = false;                                // true: a sensor axis near the estimate
  double vertical_tilt_deg = 0;      // angle of the estimate (or the given vertical) from +y
  double median_trunk_tilt_deg = 0;  // angle of hips -> upper reference from the vertical
  double p95_trunk_tilt_deg = 0;
  double median_hip_horizontal = 0;  // horizontal length of the hip vector (metres)
  double median_body_size = 0;       // body_size per sequence, median over sequences
  std::size_t degenerate = 0;        // frames without a heading (hip vector on the vertical)
};
HeadingDiagnostics heading_diagnostics(const std::vector<const Frames*>& sequences,
                                       const Topology& topology, double epsilon = 1e-3,
                                       double snap_deg = 20);

// ---- Link scaling (eq 6) ---------------------------------------------------------------------

// Mean length of each bone over all frames of the given sequences, indexed by child joint
// (entry of the root is 0). Requires at least one frame.
std::vector<double> mean_bone_lengths(const std::vector<const Frames*>& sequences,
                                      const Topology& topology);

// Requires: lengths.size() == joint_count. Ensures: walking the bone tree from the root, every
// bone has length lengths[child] and its original direction; each subtree moves with its bone.
// The root stays where it is. A zero-length bone keeps zero length (no direction to keep).
Frames scale_links(const Frames& frames, const Topology& topology,
                   const std::vector<double>& lengths);

// ---- Attention (label-free) ------------------------------------------------------------------

enum class AttentionMode { none, part, mask };
const char* attention_mode_name(AttentionMode mode);
AttentionMode parse_attention_mode(const std::string& text);  // throws std::invalid_argument

// Movement of each body part: sum over time and the part's joints of ||p_j(t) - p_j(t-1)||.
std::array<double, kBodyPartCount> part_movement(const Frames& frames, const Topology& topology);
// The most-moving part (ties: the lower BodyPart value).
BodyPart most_moving_part(const Frames& frames, const Topology& topology);

// none: frames unchanged. part: only the joints of the most-moving part (3|P| columns, in the
// part's joint order). mask: all joints, every joint outside the most-moving part held at its
// first-frame position. Requires for `part` that all parts have the same number of joints, so
// sequences that attend to different parts give vectors of one dimension.
Frames apply_attention(const Frames& frames, const Topology& topology, AttentionMode mode,
                       BodyPart* chosen = nullptr);

// ---- Dynamics --------------------------------------------------------------------------------

// order 0: [p]; 1: [p, g_v v]; 2: [p, g_v v, g_a a] with v_t = p_t - p_{t-1} (v_0 = 0) and
// a_t = v_t - v_{t-1} (a_0 = a_1 = 0). Requires 0 <= order <= 2.
Frames add_dynamics(const Frames& positions, int order, double velocity_gain,
                    double acceleration_gain);

// ---- Joint weights ---------------------------------------------------------------------------

// The weights preprocess.joint_weight_power gives the joints, from the training sequences'
// positions (each frames x 3J, after the frame and scaling steps): v_j, joint j's mean squared
// distance from its mean position over every row of every sequence, is averaged with its mirror
// partner's (mirror_partners, where the topology's joints pair by name; otherwise each its own),
// so that a sequence and its mirror image are weighed alike; w_j = v_j^(power / 2), all scaled by
// one factor so that sum_j w_j^2 v_j = sum_j v_j (the training rows' total variance, and with it
// the scale of squared distances, is kept). A joint that never moves gets weight 0. Rows with a
// value that is not finite are skipped. Requires: power > 0 and finite; every sequence's
// columns topology.feature_count(); some row, and some joint that moves (std::invalid_argument
// otherwise).
std::vector<double> variance_joint_weights(const std::vector<const Frames*>& positions,
                                           const Topology& topology, double power);

// ---- The chain -------------------------------------------------------------------------------

// The coordinate frame every joint is expressed in. ego: the paper's torso-fixed frame (eqs
// 1-5). heading: the heading-aligned body frame above. camera: the sensor's coordinates as
// loaded (absolute positions; the place where the action was done stays in the data).
enum class BodyFrame { ego, heading, camera };
const char* body_frame_name(BodyFrame frame);
BodyFrame parse_body_frame(const std::string& text);  // throws std::invalid_argument

// How a skeleton's size is normalised. links: every bone to its mean training length (eq 6).
// body: each sequence divided by its own body_size() (one factor; the result is unitless, a
// body size is 1). none: metres as loaded.
enum class ScaleMode { none, links, body };
const char* scale_mode_name(ScaleMode mode);
ScaleMode parse_scale_mode(const std::string& text);  // throws std::invalid_argument

struct PreprocessParams {
  BodyFrame frame = BodyFrame::ego;  // the paper's ego-centred frame (eqs 1-5)
  // Degeneracy threshold of both frames (metres): ego axes below it, or a hip vector within it
  // of the vertical, leave a frame without a frame: it is dropped.
  EgoParams ego_params;
  // Heading frame without a vertical in the topology: snap the estimate to a sensor axis
  // within this many degrees (snap_vertical; 0: use the estimate as it is).
  double vertical_snap_deg = 20;
  ScaleMode scale = ScaleMode::links;  // link scaling (eq 6), lengths learned by fit
  AttentionMode attention = AttentionMode::none;
  int dynamics_order = 0;  // 0, 1 or 2
  // Gains bring v and a to the spread of the positions: over the ego-frame, scaled frames of
  // MSR, UTKinect and Florence the mean per-feature std of p is 2.5-3.1x that of v and
  // 1.8-2.5x that of a (docs/PREPROCESSING.md).
  double velocity_gain = 3.0;
  double acceleration_gain = 2.0;
  bool standardise = false;  // per-feature z-score with training statistics
  // Each sequence whose left side moves clearly more than its right (left_side_dominance >
  // side_margin) is replaced by its mirror image before anything else, so that an action done
  // with the left hand looks like the same action done with the right one. Label-free, one
  // decision per sequence, on a topology whose joints pair by name (mirror_partners); on one
  // without sides (has_sides false) it does nothing. The streaming recogniser decides it over
  // each window it scores.
  bool canonical_side = false;
  // The share past which the left side dominates, in [0, 1). 1/3: the left side moves at
  // least twice as much as the right, so that two-sided actions (a clap, a golf swing), whose
  // share stays near 0, are left as recorded rather than mirrored by chance.
  double side_margin = 1.0 / 3.0;
  // Each joint's three coordinates multiplied by a weight learned from the training frames,
  // after the frame and scaling steps and before attention: variance_joint_weights at this
  // power, so that the joints that move more count for more in every Euclidean distance (DTW's
  // frame cost, a map's winner search). Label-free. 0: off (no weights, the chain as without).
  // In [0, 4].
  double joint_weight_power = 0;
};
// Throws std::invalid_argument naming the offending field.
void validate(const PreprocessParams& params);

// What fit learns from training data; stored in a model so prediction repeats it exactly.
struct PreprocessStats {
  std::vector<double> bone_lengths;   // per child joint, metres (empty unless scale == links)
  std::vector<double> vertical;       // unit x, y, z of the heading frame (empty unless heading)
  std::vector<double> feature_mean;   // per output feature (empty when standardise is off)
  std::vector<double> feature_scale;  // 1/std per output feature
  std::vector<double> joint_weights;  // per joint (empty unless joint_weight_power > 0)
  bool operator==(const PreprocessStats&) const = default;
};

// The result of preprocessing one sequence.
struct Preprocessed {
  Frames features;                      // one row per kept frame
  std::vector<int> kept_rows;           // row of the input each output row came from
  BodyPart attended = BodyPart::torso;  // meaningful for part/mask attention
  bool mirrored = false;                // canonical_side replaced the frames by their mirror
};

class Preprocessor {
 public:
  Preprocessor(Topology topology, PreprocessParams params);
  Preprocessor(Topology topology, PreprocessParams params, PreprocessStats stats);

  // Learns the vertical (heading frame, when the topology gives none), bone lengths, joint
  // weights and standardisation statistics from training sequences only.
  // Requires: at least one sequence with at least one frame that survives the ego step.
  void fit(const std::vector<const Frames*>& training);
  bool fitted() const { return fitted_; }

  // Requires: fitted() (or constructed with stats). Never looks at a label.
  Preprocessed transform(const Frames& frames) const;

  // Requires: fitted(). Ensures: mirror_frames(frames) about this preprocessing's vertical (the
  // heading frame's, else the sensor's +y), the partners of mirror_partners(topology()); the
  // frames are raw, to be transformed like any other.
  Frames mirrored(const Frames& frames) const;
  // The vertical mirror images are made about: the heading frame's, else the sensor's +y.
  // Requires: fitted() when the frame is heading.
  Eigen::Vector3d mirror_vertical() const;
  // canonical_side is on and the topology has sides: transform may mirror a sequence.
  bool sided() const { return !partners_.empty(); }

  // For streams (stream.h), transform in two steps, so that a caller can estimate the body's
  // size over a recording rather than over one sequence: in_frame() is the frame step alone
  // (the body frame, dropping degenerate frames); in_stream() finishes what transform does, with
  // scale == body dividing every frame by `size` (the caller's running estimate, in the frame
  // step's units) instead of by the frames' own body_size. A size below the degeneracy epsilon
  // (or not finite) keeps nothing. Requires: fitted(); attention none, dynamics_order 0 and
  // canonical_side off (each looks at a whole sequence: std::invalid_argument otherwise). Ensures:
  // for frames whose own body_size is `size`, in_stream(in_frame(frames), size) is
  // transform(frames).
  EgoResult in_frame(const Frames& frames) const;
  Preprocessed in_stream(EgoResult framed, double size) const;

  // Dimension of every feature row transform produces.
  int feature_count() const;
  const PreprocessStats& stats() const { return stats_; }
  const PreprocessParams& params() const { return params_; }
  const Topology& topology() const { return topology_; }

 private:
  Preprocessed geometric(const Frames& frames) const;           // everything but standardisation
  Preprocessed geometric_in_place(const Frames& frames) const;  // the same, canonical_side aside
  // The frame and scaling steps (the body's own size with scale == body), then the joint
  // weights when they are learned: the positions attention and dynamics start from.
  Preprocessed positioned(const Frames& frames) const;
  void scale_by_size(Preprocessed& out, double size) const;  // scale == body's one factor
  void weigh_joints(Frames& positions) const;                // the joint weights (when on)
  bool mirrors(const Frames& frames) const;                  // canonical_side replaces these frames
  void standardise_rows(Frames& features) const;             // standardisation (when it is on)
  Eigen::Vector3d vertical() const;                          // the heading frame's, from stats_
  Topology topology_;
  PreprocessParams params_;
  PreprocessStats stats_;
  std::vector<int> partners_;  // mirror_partners(topology_) when canonical_side is on
  bool fitted_ = false;
};

}  // namespace hgg
