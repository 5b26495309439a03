#include "hgg/preprocess.h"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "enum_names.h"

namespace hgg {

using Vec3 = Eigen::Vector3d;

namespace {

Vec3 joint(const Frames& f, Eigen::Index row, int j) {
  return Vec3(f(row, 3 * j), f(row, 3 * j + 1), f(row, 3 * j + 2));
}
void set_joint(Frames& f, Eigen::Index row, int j, const Vec3& v) {
  f(row, 3 * j) = v.x();
  f(row, 3 * j + 1) = v.y();
  f(row, 3 * j + 2) = v.z();
}
void require_skeleton(const Frames& frames, const Topology& t, const char* what) {
  if (frames.cols() != t.feature_count())
    throw std::invalid_argument(
        fmt::format("{}: frames have {} columns, the topology '{}' needs {}", what, frames.cols(),
                    t.name, t.feature_count()));
}

// The ego axes of one frame; false if degenerate.
struct EgoAxes {
  Vec3 origin, x, y, z;
  double up_offset, hip_width;
};
bool ego_axes(const Frames& f, Eigen::Index r, const Topology& t, double eps, EgoAxes& a) {
  const Vec3 j1 = joint(f, r, t.stomach);
  const Vec3 j2 = joint(f, r, t.left_hip);
  const Vec3 j3 = joint(f, r, t.right_hip);
  const Vec3 hip = j3 - j2;
  a.hip_width = hip.norm();
  a.up_offset = 0;
  if (!(a.hip_width >= eps)) return false;
  const Vec3 n = hip / a.hip_width;  // eq 1: direction of the hip line
  Vec3 rise;
  if (t.ego_up < 0 || t.ego_up == t.stomach) {
    const Vec3 jn = j2 + (j1 - j2).dot(n) * n;  // eqs 1-3: J1 projected onto the hip line
    rise = j1 - jn;                             // eq 2: z_E along J1 - Jn
  } else {
    // Deviation (docs/PREPROCESSING.md): z_E along the part of J1 -> J_up orthogonal to the
    // hip line, for skeletons whose stomach lies (almost) on the hip line.
    const Vec3 to_up = joint(f, r, t.ego_up) - j1;
    rise = to_up - to_up.dot(n) * n;
  }
  a.up_offset = rise.norm();
  if (!(a.up_offset >= eps)) return false;
  a.origin = j1;
  a.y = n;  // eq 2 writes (J3 - Jn)/|J3 - Jn|: the same unit vector whenever Jn is not past J3
  a.z = rise / a.up_offset;
  a.x = a.y.cross(a.z);  // unit: y and z are orthonormal by construction
  return true;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

}  // namespace

EgoResult to_ego_frame(const Frames& frames, const Topology& t, const EgoParams& params) {
  require_skeleton(frames, t, "ego frame");
  EgoResult out;
  out.frames.resize(frames.rows(), frames.cols());
  Eigen::Index w = 0;
  EgoAxes a;
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    if (!ego_axes(frames, r, t, params.epsilon, a)) {
      ++out.dropped;
      continue;
    }
    for (int j = 0; j < t.joint_count(); ++j) {
      const Vec3 d = joint(frames, r, j) - a.origin;  // eq 5 with R = [x y z]: p' = R^T (p - J1)
      set_joint(out.frames, w, j, Vec3(d.dot(a.x), d.dot(a.y), d.dot(a.z)));
    }
    out.kept_rows.push_back(static_cast<int>(r));
    ++w;
  }
  out.frames.conservativeResize(w, Eigen::NoChange);
  return out;
}

EgoDiagnostics ego_diagnostics(const std::vector<const Frames*>& sequences, const Topology& t,
                               const EgoParams& params) {
  EgoDiagnostics d;
  std::vector<double> offsets, widths, jitter, tilt;
  for (const Frames* f : sequences) {
    require_skeleton(*f, t, "ego diagnostics");
    bool have_previous = false;
    Vec3 previous_z = Vec3::Zero();
    for (Eigen::Index r = 0; r < f->rows(); ++r) {
      EgoAxes a;
      ++d.frames;
      const bool ok = ego_axes(*f, r, t, params.epsilon, a);
      widths.push_back(a.hip_width);
      offsets.push_back(a.up_offset);
      if (!ok) {
        ++d.degenerate;
        have_previous = false;
        continue;
      }
      if (have_previous)
        jitter.push_back(std::acos(std::clamp(a.z.dot(previous_z), -1.0, 1.0)) * 180.0 / M_PI);
      tilt.push_back(std::acos(std::clamp(a.z.y(), -1.0, 1.0)) * 180.0 / M_PI);
      previous_z = a.z;
      have_previous = true;
    }
  }
  d.median_up_offset = percentile(offsets, 0.5);
  d.p5_up_offset = percentile(offsets, 0.05);
  d.min_up_offset = offsets.empty() ? 0 : *std::min_element(offsets.begin(), offsets.end());
  d.median_hip_width = percentile(widths, 0.5);
  d.median_axis_jitter_deg = percentile(jitter, 0.5);
  d.p95_axis_jitter_deg = percentile(jitter, 0.95);
  d.median_tilt_deg = percentile(tilt, 0.5);
  d.p95_tilt_deg = percentile(tilt, 0.95);
  return d;
}

namespace {

Vec3 hip_midpoint(const Frames& f, Eigen::Index r, const Topology& t) {
  return 0.5 * (joint(f, r, t.left_hip) + joint(f, r, t.right_hip));
}

int require_upper_reference(const Topology& t) {
  const int up = upper_reference(t);
  if (up < 0)
    throw std::invalid_argument(fmt::format(
        "heading frame: topology '{}' has no upper torso joint; give it a 'neck'", t.name));
  return up;
}

// The unit vertical, or an error naming what is wrong with it.
Vec3 unit_vertical(const Vec3& v) {
  const double n = v.norm();
  if (!std::isfinite(n) || !(n > 0))
    throw std::invalid_argument("heading frame: the vertical must be finite and non-zero");
  return v / n;
}

// The heading axis of one frame (the hip vector's horizontal part, normalised); false if the
// hip vector is within eps of the vertical.
bool heading_axis(const Frames& f, Eigen::Index r, const Topology& t, const Vec3& up, double eps,
                  Vec3& x, double& horizontal) {
  const Vec3 hip = joint(f, r, t.right_hip) - joint(f, r, t.left_hip);
  const Vec3 flat = hip - hip.dot(up) * up;
  horizontal = flat.norm();
  if (!(horizontal >= eps)) return false;
  x = flat / horizontal;
  return true;
}

}  // namespace

EgoResult to_heading_frame(const Frames& frames, const Topology& t, const Vec3& vertical,
                           double epsilon) {
  require_skeleton(frames, t, "heading frame");
  const Vec3 up = unit_vertical(vertical);
  EgoResult out;
  out.frames.resize(frames.rows(), frames.cols());
  Eigen::Index w = 0;
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    Vec3 x;
    double horizontal = 0;
    if (!heading_axis(frames, r, t, up, epsilon, x, horizontal)) {
      ++out.dropped;
      continue;
    }
    const Vec3 z = x.cross(up);  // unit: x is orthogonal to up by construction
    const Vec3 origin = hip_midpoint(frames, r, t);
    for (int j = 0; j < t.joint_count(); ++j) {
      const Vec3 d = joint(frames, r, j) - origin;
      set_joint(out.frames, w, j, Vec3(d.dot(x), d.dot(up), d.dot(z)));
    }
    out.kept_rows.push_back(static_cast<int>(r));
    ++w;
  }
  out.frames.conservativeResize(w, Eigen::NoChange);
  return out;
}

