// The generic format: convert any dataset, read it back, get the same sequences.
#include <gtest/gtest.h>

#include "hgg/io.h"
#include "test_support.h"

namespace hgg {
namespace {

using test::TempDir;

void expect_same(const Dataset& a, const Dataset& b) {
  ASSERT_EQ(a.sequences.size(), b.sequences.size());
  EXPECT_EQ(a.class_names, b.class_names);
  EXPECT_EQ(a.topology.joint_names, b.topology.joint_names);
  EXPECT_EQ(a.topology.bones, b.topology.bones);
  EXPECT_EQ(a.topology.parts, b.topology.parts);
  EXPECT_EQ(a.topology.ego_up, b.topology.ego_up);
  for (std::size_t i = 0; i < a.sequences.size(); ++i) {
    const Sequence& x = a.sequences[i];
    const Sequence& y = b.sequences[i];
    ASSERT_EQ(x.id, y.id);
    EXPECT_EQ(x.label, y.label) << x.id;
    EXPECT_EQ(x.subject, y.subject) << x.id;
    EXPECT_EQ(x.repetition, y.repetition) << x.id;
    ASSERT_EQ(x.frames.rows(), y.frames.rows()) << x.id;
    // Bit-identical: coordinates are written with round-trip precision.
    EXPECT_TRUE((x.frames.array() == y.frames.array()).all()) << x.id;
  }
}

class RealRoundTrip : public ::testing::TestWithParam<const char*> {};

TEST_P(RealRoundTrip, ConvertThenReadGivesTheSameSequences) {
  HGG_REQUIRE_REAL_DATA();
  const Dataset original = load_dataset({GetParam(), test::data_root()});
  TempDir dir;
  write_generic(original, dir / "out");
  const Dataset back = read_generic(dir / "out");
  EXPECT_TRUE(back.drops.empty());
  expect_same(original, back);
}
INSTANTIATE_TEST_SUITE_P(Datasets, RealRoundTrip, ::testing::Values("msr", "utkinect", "florence"));

TEST(Generic, RefusesToOverwriteAndLeavesNothingOnFailure) {
  TempDir dir;
  Dataset d;
  d.name = "x";
  d.topology = msr_topology();
  d.class_names = {"one"};
  Sequence s;
  s.id = "a/b";  // not a safe file name: written under a sanitised name
  s.label = 0;
  s.subject = 1;
  s.repetition = 1;
  s.frames = test::msr_pose_sequence(3, 7);
  d.sequences.push_back(s);
  test::write_text(dir / "full" / "keep.txt", "mine");
  EXPECT_THROW(write_generic(d, dir / "full"), DataError);
  EXPECT_EQ(test::read_text(dir / "full" / "keep.txt"), "mine");
  // Only the kept file and nothing temporary next to it.
  int entries = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir.path())) ++entries;
  EXPECT_EQ(entries, 1);
  write_generic(d, dir / "fresh");
  const Dataset back = read_generic(dir / "fresh");
  ASSERT_EQ(back.sequences.size(), 1u);
  EXPECT_EQ(back.sequences[0].id, "a/b");
  EXPECT_TRUE(std::filesystem::exists(dir / "fresh" / "sequences" / "a_b.txt"));
}

TEST(Generic, StartEndSegmentsUnitsAndClassesFile) {
  TempDir dir;
  test::write_text(dir / "topology.json",
                   R"({"joints": ["root", "lhip", "rhip", "head", "larm", "rarm"],
  "bones": [["root","lhip"],["root","rhip"],["root","head"],["head","larm"],["head","rarm"]],
  "parts": {"torso": ["root", "head"], "left_arm": ["larm"], "right_arm": ["rarm"],
            "left_leg": ["lhip"], "right_leg": ["rhip"]},
  "ego": {"stomach": "root", "left_hip": "lhip", "right_hip": "rhip"}, "units": "cm"})");
  std::string frames;
  for (int t = 0; t < 6; ++t)
    frames +=
        std::to_string(t) + ",0,200, -10,-10,200, 10,-10,200, 0,50,200, -30,40,200, 30,40,200\n";
  test::write_text(dir / "rec.txt", frames);
  test::write_text(dir / "classes.txt", "clap\nwave\n");
  test::write_text(dir / "manifest.csv",
                   "id,file,label,subject,repetition,start,end\n"
                   "# comments and blank lines are ignored\n\n"
                   "w1,rec.txt,wave,3,1,0,2\n\"c,1\",rec.txt,clap,4,2,3,5\n");
  const Dataset d = read_generic(dir.path());
  ASSERT_EQ(d.sequences.size(), 2u);
  EXPECT_EQ(d.class_names, (std::vector<std::string>{"clap", "wave"}));
  EXPECT_EQ(d.sequences[0].label, 1);
  EXPECT_EQ(d.sequences[1].id, "c,1");
  EXPECT_EQ(d.sequences[1].label, 0);
  EXPECT_EQ(d.sequences[1].repetition, 2);
  EXPECT_EQ(d.sequences[1].frames.rows(), 3);
  EXPECT_DOUBLE_EQ(d.sequences[1].frames(0, 0), 0.03);  // 3 cm
  EXPECT_DOUBLE_EQ(d.sequences[1].frames(0, 2), 2.0);
  test::write_text(dir / "manifest.csv", "id,file,label,subject\nz,rec.txt,jump,1\n");
  EXPECT_THROW(read_generic(dir.path()), DataError);  // not in classes.txt
}

}  // namespace
}  // namespace hgg
