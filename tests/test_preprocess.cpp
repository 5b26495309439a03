#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "hgg/io.h"
#include "hgg/preprocess.h"
#include "test_support.h"

namespace hgg {
namespace {

Eigen::Vector3d at(const Frames& f, Eigen::Index r, int j) {
  return {f(r, 3 * j), f(r, 3 * j + 1), f(r, 3 * j + 2)};
}

// The paper's construction (up reference = stomach) on a topology without a special up joint.
Topology paper_msr() {
  Topology t = msr_topology();
  t.ego_up = -1;
  return t;
}

Frames rigidly_moved(const Frames& f, const Eigen::Matrix3d& rot, const Eigen::Vector3d& shift) {
  Frames out(f.rows(), f.cols());
  for (Eigen::Index r = 0; r < f.rows(); ++r)
    for (int j = 0; j < f.cols() / 3; ++j) {
      const Eigen::Vector3d p = rot * at(f, r, j) + shift;
      out(r, 3 * j) = p.x();
      out(r, 3 * j + 1) = p.y();
      out(r, 3 * j + 2) = p.z();
    }
  return out;
}

TEST(EgoFrame, StomachAtOriginHipsOnTheYAxisLine) {
  const Topology t = paper_msr();
  const Frames f = test::msr_pose_sequence(20, 3, 0.03);
  const EgoResult e = to_ego_frame(f, t);
  ASSERT_EQ(e.frames.rows(), 20);
  EXPECT_EQ(e.dropped, 0);
  for (Eigen::Index r = 0; r < e.frames.rows(); ++r) {
    EXPECT_LT(at(e.frames, r, t.stomach).norm(), 1e-12);
    const Eigen::Vector3d l = at(e.frames, r, t.left_hip), rh = at(e.frames, r, t.right_hip);
    // Both hips on one line parallel to y_E, in the y-z plane, right hip on +y; the stomach
    // lies above that line on +z.
    EXPECT_NEAR(l.x(), 0, 1e-12);
    EXPECT_NEAR(rh.x(), 0, 1e-12);
    EXPECT_NEAR(l.z(), rh.z(), 1e-12);
    EXPECT_LT(l.z(), 0);
    EXPECT_GT(rh.y(), l.y());
  }
}

TEST(EgoFrame, IsAProperRotationOfEachFrame) {
  const Topology t = paper_msr();
  const Frames f = test::msr_pose_sequence(10, 5, 0.03);
  const EgoResult e = to_ego_frame(f, t);
  for (Eigen::Index r = 0; r < f.rows(); ++r) {
    // An isometry: all pairwise distances kept.
    for (int a = 0; a < 20; ++a)
      for (int b = a + 1; b < 20; ++b)
        EXPECT_NEAR((at(f, r, a) - at(f, r, b)).norm(),
                    (at(e.frames, r, a) - at(e.frames, r, b)).norm(), 1e-12);
    // Orientation kept (det +1, not a reflection): the sign of a triple product survives.
    auto triple = [&](const Frames& g) {
      const Eigen::Vector3d o = at(g, r, 6);
      return (at(g, r, 0) - o).cross(at(g, r, 1) - o).dot(at(g, r, 19) - o);
    };
    EXPECT_NEAR(triple(f), triple(e.frames), 1e-12);
  }
}

TEST(EgoFrame, InvariantToRigidMotionOfTheInput) {
  for (const Topology& t : {paper_msr(), msr_topology()}) {
    const Frames f = test::msr_pose_sequence(15, 11, 0.03);
    const Eigen::Matrix3d rot =
        (Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.3, 1, -0.2).normalized()) *
         Eigen::AngleAxisd(-0.4, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
    const Frames moved = rigidly_moved(f, rot, Eigen::Vector3d(4.0, -2.5, 7.0));
    const EgoResult a = to_ego_frame(f, t), b = to_ego_frame(moved, t);
    ASSERT_EQ(a.frames.rows(), b.frames.rows());
    EXPECT_LT((a.frames - b.frames).cwiseAbs().maxCoeff(), 1e-11);
    // Not trivially so: the input did change.
    EXPECT_GT((f - moved).cwiseAbs().maxCoeff(), 1.0);
  }
}

TEST(EgoFrame, SpineUpReferenceKeepsTheSpineInTheYzPlane) {
  const Topology t = msr_topology();  // ego_up = spine
  const Frames f = test::msr_pose_sequence(10, 13, 0.03);
  const EgoResult e = to_ego_frame(f, t);
  for (Eigen::Index r = 0; r < e.frames.rows(); ++r) {
    EXPECT_NEAR(at(e.frames, r, t.ego_up).x(), 0, 1e-12);
    EXPECT_GT(at(e.frames, r, t.ego_up).z(), 0);
  }
}

TEST(EgoFrame, DegenerateFramesAreDropped) {
  const Topology t = paper_msr();
  Frames f = test::msr_pose_sequence(5, 17);
  for (int c = 0; c < 3; ++c)
    f(2, 3 * t.right_hip + c) = f(2, 3 * t.left_hip + c);  // hips coincide
  const EgoResult e = to_ego_frame(f, t);
  EXPECT_EQ(e.dropped, 1);
  EXPECT_EQ(e.kept_rows, (std::vector<int>{0, 1, 3, 4}));
}

// A rotation of the scene about the world's vertical `up` by `angle`, about the point `pivot`.
Frames turned_about_vertical(const Frames& f, const Eigen::Vector3d& up, double angle,
                             const Eigen::Vector3d& shift) {
  return rigidly_moved(f, Eigen::AngleAxisd(angle, up.normalized()).toRotationMatrix(), shift);
}

TEST(HeadingFrame, KeepsTheVerticalCoordinateAndPutsTheHipsOnPlusX) {
  const Topology t = msr_topology();
  // A vertical that is not a sensor axis, as with a tilted camera.
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, 1, -0.2).normalized();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  for (int trial = 0; trial < 20; ++trial) {
    const Frames f = turned_about_vertical(test::msr_pose_sequence(12, 50 + trial, 0.03), up,
                                           angle(rng), Eigen::Vector3d(0.3 * trial, -1, 2));
    const EgoResult h = to_heading_frame(f, t, up);
    ASSERT_EQ(h.frames.rows(), 12);
    EXPECT_EQ(h.dropped, 0);
    for (Eigen::Index r = 0; r < f.rows(); ++r) {
      const Eigen::Vector3d origin = 0.5 * (at(f, r, t.left_hip) + at(f, r, t.right_hip));
      for (int j = 0; j < t.joint_count(); ++j) {
        // The vertical coordinate is the height above the hips' midpoint, untouched.
        EXPECT_NEAR(at(h.frames, r, j).y(), (at(f, r, j) - origin).dot(up), 1e-12);
        // Distances from the origin are kept (a rotation, no scaling).
        EXPECT_NEAR(at(h.frames, r, j).norm(), (at(f, r, j) - origin).norm(), 1e-12);
      }
      const Eigen::Vector3d hip = at(h.frames, r, t.right_hip) - at(h.frames, r, t.left_hip);
      EXPECT_GT(hip.x(), 0);           // left -> right along +x
      EXPECT_NEAR(hip.z(), 0, 1e-12);  // with nothing along the third axis
      EXPECT_NEAR((at(h.frames, r, t.left_hip) + at(h.frames, r, t.right_hip)).norm(), 0, 1e-12);
    }
  }
}

TEST(HeadingFrame, InvariantToARotationOfTheSceneAboutTheVertical) {
  const Topology t = utkinect_topology();
  const Eigen::Vector3d up = Eigen::Vector3d(-0.05, 1, 0.15).normalized();
  // A UTKinect-shaped skeleton: the MSR pose's joints in another order are still a skeleton
  // with hips and a neck; only the transform's invariance matters here.
  const Frames base = test::msr_pose_sequence(15, 3, 0.03);
  const EgoResult reference = to_heading_frame(base, t, up);
  ASSERT_EQ(reference.frames.rows(), 15);
  for (double angle : {0.3, -2.0, 3.1}) {
    const Frames moved = turned_about_vertical(base, up, angle, Eigen::Vector3d(1.5, 0.2, -0.7));
    const EgoResult h = to_heading_frame(moved, t, up);
    ASSERT_EQ(h.frames.rows(), reference.frames.rows());
    EXPECT_LT((h.frames - reference.frames).cwiseAbs().maxCoeff(), 1e-12) << angle;
  }
  // A tilt of the scene is not removed (unlike the ego frame): bending stays in the data.
  const Frames tilted =
      rigidly_moved(base, Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitX()).toRotationMatrix(),
                    Eigen::Vector3d::Zero());
  EXPECT_GT((to_heading_frame(tilted, t, up).frames - reference.frames).cwiseAbs().maxCoeff(),
            0.05);
}