Vec3 estimate_vertical(const std::vector<const Frames*>& sequences, const Topology& t) {
  const int top = require_upper_reference(t);
  Vec3 sum = Vec3::Zero();
  std::size_t used = 0;
  for (const Frames* f : sequences) {
    require_skeleton(*f, t, "vertical estimate");
    for (Eigen::Index r = 0; r < f->rows(); ++r) {
      const Vec3 rise = joint(*f, r, top) - hip_midpoint(*f, r, t);
      const double n = rise.norm();
      if (n > 0 && std::isfinite(n)) sum += rise / n, ++used;
    }
  }
  if (used == 0 || !(sum.norm() > 0))
    throw std::invalid_argument("vertical estimate: no frame with a torso to measure");
  return sum / sum.norm();
}

Vec3 snap_vertical(const Vec3& estimate, double snap_deg) {
  if (!(snap_deg > 0)) return estimate;
  Eigen::Index axis = 0;
  estimate.cwiseAbs().maxCoeff(&axis);
  Vec3 nearest = Vec3::Zero();
  nearest[axis] = estimate[axis] < 0 ? -1.0 : 1.0;
  const double angle = std::acos(std::clamp(estimate.dot(nearest), -1.0, 1.0)) * 180.0 / M_PI;
  return angle <= snap_deg ? nearest : estimate;
}

double body_size(const Frames& frames, const Topology& t) {
  const int top = require_upper_reference(t);
  require_skeleton(frames, t, "body size");
  double sum = 0;
  for (Eigen::Index r = 0; r < frames.rows(); ++r)
    sum += (joint(frames, r, top) - hip_midpoint(frames, r, t)).norm();
  return frames.rows() > 0 ? sum / static_cast<double>(frames.rows()) : 0.0;
}

