// What the benchmarks that run on a real split share: their command line (a split's options,
// repeats, threads, and options of their own), the split's loading, timing and medians.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/io.h"

namespace bench {

struct SplitOptions {
  std::string data, dataset = "msr", subset = "cvpr12", protocol = "cs";
  int repeats = 5, threads = 2;
};

// Parses --data, --dataset, --subset, --protocol, --repeats, --threads (each with a value) into
// `o`; any other option goes to `extra(key, value)`, which returns false if it is unknown. On a
// bad command line prints why (naming `program`) and returns false. --data defaults to $HGG_DATA,
// then ../shared/datasets.
inline bool parse_options(
    int argc, char** argv, const char* program, SplitOptions& o,
    const std::function<bool(const std::string&, const std::string&)>& extra = nullptr) {
  if (argc % 2 == 0) {
    std::fprintf(stderr, "%s: every option takes a value\n", program);
    return false;
  }
  try {
    for (int i = 1; i + 1 < argc; i += 2) {
      const std::string k = argv[i], v = argv[i + 1];
      if (k == "--data")
        o.data = v;
      else if (k == "--dataset")
        o.dataset = v;
      else if (k == "--subset")
        o.subset = v;
      else if (k == "--protocol")
        o.protocol = v;
      else if (k == "--repeats")
        o.repeats = std::stoi(v);
      else if (k == "--threads")
        o.threads = std::stoi(v);
      else if (!extra || !extra(k, v)) {
        std::fprintf(stderr, "%s: unknown option %s\n", program, k.c_str());
        return false;
      }
    }
  } catch (const std::exception&) {
    std::fprintf(stderr, "%s: an option's value is not a number\n", program);
    return false;
  }
  if (o.repeats < 1 || o.threads < 1) {
    std::fprintf(stderr, "%s: --repeats and --threads must be at least 1\n", program);
    return false;
  }
  if (o.data.empty())
    o.data = std::getenv("HGG_DATA") ? std::getenv("HGG_DATA") : "../shared/datasets";
  return true;
}

// The dataset the options name, and the first fold of its split (seed 0).
struct LoadedSplit {
  hgg::Dataset dataset;
  std::vector<const hgg::Sequence*> train, test;
};
inline LoadedSplit load_split(const SplitOptions& o) {
  LoadedSplit s{hgg::load_dataset({o.dataset, o.data, o.subset, ""}), {}, {}};
  const hgg::Split split = hgg::make_split(s.dataset, o.subset, o.protocol, 0);
  s.train = hgg::select(s.dataset, split.folds.front().train);
  s.test = hgg::select(s.dataset, split.folds.front().test);
  return s;
}

inline double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}
inline double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace bench