TEST(Mirror, JointsPairByNameAndOthersAreTheirOwn) {
  for (const Topology& t : {msr_topology(), utkinect_topology(), florence_topology()}) {
    const std::vector<int> partner = mirror_partners(t);
    ASSERT_EQ(partner.size(), static_cast<std::size_t>(t.joint_count())) << t.name;
    EXPECT_EQ(partner[t.left_hip], t.right_hip) << t.name;
    for (int j = 0; j < t.joint_count(); ++j) {
      EXPECT_EQ(partner[partner[j]], j) << t.name;
      const std::string& name = t.joint_names[j];
      const bool sided =
          name.find("left") != std::string::npos || name.find("right") != std::string::npos;
      EXPECT_EQ(partner[j] != j, sided) << t.name << " " << name;
    }
  }
  Topology unnamed = msr_topology();
  for (int j = 0; j < unnamed.joint_count(); ++j) unnamed.joint_names[j] = "j" + std::to_string(j);
  try {
    mirror_partners(unnamed);
    FAIL() << "a topology without left/right names was mirrored";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no joint of topology"), std::string::npos) << e.what();
  }
}

// In the heading-aligned frame a mirror image is the original with x negated and each joint in
// its partner's place, wherever the subject stood and faced and however the camera was tilted;
// mirroring twice gives the original back.
TEST(Mirror, InTheHeadingFrameNegatesXAndSwapsThePartners) {
  const Topology t = msr_topology();
  const std::vector<int> partner = mirror_partners(t);
  const Eigen::Vector3d up = Eigen::Vector3d(0.1, 1, -0.2).normalized();
  for (int trial = 0; trial < 5; ++trial) {
    const Frames f = turned_about_vertical(test::msr_pose_sequence(10, 30 + trial, 0.03), up,
                                           0.7 * trial - 1.3, Eigen::Vector3d(0.2 * trial, -1, 2));
    const Frames m = mirror_frames(f, partner, up);
    EXPECT_LT((mirror_frames(m, partner, up) - f).cwiseAbs().maxCoeff(), 1e-12);
    const Frames a = to_heading_frame(f, t, up).frames, b = to_heading_frame(m, t, up).frames;
    ASSERT_EQ(a.rows(), b.rows());
    for (Eigen::Index r = 0; r < a.rows(); ++r)
      for (int j = 0; j < t.joint_count(); ++j) {
        const Eigen::Vector3d p = at(a, r, j), q = at(b, r, partner[j]);
        EXPECT_NEAR(q.x(), -p.x(), 1e-12);
        EXPECT_NEAR(q.y(), p.y(), 1e-12);
        EXPECT_NEAR(q.z(), p.z(), 1e-12);
      }
  }
  EXPECT_THROW(mirror_frames(Frames::Zero(2, 9), partner, up), std::invalid_argument);
  EXPECT_THROW(mirror_frames(Frames::Zero(2, 60), partner, Eigen::Vector3d::Zero()),
               std::invalid_argument);
}

