#include "hgg/activity_pyramid.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

#include "hgg/preprocess.h"

namespace hgg {

void validate(const PyramidParams& p) {
  if (p.levels < 1 || p.levels > 8)
    throw std::invalid_argument("pyramid: levels must be in [1, 8]");
  if (!(p.temperature > 0) || !std::isfinite(p.temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  if (!(p.motion_temperature > 0) || !std::isfinite(p.motion_temperature))
    throw std::invalid_argument("pyramid: motion_temperature must be positive and finite");
  if (p.motion_lag < 1 || p.motion_lag > 100)
    throw std::invalid_argument("pyramid: motion_lag must be in [1, 100]");
  if (!(p.motion_gain > 0) || !std::isfinite(p.motion_gain))
    throw std::invalid_argument("pyramid: motion_gain must be positive and finite");
  if (!(p.level_weight > 0) || !(p.level_weight <= 1))
    throw std::invalid_argument("pyramid: level_weight must be in (0, 1]");
  if (p.ensemble < 1 || p.ensemble > 64)
    throw std::invalid_argument("pyramid: ensemble must be in [1, 64]");
  if (p.trajectory_stride < 1 || p.trajectory_stride > 16)
    throw std::invalid_argument("pyramid: trajectory_stride must be in [1, 16]");
  if (!(p.trajectory_motion_weight >= 0) || !(p.trajectory_motion_weight <= 16))
    throw std::invalid_argument("pyramid: trajectory_motion_weight must be in [0, 16]");
  if (!(p.trajectory_joint_weights >= 0) || !(p.trajectory_joint_weights <= 4))
    throw std::invalid_argument("pyramid: trajectory_joint_weights must be in [0, 4]");
  if (p.trajectory_joint_weights > 0 && p.trajectory_frames)
    throw std::invalid_argument(
        "pyramid: trajectory_joint_weights needs trajectory_frames off (it weighs the tables of "
        "the maps' neurons)");
  if (p.trajectory_neighbours < 1 || p.trajectory_neighbours > 16)
    throw std::invalid_argument("pyramid: trajectory_neighbours must be in [1, 16]");
  if (!(p.trajectory_band >= 0) || !(p.trajectory_band <= 1))
    throw std::invalid_argument("pyramid: trajectory_band must be in [0, 1]");
  if (!(p.trajectory_prototypes >= 0) || !(p.trajectory_prototypes <= 1))
    throw std::invalid_argument("pyramid: trajectory_prototypes must be in [0, 1]");
  if (p.trajectory_prototypes > 0 && p.trajectory_radius)
    throw std::invalid_argument(
        "pyramid: trajectory_prototypes needs trajectory_radius off (the radii are every "
        "path's)");
  if (!(p.map_frame_spacing >= 0) || !(p.map_frame_spacing <= 8))
    throw std::invalid_argument("pyramid: map_frame_spacing must be in [0, 8]");
  if (!(p.side_mode_share >= 0) || !(p.side_mode_share < 1))
    throw std::invalid_argument("pyramid: side_mode_share must be in [0, 1)");
  if (!(p.ensemble_size_spread >= 0) || !(p.ensemble_size_spread <= 0.9))
    throw std::invalid_argument("pyramid: ensemble_size_spread must be in [0, 0.9]");
  if (!(p.trajectory_map_scale >= 0.25) || !(p.trajectory_map_scale <= 8))
    throw std::invalid_argument("pyramid: trajectory_map_scale must be in [0.25, 8]");
  if (p.trajectory_map_scale != 1 && !(p.trajectories && p.shared_trajectories && p.ensemble > 1))
    throw std::invalid_argument(
        "pyramid: trajectory_map_scale sizes the maps of an ensemble's shared trajectory layer: "
        "it needs trajectories, shared_trajectories and an ensemble of two or more");
  if (!(p.map_mode_share > 0) || !(p.map_mode_share <= 0.5))
    throw std::invalid_argument("pyramid: map_mode_share must be in (0, 0.5]");
  if (p.map_modes && p.side_modes)
    throw std::invalid_argument(
        "pyramid: map_modes needs side_modes off (both choose the read-out's targets)");
  if (p.trajectory_stride > 1 && p.trajectory_frames)
    throw std::invalid_argument(
        "pyramid: trajectory_frames aligns every frame: it needs trajectory_stride 1 (the "
        "stride thins paths)");
  if (p.shared_trajectories && p.trajectory_frames)
    throw std::invalid_argument(
        "pyramid: trajectory_frames needs shared_trajectories off (the ensemble's shared layer "
        "aligns paths)");
  if ((p.side_view || p.side_blend) && p.mirror)
    throw std::invalid_argument(
        fmt::format("pyramid: {} needs mirror off (the maps would already see both sides)",
                    p.side_view ? "side_view" : "side_blend"));
  if (p.side_view && p.side_blend)
    throw std::invalid_argument(
        "pyramid: side_view and side_blend are two uses of one view: "
        "choose one");
  if (!(p.motion_posture >= 0) || !(p.motion_posture <= 16))
    throw std::invalid_argument("pyramid: motion_posture must be in [0, 16]");
  if (!(p.crop_fraction >= 0) || !(p.crop_fraction <= 0.45))
    throw std::invalid_argument("pyramid: crop_fraction must be in [0, 0.45]");
  if (p.crop_fraction > 0 && (p.side_view || p.side_blend))
    throw std::invalid_argument(
        fmt::format("pyramid: crop_fraction needs {} off (the crops have no view)",
                    p.side_view ? "side_view" : "side_blend"));
  if (p.ensemble_lag_spread < 0 || p.ensemble_lag_spread > 8)
    throw std::invalid_argument("pyramid: ensemble_lag_spread must be in [0, 8]");
  if (p.ensemble_lag_spread > 0 && !(p.ensemble > 1 && p.motion))
    throw std::invalid_argument(
        "pyramid: ensemble_lag_spread spreads the motion lags of an ensemble's members: it "
        "needs an ensemble of two or more and the motion map");
  if (p.ensemble_lag_spread >= p.motion_lag && p.ensemble_lag_spread > 0)
    throw std::invalid_argument(fmt::format(
        "pyramid: ensemble_lag_spread ({}) must be below motion_lag ({}): every member's lag "
        "is at least 1",
        p.ensemble_lag_spread, p.motion_lag));
  if (!(p.segment_motion >= 0) || !(p.segment_motion <= 1))
    throw std::invalid_argument("pyramid: segment_motion must be in [0, 1]");
  if (p.segment_motion > 0 && (p.side_view || p.side_blend))
    throw std::invalid_argument(
        fmt::format("pyramid: segment_motion needs {} off (the view's frames have places of "
                    "their own)",
                    p.side_view ? "side_view" : "side_blend"));
  if (p.trajectory_mirror && p.mirror)
    throw std::invalid_argument(
        "pyramid: trajectory_mirror needs mirror off (with mirror the paths already include "
        "every mirror image's)");
  if (!(p.mirror_share >= 0) || !(p.mirror_share <= 0.5))
    throw std::invalid_argument(
        "pyramid: mirror_share must be in [0, 0.5] (0: the mirror images always used)");
  if (p.hand_map < 0 || p.hand_map > 10000)
    throw std::invalid_argument("pyramid: hand_map must be in [0, 10000] (0: no hand map)");
  if (p.hand_map > 0 && p.hand_map_share == 0 && (p.side_view || p.side_blend))
    throw std::invalid_argument(
        fmt::format("pyramid: hand_map needs {} off (the view has no hand map)",
                    p.side_view ? "side_view" : "side_blend"));
  if (!(p.hand_temperature > 0) || !std::isfinite(p.hand_temperature))
    throw std::invalid_argument("pyramid: hand_temperature must be positive and finite");
  if (!(p.hand_weight > 0) || !(p.hand_weight <= 16))
    throw std::invalid_argument("pyramid: hand_weight must be in (0, 16]");
  if (p.choose_hand_map && p.hand_map == 0)
    throw std::invalid_argument(
        "pyramid: choose_hand_map chooses whether to keep the hand map: it needs hand_map > 0");
  if (!(p.hand_map_share >= 0) || !(p.hand_map_share <= 0.5))
    throw std::invalid_argument("pyramid: hand_map_share must be in [0, 0.5] (0: always built)");
  if (p.hand_pairs && p.hand_map == 0)
    throw std::invalid_argument(
        "pyramid: hand_pairs splits the hand map's activity by arm: it needs hand_map > 0");
  if (p.hand_other && p.hand_map == 0)
    throw std::invalid_argument(
        "pyramid: hand_other adds the other hand to the hand map's input: it needs hand_map > 0");
}

ArmJoints arm_joints(const Topology& topology) {
  ArmJoints arms;
  const std::vector<int> partners = mirror_partners(topology);
  const auto& left = topology.parts[static_cast<int>(BodyPart::left_arm)];
  arms.right = topology.parts[static_cast<int>(BodyPart::right_arm)];
  if (arms.right.empty())
    throw std::invalid_argument(
        fmt::format("pyramid.hand_map: topology '{}' has no right arm", topology.name));
  for (const int j : arms.right) {
    const int partner = partners[static_cast<std::size_t>(j)];
    if (partner == j || std::find(left.begin(), left.end(), partner) == left.end())
      throw std::invalid_argument(fmt::format(
          "pyramid.hand_map: the right arm's joint '{}' of topology '{}' has no partner by "
          "name in the left arm",
          topology.joint_names[static_cast<std::size_t>(j)], topology.name));
    arms.left.push_back(partner);
  }
  // Bones from the stomach to joint j.
  const BoneTree tree = bone_tree(topology);
  const auto depth_of = [&](int j) {
    int depth = 0;
    for (int k = j; tree.parent[static_cast<std::size_t>(k)] >= 0;
         k = tree.parent[static_cast<std::size_t>(k)])
      ++depth;
    return depth;
  };
  // The head: the torso joint farthest from the stomach along the bones.
  int best_depth = 0;
  for (const int j : topology.parts[static_cast<int>(BodyPart::torso)]) {
    const int depth = depth_of(j);
    if (depth > best_depth || (depth == best_depth && depth > 0 && j < arms.head))
      best_depth = depth, arms.head = j;
  }
  if (arms.head < 0)
    throw std::invalid_argument(fmt::format(
        "pyramid.hand_map: topology '{}' has no torso joint but the stomach", topology.name));
  // The hands: the right arm's joint farthest from the torso along the bones, and its partner.
  int hand_depth = -1;
  for (std::size_t i = 0; i < arms.right.size(); ++i) {
    const int depth = depth_of(arms.right[i]);
    if (depth > hand_depth)
      hand_depth = depth, arms.right_hand = arms.right[i], arms.left_hand = arms.left[i];
  }
  return arms;
}

ArmJoints arm_joints(const Topology& topology, const PyramidParams& params) {
  ArmJoints arms = arm_joints(topology);
  arms.other_hand = params.hand_other;
  return arms;
}

std::vector<float> hand_inputs(const float* x, std::size_t frames, int dim, const ArmJoints& arms) {
  if (frames == 0) throw std::invalid_argument("hand_inputs: an empty sequence");
  const auto d = static_cast<std::size_t>(dim);
  const auto a = static_cast<std::size_t>(arms.dim());
  for (const int j : {arms.head, *std::max_element(arms.right.begin(), arms.right.end()),
                      *std::max_element(arms.left.begin(), arms.left.end())})
    if (j < 0 || 3 * static_cast<std::size_t>(j) + 3 > d)
      throw std::invalid_argument("hand_inputs: a joint beyond the frames' features");
  std::vector<float> out(2 * frames * a);
  for (std::size_t t = 0; t < frames; ++t) {
    const float* f = x + t * d;
    const float* head = f + 3 * static_cast<std::size_t>(arms.head);
    float* right = &out[2 * t * a];
    float* left = right + a;
    for (std::size_t i = 0; i < arms.right.size(); ++i)
      for (std::size_t c = 0; c < 3; ++c) {
        right[3 * i + c] = f[3 * static_cast<std::size_t>(arms.right[i]) + c] - head[c];
        const float l = f[3 * static_cast<std::size_t>(arms.left[i]) + c] - head[c];
        left[3 * i + c] = c == 0 ? -l : l;  // the mirror: the lateral coordinate negated
      }
    if (arms.other_hand) {  // pyramid.hand_other: the other hand relative to this one
      const float* rh = f + 3 * static_cast<std::size_t>(arms.right_hand);
      const float* lh = f + 3 * static_cast<std::size_t>(arms.left_hand);
      const std::size_t at = 3 * arms.right.size();
      for (std::size_t c = 0; c < 3; ++c) {
        right[at + c] = lh[c] - rh[c];
        const float l = rh[c] - lh[c];
        left[at + c] = c == 0 ? -l : l;
      }
    }
  }
  return out;
}

std::vector<double> hand_activities(const NeuronGrid& map, const float* arms_input,
                                    std::size_t frames, double temperature,
                                    const ArmJoints* pairs) {
  const auto n = static_cast<std::size_t>(map.size());
  const auto both = frame_activities(map, arms_input, 2 * frames, temperature);
  if (pairs == nullptr) {
    std::vector<double> out(frames * n);
    for (std::size_t t = 0; t < frames; ++t)
      for (std::size_t k = 0; k < n; ++k)
        out[t * n + k] = (both[2 * t * n + k] + both[(2 * t + 1) * n + k]) / 2;
    return out;
  }
  // Which arm is higher: the sum of its joints' heights relative to the head (the mirror leaves
  // y alone, so a mirror image finds the same arm, the other side's); pyramid.hand_other's
  // values after the joints are not heights and are left out.
  const auto a = static_cast<std::size_t>(map.dim());
  const std::size_t joint_values = 3 * pairs->right.size();
  const auto height = [&](std::size_t row) {
    double h = 0;
    for (std::size_t i = 1; i < joint_values; i += 3) h += arms_input[row * a + i];
    return h;
  };
  std::vector<double> out(frames * 2 * n);
  for (std::size_t t = 0; t < frames; ++t) {
    const std::size_t right = 2 * t, left = 2 * t + 1;
    const bool left_higher = height(left) > height(right);
    const double* higher = &both[(left_higher ? left : right) * n];
    const double* other = &both[(left_higher ? right : left) * n];
    std::copy(higher, higher + n, out.begin() + static_cast<long>(2 * t * n));
    std::copy(other, other + n, out.begin() + static_cast<long>((2 * t + 1) * n));
  }
  return out;
}

std::size_t hand_activity_width(const PyramidParams& params, const NeuronGrid& map) {
  return static_cast<std::size_t>(map.size()) * (params.hand_pairs ? 2 : 1);
}

double ensemble_size_offset(int member, int members) {
  if (members < 2 || member < 0 || member >= members)
    throw std::invalid_argument("ensemble_size_offset: no such member");
  const int middle = (members - 1) / 2;  // the first member's place in ascending order
  const int place = member == 0 ? middle : member <= middle ? member - 1 : member;
  return -1.0 + 2.0 * place / (members - 1);
}

int pyramid_level(int s) {
  int level = 0;
  while (s >= (2 << level) - 1) ++level;
  return level;
}

int pyramid_segments(const PyramidParams& p) { return (1 << p.levels) - 1; }

int pyramid_values_per_neuron(const PyramidParams& p) {
  return (1 + (p.pool_max ? 1 : 0) + (p.pool_time ? 1 : 0)) * (p.side_view ? 2 : 1);
}

std::pair<std::size_t, std::size_t> pyramid_segment(std::size_t frames, int s,
                                                    const PyramidParams& p) {
  if (frames == 0 || s < 0 || s >= pyramid_segments(p))
    throw std::invalid_argument("pyramid: no such segment, or an empty sequence");
  const int level = pyramid_level(s);
  const auto parts = std::size_t{1} << level;
  const auto i = static_cast<std::size_t>(s - ((1 << level) - 1));
  const std::size_t begin = i * frames / parts, end = (i + 1) * frames / parts;
  if (end > begin) return {begin, end};
  const std::size_t at = std::min(frames - 1, (2 * i + 1) * frames / (2 * parts));
  return {at, at + 1};
}

std::pair<std::size_t, std::size_t> pyramid_segment(std::size_t frames, int s,
                                                    const PyramidParams& p, const double* place) {
  if (place == nullptr) return pyramid_segment(frames, s, p);
  if (frames == 0 || s < 0 || s >= pyramid_segments(p))
    throw std::invalid_argument("pyramid: no such segment, or an empty sequence");
  const int level = pyramid_level(s);
  const auto parts = std::size_t{1} << level;
  const auto i = static_cast<std::size_t>(s - ((1 << level) - 1));
  const double lo = static_cast<double>(i) / static_cast<double>(parts);
  const double hi = static_cast<double>(i + 1) / static_cast<double>(parts);
  const double* end_of = place + frames;
  const auto begin = i == 0 ? std::size_t{0}
                            : static_cast<std::size_t>(std::lower_bound(place, end_of, lo) - place);
  const auto end = i + 1 == parts
                       ? frames
                       : static_cast<std::size_t>(std::lower_bound(place, end_of, hi) - place);
  if (end > begin) return {begin, end};
  const double middle = (lo + hi) / 2;
  std::size_t at = 0;
  for (std::size_t t = 1; t < frames; ++t)
    if (std::abs(place[t] - middle) < std::abs(place[at] - middle)) at = t;
  return {at, at + 1};
}

std::vector<double> segment_places(const float* x, std::size_t frames, int dim, double m) {
  if (frames == 0 || dim < 1 || !(m >= 0) || !(m <= 1))
    throw std::invalid_argument("segment_places: an empty sequence, or m outside [0, 1]");
  const auto d = static_cast<std::size_t>(dim);
  // share[t]: frame t's part of the motion, half of each step it is an end of.
  std::vector<double> share(frames, 0.0);
  double total = 0;
  for (std::size_t t = 1; t < frames; ++t) {
    double sq = 0;
    for (std::size_t k = 0; k < d; ++k) {
      const double diff = static_cast<double>(x[t * d + k]) - x[(t - 1) * d + k];
      sq += diff * diff;
    }
    const double step = std::sqrt(sq);
    share[t - 1] += step / 2;
    share[t] += step / 2;
    total += step;
  }
  const bool moves = total > 0 && std::isfinite(total);
  std::vector<double> place(frames);
  double before = 0;
  const auto count = static_cast<double>(frames);
  for (std::size_t t = 0; t < frames; ++t) {
    const double time = (static_cast<double>(t) + 0.5) / count;
    const double motion = moves ? (before + share[t] / 2) / total : time;
    place[t] = std::clamp((1 - m) * time + m * motion, 0.0, 1.0);
    before += share[t];
  }
  // Rounding must not make the places step back.
  for (std::size_t t = 1; t < frames; ++t) place[t] = std::max(place[t], place[t - 1]);
  return place;
}

namespace {

// The soft activity of one frame from its squared distances d2[0 .. n).
void activity_from_distances(const float* d2, int n, double temperature, double* out) {
  float dmin = std::numeric_limits<float>::infinity();
  for (int k = 0; k < n; ++k) dmin = std::min(dmin, d2[k]);
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    out[k] = std::exp(-(static_cast<double>(d2[k]) - dmin) / temperature);
    sum += out[k];
  }
  if (!(sum > 0) || !std::isfinite(sum)) {  // a non-finite input: no neuron is nearer than another
    for (int k = 0; k < n; ++k) out[k] = 1.0 / n;
    return;
  }
  for (int k = 0; k < n; ++k) out[k] /= sum;
}

}  // namespace

void soft_activity(const NeuronGrid& map, const float* x, double temperature, double* out) {
  thread_local std::vector<float> d2;
  d2.resize(static_cast<std::size_t>(map.padded_size()));
  map.distances_sq(x, d2.data());
  activity_from_distances(d2.data(), map.size(), temperature, out);
}

std::vector<double> frame_activities(const NeuronGrid& map, const float* x, std::size_t frames,
                                     double temperature) {
  if (!(temperature > 0) || !std::isfinite(temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  const auto n = static_cast<std::size_t>(map.size());
  const auto dim = static_cast<std::size_t>(map.dim());
  std::vector<double> activity(frames * n);
  if (frames == 0) return activity;
  // Every frame's distances in one pass of the many-input kernel (each weight loaded once for
  // eight frames; the same values as soft_activity's one frame at a time, bit for bit), on the
  // calling thread: a sequence's prediction is one core's work.
  const auto padded = static_cast<std::size_t>(map.padded_size());
  thread_local std::vector<float> d2;
  thread_local std::vector<const float*> rows;
  d2.resize(frames * padded);
  rows.resize(frames);
  for (std::size_t t = 0; t < frames; ++t) rows[t] = x + t * dim;
  map.distances_sq_many(rows.data(), static_cast<int>(frames), d2.data(), 1);
  for (std::size_t t = 0; t < frames; ++t)
    activity_from_distances(&d2[t * padded], map.size(), temperature, &activity[t * n]);
  return activity;
}

void pool_activities(const double* activity, std::size_t frames, std::size_t n,
                     const PyramidParams& p, double* out, const double* place) {
  if (frames == 0) throw std::invalid_argument("pyramid: an empty sequence");
  if (p.side_view || p.side_blend)
    throw std::invalid_argument(
        "pyramid: pool_activities pools one view (side_view and side_blend are off)");
  const int segments = pyramid_segments(p);
  const auto width = static_cast<std::size_t>(pyramid_values_per_neuron(p)) * n;
  std::fill(out, out + static_cast<std::size_t>(segments) * width, 0.0);
  for (int s = 0; s < segments; ++s) {
    const auto [b, e] = pyramid_segment(frames, s, p, place);
    double* o = &out[static_cast<std::size_t>(s) * width];
    for (std::size_t t = b; t < e; ++t)
      for (std::size_t k = 0; k < n; ++k) o[k] += activity[t * n + k];
    const double inv = 1.0 / static_cast<double>(e - b);
    for (std::size_t k = 0; k < n; ++k) o[k] *= inv;
    if (p.pool_max) {
      double* mx = o + n;  // activities are positive: 0 is below every one
      for (std::size_t t = b; t < e; ++t)
        for (std::size_t k = 0; k < n; ++k) mx[k] = std::max(mx[k], activity[t * n + k]);
    }
    if (p.pool_time) {
      double* moment = o + (p.pool_max ? 2 : 1) * n;
      for (std::size_t t = b; t < e; ++t) {
        const double when = (static_cast<double>(t - b) + 0.5) / static_cast<double>(e - b) - 0.5;
        for (std::size_t k = 0; k < n; ++k) moment[k] += activity[t * n + k] * when;
      }
      for (std::size_t k = 0; k < n; ++k) moment[k] *= inv;
    }
  }
}

std::size_t pyramid_size(const PyramidParams& p, std::size_t neurons) {
  return static_cast<std::size_t>(pyramid_segments(p)) *
         static_cast<std::size_t>(pyramid_values_per_neuron(p)) * neurons;
}

std::vector<double> activity_pyramid(const NeuronGrid& map, const float* x, std::size_t frames,
                                     const PyramidParams& p, double temperature, const float* view,
                                     std::size_t view_frames, const double* place) {
  validate(p);
  if (temperature < 0 || !std::isfinite(temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  if (frames == 0) throw std::invalid_argument("pyramid: an empty sequence");
  if (view != nullptr && view_frames == 0)
    throw std::invalid_argument("pyramid: an empty side view");
  const double tau = temperature > 0 ? temperature : p.temperature;
  const auto n = static_cast<std::size_t>(map.size());
  PyramidParams one = p;  // the values of one view
  one.side_view = one.side_blend = false;
  const auto activity = frame_activities(map, x, frames, tau);
  std::vector<double> out(pyramid_size(one, n));
  pool_activities(activity.data(), frames, n, one, out.data(), place);
  if (!p.side_view && !p.side_blend) return out;
  std::vector<double> pooled_view;
  if (view != nullptr) {
    const auto view_activity = frame_activities(map, view, view_frames, tau);
    pooled_view.resize(out.size());
    pool_activities(view_activity.data(), view_frames, n, one, pooled_view.data());
  }
  if (p.side_blend) {  // a sequence without a view keeps its values, as (o + o) / 2 would
    if (view != nullptr)
      for (std::size_t k = 0; k < out.size(); ++k) out[k] = (out[k] + pooled_view[k]) / 2;
    return out;
  }
  // Segment by segment: the sequence's values, then the view's (without one, its own again).
  const std::vector<double>& seen = view ? pooled_view : out;
  const auto width = static_cast<std::size_t>(pyramid_values_per_neuron(one)) * n;
  std::vector<double> both;
  both.reserve(2 * out.size());
  for (std::size_t at = 0; at < out.size(); at += width) {
    both.insert(both.end(), out.begin() + static_cast<long>(at),
                out.begin() + static_cast<long>(at + width));
    both.insert(both.end(), seen.begin() + static_cast<long>(at),
                seen.begin() + static_cast<long>(at + width));
  }
  return both;
}

std::vector<float> motion_frames(const float* x, std::size_t frames, int dim, int lag,
                                 double gain) {
  if (frames == 0 || dim < 1 || lag < 1)
    throw std::invalid_argument("motion: an empty sequence, or a bad dimension or lag");
  const auto d = static_cast<std::size_t>(dim), l = static_cast<std::size_t>(lag);
  std::vector<float> out(frames * d);
  for (std::size_t t = 0; t < frames; ++t) {
    const float* next = x + std::min(t + l, frames - 1) * d;
    const float* prev = x + (t >= l ? t - l : 0) * d;
    for (std::size_t k = 0; k < d; ++k)
      out[t * d + k] = static_cast<float>((static_cast<double>(next[k]) - prev[k]) * gain);
  }
  return out;
}

int motion_input_dim(const PyramidParams& p, int dim) {
  return p.motion_posture > 0 ? 2 * dim : dim;
}

std::vector<float> motion_inputs(const float* x, std::size_t frames, int dim,
                                 const PyramidParams& p) {
  auto motion = motion_frames(x, frames, dim, p.motion_lag, p.motion_gain);
  if (!(p.motion_posture > 0)) return motion;
  const auto d = static_cast<std::size_t>(dim);
  std::vector<float> out(2 * frames * d);
  for (std::size_t t = 0; t < frames; ++t) {
    std::copy(motion.begin() + static_cast<long>(t * d),
              motion.begin() + static_cast<long>((t + 1) * d),
              out.begin() + static_cast<long>(2 * t * d));
    for (std::size_t k = 0; k < d; ++k)
      out[(2 * t + 1) * d + k] = static_cast<float>(x[t * d + k] * p.motion_posture);
  }
  return out;
}

std::vector<int> activity_modes(const FeatureRows& x, const std::vector<int>& labels,
                                double share) {
  const std::size_t rows = x.rows();
  if (labels.size() != rows) throw std::invalid_argument("activity modes: one label per row");
  if (!(share > 0) || !(share <= 0.5))
    throw std::invalid_argument("activity modes: share must be in (0, 0.5]");
  const auto features = static_cast<std::size_t>(std::max(x.features, 0));
  for (const double v : x.values)
    if (!std::isfinite(v)) throw std::invalid_argument("activity modes: a value is not finite");
  // Standardised columns, those with spread only: z[r * kept + j].
  std::vector<std::size_t> columns;
  std::vector<double> mean, scale;
  for (std::size_t j = 0; j < features; ++j) {
    double m = 0, ss = 0;
    for (std::size_t r = 0; r < rows; ++r) m += x.row(r)[j];
    m /= static_cast<double>(std::max<std::size_t>(rows, 1));
    for (std::size_t r = 0; r < rows; ++r) ss += (x.row(r)[j] - m) * (x.row(r)[j] - m);
    const double sd = std::sqrt(ss / static_cast<double>(std::max<std::size_t>(rows, 1)));
    if (!(sd > 1e-12 * (1 + std::abs(m)))) continue;
    columns.push_back(j);
    mean.push_back(m);
    scale.push_back(1 / sd);
  }
  const std::size_t kept = columns.size();
  std::vector<double> z(rows * kept);
  for (std::size_t r = 0; r < rows; ++r)
    for (std::size_t k = 0; k < kept; ++k)
      z[r * kept + k] = (x.row(r)[columns[k]] - mean[k]) * scale[k];
  const auto distance = [&](std::size_t r, const double* c) {
    double d = 0;
    for (std::size_t k = 0; k < kept; ++k) d += (z[r * kept + k] - c[k]) * (z[r * kept + k] - c[k]);
    return d;
  };
  // The row of `members` farthest from c (ties: the earlier row).
  const auto farthest = [&](const std::vector<std::size_t>& members, const double* c) {
    std::size_t best = members.front();
    double far = -1;
    for (const std::size_t r : members)
      if (const double d = distance(r, c); d > far) far = d, best = r;
    return best;
  };
  std::map<int, std::vector<std::size_t>> by_class;
  for (std::size_t r = 0; r < rows; ++r) by_class[labels[r]].push_back(r);
  std::vector<int> modes(rows, 0);
  for (const auto& [label, members] : by_class) {
    const std::size_t n = members.size();
    const auto least = std::max<std::size_t>(2, static_cast<std::size_t>(std::ceil(share * n)));
    if (n < 2 * least || kept == 0) continue;
    std::vector<double> centre(2 * kept, 0.0);
    for (const std::size_t r : members)
      for (std::size_t k = 0; k < kept; ++k) centre[k] += z[r * kept + k] / static_cast<double>(n);
    const std::size_t a = farthest(members, centre.data());
    const std::size_t b = farthest(members, z.data() + a * kept);
    std::copy_n(z.data() + a * kept, kept, centre.data());
    std::copy_n(z.data() + b * kept, kept, centre.data() + kept);
    std::vector<int> group(n, -1);
    for (int round = 0; round < 100; ++round) {
      bool changed = false;
      std::size_t second = 0;
      for (std::size_t i = 0; i < n; ++i) {
        const int g =
            distance(members[i], centre.data() + kept) < distance(members[i], centre.data()) ? 1
                                                                                             : 0;
        changed = changed || g != group[i];
        group[i] = g;
        second += static_cast<std::size_t>(g);
      }
      if (!changed || second == 0 || second == n) break;
      std::fill(centre.begin(), centre.end(), 0.0);
      for (std::size_t i = 0; i < n; ++i) {
        const double share_of = 1.0 / static_cast<double>(group[i] == 1 ? second : n - second);
        double* c = centre.data() + static_cast<std::size_t>(group[i]) * kept;
        for (std::size_t k = 0; k < kept; ++k) c[k] += z[members[i] * kept + k] * share_of;
      }
    }
    std::size_t second = 0;
    for (const int g : group) second += static_cast<std::size_t>(g);
    if (std::min(second, n - second) < least) continue;
    for (std::size_t i = 0; i < n; ++i) modes[members[i]] = group[i];
  }
  return modes;
}

double mean_quantisation_error(const NeuronGrid& map, const float* x, std::size_t rows) {
  if (rows == 0) throw std::invalid_argument("quantisation error: no rows");
  std::vector<Winner> w(rows);
  map.winners(x, rows, w.data());
  double sum = 0;
  for (const Winner& a : w) sum += a.distance_sq;
  return sum / static_cast<double>(rows);
}

}  // namespace hgg
