#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "hgg/io.h"
#include "test_support.h"

namespace hgg {
namespace {

using test::TempDir;

TEST(Topology, BuiltInsAreValidTrees) {
  for (const Topology& t :
       {msr_topology(), msr_screen_topology(), utkinect_topology(), florence_topology()}) {
    EXPECT_NO_THROW(validate_topology(t)) << t.name;
    const BoneTree tree = bone_tree(t);
    ASSERT_EQ(static_cast<int>(tree.order.size()), t.joint_count());
    EXPECT_EQ(tree.order.front(), t.stomach);
    EXPECT_EQ(tree.parent[t.stomach], -1);
    // Every parent comes before its child in the walk.
    std::vector<int> position(t.joint_count());
    for (std::size_t i = 0; i < tree.order.size(); ++i)
      position[tree.order[i]] = static_cast<int>(i);
    for (int j = 0; j < t.joint_count(); ++j)
      if (tree.parent[j] >= 0) EXPECT_LT(position[tree.parent[j]], position[j]);
  }
}

TEST(Topology, MsrJointsFollowTheDatasetDocs) {
  const Topology t = msr_topology();
  EXPECT_EQ(t.joint_names[6], "hip_centre");
  EXPECT_EQ(t.stomach, 6);
  EXPECT_EQ(t.left_hip, 4);
  EXPECT_EQ(t.right_hip, 5);
  EXPECT_EQ(t.joint_names[t.ego_up], "spine");
  EXPECT_EQ(florence_topology().metres_per_unit, 0.001);
}

Topology tiny() {
  Topology t;
  t.name = "tiny";
  t.joint_names = {"root", "lhip", "rhip", "head", "larm", "rarm"};
  t.bones = {{0, 1}, {0, 2}, {0, 3}, {3, 4}, {3, 5}};
  t.parts = {{{0, 3}, {4}, {5}, {1}, {2}}};
  t.stomach = 0;
  t.left_hip = 1;
  t.right_hip = 2;
  return t;
}

TEST(Topology, RejectsCycleDisconnectedAndOverlap) {
  Topology cycle = tiny();
  cycle.bones[4] = {4, 0};  // 5 links but joint 5 unreachable and a cycle 0-3-4-0
  EXPECT_THROW(validate_topology(cycle), std::invalid_argument);
  Topology few = tiny();
  few.bones.pop_back();
  EXPECT_THROW(validate_topology(few), std::invalid_argument);
  Topology overlap = tiny();
  overlap.parts[1].push_back(0);
  EXPECT_THROW(validate_topology(overlap), std::invalid_argument);
  Topology same_hips = tiny();
  same_hips.right_hip = 1;
  EXPECT_THROW(validate_topology(same_hips), std::invalid_argument);
  EXPECT_NO_THROW(validate_topology(tiny()));
}

TEST(TopologyFile, RoundTripsThroughJson) {
  TempDir dir;
  for (const Topology& t : {msr_topology(), florence_topology(), tiny()}) {
    const auto file = dir / (t.name + ".json");
    write_topology(t, file);
    const Topology back = read_topology(file);
    EXPECT_EQ(back.joint_names, t.joint_names);
    EXPECT_EQ(back.bones, t.bones);
    EXPECT_EQ(back.parts, t.parts);
    EXPECT_EQ(back.stomach, t.stomach);
    EXPECT_EQ(back.left_hip, t.left_hip);
    EXPECT_EQ(back.right_hip, t.right_hip);
    EXPECT_EQ(back.ego_up, t.ego_up);
    EXPECT_EQ(back.neck, t.neck);
    EXPECT_EQ(back.vertical, t.vertical);
    EXPECT_EQ(back.metres_per_unit, t.metres_per_unit);
  }
  // The heading frame's keys: an upper reference and a vertical.
  Topology t = tiny();
  t.neck = 3;
  t.vertical = {0, 0, 1};
  write_topology(t, dir / "heading.json");
  const Topology back = read_topology(dir / "heading.json");
  EXPECT_EQ(back.neck, 3);
  EXPECT_EQ(back.vertical, (std::array<double, 3>{0, 0, 1}));
  EXPECT_EQ(upper_reference(back), 3);
  EXPECT_EQ(upper_reference(tiny()), 3);  // without a neck: the torso joint farthest up the tree
}

std::string topology_text(const std::string& bones) {
  return R"({"joints": ["root", "lhip", "rhip", "head", "larm", "rarm"],
  "bones": )" +
         bones + R"(,
  "parts": {"torso": ["root", "head"], "left_arm": ["larm"], "right_arm": ["rarm"],
            "left_leg": ["lhip"], "right_leg": ["rhip"]},
  "ego": {"stomach": "root", "left_hip": "lhip", "right_hip": "rhip"},
  "units": "mm"})";
}

