// train / eval / predict / split through the CLI, in-process, on real data with few epochs.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <csignal>
#include <cstdlib>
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
std::vector<std::string> quick() {
  return {"--set", "layer1_gg.epochs=6",        "--set", "layer2_gg.epochs=12",
          "--set", "layer1_gg.max_neurons=100", "--set", "layer2_gg.max_neurons=100",
          "--set", "labeller.epochs=30",        "-q"};
}
std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

class CliModel : public ::testing::Test {
 protected:
  void SetUp() override { HGG_REQUIRE_REAL_DATA(); }
  std::string data = test::data_root().string();
  TempDir dir;
};

// Output paths as a new user types them (issue 16): a trailing slash, an existing empty
// directory, a missing parent. `convert -o out/` once refused "parent directory out does not
// exist", `-o empty/` ended in a raw filesystem error, and `split -o new/x.json` did not make new/.
TEST_F(CliModel, OutputPathsTakeATrailingSlashAnEmptyDirectoryAndAMissingParent) {
  const std::vector<std::string> convert{"convert", "--dataset", "florence", "--data",
                                         data,      "--subset",  "1",        "-o"};
  Result r = hgg_run(convert + std::vector<std::string>{(dir / "slash").string() + "/"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "slash" / "manifest.csv"));
  std::filesystem::create_directories(dir / "empty");
  r = hgg_run(convert + std::vector<std::string>{(dir / "empty").string() + "//"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read_generic(dir / "empty").sequences.size(),
            read_generic(dir / "slash").sequences.size());
  r = hgg_run(convert + std::vector<std::string>{(dir / "new" / "deeper" / "g").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "new" / "deeper" / "g" / "topology.json"));
  r = hgg_run(convert + std::vector<std::string>{(dir / "slash").string()});  // not empty now
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("not an empty directory"), std::string::npos) << r.err;
  // Files: a missing parent is made; a directory is not a file name.
  const std::vector<std::string> split{"split", "--dataset",  "florence", "--data",
                                       data,    "--protocol", "loso",     "-o"};
  r = hgg_run(split + std::vector<std::string>{(dir / "splits" / "loso.json").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read_split(dir / "splits" / "loso.json").folds.size(), 10u);
  r = hgg_run(split + std::vector<std::string>{(dir / "splits").string() + "/"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("needs a name"), std::string::npos) << r.err;
  r = hgg_run(split + std::vector<std::string>{(dir / "splits").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("is a directory"), std::string::npos) << r.err;
}

TEST_F(CliModel, SplitTrainEvalPredict) {
  const std::string split = (dir / "split.json").string(), model = (dir / "m.hgg").string();
  Result r = hgg_run(
      {"split", "--dataset", "florence", "--data", data, "--protocol", "loso", "-o", split});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read_split(split).folds.size(), 10u);
  r = hgg_run(std::vector<std::string>{"train", "--dataset", "florence", "--data", data, "--split",
                                       split, "--fold", "2", "-o", model} +
              quick());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("training accuracy"), std::string::npos);
  // eval without --split scores the fold held out at training: subject 3's 21 sequences.
  r = hgg_run({"eval", "--model", model, "--dataset", "florence", "--data", data, "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["sequences"], 21);
  EXPECT_GT(j["accuracy"].get<double>(), 0.2);  // chance is 1/9
  EXPECT_EQ(j["confusion"]["matrix"].size(), 9u);
  r = hgg_run({"eval", "--model", model, "--dataset", "florence", "--data", data, "-o",
               (dir / "ev").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(test::read_text(dir / "ev" / "confusion.csv").find("true\\predicted,wave"),
            std::string::npos);
  EXPECT_NE(hgg_run({"eval", "--model", model, "--dataset", "florence", "--data", data, "-o",
                     (dir / "ev").string()})
                .status,
            0);
  {
    // A full disk, as far as this process can tell: with the file size limit at 64 bytes (and
    // SIGXFSZ ignored) every larger write fails with EFBIG, root or not. eval -o must fail,
    // say why, and leave no directory behind (it once left an empty one).
    rlimit before{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &before), 0);
    rlimit tiny = before;
    tiny.rlim_cur = 64;
    const auto handler = std::signal(SIGXFSZ, SIG_IGN);
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &tiny), 0);
    r = hgg_run({"eval", "--model", model, "--dataset", "florence", "--data", data, "-o",
                 (dir / "full").string()});
    ::setrlimit(RLIMIT_FSIZE, &before);
    std::signal(SIGXFSZ, handler);
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("disk full"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "full"));
  }

  // predict: a generic-format dataset (true labels shown) and a single sequence file.
  r = hgg_run({"convert", "--dataset", "florence", "--data", data, "--subset", "1,4", "-o",
               (dir / "g").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  r = hgg_run({"predict", "--model", model, (dir / "g").string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto p = nlohmann::json::parse(r.out);
  EXPECT_EQ(p.size(), 24u + 29u);
  EXPECT_EQ(p[0]["scores"].size(), 9u);
  EXPECT_TRUE(p[0].contains("true"));
  // eval matches classes by name: the converted data numbers its two classes 0 and 1, the
  // model (all nine of Florence3D) 0 and 3; its accuracy is predict's, counted by name.
  long by_name = 0;
  for (const auto& e : p) by_name += e["predicted"] == e["true"];
  r = hgg_run(
      {"eval", "--model", model, "--dataset", "generic", "--data", (dir / "g").string(), "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto ev = nlohmann::json::parse(r.out);
  EXPECT_EQ(ev["sequences"], 24 + 29);
  EXPECT_EQ(ev["correct"].get<long>(), by_name);
  EXPECT_EQ(ev["confusion"]["matrix"].size(), 9u);  // the model's nine classes
  const std::string one = (dir / "g" / "sequences" / "a01_s01_v001.txt").string();
  r = hgg_run({"predict", "--model", model, one});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("a01_s01_v001"), std::string::npos);
  EXPECT_NE(r.out.find(" p 0."), std::string::npos) << r.out;
  // Scores' softmax: non-negative, summing to 1, the best the predicted class's; --top K.
  r = hgg_run({"predict", "--model", model, one, "--top", "3", "--json"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto one_json = nlohmann::json::parse(r.out).at(0);
  double total = 0;
  for (const auto& [name, v] : one_json["probabilities"].items()) {
    EXPECT_GE(v.get<double>(), 0) << name;
    total += v.get<double>();
  }
  EXPECT_NEAR(total, 1.0, 1e-12);
  ASSERT_EQ(one_json["top"].size(), 3u);
  EXPECT_EQ(one_json["top"][0]["action"], one_json["predicted"]);
  EXPECT_GE(one_json["top"][0]["probability"], one_json["top"][1]["probability"]);
  EXPECT_GE(one_json["top"][1]["probability"], one_json["top"][2]["probability"]);
  // A built-in dataset's own file: Florence3D's, every sequence with its true action.
  r = hgg_run({"predict", "--model", model, "--json", "--top", "2",
               data + "/florence3d/Florence_dataset_WorldCoordinates_reconstructed.txt"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto native = nlohmann::json::parse(r.out);
  EXPECT_EQ(native.size(), 215u);
  EXPECT_TRUE(native[0].contains("true"));
  long native_correct = 0;
  for (const auto& e : native) native_correct += e["predicted"] == e["true"];
  EXPECT_GT(native_correct, 215 / 3);  // it trained on most of these; chance is 1 in 9
  // A UTKinect joints file holds several actions: its directory is what predicts them.
  r = hgg_run({"predict", "--model", model, data + "/utkinect/joints/joints_s01_e01.txt"});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("give its directory"), std::string::npos) << r.err;

  // A run that predicts nothing fails after writing every result: a sequence whose every frame
  // is degenerate (all joints at the origin) leaves nothing to predict from.
  std::string zeros;
  for (int i = 0; i < 45; ++i) zeros += i ? " 0" : "0";
  test::write_text(dir / "zero.txt", zeros + "\n");
  r = hgg_run({"predict", "--model", model, (dir / "zero.txt").string()});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.out.find("zero"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("none of the 1 sequence(s) could be predicted"), std::string::npos) << r.err;
  r = hgg_run({"predict", "--model", model, one, (dir / "zero.txt").string()});
  EXPECT_EQ(r.status, 0) << r.err;  // one of the two predicted: the other's error is in its line
  std::filesystem::create_directories(dir / "empty");
  test::write_text(dir / "empty" / "topology.json", test::read_text(dir / "g" / "topology.json"));
  test::write_text(dir / "empty" / "manifest.csv", "id,file,label,subject\n");
  r = hgg_run({"predict", "--model", model, (dir / "empty").string()});
  EXPECT_NE(r.status, 0);

  // A model of another topology is refused, naming both.
  r = hgg_run({"predict", "--model", model, data + "/msr_action3d/a01_s01_e01_skeleton3D.txt"});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("florence3d"), std::string::npos) << r.err;
  r = hgg_run({"eval", "--model", model, "--dataset", "msr", "--data", data});
  EXPECT_EQ(r.status, 2);
}

// A grid whose growth never ended says so, with what would let it settle (the summary once read
// "5 epochs (0 growing)" although all five grew); one that reached its size says when.
TEST_F(CliModel, TrainingSaysWhenGrowthNeverEnded) {
  const std::vector<std::string> train{"train",  "--arch", "gg",       "--dataset", "florence",
                                       "--data", data,     "--subset", "1-3",       "--protocol",
                                       "rand25", "-q",     "-o"};
  Result r = hgg_run(
      train + std::vector<std::string>{(dir / "a.hgg").string(), "--set", "layer1_gg.epochs=2",
                                       "--set", "layer2_gg.epochs=3", "--set",
                                       "layer2_gg.max_neurons=4", "--set", "labeller.epochs=5"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("2 epochs, all growing (no fine-tuning)"), std::string::npos) << r.out;
  EXPECT_NE(r.err.find("warning: layer1_gg was still growing after its 2 epochs (it stops at 900 "
                       "neurons), so it was never fine-tuned; more epochs (layer1_gg.epochs)"),
            std::string::npos)
      << r.err;
  // Layer 2 cannot grow past 2 x 2: its growth ends in the first epoch, and nothing warns of it.
  EXPECT_NE(r.out.find("3 epochs, growth ended in epoch 1"), std::string::npos) << r.out;
  EXPECT_EQ(r.err.find("layer2_gg was still growing"), std::string::npos) << r.err;
  EXPECT_EQ(r.out.find("growing)"), std::string::npos) << r.out;
}

// HGG_QUICK=N divides every epoch count by N, says so, and refuses what is not a positive integer.
TEST_F(CliModel, QuickModeDividesTheEpochsAndSaysSo) {
  const std::vector<std::string> train{"train",  "--arch", "gg",       "--dataset", "florence",
                                       "--data", data,     "--subset", "1-3",       "--protocol",
                                       "rand25", "-q",     "-o"};
  ::setenv("HGG_QUICK", "50", 1);
  Result r = hgg_run(train + std::vector<std::string>{(dir / "q.hgg").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("HGG_QUICK=50: every epoch count divided by 50"), std::string::npos)
      << r.err;
  EXPECT_NE(r.out.find("  layer 1  "), std::string::npos);
  EXPECT_NE(r.out.find(" 3 epochs"), std::string::npos) << r.out;  // 150 / 50
  for (const char* bad : {"0", "-2", "fast", "2x"}) {
    ::setenv("HGG_QUICK", bad, 1);
    r = hgg_run(train + std::vector<std::string>{(dir / "bad.hgg").string()});
    EXPECT_EQ(r.status, 2) << bad;
    EXPECT_NE(r.err.find("expected a positive integer"), std::string::npos) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "bad.hgg")) << bad;
  }
  ::unsetenv("HGG_QUICK");
}

TEST_F(CliModel, BadParametersAreRejectedAndNothingIsWritten) {
  const std::string model = (dir / "m.hgg").string();
  auto train = [&](std::vector<std::string> extra) {
    return hgg_run(std::vector<std::string>{"train", "--arch", "gg", "--dataset", "florence",
                                            "--data", data, "--protocol", "rand25", "-o", model} +
                   extra);
  };
  for (const auto& bad :
       std::vector<std::vector<std::string>>{{"--set", "layer1_gg.epochz=3"},
                                             {"--set", "layer1_gg.epochs=0"},
                                             {"--set", "layer2_gg.max_neurons=2"},
                                             {"--set", "preprocess.dynamics_order=5"},
                                             {"--set", "labeller.learning_rate=-1"},
                                             {"--arch", "kohonen"},
                                             {"--fold", "3"},
                                             {"--log", (dir / "log.txt").string()}}) {
    const Result r = train(bad);
    EXPECT_EQ(r.status, 2) << bad[0] << " " << bad[1] << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(model)) << bad[1];
  }
  Result r =
      train({"--set", "layer1_gg.epochs=7", "--set", "preprocess.attention=part", "--dry-run"});
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["params"]["layer1_gg"]["epochs"], 7);
  EXPECT_EQ(j["params"]["preprocess"]["attention"], "part");
  EXPECT_EQ(j["params"]["layer1_gg"]["max_neurons"], 900);
  EXPECT_FALSE(std::filesystem::exists(model));
  // --config takes a file; an unknown key there is an error too.
  test::write_text(dir / "c.json", R"({"layer2_gg": {"epochs": 9}, "seed": 4})");
  r = train({"--config", (dir / "c.json").string(), "--dry-run"});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out)["params"]["layer2_gg"]["epochs"], 9);
  test::write_text(dir / "c.json", R"({"layer2": {"epochs": 9}})");
  EXPECT_EQ(train({"--config", (dir / "c.json").string(), "--dry-run"}).status, 2);
}

// Without --arch, hgg train fits the pyramid (docs/MODEL.md) with its own defaults, and refuses
// the pyramid's bad parameters by name; --arch gg is the paper's model.
TEST_F(CliModel, ThePyramidIsTheDefaultArchitecture) {
  auto dry_run = [&](std::vector<std::string> extra) {
    return hgg_run(std::vector<std::string>{"train", "--dataset", "florence", "--data", data,
                                            "--protocol", "loso", "--dry-run"} +
                   extra);
  };
  Result r = dry_run({});
  ASSERT_EQ(r.status, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["params"]["architecture"], "pyramid");
  EXPECT_EQ(j["params"]["preprocess"]["frame"], "heading");
  EXPECT_EQ(j["params"]["pyramid"]["pool_max"], true);
  EXPECT_EQ(j["params"]["pyramid"]["hand_map"], 400);
  EXPECT_EQ(j["params"]["pyramid"]["hand_map_share"], 0.1);
  EXPECT_EQ(j["params"]["pyramid"]["mirror"], true);
  EXPECT_EQ(j["params"]["pyramid"]["mirror_share"], 0.1);
  r = dry_run({"--arch", "gg"});
  ASSERT_EQ(r.status, 0) << r.err;
  j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["params"]["architecture"], "gg");
  EXPECT_EQ(j["params"]["preprocess"]["frame"], "ego");  // the paper's
  // A trained pyramid says how its probabilities are made, and (Florence3D's subjects leading
  // with either side) that it built its hand map and used the mirror images.
  r = hgg_run({"train", "--dataset", "florence", "--data", data, "--protocol", "loso", "--set",
               "pyramid_map.epochs=3", "--set", "motion_map.epochs=3", "-o",
               (dir / "p.hgg").string()});
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("probabilities: calibrated on the grouped folds, softmax(score / "),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("kept by 7 of 7 models, each side leading "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("  mirror   the mirror images used"), std::string::npos) << r.out;
  for (const char* bad : {"pyramid.levels=0", "pyramid.temperature=-1", "pyramid_map.epochs=0",
                          "readout.folds=1", "pyramid.mirror_share=0.7"}) {
    r = dry_run({"--set", bad});
    EXPECT_EQ(r.status, 2) << bad;
    const std::string key = std::string(bad).substr(0, std::string(bad).find('='));
    const std::string field = key.substr(key.find('.') + 1);
    EXPECT_NE(r.err.find(field), std::string::npos) << bad << ": " << r.err;
  }
}

TEST_F(CliModel, SameSeedSameModelFileAndNoOverwrite) {
  const std::string a = (dir / "a.hgg").string(), b = (dir / "b.hgg").string(),
                    log = (dir / "log.json").string();
  auto train = [&](const std::string& out, std::vector<std::string> extra) {
    return hgg_run(std::vector<std::string>{"train", "--arch", "gg", "--dataset", "florence",
                                            "--data", data, "--protocol", "rand25", "--seed", "3",
                                            "-o", out} +
                   quick() + extra);
  };
  ASSERT_EQ(train(a, {"--log", log}).status, 0);
  ASSERT_EQ(train(b, {}).status, 0);
  EXPECT_EQ(test::read_text(a), test::read_text(b));
  const auto l = nlohmann::json::parse(test::read_text(log));
  EXPECT_EQ(l["layer1"]["epochs"].size(), 6u);
  EXPECT_GT(l["layer1"]["insertions"].size(), 0u);
  // An existing model is not replaced without --force, and is left intact.
  const std::string before = test::read_text(a);
  Result r = train(a, {"--seed", "4"});
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(test::read_text(a), before);
  // A corrupted model file is refused with exit status 1.
  std::string bytes = before;
  bytes[bytes.size() / 3] ^= 1;
  test::write_text(dir / "bad.hgg", bytes);
  r = hgg_run(
      {"eval", "--model", (dir / "bad.hgg").string(), "--dataset", "florence", "--data", data});
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("corrupted"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace hgg