// A standing pose whose arm on one side swings (amplitude `swing` metres in x and y).
Frames one_arm_swinging(const Topology& t, const std::string& side, double swing, unsigned seed) {
  Frames f = test::msr_pose_sequence(24, seed, 0.005);
  for (int j = 0; j < t.joint_count(); ++j) {
    const std::string& name = t.joint_names[j];
    if (name.find(side) == std::string::npos) continue;
    if (name.find("wrist") == std::string::npos && name.find("hand") == std::string::npos &&
        name.find("elbow") == std::string::npos)
      continue;
    for (Eigen::Index r = 0; r < f.rows(); ++r) {
      f(r, 3 * j) += swing * std::sin(0.5 * static_cast<double>(r));
      f(r, 3 * j + 1) += swing * std::cos(0.5 * static_cast<double>(r));
    }
  }
  return f;
}

// The side share is +-1 for one arm moving alone, changes sign with the mirror image, and does
// not see where the subject stands or faces.
TEST(CanonicalSide, TheShareOfTheLeftSideIsSignedAndInvariant) {
  const Topology t = msr_topology();
  const std::vector<int> partner = mirror_partners(t);
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  const Frames left = one_arm_swinging(t, "left", 0.2, 3),
               right = one_arm_swinging(t, "right", 0.2, 4);
  const double l = left_side_dominance(left, t, partner),
               r = left_side_dominance(right, t, partner);
  EXPECT_GT(l, 0.9);
  EXPECT_LT(r, -0.9);
  EXPECT_NEAR(left_side_dominance(mirror_frames(left, partner, up), t, partner), -l, 1e-9);
  const Frames moved = turned_about_vertical(left, up, 2.1, Eigen::Vector3d(1, 0.3, -2));
  EXPECT_NEAR(left_side_dominance(moved, t, partner), l, 1e-9);
  // Both arms alike: near 0; one frame: 0; a frame of NaN is skipped.
  const Frames both = one_arm_swinging(t, "right", 0.2, 5) + one_arm_swinging(t, "left", 0.2, 5) -
                      test::msr_pose_sequence(24, 5, 0.005);
  EXPECT_LT(std::abs(left_side_dominance(both, t, partner)), 0.05);
  EXPECT_EQ(left_side_dominance(left.topRows(1), t, partner), 0.0);
  Frames holed = left;
  holed(3, 7) = std::nan("");
  EXPECT_GT(left_side_dominance(holed, t, partner), 0.9);
  EXPECT_THROW(left_side_dominance(Frames::Zero(3, 9), t, partner), std::invalid_argument);
}

// canonical_side: a left-armed sequence comes out as its mirror image would without it (and
// says so); a right-armed one and a two-armed one as they were; the margin decides.
TEST(CanonicalSide, MirrorsTheSequencesWhoseLeftSideDominates) {
  const Topology t = msr_topology();
  const std::vector<int> partner = mirror_partners(t);
  PreprocessParams plain;
  plain.frame = BodyFrame::heading;
  plain.scale = ScaleMode::body;
  PreprocessParams side = plain;
  side.canonical_side = true;
  const Frames left = one_arm_swinging(t, "left", 0.2, 7),
               right = one_arm_swinging(t, "right", 0.2, 8);
  std::vector<const Frames*> training{&left, &right};
  Preprocessor p0(t, plain), p1(t, side);
  p0.fit(training);
  p1.fit(training);
  const Preprocessed a = p1.transform(left);
  EXPECT_TRUE(a.mirrored);
  const Eigen::Vector3d up(p1.stats().vertical[0], p1.stats().vertical[1], p1.stats().vertical[2]);
  EXPECT_LT(
      (a.features - p0.transform(mirror_frames(left, partner, up)).features).cwiseAbs().maxCoeff(),
      1e-12);
  const Preprocessed b = p1.transform(right);
  EXPECT_FALSE(b.mirrored);
  EXPECT_EQ(b.features, p0.transform(right).features);
  EXPECT_FALSE(p0.transform(left).mirrored);
  // A left arm swinging 1.5 times as far as the right (variances 2.25 : 1, a share of 1.25 /
  // 3.25 = 0.38): past the default margin of 1/3 it is mirrored, under a margin of 0.5 not.
  const Frames uneven = one_arm_swinging(t, "left", 0.15, 9) +
                        one_arm_swinging(t, "right", 0.1, 9) -
                        test::msr_pose_sequence(24, 9, 0.005);
  const double share = left_side_dominance(uneven, t, partner);
  ASSERT_GT(share, 1.0 / 3.0);
  ASSERT_LT(share, 0.5);
  EXPECT_TRUE(p1.transform(uneven).mirrored);
  side.side_margin = 0.5;
  Preprocessor p2(t, side);
  p2.fit(training);
  EXPECT_FALSE(p2.transform(uneven).mirrored);
}