TEST(TopologyFile, ReadsUnitsAndNames) {
  TempDir dir;
  test::write_text(
      dir / "t.json",
      topology_text(
          R"([["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["head","rarm"]])"));
  const Topology t = read_topology(dir / "t.json");
  EXPECT_EQ(t.joint_count(), 6);
  EXPECT_DOUBLE_EQ(t.metres_per_unit, 0.001);
}

void expect_data_error(const std::filesystem::path& file, const std::string& needle) {
  try {
    read_topology(file);
    ADD_FAILURE() << "no error for " << file;
  } catch (const DataError& e) {
    EXPECT_NE(std::string(e.what()).find(file.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(TopologyFile, BadHeadingKeysAreErrorsNamingTheFile) {
  TempDir dir;
  const std::string bones =
      R"([["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["head","rarm"]])";
  auto with = [&](const std::string& extra) {
    std::string text = topology_text(bones);
    return text.substr(0, text.size() - 1) + ", " + extra + "}";
  };
  test::write_text(dir / "v2.json", with(R"("vertical": [0, 1])"));
  expect_data_error(dir / "v2.json", "three numbers");
  test::write_text(dir / "v0.json", with(R"("vertical": [0, 0, 0])"));
  expect_data_error(dir / "v0.json", "[0, 0, 0]");
  test::write_text(dir / "vs.json", with(R"("vertical": ["up", 0, 0])"));
  expect_data_error(dir / "vs.json", "three numbers");
  test::write_text(dir / "neck.json", with(R"("neck": "collar")"));
  expect_data_error(dir / "neck.json", "'collar'");
  test::write_text(dir / "hip.json", with(R"("neck": "lhip")"));
  expect_data_error(dir / "hip.json", "must not be a hip");
}

TEST(JsonFiles, DeepNestingAndBadSyntaxAreErrorsNamingTheFileAndLine) {
  TempDir dir;
  // Tens of thousands of '[' once overflowed the stack while the JSON library built its error.
  test::write_text(dir / "deep.json", "{\"joints\":\n" + std::string(50000, '[') + "\n");
  expect_data_error(dir / "deep.json", "nested more than 256 levels deep");
  try {
    read_json_file(dir / "deep.json");
  } catch (const DataError& e) {
    EXPECT_EQ(e.line(), 2);
  }
  // Brackets inside strings do not count.
  test::write_text(dir / "strings.json", "[\"" + std::string(1000, '[') + "\"]");
  EXPECT_EQ(read_json_file(dir / "strings.json").size(), 1u);
  test::write_text(dir / "syntax.json", "{\n  \"a\": 1,\n  \"b\": ]\n}");
  try {
    read_json_file(dir / "syntax.json");
    ADD_FAILURE() << "accepted";
  } catch (const DataError& e) {
    EXPECT_EQ(e.line(), 3) << e.what();
    EXPECT_NE(std::string(e.what()).find("syntax.json:3"), std::string::npos) << e.what();
  }
  EXPECT_THROW(read_json_file(dir / "missing.json"), DataError);
  EXPECT_THROW(parse_json_text(std::string(300, '[') + std::string(300, ']'), "--set x"),
               DataError);
  EXPECT_EQ(parse_json_text(std::string(200, '[') + std::string(200, ']'), "--set x").size(), 1u);
}

TEST(TopologyFile, NotATreeIsAnErrorNamingTheFile) {
  TempDir dir;
  // A cycle root-head-larm-root, and rarm left unconnected.
  test::write_text(
      dir / "cycle.json",
      topology_text(
          R"([["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["larm","root"]])"));
  expect_data_error(dir / "cycle.json", "not a tree");
  test::write_text(dir / "short.json", topology_text(R"([["root","lhip"],["root","rhip"]])"));
  expect_data_error(dir / "short.json", "a tree has exactly 5");
  test::write_text(
      dir / "unknown.json",
      topology_text(
          R"([["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["head","tail"]])"));
  expect_data_error(dir / "unknown.json", "'tail'");
  test::write_text(dir / "broken.json", "{\n  \"joints\": [\"a\",\n  ]\n}");
  try {
    read_topology(dir / "broken.json");
    ADD_FAILURE() << "no error";
  } catch (const DataError& e) {
    EXPECT_GE(e.line(), 2) << e.what();
  }
}

}  // namespace
}  // namespace hgg