HeadingDiagnostics heading_diagnostics(const std::vector<const Frames*>& sequences,
                                       const Topology& t, double epsilon, double snap_deg) {
  HeadingDiagnostics d;
  d.estimated = !t.has_vertical();
  if (d.estimated) {
    d.estimate = estimate_vertical(sequences, t);
    d.vertical = snap_vertical(d.estimate, snap_deg);
    d.snapped = d.vertical != d.estimate;
  } else {
    d.vertical = unit_vertical(Vec3(t.vertical[0], t.vertical[1], t.vertical[2]));
  }
  const Vec3& seen = d.estimated ? d.estimate : d.vertical;
  d.vertical_tilt_deg = std::acos(std::clamp(seen.y(), -1.0, 1.0)) * 180.0 / M_PI;
  const int top = require_upper_reference(t);
  std::vector<double> tilt, horizontal, sizes;
  for (const Frames* f : sequences) {
    require_skeleton(*f, t, "heading diagnostics");
    for (Eigen::Index r = 0; r < f->rows(); ++r) {
      ++d.frames;
      Vec3 x;
      double h = 0;
      if (!heading_axis(*f, r, t, d.vertical, epsilon, x, h)) ++d.degenerate;
      horizontal.push_back(h);
      const Vec3 rise = joint(*f, r, top) - hip_midpoint(*f, r, t);
      if (rise.norm() > 0)
        tilt.push_back(std::acos(std::clamp(rise.normalized().dot(d.vertical), -1.0, 1.0)) * 180.0 /
                       M_PI);
    }
    if (f->rows() > 0) sizes.push_back(body_size(*f, t));
  }
  d.median_trunk_tilt_deg = percentile(tilt, 0.5);
  d.p95_trunk_tilt_deg = percentile(tilt, 0.95);
  d.median_hip_horizontal = percentile(horizontal, 0.5);
  d.median_body_size = percentile(sizes, 0.5);
  return d;
}

namespace {

// Sums of every bone's length over frames, one sequence at a time, so that a caller need not
// hold every transformed sequence at once. The sums run in the order the frames are added.
class BoneLengthSums {
 public:
  explicit BoneLengthSums(const Topology& t) : t_(t), tree_(bone_tree(t)), sum_(t.joint_count()) {}
  void add(const Frames& f) {
    require_skeleton(f, t_, "bone lengths");
    for (Eigen::Index r = 0; r < f.rows(); ++r) {
      for (int j = 0; j < t_.joint_count(); ++j)
        if (tree_.parent[j] >= 0) sum_[j] += (joint(f, r, j) - joint(f, r, tree_.parent[j])).norm();
      ++count_;
    }
  }
  std::vector<double> means() const {
    if (count_ == 0) throw std::invalid_argument("bone lengths: no frames to learn from");
    std::vector<double> out = sum_;
    for (double& s : out) s /= static_cast<double>(count_);
    return out;
  }

 private:
  const Topology& t_;
  BoneTree tree_;
  std::vector<double> sum_;
  std::size_t count_ = 0;
};

}  // namespace

std::vector<double> mean_bone_lengths(const std::vector<const Frames*>& sequences,
                                      const Topology& t) {
  BoneLengthSums sums(t);
  for (const Frames* f : sequences) sums.add(*f);
  return sums.means();
}

Frames scale_links(const Frames& frames, const Topology& t, const std::vector<double>& lengths) {
  require_skeleton(frames, t, "link scaling");
  if (static_cast<int>(lengths.size()) != t.joint_count())
    throw std::invalid_argument(fmt::format("link scaling: {} bone lengths for {} joints",
                                            lengths.size(), t.joint_count()));
  const BoneTree tree = bone_tree(t);
  Frames out(frames.rows(), frames.cols());
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    for (int j : tree.order) {
      const int p = tree.parent[j];
      if (p < 0) {
        set_joint(out, r, j, joint(frames, r, j));
        continue;
      }
      const Vec3 bone = joint(frames, r, j) - joint(frames, r, p);
      const double len = bone.norm();
      // eq 6: J_n = J_parent' + L * N, with N the original bone direction.
      const Vec3 placed =
          len > 0 ? Vec3(joint(out, r, p) + bone * (lengths[j] / len)) : joint(out, r, p);
      set_joint(out, r, j, placed);
    }
  }
  return out;
}

namespace {
constexpr detail::NamedValue<AttentionMode> kAttentionModes[] = {
    {AttentionMode::none, "none"}, {AttentionMode::part, "part"}, {AttentionMode::mask, "mask"}};
constexpr detail::NamedValue<BodyFrame> kBodyFrames[] = {
    {BodyFrame::ego, "ego"}, {BodyFrame::heading, "heading"}, {BodyFrame::camera, "camera"}};
constexpr detail::NamedValue<ScaleMode> kScaleModes[] = {
    {ScaleMode::links, "links"}, {ScaleMode::body, "body"}, {ScaleMode::none, "none"}};
}  // namespace