TEST(CanonicalSide, BadSettingsAreRefusedByName) {
  PreprocessParams p;
  p.canonical_side = true;
  for (const double margin : {-0.1, 1.0, std::nan("")}) {
    p.side_margin = margin;
    try {
      Preprocessor(msr_topology(), p);
      FAIL() << margin;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("side_margin"), std::string::npos) << e.what();
    }
  }
  p.side_margin = 0.25;
  // A topology without sides: nothing to mirror, every sequence as it was.
  Topology unnamed = msr_topology();
  for (int j = 0; j < unnamed.joint_count(); ++j) unnamed.joint_names[j] = "j" + std::to_string(j);
  EXPECT_FALSE(has_sides(unnamed));
  EXPECT_TRUE(has_sides(msr_topology()));
  Preprocessor sideless(unnamed, p);
  EXPECT_FALSE(sideless.sided());
  const Frames left = one_arm_swinging(msr_topology(), "left", 0.2, 11);
  const std::vector<const Frames*> training{&left};
  sideless.fit(training);
  Preprocessor plain(unnamed, PreprocessParams{});
  plain.fit(training);
  EXPECT_FALSE(sideless.transform(left).mirrored);
  EXPECT_EQ(sideless.transform(left).features, plain.transform(left).features);
  // Sides that pair ambiguously are an error that names the setting.
  Topology ambiguous = msr_topology();
  ambiguous.joint_names[0] = "left_left_x";
  try {
    Preprocessor(ambiguous, p);
    FAIL() << "an ambiguous pairing was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("canonical_side"), std::string::npos) << e.what();
  }
}

TEST(HeadingFrame, HipsOnTheVerticalAreDroppedAndCounted) {
  const Topology t = msr_topology();
  Frames f = test::msr_pose_sequence(6, 9, 0.0);
  // Frames 2 and 4: the right hip straight above the left one.
  for (int r : {2, 4}) {
    f(r, 3 * t.right_hip) = f(r, 3 * t.left_hip);
    f(r, 3 * t.right_hip + 2) = f(r, 3 * t.left_hip + 2);
  }
  const EgoResult h = to_heading_frame(f, t, Eigen::Vector3d::UnitY());
  EXPECT_EQ(h.dropped, 2);
  EXPECT_EQ(h.kept_rows, (std::vector<int>{0, 1, 3, 5}));
  std::vector<const Frames*> seqs{&f};
  EXPECT_EQ(heading_diagnostics(seqs, t).degenerate, 2u);
  EXPECT_THROW(to_heading_frame(f, t, Eigen::Vector3d::Zero()), std::invalid_argument);
}

TEST(HeadingFrame, VerticalIsEstimatedFromTrainingFramesWhenTheTopologyGivesNone) {
  Topology t = msr_topology();
  const Eigen::Vector3d up = Eigen::Vector3d(0.2, 1, -0.1).normalized();
  // Upright skeletons (y up) seen by a camera tilted so that the world's up is `up`.
  const Eigen::Matrix3d tilt =
      Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitY(), up).toRotationMatrix();
  std::vector<Frames> train;
  for (unsigned k = 0; k < 4; ++k)
    train.push_back(
        rigidly_moved(test::msr_pose_sequence(20, 70 + k, 0.01), tilt, Eigen::Vector3d::Zero()));
  std::vector<const Frames*> ptrs;
  for (const auto& f : train) ptrs.push_back(&f);
  const Eigen::Vector3d estimate = estimate_vertical(ptrs, t);
  // The pose's neck is 0.50 m above and 0.05 m in front of the hips' midpoint: 5.7 deg off.
  EXPECT_LT(std::acos(std::clamp(estimate.dot(up), -1.0, 1.0)) * 180 / M_PI, 7.0);
  PreprocessParams params;
  params.frame = BodyFrame::heading;
  params.scale = ScaleMode::body;
  params.vertical_snap_deg = 5;  // the camera is 13 deg off level: no axis is near enough
  Preprocessor pre(t, params);
  pre.fit(ptrs);
  ASSERT_EQ(pre.stats().vertical.size(), 3u);
  EXPECT_NEAR(
      Eigen::Vector3d(pre.stats().vertical[0], pre.stats().vertical[1], pre.stats().vertical[2])
          .dot(estimate),
      1.0, 1e-12);
  // Body scale: every sequence has size 1 afterwards, whatever its size before.
  const Frames larger = train[0] * 1.7;
  EXPECT_NEAR(body_size(pre.transform(larger).features, t), 1.0, 1e-12);
  EXPECT_NEAR(body_size(pre.transform(train[1]).features, t), 1.0, 1e-12);
  // With the default 20 deg the estimate snaps to the sensor's +y.
  params.vertical_snap_deg = 20;
  Preprocessor snapped(t, params);
  snapped.fit(ptrs);
  EXPECT_EQ(snapped.stats().vertical, (std::vector<double>{0, 1, 0}));
  EXPECT_EQ(snap_vertical(Eigen::Vector3d(0, -0.1, 0.995).normalized(), 20),
            Eigen::Vector3d::UnitZ());
  EXPECT_EQ(snap_vertical(Eigen::Vector3d(0, -1, 0), 0), Eigen::Vector3d(0, -1, 0));
  const Eigen::Vector3d diagonal = Eigen::Vector3d(1, 1, 0).normalized();
  EXPECT_EQ(snap_vertical(diagonal, 20), diagonal);
  // A vertical the topology gives is used as it is.
  t.vertical = {0, 2, 0};
  Preprocessor given(t, params);
  given.fit(ptrs);
  EXPECT_EQ(given.stats().vertical, (std::vector<double>{0, 1, 0}));
  // The stored statistics rebuild the same preprocessor; without the vertical, none.
  Preprocessor again(msr_topology(), params, pre.stats());
  EXPECT_EQ(again.transform(train[2]).features, pre.transform(train[2]).features);
  PreprocessStats missing = pre.stats();
  missing.vertical.clear();
  EXPECT_THROW(Preprocessor(msr_topology(), params, missing), std::invalid_argument);
}

