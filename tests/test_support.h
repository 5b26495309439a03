// Shared helpers for the tests: where the real data is, temporary directories, small files.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli.h"
#include "hgg/skeleton.h"

namespace hgg::test {

namespace fs = std::filesystem;

// The shared datasets: $HGG_DATA, else ../shared/datasets beside the source tree.
inline fs::path data_root() {
  if (const char* env = std::getenv("HGG_DATA"); env && *env) return env;
  return fs::path(HGG_SOURCE_DIR) / ".." / "shared" / "datasets";
}

// Real-data tests skip when the data is absent, unless HGG_REQUIRE_DATA is set (CI sets it).
#define HGG_REQUIRE_REAL_DATA()                                     \
  do {                                                              \
    if (!std::filesystem::is_directory(::hgg::test::data_root())) { \
      if (const char* r = std::getenv("HGG_REQUIRE_DATA"); r && *r) \
        FAIL() << "no data at " << ::hgg::test::data_root();        \
      GTEST_SKIP() << "no data at " << ::hgg::test::data_root();    \
    }                                                               \
  } while (0)

class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() / ("hgg-test-" + std::to_string(rd()) + std::to_string(rd()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

inline void write_text(const fs::path& file, const std::string& content) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary);
  out << content;
}

inline std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A plausible standing MSR-topology pose (metres, y up, z depth) with per-joint jitter.
inline Frames msr_pose_sequence(int frames, unsigned seed, double jitter = 0.01) {
  // x, y, z of the 20 MSR joints (see docs/PROTOCOLS.md §4 for the order).
  static const double base[20][3] = {
      {-0.18, 0.45, 2.5},  {0.18, 0.45, 2.5},    {0.0, 0.50, 2.5},    {0.0, 0.25, 2.5},
      {-0.12, 0.0, 2.45},  {0.12, 0.0, 2.45},    {0.0, 0.02, 2.55},   {-0.25, 0.2, 2.5},
      {0.25, 0.2, 2.5},    {-0.28, 0.0, 2.45},   {0.28, 0.0, 2.45},   {-0.29, -0.08, 2.43},
      {0.29, -0.08, 2.43}, {-0.13, -0.42, 2.45}, {0.13, -0.42, 2.45}, {-0.13, -0.82, 2.5},
      {0.13, -0.82, 2.5},  {-0.13, -0.88, 2.42}, {0.13, -0.88, 2.42}, {0.0, 0.70, 2.5}};
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, jitter);
  Frames f(frames, 60);
  for (int t = 0; t < frames; ++t)
    for (int j = 0; j < 20; ++j)
      for (int c = 0; c < 3; ++c) f(t, 3 * j + c) = base[j][c] + noise(rng);
  return f;
}

// Runs the CLI in-process and captures its exit status and output.
struct CliResult {
  int status;
  std::string out, err;
};
inline CliResult hgg_run(const std::vector<std::string>& args) {
  std::ostringstream out, err;
  const int status = cli::run(args, out, err);
  return {status, out.str(), err.str()};
}

}  // namespace hgg::test