const char* attention_mode_name(AttentionMode mode) {
  return detail::name_of(kAttentionModes, mode);
}
AttentionMode parse_attention_mode(const std::string& text) {
  return detail::value_named(kAttentionModes, text, "attention");
}
const char* body_frame_name(BodyFrame frame) { return detail::name_of(kBodyFrames, frame); }
BodyFrame parse_body_frame(const std::string& text) {
  return detail::value_named(kBodyFrames, text, "frame");
}
const char* scale_mode_name(ScaleMode mode) { return detail::name_of(kScaleModes, mode); }
ScaleMode parse_scale_mode(const std::string& text) {
  return detail::value_named(kScaleModes, text, "scale");
}

std::array<double, kBodyPartCount> part_movement(const Frames& frames, const Topology& t) {
  require_skeleton(frames, t, "part movement");
  std::array<double, kBodyPartCount> movement{};
  for (int p = 0; p < kBodyPartCount; ++p)
    for (Eigen::Index r = 1; r < frames.rows(); ++r)
      for (int j : t.parts[p])
        movement[p] += (joint(frames, r, j) - joint(frames, r - 1, j)).norm();
  return movement;
}

BodyPart most_moving_part(const Frames& frames, const Topology& t) {
  const auto m = part_movement(frames, t);
  return static_cast<BodyPart>(std::max_element(m.begin(), m.end()) - m.begin());
}

Frames apply_attention(const Frames& frames, const Topology& t, AttentionMode mode,
                       BodyPart* chosen) {
  require_skeleton(frames, t, "attention");
  if (mode == AttentionMode::none) return frames;
  const BodyPart part = most_moving_part(frames, t);
  if (chosen) *chosen = part;
  const auto& joints = t.parts[static_cast<int>(part)];
  if (mode == AttentionMode::part) {
    for (const auto& p : t.parts)
      if (p.size() != t.parts[0].size())
        throw std::invalid_argument(fmt::format(
            "attention 'part' needs body parts of equal size (topology '{}' has {} and {} joints)",
            t.name, t.parts[0].size(), p.size()));
    Frames out(frames.rows(), static_cast<Eigen::Index>(3 * joints.size()));
    for (Eigen::Index r = 0; r < frames.rows(); ++r)
      for (std::size_t k = 0; k < joints.size(); ++k)
        set_joint(out, r, static_cast<int>(k), joint(frames, r, joints[k]));
    return out;
  }
  Frames out = frames;
  std::vector<bool> attended(t.joint_count(), false);
  for (int j : joints) attended[j] = true;
  for (Eigen::Index r = 1; r < frames.rows(); ++r)
    for (int j = 0; j < t.joint_count(); ++j)
      if (!attended[j]) set_joint(out, r, j, joint(frames, 0, j));
  return out;
}

Frames add_dynamics(const Frames& p, int order, double velocity_gain, double acceleration_gain) {
  if (order < 0 || order > 2)
    throw std::invalid_argument(fmt::format("dynamics order {} is not 0, 1 or 2", order));
  const Eigen::Index n = p.rows(), d = p.cols();
  Frames out = Frames::Zero(n, d * (order + 1));
  out.leftCols(d) = p;
  if (order >= 1)
    for (Eigen::Index t = 1; t < n; ++t)
      out.block(t, d, 1, d) = velocity_gain * (p.row(t) - p.row(t - 1));
  if (order >= 2)
    for (Eigen::Index t = 2; t < n; ++t)
      out.block(t, 2 * d, 1, d) =
          acceleration_gain * ((p.row(t) - p.row(t - 1)) - (p.row(t - 1) - p.row(t - 2)));
  return out;
}

void validate(const PreprocessParams& p) {
  if (p.dynamics_order < 0 || p.dynamics_order > 2)
    throw std::invalid_argument(
        fmt::format("dynamics_order {} is not 0, 1 or 2", p.dynamics_order));
  if (!(p.ego_params.epsilon >= 0))
    throw std::invalid_argument("ego_epsilon must be a non-negative number");
  if (!(p.vertical_snap_deg >= 0 && p.vertical_snap_deg <= 90))
    throw std::invalid_argument("vertical_snap_deg must be between 0 and 90 degrees");
  if (!std::isfinite(p.velocity_gain) || !std::isfinite(p.acceleration_gain))
    throw std::invalid_argument("velocity_gain and acceleration_gain must be finite");
  if (!(p.side_margin >= 0 && p.side_margin < 1))
    throw std::invalid_argument(fmt::format(
        "side_margin {} is not in [0, 1): a share of the two sides' movement", p.side_margin));
  if (!(p.joint_weight_power >= 0 && p.joint_weight_power <= 4))
    throw std::invalid_argument(fmt::format(
        "joint_weight_power {} is not in [0, 4] (0: no joint weights)", p.joint_weight_power));
}