TEST(HeadingFrame, CameraFrameKeepsTheSensorsCoordinates) {
  PreprocessParams params;
  params.frame = BodyFrame::camera;
  params.scale = ScaleMode::none;
  Preprocessor pre(msr_topology(), params);
  const Frames f = test::msr_pose_sequence(5, 2, 0.02);
  pre.fit({&f});
  EXPECT_EQ(pre.transform(f).features, f);
  EXPECT_EQ(parse_body_frame("heading"), BodyFrame::heading);
  EXPECT_THROW(parse_body_frame("torso"), std::invalid_argument);
  EXPECT_EQ(parse_scale_mode("body"), ScaleMode::body);
  EXPECT_THROW(parse_scale_mode("bones"), std::invalid_argument);
}

TEST(LinkScaling, EveryBoneGetsItsReferenceLengthAndKeepsItsDirection) {
  const Topology t = msr_topology();
  const Frames f = test::msr_pose_sequence(8, 19, 0.03);
  const BoneTree tree = bone_tree(t);
  std::vector<double> lengths(20, 0.0);
  for (int j = 0; j < 20; ++j)
    if (tree.parent[j] >= 0) lengths[j] = 0.1 + 0.01 * j;
  const Frames s = scale_links(f, t, lengths);
  for (Eigen::Index r = 0; r < f.rows(); ++r) {
    EXPECT_EQ(at(s, r, t.stomach), at(f, r, t.stomach));  // the root stays
    for (int j = 0; j < 20; ++j) {
      const int p = tree.parent[j];
      if (p < 0) continue;
      const Eigen::Vector3d before = at(f, r, j) - at(f, r, p), after = at(s, r, j) - at(s, r, p);
      EXPECT_NEAR(after.norm(), lengths[j], 1e-12);
      EXPECT_NEAR(after.normalized().dot(before.normalized()), 1.0, 1e-12);
    }
  }
}

TEST(LinkScaling, MeanBoneLengthsOfKnownSkeletons) {
  const Topology t = msr_topology();
  const Frames a = test::msr_pose_sequence(1, 1, 0.0);
  Frames b = a * 2.0;  // every bone twice as long
  const auto la = mean_bone_lengths({&a}, t);
  const auto lab = mean_bone_lengths({&a, &b}, t);
  EXPECT_EQ(la[t.stomach], 0.0);
  for (int j = 0; j < 20; ++j) EXPECT_NEAR(lab[j], 1.5 * la[j], 1e-12);
  // Spine -> hip centre in the pose: (0, 0.25, 2.5) - (0, 0.02, 2.55).
  EXPECT_NEAR(la[3], std::hypot(0.23, 0.05), 1e-12);
}

// A sequence in which only the given part's joints move.
Frames moving(const Topology& t, BodyPart part, int frames) {
  Frames f = test::msr_pose_sequence(1, 23, 0.0).replicate(frames, 1);
  for (int r = 0; r < frames; ++r)
    for (int j : t.parts[static_cast<int>(part)]) f(r, 3 * j + 1) += 0.05 * std::sin(0.7 * r);
  return f;
}

