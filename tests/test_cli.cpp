// The CLI, run in-process: outputs, exit statuses, and refusal of bad parameters.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "cli.h"
#include "hgg/io.h"
#include "test_support.h"

namespace hgg {
namespace {

using test::TempDir;

using Result = test::CliResult;
using test::hgg_run;
std::string data() { return test::data_root().string(); }

TEST(Cli, HelpAndUsageErrors) {
  Result r = hgg_run({"--help"});
  EXPECT_EQ(r.status, 0);
  EXPECT_NE(r.out.find("inspect"), std::string::npos);
  EXPECT_NE(r.out.find("preprocess"), std::string::npos);
  EXPECT_EQ(hgg_run({}).status, 2);                                    // no subcommand
  EXPECT_EQ(hgg_run({"inspect"}).status, 2);                           // --dataset missing
  EXPECT_EQ(hgg_run({"inspect", "--dataset", "kinetics"}).status, 2);  // unknown dataset
  r = hgg_run({"preprocess", "--dataset", "msr", "--dynamics", "3", "-o", "x.csv"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("dynamics"), std::string::npos) << r.err;
}

TEST(Cli, MissingDataDirectorySaysWhereItLooked) {
  Result r = hgg_run({"inspect", "--dataset", "msr", "--data", "/nonexistent/hgg-data"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("/nonexistent/hgg-data"), std::string::npos) << r.err;
  TempDir empty;
  r = hgg_run({"inspect", "--dataset", "florence", "--data", empty.path().string()});
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("florence3d"), std::string::npos) << r.err;
}

TEST(Cli, InspectCountsOnRealData) {
  HGG_REQUIRE_REAL_DATA();
  Result r = hgg_run({"inspect", "--dataset", "msr", "--data", data()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("566 usable of 567 read"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("a13_s09_e02"), std::string::npos);
  r = hgg_run({"inspect", "--dataset", "utkinect", "--data", data(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sequences"], 199);
  EXPECT_EQ(j["classes"].size(), 10u);
  EXPECT_EQ(j["classes"][0]["name"], "walk");
  r = hgg_run({"inspect", "--dataset", "florence", "--data", data(), "--json", "--ego"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto f = nlohmann::json::parse(r.out);
  EXPECT_EQ(f["sequences"], 215);
  EXPECT_EQ(f["frames"]["median"], 17);
  EXPECT_EQ(f["ego"]["degenerate_frames"], 0);
  // The heading frame's vertical, estimated without labels and snapped to the sensor's +y.
  EXPECT_EQ(f["heading"]["vertical_estimated"], true);
  EXPECT_EQ(f["heading"]["vertical_snapped"], true);
  EXPECT_EQ(f["heading"]["vertical"], nlohmann::json::parse("[0.0, 1.0, 0.0]"));
  EXPECT_GT(f["heading"]["vertical_tilt_deg"].get<double>(), 5.0);
  EXPECT_EQ(f["heading"]["degenerate_frames"], 0);
  EXPECT_EQ(f["heading"]["upper_reference"], "neck");
  r = hgg_run({"inspect", "--dataset", "msr", "--data", data(), "--subset", "AS9"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("unknown subset 'AS9'"), std::string::npos) << r.err;
  EXPECT_EQ(hgg_run({"inspect", "--dataset", "msr", "--data", data(), "--labels", "x.txt"}).status,
            2);
}

TEST(Cli, BadDataFileGivesFileAndLineAndStatusOne) {
  TempDir dir;
  std::string text;
  for (int i = 0; i < 20; ++i) text += "0.1 0.2 0.3 1\n";
  text += "0.1 0.2\n";
  test::write_text(dir / "a01_s01_e01_skeleton3D.txt", text);
  Result r = hgg_run({"inspect", "--dataset", "msr", "--data", dir.path().string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("a01_s01_e01_skeleton3D.txt:21: 2 columns, expected 4"), std::string::npos)
      << r.err;
}

TEST(Cli, PreprocessWritesCsvAndNpyAndNeverOverwrites) {
  HGG_REQUIRE_REAL_DATA();
  TempDir dir;
  const std::string csv = (dir / "p1.csv").string();
  Result r = hgg_run({"preprocess", "--dataset", "msr", "--data", data(), "--subset", "P1",
                      "--dynamics", "1", "--attention", "part", "-o", csv});
  ASSERT_EQ(r.status, 0) << r.err;
  const std::string text = test::read_text(csv);
  EXPECT_EQ(text.rfind("sequence,label,subject,attended,frame,part0_x", 0), 0u)
      << text.substr(0, 80);
  EXPECT_NE(text.find("v_part3_z"), std::string::npos);
  // Refuses to replace it, and leaves it as it was.
  r = hgg_run({"preprocess", "--dataset", "msr", "--data", data(), "--subset", "P1", "-o", csv});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("--force"), std::string::npos);
  EXPECT_EQ(test::read_text(csv), text);

  const std::string npy = (dir / "f.npy").string();
  r = hgg_run({"preprocess", "--dataset", "florence", "--data", data(), "--dynamics", "2",
               "--standardise", "-o", npy});
  ASSERT_EQ(r.status, 0) << r.err;
  const NpyArray a = read_npy(npy);
  EXPECT_EQ(a.rows, 3802u);
  EXPECT_EQ(a.cols, 135u);
  EXPECT_TRUE(std::filesystem::exists(npy + ".index.csv"));
  EXPECT_EQ(hgg_run({"preprocess", "--dataset", "florence", "--data", data(), "-o",
                     (dir / "f.txt").string()})
                .status,
            2);

  // The heading frame with body size: hips' midpoint at the origin, size 1, nothing dropped.
  const std::string heading = (dir / "h.npy").string();
  r = hgg_run({"preprocess", "--dataset", "florence", "--data", data(), "--frame", "heading",
               "--scale", "body", "-o", heading});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("vertical (0.0000, 1.0000, 0.0000)"), std::string::npos) << r.err;
  const NpyArray h = read_npy(heading);
  ASSERT_EQ(h.rows, 3802u);
  ASSERT_EQ(h.cols, 45u);
  const Topology t = florence_topology();
  for (std::size_t row = 0; row < h.rows; row += 97)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(h.data[row * 45 + 3 * t.left_hip + k] + h.data[row * 45 + 3 * t.right_hip + k],
                  0.0, 1e-9);
  // --joint-weights P: each joint's columns times one weight, learned from the frames read.
  const std::string weighed = (dir / "w.npy").string();
  r = hgg_run({"preprocess", "--dataset", "florence", "--data", data(), "--frame", "heading",
               "--scale", "body", "--joint-weights", "1", "-o", weighed});
  ASSERT_EQ(r.status, 0) << r.err;
  const NpyArray w = read_npy(weighed);
  ASSERT_EQ(w.rows, h.rows);
  ASSERT_EQ(w.cols, h.cols);
  const std::size_t wrist = 3 * static_cast<std::size_t>(t.parts[2].back()) + 1;  // a height
  const double ratio = w.data[wrist] / h.data[wrist];
  EXPECT_GT(ratio, 1.05);  // the wrists move more than the joints' mean
  for (std::size_t row = 0; row < h.rows; row += 97)
    EXPECT_NEAR(w.data[row * 45 + wrist], ratio * h.data[row * 45 + wrist], 1e-9) << row;
  for (const char* bad : {"--frame=torso", "--scale=bones", "--joint-weights=5"}) {
    r = hgg_run({"preprocess", "--dataset", "florence", "--data", data(), bad, "-o",
                 (dir / "x.csv").string()});
    EXPECT_EQ(r.status, 2) << bad;
  }
  r = hgg_run({"preprocess", "--dataset", "florence", "--data", data(), "--no-ego", "--frame",
               "heading", "-o", (dir / "x.csv").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("contradicts"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.csv"));
}

TEST(Cli, ConvertRoundTripsAndRefusesNonEmptyOutput) {
  HGG_REQUIRE_REAL_DATA();
  TempDir dir;
  const std::string out = (dir / "flo").string();
  Result r = hgg_run({"convert", "--dataset", "florence", "--data", data(), "-o", out});
  ASSERT_EQ(r.status, 0) << r.err;
  r = hgg_run({"inspect", "--dataset", "generic", "--data", out, "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["sequences"], 215);
  r = hgg_run({"convert", "--dataset", "florence", "--data", data(), "-o", out});
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("not overwriting"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace hgg