Preprocessor::Preprocessor(Topology topology, PreprocessParams params)
    : topology_(std::move(topology)), params_(params) {
  validate_topology(topology_);
  validate(params_);
  if (params_.canonical_side && has_sides(topology_)) {
    try {
      partners_ = mirror_partners(topology_);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("preprocess.canonical_side: {}", e.what()));
    }
  }
}

Preprocessor::Preprocessor(Topology topology, PreprocessParams params, PreprocessStats stats)
    : Preprocessor(std::move(topology), params) {
  if (params_.scale == ScaleMode::links &&
      static_cast<int>(stats.bone_lengths.size()) != topology_.joint_count())
    throw std::invalid_argument("preprocessing statistics: bone lengths do not match the topology");
  if (params_.frame == BodyFrame::heading) {
    if (stats.vertical.size() != 3)
      throw std::invalid_argument("preprocessing statistics: the heading frame has no vertical");
    (void)unit_vertical(Vec3(stats.vertical[0], stats.vertical[1], stats.vertical[2]));
  }
  if (params_.standardise && (static_cast<int>(stats.feature_mean.size()) != feature_count() ||
                              stats.feature_scale.size() != stats.feature_mean.size()))
    throw std::invalid_argument(
        "preprocessing statistics: standardisation does not match the features");
  if (params_.joint_weight_power > 0) {
    if (static_cast<int>(stats.joint_weights.size()) != topology_.joint_count())
      throw std::invalid_argument(
          "preprocessing statistics: the joint weights do not match the topology");
    for (const double w : stats.joint_weights)
      if (!(w >= 0) || !std::isfinite(w))
        throw std::invalid_argument(
            "preprocessing statistics: a joint weight is negative or not finite");
  } else if (!stats.joint_weights.empty()) {
    throw std::invalid_argument(
        "preprocessing statistics: joint weights without preprocess.joint_weight_power");
  }
  stats_ = std::move(stats);
  fitted_ = true;
}

namespace {

// The joint named as `name` with its first `from` replaced by `to`; -1 when there is none.
int named_partner(const Topology& t, const std::string& name, const std::string& from,
                  const std::string& to) {
  const auto at = name.find(from);
  if (at == std::string::npos) return -1;
  std::string other = name;
  other.replace(at, from.size(), to);
  const auto it = std::find(t.joint_names.begin(), t.joint_names.end(), other);
  return it == t.joint_names.end() ? -1 : static_cast<int>(it - t.joint_names.begin());
}

}  // namespace

bool has_sides(const Topology& t) {
  for (const std::string& name : t.joint_names)
    if (named_partner(t, name, "left", "right") >= 0 ||
        named_partner(t, name, "right", "left") >= 0)
      return true;
  return false;
}

std::vector<int> mirror_partners(const Topology& t) {
  const int n = t.joint_count();
  std::vector<int> partner(static_cast<std::size_t>(n));
  bool any = false;
  for (int j = 0; j < n; ++j) {
    partner[j] = j;
    const std::string& name = t.joint_names[j];
    for (const auto& [from, to] : {std::pair<std::string, std::string>{"left", "right"},
                                   std::pair<std::string, std::string>{"right", "left"}}) {
      const auto at = name.find(from);
      if (at == std::string::npos) continue;
      if (name.find(from, at + 1) != std::string::npos)
        throw std::invalid_argument(fmt::format(
            "mirror: joint name '{}' holds '{}' twice: its partner is ambiguous", name, from));
      const int other = named_partner(t, name, from, to);
      if (other >= 0) {
        partner[j] = other;
        any = true;
      }
    }
  }
  for (int j = 0; j < n; ++j)
    if (partner[partner[j]] != j)
      throw std::invalid_argument(
          fmt::format("mirror: joints '{}' and '{}' do not pair with each other", t.joint_names[j],
                      t.joint_names[partner[j]]));
  if (!any)
    throw std::invalid_argument(fmt::format(
        "mirror: no joint of topology '{}' has a left/right partner by name (a joint named "
        "left_X needs one named right_X)",
        t.name));
  return partner;
}