TEST(Attention, PicksThePartThatMoves) {
  const Topology t = msr_topology();
  for (BodyPart p : {BodyPart::left_arm, BodyPart::right_leg, BodyPart::torso}) {
    const Frames f = moving(t, p, 12);
    EXPECT_EQ(most_moving_part(f, t), p);
    const auto m = part_movement(f, t);
    for (int q = 0; q < kBodyPartCount; ++q)
      if (q != static_cast<int>(p)) EXPECT_EQ(m[q], 0.0);
    BodyPart chosen;
    const Frames part = apply_attention(f, t, AttentionMode::part, &chosen);
    EXPECT_EQ(chosen, p);
    ASSERT_EQ(part.cols(), 12);
    const auto& joints = t.parts[static_cast<int>(p)];
    for (Eigen::Index r = 0; r < f.rows(); ++r)
      for (std::size_t k = 0; k < joints.size(); ++k)
        EXPECT_EQ(at(part, r, static_cast<int>(k)), at(f, r, joints[k]));
  }
}

TEST(Attention, MaskHoldsOtherPartsAtTheFirstFrame) {
  const Topology t = msr_topology();
  Frames f = moving(t, BodyPart::right_arm, 10);
  f += test::msr_pose_sequence(10, 29, 0.001) - test::msr_pose_sequence(1, 1, 0.0).replicate(10, 1);
  const Frames m = apply_attention(f, t, AttentionMode::mask);
  ASSERT_EQ(m.cols(), 60);
  for (Eigen::Index r = 0; r < f.rows(); ++r)
    for (int j = 0; j < 20; ++j) {
      const bool attended = std::count(t.parts[2].begin(), t.parts[2].end(), j) > 0;
      EXPECT_EQ(at(m, r, j), attended ? at(f, r, j) : at(f, 0, j)) << r << " " << j;
    }
  EXPECT_EQ(apply_attention(f, t, AttentionMode::none), f);
}

TEST(Attention, PartModeNeedsEqualPartSizes) {
  Topology t = florence_topology();
  t.parts[0] = {0, 1};
  t.parts[3].push_back(2);
  EXPECT_THROW(apply_attention(Frames::Zero(3, 45), t, AttentionMode::part), std::invalid_argument);
  EXPECT_THROW(parse_attention_mode("all"), std::invalid_argument);
}

TEST(Dynamics, VelocityAndAccelerationOfAKnownSequence) {
  Frames p(5, 2);
  for (int t = 0; t < 5; ++t) {
    p(t, 0) = t * t;    // v = 0 1 3 5 7, a = 0 0 2 2 2
    p(t, 1) = 3.0 * t;  // v = 0 3 3 3 3, a = 0 0 0 0 0
  }
  const Frames d = add_dynamics(p, 2, 10.0, 100.0);
  ASSERT_EQ(d.cols(), 6);
  const double v0[] = {0, 1, 3, 5, 7}, a0[] = {0, 0, 2, 2, 2}, v1[] = {0, 3, 3, 3, 3};
  for (int t = 0; t < 5; ++t) {
    EXPECT_EQ(d(t, 0), p(t, 0));
    EXPECT_EQ(d(t, 2), 10.0 * v0[t]);
    EXPECT_EQ(d(t, 3), 10.0 * v1[t]);
    EXPECT_EQ(d(t, 4), 100.0 * a0[t]);
    EXPECT_EQ(d(t, 5), 0.0);
  }
  EXPECT_EQ(add_dynamics(p, 0, 1, 1), p);
  EXPECT_EQ(add_dynamics(p, 1, 1, 1).cols(), 4);
  EXPECT_THROW(add_dynamics(p, 3, 1, 1), std::invalid_argument);
}

TEST(Preprocessor, FitsStatisticsOnTrainingOnlyAndStandardises) {
  const Topology t = msr_topology();
  PreprocessParams params;
  params.dynamics_order = 1;
  params.standardise = true;
  params.attention = AttentionMode::mask;
  Preprocessor pre(t, params);
  std::vector<Frames> train{test::msr_pose_sequence(30, 31, 0.02),
                            test::msr_pose_sequence(25, 37, 0.02)};
  const Frames unseen = test::msr_pose_sequence(20, 41, 0.05) * 1.3;
  pre.fit({&train[0], &train[1]});
  const PreprocessStats stats = pre.stats();
  EXPECT_EQ(stats.bone_lengths.size(), 20u);
  EXPECT_EQ(pre.feature_count(), 120);
  EXPECT_EQ(static_cast<int>(stats.feature_mean.size()), 120);
  // Transforming other data never changes what was learned.
  (void)pre.transform(unseen);
  EXPECT_EQ(pre.stats(), stats);
  // On the training features the non-constant columns are standardised.
  Eigen::ArrayXd sum = Eigen::ArrayXd::Zero(120), sq = Eigen::ArrayXd::Zero(120);
  double n = 0;
  for (const auto& f : train) {
    const Frames x = pre.transform(f).features;
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      sum += x.row(r).transpose().array();
      sq += x.row(r).transpose().array().square();
      ++n;
    }
  }
  int standardised = 0;
  for (int c = 0; c < 120; ++c) {
    EXPECT_NEAR(sum[c] / n, 0.0, 1e-9) << c;
    const double var = sq[c] / n - (sum[c] / n) * (sum[c] / n);
    if (var > 1e-6) {
      EXPECT_NEAR(var, 1.0, 1e-9) << c;
      ++standardised;
    }
  }
  EXPECT_GT(standardised, 60);
  // The same statistics rebuild an identical preprocessor.
  Preprocessor again(t, params, stats);
  EXPECT_EQ(again.transform(unseen).features, pre.transform(unseen).features);
  // Scaling gives the unseen (1.3x larger) skeleton the training bone lengths.
  PreprocessParams geometric_only;
  Preprocessor scaler(t, geometric_only);
  scaler.fit({&train[0], &train[1]});
  const Frames scaled = scaler.transform(unseen).features;
  const BoneTree tree = bone_tree(t);
  for (int j = 0; j < 20; ++j)
    if (tree.parent[j] >= 0)
      EXPECT_NEAR((at(scaled, 0, j) - at(scaled, 0, tree.parent[j])).norm(),
                  scaler.stats().bone_lengths[j], 1e-12);
}

