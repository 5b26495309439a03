// Skeleton topology and action sequences: the data model every other part of hgg works on.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <utility>
#include <vector>

namespace hgg {

// A matrix of frames: one row per time step. For raw skeletons a row holds J joints as
// x0 y0 z0 x1 y1 z1 ...; after preprocessing a row holds whatever features that step produced.
using Frames = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// The five body parts of the paper's attention mechanism, in this fixed order.
enum class BodyPart { torso = 0, left_arm = 1, right_arm = 2, left_leg = 3, right_leg = 4 };
inline constexpr int kBodyPartCount = 5;
const char* body_part_name(BodyPart part);

// Skeleton topology. Joint indices are 0-based everywhere in the library; files and docs that
// follow the datasets' 1-based numbering convert at the IO boundary.
struct Topology {
  std::string name;                                    // e.g. "msr_action3d"
  std::vector<std::string> joint_names;                // one per joint, in file order
  std::vector<std::pair<int, int>> bones;              // undirected links between joints
  std::array<std::vector<int>, kBodyPartCount> parts;  // indexed by BodyPart, disjoint
  int stomach = -1;                                    // ego origin and bone-tree root (J1)
  int left_hip = -1;                                   // J2
  int right_hip = -1;                                  // J3
  // The ego "up" reference. -1: z_E points from the hip line to the stomach, as in the paper
  // (eq 2). A joint j: z_E is the direction stomach -> j made orthogonal to the hip line.
  int ego_up = -1;
  // The heading-aligned frame's upper torso reference (the neck or shoulder centre): its mean
  // distance from the hips' midpoint is a sequence's size, and its mean direction from there is
  // the vertical estimated from training frames. -1: none given (upper_reference() picks one).
  int neck = -1;
  // The world's up direction in the file's coordinates, when the recording set-up knows it.
  // All zero: not given; the heading frame then estimates it from training frames.
  std::array<double, 3> vertical{0.0, 0.0, 0.0};
  std::string units = "m";       // units of the coordinates in the dataset's files
  double metres_per_unit = 1.0;  // readers multiply coordinates by this on load

  int joint_count() const { return static_cast<int>(joint_names.size()); }
  int feature_count() const { return 3 * joint_count(); }
  bool has_vertical() const { return vertical[0] != 0 || vertical[1] != 0 || vertical[2] != 0; }
};

// Requires: validate_topology(topology) passes. Ensures: the joint the heading frame measures
// size and the vertical with: `neck` when given, else `ego_up` when given, else the torso
// joint farthest from the stomach along the bones (ties: the lowest index); -1 when the torso
// holds no joint but the stomach.
int upper_reference(const Topology& topology);

// The bone tree of a topology, rooted at the stomach: parent[j] is the joint one step nearer
// the root (-1 for the root) and order lists the joints so that every parent precedes its
// children (breadth first from the root).
struct BoneTree {
  std::vector<int> parent;
  std::vector<int> order;
};

// Requires: nothing. Ensures: returns normally only if the topology is usable: at least 3
// joints, unique non-empty names, bones within range and forming a spanning tree (J-1 links,
// connected, no cycles), ego joints distinct and in range, parts disjoint and in range, a
// positive metres_per_unit, a neck (if given) in range and not a hip, a finite vertical. Throws
// std::invalid_argument naming the first problem otherwise.
void validate_topology(const Topology& topology);

// Requires: validate_topology(topology) passes. Ensures: the tree rooted at topology.stomach.
BoneTree bone_tree(const Topology& topology);

// One recorded action.
struct Sequence {
  std::string id;      // stable and unique within its dataset, e.g. "a01_s01_e01"
  int label = -1;      // 0-based index into the dataset's class_names
  int subject = 0;     // 1-based as in the datasets
  int repetition = 0;  // 1-based
  Frames frames;       // T x 3J, metres after loading
  std::string source;  // file it was read from, for messages
  // Frame index (or frame number, for formats that carry one) of each row in the source file.
  std::vector<int> source_frames;
};

}  // namespace hgg