namespace {

// Per joint, the sums variance_joint_weights needs, one sequence at a time.
class JointVarianceSums {
 public:
  explicit JointVarianceSums(int joints)
      : sum_(Eigen::MatrixXd::Zero(joints, 3)), square_(Eigen::VectorXd::Zero(joints)) {}
  void add(const Frames& positions) {
    const Eigen::Index joints = sum_.rows();
    if (positions.cols() != 3 * joints)
      throw std::invalid_argument(fmt::format("joint weights: frames of {} values for {} joints",
                                              positions.cols(), joints));
    for (Eigen::Index r = 0; r < positions.rows(); ++r) {
      if (!positions.row(r).allFinite()) continue;
      for (Eigen::Index j = 0; j < joints; ++j) {
        const Eigen::RowVector3d p = positions.row(r).segment<3>(3 * j);
        sum_.row(j) += p;
        square_[j] += p.squaredNorm();
      }
      rows_ += 1;
    }
  }
  std::vector<double> weights(const Topology& topology, double power) const {
    if (rows_ == 0) throw std::invalid_argument("joint weights: no training frame to measure");
    const Eigen::Index joints = sum_.rows();
    std::vector<double> v(static_cast<std::size_t>(joints));
    for (Eigen::Index j = 0; j < joints; ++j)
      v[j] = std::max(0.0, square_[j] / rows_ - (sum_.row(j) / rows_).squaredNorm());
    if (has_sides(topology)) {
      std::vector<int> partner;
      try {
        partner = mirror_partners(topology);
      } catch (const std::invalid_argument&) {
        partner.clear();  // ambiguous names: each joint its own
      }
      if (!partner.empty()) {
        std::vector<double> both(v.size());
        for (std::size_t j = 0; j < v.size(); ++j) both[j] = 0.5 * (v[j] + v[partner[j]]);
        v = both;
      }
    }
    double total = 0, weighted = 0;
    std::vector<double> w(v.size());
    for (std::size_t j = 0; j < v.size(); ++j) {
      w[j] = v[j] > 0 ? std::pow(v[j], power / 2) : 0.0;
      total += v[j];
      weighted += w[j] * w[j] * v[j];
    }
    if (!(total > 0) || !(weighted > 0) || !std::isfinite(weighted))
      throw std::invalid_argument("joint weights: no joint moves over the training frames");
    const double k = std::sqrt(total / weighted);
    for (double& x : w) x *= k;
    return w;
  }

 private:
  Eigen::MatrixXd sum_;
  Eigen::VectorXd square_;
  double rows_ = 0;
};

}  // namespace

std::vector<double> variance_joint_weights(const std::vector<const Frames*>& positions,
                                           const Topology& topology, double power) {
  if (!(power > 0) || !std::isfinite(power))
    throw std::invalid_argument(
        fmt::format("joint weights: the power {} is not positive and finite", power));
  JointVarianceSums sums(topology.joint_count());
  for (const Frames* f : positions) sums.add(*f);
  return sums.weights(topology, power);
}

Frames mirror_frames(const Frames& frames, const std::vector<int>& partners, const Vec3& vertical) {
  const Eigen::Index joints = static_cast<Eigen::Index>(partners.size());
  if (frames.cols() != 3 * joints)
    throw std::invalid_argument(
        fmt::format("mirror: frames of {} values for {} joints", frames.cols(), joints));
  if (!(vertical.norm() > 0) || !vertical.allFinite())
    throw std::invalid_argument("mirror: the vertical must be finite and non-zero");
  const Vec3 v = vertical.normalized();
  // The plane's normal: the sensor's x without its vertical part (its z when x is vertical).
  Vec3 normal = Vec3::UnitX() - v.x() * v;
  if (normal.norm() < 1e-6) normal = Vec3::UnitZ() - v.z() * v;
  normal.normalize();
  Frames out(frames.rows(), frames.cols());
  for (Eigen::Index r = 0; r < frames.rows(); ++r)
    for (Eigen::Index j = 0; j < joints; ++j) {
      const Vec3 p = joint(frames, r, static_cast<int>(j));
      set_joint(out, r, partners[static_cast<std::size_t>(j)], p - 2.0 * p.dot(normal) * normal);
    }
  return out;
}

double left_side_dominance(const Frames& frames, const Topology& t,
                           const std::vector<int>& partners) {
  require_skeleton(frames, t, "side");
  if (partners.size() != static_cast<std::size_t>(t.joint_count()))
    throw std::invalid_argument("side: partners do not match the topology");
  // +1 for a left joint, -1 for its right partner, 0 for a joint without one.
  std::vector<double> sign(partners.size(), 0.0);
  for (std::size_t j = 0; j < partners.size(); ++j)
    if (partners[j] != static_cast<int>(j))
      sign[j] = t.joint_names[j].find("left") != std::string::npos ? 1.0 : -1.0;
  // Per joint, the sums of hip-centred positions and of their squares: the trace of the
  // covariance is sum |p|^2 / n - |sum p / n|^2.
  std::vector<Vec3> sum(partners.size(), Vec3::Zero());
  std::vector<double> square(partners.size(), 0.0);
  double n = 0;
  for (Eigen::Index r = 0; r < frames.rows(); ++r) {
    if (!frames.row(r).allFinite()) continue;
    const Vec3 origin = hip_midpoint(frames, r, t);
    for (std::size_t j = 0; j < partners.size(); ++j) {
      if (sign[j] == 0) continue;
      const Vec3 p = joint(frames, r, static_cast<int>(j)) - origin;
      sum[j] += p;
      square[j] += p.squaredNorm();
    }
    n += 1;
  }
  if (n < 2) return 0;
  double left = 0, right = 0;
  for (std::size_t j = 0; j < partners.size(); ++j) {
    if (sign[j] == 0) continue;
    const double spread = std::max(0.0, square[j] / n - (sum[j] / n).squaredNorm());
    (sign[j] > 0 ? left : right) += spread;
  }
  return left + right > 0 ? (left - right) / (left + right) : 0.0;
}

