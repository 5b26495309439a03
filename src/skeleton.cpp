#include "hgg/skeleton.h"

#include <fmt/format.h>

#include <cmath>
#include <queue>
#include <set>
#include <stdexcept>

#include "enum_names.h"

namespace hgg {

namespace {
constexpr detail::NamedValue<BodyPart> kBodyParts[] = {{BodyPart::torso, "torso"},
                                                       {BodyPart::left_arm, "left_arm"},
                                                       {BodyPart::right_arm, "right_arm"},
                                                       {BodyPart::left_leg, "left_leg"},
                                                       {BodyPart::right_leg, "right_leg"}};
}  // namespace

const char* body_part_name(BodyPart part) { return detail::name_of(kBodyParts, part); }

namespace {
void fail(const Topology& t, const std::string& what) {
  throw std::invalid_argument(fmt::format("topology '{}': {}", t.name, what));
}
}  // namespace

void validate_topology(const Topology& t) {
  const int n = t.joint_count();
  if (n < 3) fail(t, fmt::format("{} joints; at least 3 are needed (stomach and two hips)", n));
  std::set<std::string> names;
  for (const auto& name : t.joint_names) {
    if (name.empty()) fail(t, "a joint has an empty name");
    if (!names.insert(name).second) fail(t, fmt::format("joint name '{}' appears twice", name));
  }
  auto check_joint = [&](int j, const std::string& role) {
    if (j < 0 || j >= n)
      fail(t, fmt::format("{} joint {} is not one of the {} joints", role, j, n));
  };
  check_joint(t.stomach, "stomach");
  check_joint(t.left_hip, "left hip");
  check_joint(t.right_hip, "right hip");
  if (t.ego_up != -1) check_joint(t.ego_up, "ego up");
  if (t.neck != -1) {
    check_joint(t.neck, "neck");
    if (t.neck == t.left_hip || t.neck == t.right_hip)
      fail(t, "the neck reference must not be a hip");
  }
  for (double v : t.vertical)
    if (!std::isfinite(v)) fail(t, "the vertical must be three finite numbers");
  if (t.stomach == t.left_hip || t.stomach == t.right_hip || t.left_hip == t.right_hip)
    fail(t, "the stomach and the two hips must be three different joints");
  if (!(t.metres_per_unit > 0)) fail(t, "metres_per_unit must be positive");

  if (static_cast<int>(t.bones.size()) != n - 1)
    fail(t, fmt::format("{} bones for {} joints; a tree has exactly {}", t.bones.size(), n, n - 1));
  std::vector<std::vector<int>> adjacency(n);
  for (const auto& [a, b] : t.bones) {
    check_joint(a, "bone");
    check_joint(b, "bone");
    if (a == b)
      fail(t,
           fmt::format("bone {}-{} links a joint to itself", t.joint_names[a], t.joint_names[a]));
    adjacency[a].push_back(b);
    adjacency[b].push_back(a);
  }
  // With n-1 links, connected <=> acyclic <=> tree.
  std::vector<bool> seen(n, false);
  std::queue<int> q;
  q.push(t.stomach);
  seen[t.stomach] = true;
  int reached = 1;
  while (!q.empty()) {
    int j = q.front();
    q.pop();
    for (int k : adjacency[j])
      if (!seen[k]) {
        seen[k] = true;
        ++reached;
        q.push(k);
      }
  }
  if (reached != n) {
    for (int j = 0; j < n; ++j)
      if (!seen[j])
        fail(t, fmt::format("the bones are not a tree: joint '{}' is not connected to the stomach "
                            "'{}' (or the bones contain a cycle)",
                            t.joint_names[j], t.joint_names[t.stomach]));
  }
  std::vector<int> owner(n, -1);
  for (int p = 0; p < kBodyPartCount; ++p) {
    if (t.parts[p].empty())
      fail(t,
           fmt::format("body part '{}' has no joints", body_part_name(static_cast<BodyPart>(p))));
    for (int j : t.parts[p]) {
      check_joint(j, fmt::format("part '{}'", body_part_name(static_cast<BodyPart>(p))));
      if (owner[j] != -1)
        fail(t, fmt::format("joint '{}' is in two body parts ('{}' and '{}')", t.joint_names[j],
                            body_part_name(static_cast<BodyPart>(owner[j])),
                            body_part_name(static_cast<BodyPart>(p))));
      owner[j] = p;
    }
  }
}

BoneTree bone_tree(const Topology& t) {
  const int n = t.joint_count();
  std::vector<std::vector<int>> adjacency(n);
  for (const auto& [a, b] : t.bones) {
    adjacency[a].push_back(b);
    adjacency[b].push_back(a);
  }
  BoneTree tree;
  tree.parent.assign(n, -1);
  std::vector<bool> seen(n, false);
  std::queue<int> q;
  q.push(t.stomach);
  seen[t.stomach] = true;
  while (!q.empty()) {
    int j = q.front();
    q.pop();
    tree.order.push_back(j);
    for (int k : adjacency[j])
      if (!seen[k]) {
        seen[k] = true;
        tree.parent[k] = j;
        q.push(k);
      }
  }
  return tree;
}

int upper_reference(const Topology& t) {
  if (t.neck >= 0) return t.neck;
  if (t.ego_up >= 0 && t.ego_up != t.stomach) return t.ego_up;
  const BoneTree tree = bone_tree(t);
  std::vector<int> depth(static_cast<std::size_t>(t.joint_count()), 0);
  for (int j : tree.order)
    if (tree.parent[j] >= 0) depth[j] = depth[tree.parent[j]] + 1;
  int best = -1;
  for (int j : t.parts[static_cast<int>(BodyPart::torso)])
    if (j != t.stomach && j != t.left_hip && j != t.right_hip &&
        (best < 0 || depth[j] > depth[best] || (depth[j] == depth[best] && j < best)))
      best = j;
  return best;
}

}  // namespace hgg
