// The readers on the real shared datasets: counts from ../shared/datasets/README.md.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

#include "hgg/io.h"
#include "test_support.h"

namespace hgg {
namespace {

const Sequence* find(const Dataset& d, const std::string& id) {
  for (const auto& s : d.sequences)
    if (s.id == id) return &s;
  return nullptr;
}
int count_drops(const Dataset& d, DropRecord::Kind kind, const std::string& reason) {
  return static_cast<int>(std::count_if(d.drops.begin(), d.drops.end(), [&](const DropRecord& r) {
    return r.kind == kind && r.reason == reason;
  }));
}

class RealData : public ::testing::Test {
 protected:
  void SetUp() override { HGG_REQUIRE_REAL_DATA(); }
};

TEST_F(RealData, MsrCountsAndDefects) {
  const Dataset d = load_dataset({"msr", test::data_root()});
  EXPECT_EQ(d.files_read, 567);
  EXPECT_EQ(d.sequences.size(), 566u);
  EXPECT_EQ(d.class_names.size(), 20u);
  EXPECT_EQ(find(d, "a13_s09_e02"), nullptr);  // all zeros
  EXPECT_EQ(count_drops(d, DropRecord::Kind::sequence_skipped, "too few frames"), 1);
  // 18 files with a zero run, a13_s09_e03's tail, and the all-zero a13_s09_e02.
  EXPECT_EQ(count_drops(d, DropRecord::Kind::frames_dropped, "all-zero frame"), 20);
  const Sequence* tail = find(d, "a13_s09_e03");
  ASSERT_NE(tail, nullptr);
  EXPECT_EQ(tail->frames.rows(), 196);
  const Sequence* gap = find(d, "a07_s04_e01");  // frames 0-35 of 45 are zero
  ASSERT_NE(gap, nullptr);
  EXPECT_EQ(gap->frames.rows(), 9);
  EXPECT_EQ(gap->source_frames.front(), 36);
  std::map<int, int> per_action, per_subject;
  for (const auto& s : d.sequences) {
    ++per_action[s.label + 1];
    ++per_subject[s.subject];
    EXPECT_EQ(s.frames.cols(), 60);
    EXPECT_TRUE(s.frames.allFinite());
  }
  EXPECT_EQ(per_action[1], 27);
  EXPECT_EQ(per_action[15], 20);
  EXPECT_EQ(per_action[13], 29);  // 30 minus the all-zero a13_s09_e02
  EXPECT_EQ(per_subject[4], 38);
  // First row of a01_s01_e01, left shoulder: -0.371736 0.371031 2.674849.
  const Sequence* first = find(d, "a01_s01_e01");
  ASSERT_NE(first, nullptr);
  EXPECT_DOUBLE_EQ(first->frames(0, 0), -0.371736);
  EXPECT_DOUBLE_EQ(first->frames(0, 2), 2.674849);
}

TEST_F(RealData, MsrSubsets) {
  const Dataset d = load_dataset({"msr", test::data_root()});
  const auto list = read_msr_cvpr12_list(dataset_directory("msr", test::data_root()));
  EXPECT_EQ(list.size(), 557u);
  const Dataset cvpr = select_subset(d, "cvpr12", list);
  EXPECT_EQ(cvpr.sequences.size(), 557u);
  const Dataset p1 = select_subset(d, "P1");
  std::set<int> labels;
  for (const auto& s : p1.sequences) labels.insert(s.label + 1);
  EXPECT_EQ(labels, (std::set<int>{10, 11, 12, 13, 14, 15, 16, 18, 19, 20}));
  EXPECT_EQ(p1.sequences.size(), 30u * 9 + 20 - 1);  // a15 has 20, a13 lost one
  // The skipped a13_s09_e02 belongs to P1 (action 13) and stays in its report.
  EXPECT_EQ(count_drops(p1, DropRecord::Kind::sequence_skipped, "too few frames"), 1);
  const Dataset as1 = select_subset(d, "AS1");
  labels.clear();
  for (const auto& s : as1.sequences) labels.insert(s.label + 1);
  EXPECT_EQ(labels, (std::set<int>{2, 3, 5, 6, 10, 13, 18, 20}));
  EXPECT_EQ(
      count_drops(select_subset(d, "AS2"), DropRecord::Kind::sequence_skipped, "too few frames"),
      0);
  EXPECT_EQ(select_subset(d, "1,3-4").sequences.size(), 27u + 27 + 26);
  EXPECT_EQ(select_subset(d, "P2").sequences.size(), 566u);
  EXPECT_THROW(select_subset(d, "P9"), std::invalid_argument);
  EXPECT_THROW(select_subset(d, "0,3"), std::invalid_argument);
  EXPECT_THROW(select_subset(d, "21"), std::invalid_argument);
}

TEST_F(RealData, MsrScreenVariantDropsSentinels) {
  const Dataset d = load_dataset({"msr-screen", test::data_root()});
  EXPECT_EQ(d.files_read, 567);
  EXPECT_EQ(d.sequences.size(), 566u);
  EXPECT_EQ(count_drops(d, DropRecord::Kind::frames_dropped, "sentinel value"), 20);
  for (const auto& s : d.sequences) EXPECT_LT(s.frames.cwiseAbs().maxCoeff(), 1e9) << s.id;
  // Same 196 valid frames of a13_s09_e03 as the real-world file.
  EXPECT_EQ(find(d, "a13_s09_e03")->frames.rows(), 196);
}

TEST_F(RealData, UtkinectCountsAndDefects) {
  const Dataset d = load_dataset({"utkinect", test::data_root()});
  EXPECT_EQ(d.files_read, 200);
  EXPECT_EQ(d.sequences.size(), 199u);
  EXPECT_EQ(find(d, "s10_e02_carry"), nullptr);
  EXPECT_EQ(count_drops(d, DropRecord::Kind::sequence_skipped, "unlabelled segment"), 1);
  EXPECT_EQ(count_drops(d, DropRecord::Kind::frames_dropped, "repeated frame number"), 67);
  EXPECT_EQ(count_drops(d, DropRecord::Kind::note, "label boundary absent from file"), 4);
  EXPECT_EQ(count_drops(d, DropRecord::Kind::note, "overlapping segments"), 3);
  std::size_t min_frames = 1000, max_frames = 0;
  for (const auto& s : d.sequences) {
    min_frames = std::min<std::size_t>(min_frames, s.frames.rows());
    max_frames = std::max<std::size_t>(max_frames, s.frames.rows());
    // Frame numbers strictly increase: repeated numbers were dropped.
    for (std::size_t i = 1; i < s.source_frames.size(); ++i)
      ASSERT_LT(s.source_frames[i - 1], s.source_frames[i]) << s.id;
  }
  EXPECT_EQ(min_frames, 5u);  // unique frame numbers per segment: min 5, max 170
  EXPECT_EQ(max_frames, 170u);
  const Sequence* push = find(d, "s03_e01_push");
  ASSERT_NE(push, nullptr);
  EXPECT_EQ(push->source_frames.front(), 2556);
}

TEST_F(RealData, UtkinectModifiedLabelFile) {
  const Dataset d =
      load_dataset({"utkinect", test::data_root(), "all", "actionLabel_modified.txt"});
  EXPECT_EQ(d.sequences.size(), 199u);
  const Sequence* push = find(d, "s03_e01_push");
  ASSERT_NE(push, nullptr);
  EXPECT_EQ(push->source_frames.front(), 3556);
  EXPECT_LE(push->frames.rows(), 114);
}

TEST_F(RealData, FlorenceCountsAndUnits) {
  const Dataset d = load_dataset({"florence", test::data_root()});
  EXPECT_EQ(d.files_read, 215);
  EXPECT_EQ(d.sequences.size(), 215u);
  EXPECT_TRUE(d.drops.empty());
  std::map<int, int> per_action;
  std::size_t frames = 0;
  for (const auto& s : d.sequences) {
    ++per_action[s.label + 1];
    frames += s.frames.rows();
    // Depth 2156-3553 mm in the file: metres in memory.
    for (Eigen::Index r = 0; r < s.frames.rows(); ++r) {
      ASSERT_GT(s.frames(r, 2), 2.0);
      ASSERT_LT(s.frames(r, 2), 3.6);
    }
  }
  EXPECT_EQ(frames, 3802u);
  EXPECT_EQ(per_action[1], 24);
  EXPECT_EQ(per_action[9], 30);
}

}  // namespace
}  // namespace hgg