double either_side_share(const std::vector<const Frames*>& sequences, const Topology& t,
                         double margin) {
  if (sequences.empty() || !has_sides(t)) return 0;
  const std::vector<int> partners = mirror_partners(t);
  std::size_t left = 0, right = 0;
  for (const Frames* f : sequences) {
    const double lead = left_side_dominance(*f, t, partners);
    left += lead > margin;
    right += lead < -margin;
  }
  return static_cast<double>(std::min(left, right)) / static_cast<double>(sequences.size());
}

Frames Preprocessor::mirrored(const Frames& frames) const {
  if (!fitted_) throw std::logic_error("Preprocessor: mirrored before fit");
  require_skeleton(frames, topology_, "mirroring");
  return mirror_frames(frames, mirror_partners(topology_), mirror_vertical());
}

int Preprocessor::feature_count() const {
  const int joints = params_.attention == AttentionMode::part
                         ? static_cast<int>(topology_.parts[0].size())
                         : topology_.joint_count();
  return 3 * joints * (params_.dynamics_order + 1);
}

EgoResult Preprocessor::in_frame(const Frames& frames) const {
  switch (params_.frame) {
    case BodyFrame::ego:
      return to_ego_frame(frames, topology_, params_.ego_params);
    case BodyFrame::heading:
      return to_heading_frame(frames, topology_, vertical(), params_.ego_params.epsilon);
    case BodyFrame::camera:
      break;
  }
  require_skeleton(frames, topology_, "preprocessing");
  EgoResult out;
  out.frames = frames;
  out.kept_rows.resize(static_cast<std::size_t>(frames.rows()));
  for (Eigen::Index r = 0; r < frames.rows(); ++r) out.kept_rows[r] = static_cast<int>(r);
  return out;
}

Vec3 Preprocessor::vertical() const {
  if (stats_.vertical.size() != 3)
    throw std::logic_error("Preprocessor: the heading frame's vertical is not known before fit");
  return Vec3(stats_.vertical[0], stats_.vertical[1], stats_.vertical[2]);
}

Vec3 Preprocessor::mirror_vertical() const {
  return params_.frame == BodyFrame::heading ? vertical() : Vec3::UnitY();
}

bool Preprocessor::mirrors(const Frames& frames) const {
  return sided() && left_side_dominance(frames, topology_, partners_) > params_.side_margin;
}

Preprocessed Preprocessor::geometric(const Frames& frames) const {
  if (mirrors(frames)) {
    Preprocessed out = geometric_in_place(mirror_frames(frames, partners_, mirror_vertical()));
    out.mirrored = true;
    return out;
  }
  return geometric_in_place(frames);
}

void Preprocessor::scale_by_size(Preprocessed& out, double size) const {
  // A skeleton of no size has no scale to take: nothing of it is kept.
  if (!(size >= params_.ego_params.epsilon) || !std::isfinite(size)) {
    out.features.resize(0, out.features.cols());
    out.kept_rows.clear();
  } else {
    out.features /= size;
  }
}

void Preprocessor::weigh_joints(Frames& positions) const {
  for (std::size_t j = 0; j < stats_.joint_weights.size(); ++j)
    positions.middleCols(static_cast<Eigen::Index>(3 * j), 3) *= stats_.joint_weights[j];
}

Preprocessed Preprocessor::positioned(const Frames& frames) const {
  Preprocessed out;
  EgoResult framed = in_frame(frames);
  out.features = std::move(framed.frames);
  out.kept_rows = std::move(framed.kept_rows);
  if (params_.scale == ScaleMode::links && !stats_.bone_lengths.empty())
    out.features = scale_links(out.features, topology_, stats_.bone_lengths);
  if (params_.scale == ScaleMode::body && out.features.rows() > 0)
    scale_by_size(out, body_size(out.features, topology_));
  weigh_joints(out.features);
  return out;
}

