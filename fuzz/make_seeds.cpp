// Writes the fuzz targets' seed corpora into OUT/<target>/: excerpts of the real datasets (the
// first frames of real files, so that nothing of a dataset is committed), files hgg itself
// writes (topologies, splits, arrays, small trained models), the shipped experiment files, and
// every --set assignment of the defaults.
//
//   make_seeds OUT_DIR DATA_ROOT EXPERIMENTS_DIR
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "hgg/config.h"
#include "hgg/io.h"
#include "hgg/model_io.h"

namespace fs = std::filesystem;

namespace {

fs::path out_root;

void seed(const std::string& target, const std::string& name, const std::string& content) {
  const fs::path dir = out_root / target;
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << content;
}

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// The first `lines` lines of a file.
std::string head(const fs::path& file, int lines) {
  std::ifstream in(file, std::ios::binary);
  std::string line, out;
  for (int i = 0; i < lines && std::getline(in, line); ++i) out += line + '\n';
  return out;
}

// The first `lines` lines of a UTKinect joints file with the frames renumbered 1, 2, ...: the
// joints target's fixed label file names frames 1-6.
std::string renumbered(const fs::path& file, int lines) {
  std::istringstream in(head(file, lines));
  std::string line, out;
  for (int i = 1; std::getline(in, line); ++i) {
    const auto space = line.find_first_of(" \t");
    out += fmt::format("{}{}\n", i, space == std::string::npos ? "" : line.substr(space));
  }
  return out;
}

// Every "section.key=value" of a parameters document.
void assignments(const nlohmann::json& params, std::vector<std::string>& out) {
  for (const auto& [section, keys] : params.items()) {
    if (!keys.is_object()) {
      out.push_back(fmt::format("{}={}", section, keys.dump()));
      continue;
    }
    for (const auto& [key, value] : keys.items())
      out.push_back(fmt::format("{}.{}={}", section, key,
                                value.is_string() ? value.get<std::string>() : value.dump()));
  }
}

hgg::Model small_model(const hgg::Dataset& data, hgg::Architecture arch) {
  hgg::PipelineParams p = hgg::paper_params("florence", "all", arch);
  for (const char* set :
       {"layer1_gg.epochs=3", "layer2_gg.epochs=3", "layer1_gg.max_neurons=16",
        "layer2_gg.max_neurons=16", "layer1_som.epochs=3", "layer2_som.epochs=3",
        "layer1_som.rows=4", "layer1_som.cols=4", "layer2_som.rows=4", "layer2_som.cols=4",
        "labeller.epochs=3", "pyramid_map.epochs=3", "pyramid_map.max_neurons=16",
        "motion_map.epochs=3", "motion_map.max_neurons=16", "readout.folds=2"})
    p = hgg::apply_override(p, set);
  std::vector<hgg::LabelledFrames> training;
  for (const auto& s : data.sequences)
    if (s.subject <= 2 && s.label < 3) training.push_back({&s.frames, s.label, s.subject});
  return hgg::fit_model(p, data.topology, training, data.class_names);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: make_seeds OUT_DIR DATA_ROOT EXPERIMENTS_DIR\n";
    return 2;
  }
  out_root = argv[1];
  const fs::path data = argv[2], experiments = argv[3];
  try {
    // Readers: the first frames of real files.
    const fs::path msr = data / "msr_action3d";
    seed("msr", "a01_s01_e01", head(msr / "a01_s01_e01_skeleton3D.txt", 100));
    seed("msr", "a12_s07_e02", head(msr / "a12_s07_e02_skeleton3D.txt", 60));
    seed("sequence", "msr", head(msr / "a01_s01_e01_skeleton3D.txt", 80));
    seed("msr_screen", "a01_s01_e01",
         head(msr / "screen_coordinates" / "a01_s01_e01_skeleton.txt", 100));
    const fs::path utk = data / "utkinect";
    seed("utkinect_joints", "s01_e01", renumbered(utk / "joints" / "joints_s01_e01.txt", 6));
    seed("utkinect_joints", "s05_e02", renumbered(utk / "joints" / "joints_s05_e02.txt", 9));
    seed("utkinect_labels", "actionLabel", slurp(utk / "actionLabel.txt"));
    seed("utkinect_labels", "two",
         "s01_e01\nwalk: 1 2\nsitDown: 3 4\nstandUp: 5 6\npickUp: 7 8\ncarry: NaN NaN\n"
         "s01_e02\nwalk: 1 3\nthrow: 4 5\npush: 6 6\npull: 7 8\nwaveHands: 2 3\nclapHands: 1 8\n");
    const fs::path florence = data / "florence3d";
    seed("florence", "head",
         head(florence / "Florence_dataset_WorldCoordinates_reconstructed.txt", 40));
    seed("generic_manifest", "plain",
         "id,file,label,subject,repetition\na,a.txt,wave,1,1\n"
         "b,b.txt,clap,2,1\n");
    seed("generic_manifest", "ranges",
         "# two sequences of one file\nid,file,label,subject,repetition,start,end\n"
         "a1,a.txt,wave,1,1,0,2\na2,a.txt,clap,1,2,3,5\nb,b.txt,clap,2,1,0,2\n");
    seed("sequence", "generic", hgg_fuzz::frames_text(20, 4, false));
    seed("sequence", "exponents", "1e-3 -2.5E+2 0 " + hgg_fuzz::frames_text(20, 1, false));

    // Files hgg writes.
    const auto write_and_read = [](const std::function<void(const fs::path&)>& write) {
      const fs::path tmp = hgg_fuzz::scratch() / "seed";
      fs::remove(tmp);
      write(tmp);
      return slurp(tmp);
    };
    for (const auto& [name, topology] :
         std::vector<std::pair<std::string, hgg::Topology>>{{"msr", hgg::msr_topology()},
                                                            {"utkinect", hgg::utkinect_topology()},
                                                            {"florence", hgg::florence_topology()}})
      seed("topology", name, hgg::topology_json(topology));
    const double values[6] = {0, 1.5, -2, 1e-300, 3, 4};
    seed("npy", "2x3", write_and_read([&](const fs::path& f) { hgg::write_npy(f, values, 2, 3); }));
    seed("npy", "0x0", write_and_read([&](const fs::path& f) { hgg::write_npy(f, values, 0, 0); }));

    hgg::DatasetQuery query;
    query.name = "florence";
    query.root = florence;
    const hgg::Dataset flo = hgg::load_dataset(query);
    for (const char* protocol : {"loso", "rand25"}) {
      hgg::Split split = hgg::make_split(flo, "all", protocol, 7);
      split.folds.resize(std::min<std::size_t>(split.folds.size(), 2));
      for (auto& fold : split.folds) {  // a few ids a side keep the seed small
        fold.train.resize(std::min<std::size_t>(fold.train.size(), 6));
        fold.test.resize(std::min<std::size_t>(fold.test.size(), 3));
      }
      seed("split", protocol,
           write_and_read([&](const fs::path& f) { hgg::write_split(split, f); }));
    }
    for (const auto& entry : fs::directory_iterator(experiments))
      if (entry.path().extension() == ".json")
        seed("experiment", entry.path().stem().string(), slurp(entry.path()));

    std::vector<std::string> sets;
    for (const auto arch :
         {hgg::Architecture::gg, hgg::Architecture::som, hgg::Architecture::pyramid}) {
      const auto params = hgg::to_json(hgg::paper_params("msr", "all", arch));
      seed("config", fmt::format("arch{}", static_cast<int>(arch)), params.dump(2));
      assignments(params, sets);
    }
    seed("config", "baselines", hgg::to_json(hgg::BaselineParams{}).dump(2));
    seed("config", "partial",
         R"({"layer1_gg": {"epochs": 5}, "preprocess": {"frame": "heading"}})");
    assignments(hgg::to_json(hgg::BaselineParams{}), sets);
    for (std::size_t i = 0; i < sets.size(); ++i) seed("set", fmt::format("{:03}", i), sets[i]);

    // Small models of each architecture, trained on a few real sequences.
    for (const auto arch :
         {hgg::Architecture::gg, hgg::Architecture::som, hgg::Architecture::pyramid}) {
      const std::string bytes = hgg::serialise_model(small_model(flo, arch));
      const std::string name = fmt::format("arch{}", static_cast<int>(arch));
      seed("model", name, bytes);
      seed("model_payload", name, bytes.substr(24, bytes.size() - 32));  // no header, no checksum
    }
    // A pyramid model with a trajectory layer (one path of two frames per class, made here: so
    // few training sequences would weigh real paths 0), so that its loader is fuzzed too.
    hgg::Model paths = small_model(flo, hgg::Architecture::pyramid);
    paths.params.pyramid.trajectories = true;
    hgg::TrajectoryMemory& t = paths.trajectories;
    t.class_count = static_cast<int>(paths.readout.state().classes.size());
    t.starts.push_back(0);
    for (int c = 0; c < t.class_count; ++c) {
      t.posture.insert(t.posture.end(), {c % paths.layer1.size(), 0});
      t.motion.insert(t.motion.end(), {0, c % paths.motion_map.size()});
      t.starts.push_back(t.posture.size());
      t.classes.push_back(c);
    }
    t.weight = 2;
    t.scale = 1;
    t.calibration = {1.5, 0.01};
    t.tables = hgg::trajectory_tables(paths.layer1, paths.motion_map);
    const std::string bytes = hgg::serialise_model(paths);
    seed("model", "trajectories", bytes);
    seed("model_payload", "trajectories", bytes.substr(24, bytes.size() - 32));
  } catch (const std::exception& e) {
    std::cerr << "make_seeds: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