TEST(Preprocessor, RejectsBadParameters) {
  PreprocessParams p;
  p.dynamics_order = 4;
  EXPECT_THROW(Preprocessor(msr_topology(), p), std::invalid_argument);
  p.dynamics_order = 0;
  Preprocessor pre(msr_topology(), p);
  EXPECT_THROW(pre.transform(Frames::Zero(3, 60)), std::logic_error);  // not fitted
  EXPECT_THROW(pre.fit({}), std::invalid_argument);
  const Frames wrong = Frames::Zero(3, 45);
  EXPECT_THROW(pre.fit({&wrong}), std::invalid_argument);
}

// `make` throws std::invalid_argument whose message holds `name`.
template <class F>
void refused_naming(F&& make, const std::string& name) {
  try {
    make();
    ADD_FAILURE() << "not refused: " << name;
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

// Positions (20 MSR joints) where the right hand swings far, the left hand a little, the hip
// centre never moves and every other joint jitters.
Frames swinging_hands(int frames, unsigned seed) {
  Frames f = test::msr_pose_sequence(frames, seed, 0.01);
  for (int r = 0; r < frames; ++r) {
    f(r, 3 * 12) += 0.4 * std::sin(0.3 * r);      // right hand
    f(r, 3 * 11 + 1) += 0.1 * std::cos(0.2 * r);  // left hand
    f(r, 3 * 6) = 0.0;                            // the hip centre: still
    f(r, 3 * 6 + 1) = 0.02;
    f(r, 3 * 6 + 2) = 2.55;
  }
  return f;
}

// Each joint's mean squared distance from its mean position over the rows of `frames`.
std::vector<double> joint_variances(const std::vector<Frames>& frames) {
  std::vector<double> v(20, 0.0);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(20, 3);
  double n = 0;
  for (const Frames& f : frames)
    for (Eigen::Index r = 0; r < f.rows(); ++r, ++n)
      for (int j = 0; j < 20; ++j) {
        sum.row(j) += f.row(r).segment<3>(3 * j);
        v[j] += f.row(r).segment<3>(3 * j).squaredNorm();
      }
  for (int j = 0; j < 20; ++j) v[j] = v[j] / n - (sum.row(j) / n).squaredNorm();
  return v;
}

TEST(JointWeights, SpreadToThePowerMirrorPartnersAlikeTotalVarianceKept) {
  const Topology t = msr_topology();
  const std::vector<Frames> train{swinging_hands(40, 3), swinging_hands(30, 5)};
  const std::vector<double> v = joint_variances(train);
  const std::vector<int> partner = mirror_partners(t);
  for (const double power : {0.5, 1.0, 2.0}) {
    const std::vector<double> w = variance_joint_weights({&train[0], &train[1]}, t, power);
    ASSERT_EQ(w.size(), 20u);
    double total = 0, weighted = 0;
    for (int j = 0; j < 20; ++j) {
      const double both = 0.5 * (v[j] + v[partner[j]]);
      EXPECT_EQ(w[j], w[partner[j]]) << j;  // a sequence and its mirror image alike
      total += v[j];
      weighted += w[j] * w[j] * both;
    }
    EXPECT_NEAR(weighted, total, 1e-9 * total) << power;
    EXPECT_EQ(w[6], 0.0);  // the still hip centre
    // The hands (a pair) outweigh the spine and the head (their own partners), in proportion
    // to the spread to the power.
    EXPECT_GT(w[12], 3 * w[3]);
    EXPECT_NEAR(w[3] / w[19], std::pow(v[3] / v[19], power / 2), 1e-9);
    EXPECT_NEAR(w[12] / w[3], std::pow(0.5 * (v[11] + v[12]) / v[3], power / 2), 1e-9);
  }
  // A row with a value that is not finite is skipped.
  Frames holed = train[1];
  holed.conservativeResize(holed.rows() + 1, Eigen::NoChange);
  holed.row(holed.rows() - 1).setConstant(std::numeric_limits<double>::quiet_NaN());
  EXPECT_EQ(variance_joint_weights({&train[0], &holed}, t, 1),
            variance_joint_weights({&train[0], &train[1]}, t, 1));
  // Refusals: a power that is not positive and finite, no row, nothing moving, wrong columns.
  for (const double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()})
    EXPECT_THROW(variance_joint_weights({&train[0]}, t, bad), std::invalid_argument);
  const Frames none(0, 60), still = Frames::Ones(5, 60), narrow = Frames::Zero(3, 45);
  EXPECT_THROW(variance_joint_weights({&none}, t, 1), std::invalid_argument);
  EXPECT_THROW(variance_joint_weights({&still}, t, 1), std::invalid_argument);
  EXPECT_THROW(variance_joint_weights({&narrow}, t, 1), std::invalid_argument);
}

TEST(Preprocessor, JointWeightsAreLearnedOnTrainingFramesAndMultiplyEachJoint) {
  const Topology t = msr_topology();
  const std::vector<Frames> train{swinging_hands(40, 7), swinging_hands(35, 9)};
  const Frames unseen = swinging_hands(25, 11) * 1.2;
  PreprocessParams plain;
  plain.frame = BodyFrame::heading;
  plain.scale = ScaleMode::body;
  PreprocessParams weighed = plain;
  weighed.joint_weight_power = 1;
  Preprocessor a(t, plain), b(t, weighed);
  a.fit({&train[0], &train[1]});
  b.fit({&train[0], &train[1]});
  EXPECT_TRUE(a.stats().joint_weights.empty());
  // The weights are those of the training frames' positions after the frame and scaling
  // steps, and the features are those positions times them, joint by joint.
  const std::vector<Frames> positions{a.transform(train[0]).features,
                                      a.transform(train[1]).features};
  const std::vector<double> w = variance_joint_weights({&positions[0], &positions[1]}, t, 1);
  EXPECT_EQ(b.stats().joint_weights, w);
  const Frames x = a.transform(unseen).features, y = b.transform(unseen).features;
  ASSERT_EQ(y.rows(), x.rows());
  for (int j = 0; j < 20; ++j)
    EXPECT_LT((y.middleCols(3 * j, 3) - w[j] * x.middleCols(3 * j, 3)).cwiseAbs().maxCoeff(), 1e-12)
        << j;
  // Transforming other data never changes what was learned; the statistics rebuild it; the
  // stream's two steps give the same features.
  EXPECT_EQ(b.stats().joint_weights, w);
  const Preprocessor again(t, weighed, b.stats());
  EXPECT_EQ(again.transform(unseen).features, y);
  EgoResult framed = b.in_frame(unseen);
  const double size = body_size(framed.frames, t);
  EXPECT_LT((b.in_stream(std::move(framed), size).features - y).cwiseAbs().maxCoeff(), 1e-12);
  // Statistics that do not fit are refused by name: too few weights, a negative one, weights
  // the parameters do not ask for; and a power outside [0, 4].
  PreprocessStats short_stats = b.stats();
  short_stats.joint_weights.pop_back();
  refused_naming([&] { Preprocessor(t, weighed, short_stats); }, "joint weights");
  PreprocessStats negative = b.stats();
  negative.joint_weights[2] = -1;
  refused_naming([&] { Preprocessor(t, weighed, negative); }, "joint weight");
  refused_naming([&] { Preprocessor(t, plain, b.stats()); }, "joint_weight_power");
  for (const double bad : {-0.5, 4.5, std::numeric_limits<double>::quiet_NaN()}) {
    PreprocessParams p = weighed;
    p.joint_weight_power = bad;
    refused_naming([&] { Preprocessor(t, p); }, "joint_weight_power");
  }
}

TEST(EgoDiagnosticsOnRealData, MsrStomachAxisPointsAlongDepthSpineAxisIsUpright) {
  HGG_REQUIRE_REAL_DATA();
  const Dataset d = load_dataset({"msr", test::data_root()});
  std::vector<const Frames*> frames;
  for (const auto& s : d.sequences) frames.push_back(&s.frames);
  const EgoDiagnostics spine = ego_diagnostics(frames, d.topology);
  const EgoDiagnostics paper = ego_diagnostics(frames, paper_msr());
  // The measurement behind MSR's ego_up = spine (docs/PREPROCESSING.md).
  EXPECT_GT(paper.median_tilt_deg, 60.0);
  EXPECT_LT(spine.median_tilt_deg, 15.0);
  EXPECT_LT(spine.median_axis_jitter_deg, paper.median_axis_jitter_deg);
  EXPECT_EQ(spine.frames, 22365u);
}

TEST(HeadingDiagnosticsOnRealData, EstimatedVerticalIsNearTheSensorsUpAxis) {
  HGG_REQUIRE_REAL_DATA();
  // Measured (docs/PREPROCESSING.md): estimates 7.6-10.5 deg from +y, snapped to +y; no
  // degenerate frame.
  for (const char* name : {"msr", "utkinect", "florence"}) {
    const Dataset d = load_dataset({name, test::data_root()});
    std::vector<const Frames*> frames;
    for (const auto& s : d.sequences) frames.push_back(&s.frames);
    const HeadingDiagnostics h = heading_diagnostics(frames, d.topology);
    EXPECT_TRUE(h.estimated) << name;
    EXPECT_GT(h.vertical_tilt_deg, 5.0) << name;  // the mean trunk leans
    EXPECT_LT(h.vertical_tilt_deg, 15.0) << name;
    EXPECT_GT(h.estimate.y(), 0.95) << name;
    EXPECT_TRUE(h.snapped) << name;
    EXPECT_EQ(h.vertical, Eigen::Vector3d::UnitY()) << name;
    EXPECT_EQ(h.degenerate, 0u) << name;
    EXPECT_GT(h.median_body_size, 0.3) << name;
    EXPECT_LT(h.median_body_size, 0.6) << name;
  }
}

}  // namespace
}  // namespace hgg