Preprocessed Preprocessor::geometric_in_place(const Frames& frames) const {
  Preprocessed out = positioned(frames);
  Frames positions = std::move(out.features);
  if (positions.rows() > 0)
    positions = apply_attention(positions, topology_, params_.attention, &out.attended);
  else if (params_.attention == AttentionMode::part)
    positions.resize(0, static_cast<Eigen::Index>(3 * topology_.parts[0].size()));
  out.features = add_dynamics(positions, params_.dynamics_order, params_.velocity_gain,
                              params_.acceleration_gain);
  return out;
}

void Preprocessor::fit(const std::vector<const Frames*>& training) {
  if (training.empty()) throw std::invalid_argument("preprocessing fit: no training sequences");
  stats_ = PreprocessStats{};
  if (params_.frame == BodyFrame::heading) {
    const Vec3 v =
        topology_.has_vertical()
            ? unit_vertical(
                  Vec3(topology_.vertical[0], topology_.vertical[1], topology_.vertical[2]))
            : snap_vertical(estimate_vertical(training, topology_), params_.vertical_snap_deg);
    stats_.vertical = {v.x(), v.y(), v.z()};
  }
  if (params_.scale == ScaleMode::links) {
    // Lengths are measured after the frame step only so that the same frames are used as in
    // transform; rotation does not change lengths.
    // One sequence at a time: the transformed copies are never all held at once.
    BoneLengthSums sums(topology_);
    for (const Frames* f : training)
      sums.add(in_frame(mirrors(*f) ? mirror_frames(*f, partners_, mirror_vertical()) : *f).frames);
    stats_.bone_lengths = sums.means();
  }
  if (params_.joint_weight_power > 0) {
    // The weights are measured on the positions they will multiply: after the frame and
    // scaling steps (the bone lengths above; no weights yet), one sequence at a time.
    JointVarianceSums sums(topology_.joint_count());
    for (const Frames* f : training)
      sums.add(
          positioned(mirrors(*f) ? mirror_frames(*f, partners_, mirror_vertical()) : *f).features);
    stats_.joint_weights = sums.weights(topology_, params_.joint_weight_power);
  }
  if (params_.standardise) {
    const int d = feature_count();
    Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(d), sq = Eigen::ArrayXd::Zero(d);
    double n = 0;
    for (const Frames* f : training) {
      const Frames feats = geometric(*f).features;
      for (Eigen::Index r = 0; r < feats.rows(); ++r) {
        sum += feats.row(r).transpose().array();
        sq += feats.row(r).transpose().array().square();
        n += 1;
      }
    }
    if (n == 0) throw std::invalid_argument("preprocessing fit: no frame survived the ego step");
    const Eigen::ArrayXd mean = sum / n;
    const Eigen::ArrayXd var = (sq / n - mean.square()).max(0.0);
    stats_.feature_mean.assign(mean.data(), mean.data() + d);
    stats_.feature_scale.resize(d);
    // A constant feature (e.g. the ego origin, always 0) keeps scale 1 instead of dividing by 0.
    for (int i = 0; i < d; ++i)
      stats_.feature_scale[i] = var[i] > 1e-24 ? 1.0 / std::sqrt(var[i]) : 1.0;
  }
  fitted_ = true;
}

void Preprocessor::standardise_rows(Frames& features) const {
  if (!params_.standardise) return;
  const Eigen::Map<const Eigen::RowVectorXd> mean(stats_.feature_mean.data(), feature_count());
  const Eigen::Map<const Eigen::RowVectorXd> scale(stats_.feature_scale.data(), feature_count());
  for (Eigen::Index r = 0; r < features.rows(); ++r)
    features.row(r) = (features.row(r) - mean).cwiseProduct(scale);
}

Preprocessed Preprocessor::in_stream(EgoResult framed, double size) const {
  if (!fitted_) throw std::logic_error("Preprocessor::in_stream before fit");
  if (params_.attention != AttentionMode::none || params_.dynamics_order != 0 ||
      params_.canonical_side)
    throw std::invalid_argument(
        "streaming needs preprocess.attention = none, preprocess.dynamics_order = 0 and "
        "preprocess.canonical_side = false (each looks at a whole sequence)");
  Preprocessed out;
  out.features = std::move(framed.frames);
  out.kept_rows = std::move(framed.kept_rows);
  if (params_.scale == ScaleMode::links && !stats_.bone_lengths.empty())
    out.features = scale_links(out.features, topology_, stats_.bone_lengths);
  if (params_.scale == ScaleMode::body && out.features.rows() > 0) scale_by_size(out, size);
  weigh_joints(out.features);
  standardise_rows(out.features);
  return out;
}

Preprocessed Preprocessor::transform(const Frames& frames) const {
  if (!fitted_) throw std::logic_error("Preprocessor::transform before fit");
  Preprocessed out = geometric(frames);
  standardise_rows(out.features);
  return out;
}

}  // namespace hgg
