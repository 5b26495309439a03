// The DTW 1-NN search on a real split, exhaustive against pruned (lower bounds and early
// abandoning), on one and on several threads; prints each configuration's median wall time over
// repeats, the ratio to the exhaustive single-thread search measured in the same run, what the
// pruning skipped, and whether every configuration found the same neighbours.
//
//   dtw_bench [--data DIR] [--dataset msr] [--subset cvpr12] [--protocol cs] [--repeats 5]
//             [--band -1] [--threads 2]
// Defaults: MSRAction3D's 20 classes on the 557-sequence list, cross-subject, the baselines'
// preprocessing (default_baseline_params("dtw-1nn")), no band.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "bench_split.h"
#include "hgg/baselines.h"
#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/io.h"

using bench::seconds_since;

int main(int argc, char** argv) {
  bench::SplitOptions o;
  bool choose = false;
  double band = -1;
  const bool ok =
      bench::parse_options(argc, argv, "dtw_bench", o, [&](const auto& k, const auto& v) {
        if (k == "--band")
          band = std::stod(v);
        else if (k == "--choose-band")
          choose = v == "1";
        else
          return false;
        return true;
      });
  if (!ok) return 2;
  const int repeats = o.repeats, threads = o.threads;
  const std::string &dataset = o.dataset, &subset = o.subset, &protocol = o.protocol;
  const bench::LoadedSplit loaded = bench::load_split(o);
  const hgg::Dataset& d = loaded.dataset;
  const auto &train = loaded.train, &test = loaded.test;
  const hgg::BaselineParams params = hgg::default_baseline_params("dtw-1nn");
  hgg::Preprocessor pre(d.topology, params.preprocess);
  std::vector<const hgg::Frames*> raw;
  for (const auto* s : train) raw.push_back(&s->frames);
  pre.fit(raw);
  std::vector<hgg::Frames> x, q;
  std::vector<int> y;
  for (const auto* s : train) {
    x.push_back(pre.transform(s->frames).features);
    y.push_back(s->label);
  }
  for (const auto* s : test) q.push_back(pre.transform(s->frames).features);
  std::size_t cells = 0;
  for (const auto& a : q)
    for (const auto& b : x) cells += static_cast<std::size_t>(a.rows() * b.rows());
  fmt::print("{} {} {}: {} training, {} test sequences, {} features, {:.1f} M cells in all\n",
             dataset, subset, protocol, x.size(), q.size(), x.front().cols(), cells / 1e6);

  if (choose) {
    // The band choice alone: leave-one-subject-out 1-NN over the training sequences.
    std::vector<int> subjects;
    for (const auto* s : train) subjects.push_back(s->subject);
    for (bool bounds : {false, true}) {
      hgg::DtwParams p = params.dtw;
      p.choose_band = true;
      p.lower_bounds = bounds;
      p.threads = 1;
      hgg::DtwNearestNeighbour nn(p);
      const auto t0 = std::chrono::steady_clock::now();
      nn.fit(x, y, subjects);
      fmt::print("choose band, {}: {:.3f} s, band {}, accuracy per candidate {}\n",
                 bounds ? "pruned" : "exhaustive", seconds_since(t0), nn.band(),
                 fmt::join(nn.band_accuracy(), " "));
    }
  }
  struct Config {
    const char* name;
    bool bounds;
    int threads;
  };
  const std::vector<Config> configs{{"exhaustive, 1 thread", false, 1},
                                    {"pruned, 1 thread", true, 1},
                                    {"exhaustive, threads", false, threads},
                                    {"pruned, threads", true, threads}};
  std::vector<int> reference;
  double base = 0;
  bool all_same = true;
  for (const auto& c : configs) {
    hgg::DtwParams p = params.dtw;
    p.choose_band = false;
    p.band = band;
    p.lower_bounds = c.bounds;
    p.threads = c.threads;
    hgg::DtwNearestNeighbour nn(p);
    nn.fit(x, y);
    std::vector<double> times;
    std::vector<int> got;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      got = nn.predict(q);
      times.push_back(seconds_since(t0));
    }
    std::sort(times.begin(), times.end());
    const double median = times[times.size() / 2];
    if (reference.empty()) reference = got, base = median;
    const bool same = got == reference;
    all_same = all_same && same;
    long correct = 0;
    for (std::size_t i = 0; i < got.size(); ++i) correct += got[i] == test[i]->label;
    const auto s = nn.stats();
    fmt::print(
        "{:<22} threads {}  median {:.3f} s  (x{:.2f} of exhaustive, 1 thread)  accuracy {:.2f} %"
        "  pairs {} pruned {} abandoned {}  same neighbours: {}\n",
        c.name, c.threads, median, base / median, 100.0 * correct / got.size(), s.pairs, s.pruned,
        s.abandoned, same ? "yes" : "NO");
  }
  return all_same ? 0 : 1;
}
