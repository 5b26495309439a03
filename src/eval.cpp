#include "hgg/eval.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "hgg/random.h"

namespace hgg {

std::vector<std::string> protocol_names() { return {"rand25", "cs", "loso"}; }

Split make_split(const Dataset& d, const std::string& subset, const std::string& protocol,
                 std::uint64_t seed) {
  if (d.sequences.empty()) throw std::invalid_argument("split: the dataset has no sequences");
  Split s{d.name, subset, protocol, seed, {}};
  if (protocol == "rand25") {
    std::map<int, std::vector<std::string>> by_class;
    for (const auto& q : d.sequences) by_class[q.label].push_back(q.id);
    Random rng(derive_seed(seed, 100));
    Fold f;
    for (auto& [label, ids] : by_class) {
      std::sort(ids.begin(), ids.end());
      rng.shuffle(ids);
      const auto n_test =
          static_cast<std::size_t>(std::lround(0.25 * static_cast<double>(ids.size())));
      f.test.insert(f.test.end(), ids.begin(), ids.begin() + static_cast<std::ptrdiff_t>(n_test));
      f.train.insert(f.train.end(), ids.begin() + static_cast<std::ptrdiff_t>(n_test), ids.end());
    }
    std::sort(f.train.begin(), f.train.end());
    std::sort(f.test.begin(), f.test.end());
    s.folds.push_back(std::move(f));
  } else if (protocol == "cs") {
    Fold f;
    for (const auto& q : d.sequences) (q.subject % 2 == 1 ? f.train : f.test).push_back(q.id);
    if (f.train.empty() || f.test.empty())
      throw std::invalid_argument("split cs: needs both odd- and even-numbered subjects");
    s.folds.push_back(std::move(f));
  } else if (protocol == "loso") {
    std::set<int> subjects;
    for (const auto& q : d.sequences) subjects.insert(q.subject);
    if (subjects.size() < 2) throw std::invalid_argument("split loso: needs at least two subjects");
    for (int subject : subjects) {
      Fold f;
      for (const auto& q : d.sequences) (q.subject == subject ? f.test : f.train).push_back(q.id);
      s.folds.push_back(std::move(f));
    }
  } else {
    throw std::invalid_argument(
        fmt::format("unknown protocol '{}' (known: rand25, cs, loso)", protocol));
  }
  return s;
}

std::vector<const Sequence*> select(const Dataset& d, const std::vector<std::string>& ids) {
  std::map<std::string, const Sequence*> by_id;
  for (const auto& q : d.sequences) by_id[q.id] = &q;
  std::vector<const Sequence*> out;
  for (const auto& id : ids) {
    auto it = by_id.find(id);
    if (it == by_id.end())
      throw std::invalid_argument(
          fmt::format("sequence '{}' of the split is not in the dataset", id));
    out.push_back(it->second);
  }
  return out;
}

std::vector<double> Scores::per_class_accuracy() const {
  std::vector<double> out;
  for (std::size_t i = 0; i < labels.size(); ++i) {
    long n = 0;
    for (long v : confusion[i]) n += v;
    out.push_back(n ? static_cast<double>(confusion[i][i]) / static_cast<double>(n) : 0.0);
  }
  return out;
}

Scores score(const std::vector<int>& truth, const std::vector<int>& predicted,
             const std::vector<int>& labels) {
  if (truth.size() != predicted.size()) throw std::invalid_argument("score: sizes differ");
  Scores s;
  s.labels = labels;
  s.confusion.assign(labels.size(), std::vector<long>(labels.size(), 0));
  std::map<int, std::size_t> index;
  for (std::size_t i = 0; i < labels.size(); ++i) index[labels[i]] = i;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    auto t = index.find(truth[i]), p = index.find(predicted[i]);
    if (t == index.end() || p == index.end()) throw std::invalid_argument("score: unknown label");
    ++s.confusion[t->second][p->second];
    s.correct += truth[i] == predicted[i];
    ++s.total;
  }
  return s;
}

}  // namespace hgg
