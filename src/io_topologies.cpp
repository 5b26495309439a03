// Built-in topologies (docs/PROTOCOLS.md §4). Lists are written 1-based, as in the datasets' docs.
#include <initializer_list>
#include <stdexcept>

#include "hgg/io.h"

namespace hgg {
namespace {

struct OneBased {
  std::initializer_list<const char*> joints;
  std::initializer_list<std::pair<int, int>> bones;
  std::array<std::initializer_list<int>, kBodyPartCount> parts;
  int stomach, left_hip, right_hip;
};

Topology build(const std::string& name, const OneBased& spec, const std::string& units,
               double metres_per_unit) {
  Topology t;
  t.name = name;
  for (const char* j : spec.joints) t.joint_names.emplace_back(j);
  for (auto [a, b] : spec.bones) t.bones.emplace_back(a - 1, b - 1);
  for (int p = 0; p < kBodyPartCount; ++p)
    for (int j : spec.parts[p]) t.parts[p].push_back(j - 1);
  t.stomach = spec.stomach - 1;
  t.left_hip = spec.left_hip - 1;
  t.right_hip = spec.right_hip - 1;
  t.units = units;
  t.metres_per_unit = metres_per_unit;
  validate_topology(t);
  return t;
}

const OneBased kMsr{
    {"left_shoulder", "right_shoulder", "neck",       "spine",       "left_hip",
     "right_hip",     "hip_centre",     "left_elbow", "right_elbow", "left_wrist",
     "right_wrist",   "left_hand",      "right_hand", "left_knee",   "right_knee",
     "left_ankle",    "right_ankle",    "left_foot",  "right_foot",  "head"},
    {{7, 4},
     {4, 3},
     {3, 20},
     {3, 1},
     {3, 2},
     {1, 8},
     {2, 9},
     {8, 10},
     {9, 11},
     {10, 12},
     {11, 13},
     {7, 5},
     {7, 6},
     {5, 14},
     {6, 15},
     {14, 16},
     {15, 17},
     {16, 18},
     {17, 19}},
    {{{7, 4, 3, 20}, {1, 8, 10, 12}, {2, 9, 11, 13}, {5, 14, 16, 18}, {6, 15, 17, 19}}},
    7,
    5,
    6};

const OneBased kUtkinect{
    {"hip_centre",  "spine",      "shoulder_centre", "head",           "left_shoulder",
     "left_elbow",  "left_wrist", "left_hand",       "right_shoulder", "right_elbow",
     "right_wrist", "right_hand", "left_hip",        "left_knee",      "left_ankle",
     "left_foot",   "right_hip",  "right_knee",      "right_ankle",    "right_foot"},
    {{1, 2},
     {2, 3},
     {3, 4},
     {3, 5},
     {5, 6},
     {6, 7},
     {7, 8},
     {3, 9},
     {9, 10},
     {10, 11},
     {11, 12},
     {1, 13},
     {13, 14},
     {14, 15},
     {15, 16},
     {1, 17},
     {17, 18},
     {18, 19},
     {19, 20}},
    {{{1, 2, 3, 4}, {5, 6, 7, 8}, {9, 10, 11, 12}, {13, 14, 15, 16}, {17, 18, 19, 20}}},
    1,
    13,
    17};

const OneBased kFlorence{{"head", "neck", "spine", "left_shoulder", "left_elbow", "left_wrist",
                          "right_shoulder", "right_elbow", "right_wrist", "left_hip", "left_knee",
                          "left_ankle", "right_hip", "right_knee", "right_ankle"},
                         {{1, 2},
                          {2, 3},
                          {2, 4},
                          {2, 7},
                          {4, 5},
                          {5, 6},
                          {7, 8},
                          {8, 9},
                          {3, 10},
                          {3, 13},
                          {10, 11},
                          {11, 12},
                          {13, 14},
                          {14, 15}},
                         {{{1, 2, 3}, {4, 5, 6}, {7, 8, 9}, {10, 11, 12}, {13, 14, 15}}},
                         3,
                         10,
                         13};

}  // namespace

// MSR's hip centre lies at the height of the hips, 12 cm behind them: the paper's z_E
// (hip line -> stomach) points along the depth axis there (median 89.7 deg from vertical over
// all frames; `hgg inspect --dataset msr --ego`). The spine gives an upright z_E (6.3 deg), so
// it is MSR's ego up reference (docs/PREPROCESSING.md).
constexpr int kMsrSpine = 4 - 1;
// The heading frame's upper reference: the joint where the shoulders meet. No built-in topology
// gives a vertical: the heading frame estimates it from training frames (docs/PREPROCESSING.md).
constexpr int kMsrNeck = 3 - 1, kUtkinectShoulderCentre = 3 - 1, kFlorenceNeck = 2 - 1;
Topology msr_topology() {
  Topology t = build("msr_action3d", kMsr, "m", 1.0);
  t.ego_up = kMsrSpine;
  t.neck = kMsrNeck;
  return t;
}
// Screen files hold pixel u, v and a depth value; nothing is converted, so no metric claim.
Topology msr_screen_topology() {
  Topology t = build("msr_action3d_screen", kMsr, "screen", 1.0);
  t.ego_up = kMsrSpine;
  t.neck = kMsrNeck;
  return t;
}
Topology utkinect_topology() {
  Topology t = build("utkinect", kUtkinect, "m", 1.0);
  t.neck = kUtkinectShoulderCentre;
  return t;
}
Topology florence_topology() {
  Topology t = build("florence3d", kFlorence, "mm", 0.001);
  t.neck = kFlorenceNeck;
  return t;
}

}  // namespace hgg
