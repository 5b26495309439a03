#include "hgg/eval.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "hgg/random.h"

namespace hgg {

std::vector<std::string> protocol_names() {
  return {"rand25", "rand25-cv10", "cs", "cs-all", "loso"};
}

namespace {

// Each class's ids, sorted, then shuffled by the split's generator.
std::map<int, std::vector<std::string>> shuffled_by_class(const Dataset& d, Random& rng) {
  std::map<int, std::vector<std::string>> by_class;
  for (const auto& q : d.sequences) by_class[q.label].push_back(q.id);
  for (auto& [label, ids] : by_class) {
    std::sort(ids.begin(), ids.end());
    rng.shuffle(ids);
  }
  return by_class;
}

}  // namespace

Split make_split(const Dataset& d, const std::string& subset, const std::string& protocol,
                 std::uint64_t seed) {
  if (d.sequences.empty()) throw std::invalid_argument("split: the dataset has no sequences");
  Split s{d.name, subset, protocol, seed, {}};
  if (protocol == "rand25" || protocol == "rand25-cv10") {
    Random rng(derive_seed(seed, 100));
    auto by_class = shuffled_by_class(d, rng);
    Fold f;
    std::map<int, std::vector<std::string>> rest;
    for (auto& [label, ids] : by_class) {
      const auto n_test =
          static_cast<std::size_t>(std::lround(0.25 * static_cast<double>(ids.size())));
      f.test.insert(f.test.end(), ids.begin(), ids.begin() + static_cast<std::ptrdiff_t>(n_test));
      f.train.insert(f.train.end(), ids.begin() + static_cast<std::ptrdiff_t>(n_test), ids.end());
      rest[label].assign(ids.begin() + static_cast<std::ptrdiff_t>(n_test), ids.end());
    }
    std::sort(f.train.begin(), f.train.end());
    std::sort(f.test.begin(), f.test.end());
    if (protocol == "rand25") {
      s.folds.push_back(std::move(f));
    } else {
      // Deal each class's remaining (already shuffled) ids into ten parts in turn, continuing
      // from class to class, so that every part gets its share of every class.
      constexpr int kParts = 10;
      std::vector<std::vector<std::string>> parts(kParts);
      std::size_t next = 0;
      for (const auto& [label, ids] : rest)
        for (const auto& id : ids) parts[next++ % kParts].push_back(id);
      for (int i = 0; i < kParts; ++i) {
        Fold g;
        g.test = f.test;
        g.validation = parts[static_cast<std::size_t>(i)];
        for (int j = 0; j < kParts; ++j)
          if (j != i) g.train.insert(g.train.end(), parts[j].begin(), parts[j].end());
        std::sort(g.train.begin(), g.train.end());
        std::sort(g.validation.begin(), g.validation.end());
        if (g.validation.empty() || g.train.empty())
          throw std::invalid_argument("split rand25-cv10: too few sequences for ten folds");
        s.folds.push_back(std::move(g));
      }
    }
  } else if (protocol == "cs") {
    Fold f;
    for (const auto& q : d.sequences) (q.subject % 2 == 1 ? f.train : f.test).push_back(q.id);
    if (f.train.empty() || f.test.empty())
      throw std::invalid_argument("split cs: needs both odd- and even-numbered subjects");
    s.folds.push_back(std::move(f));
  } else if (protocol == "cs-all") {
    std::set<int> subject_set;
    for (const auto& q : d.sequences) subject_set.insert(q.subject);
    const std::vector<int> subjects(subject_set.begin(), subject_set.end());
    const int n = static_cast<int>(subjects.size()), k = n / 2;
    if (k < 1) throw std::invalid_argument("split cs-all: needs at least two subjects");
    // Every k-subset of the subjects, lexicographically: a selection mask from the first k.
    std::vector<int> pick(static_cast<std::size_t>(n), 0);
    std::fill(pick.begin(), pick.begin() + k, 1);
    do {
      std::set<int> train_subjects;
      for (int i = 0; i < n; ++i)
        if (pick[static_cast<std::size_t>(i)]) train_subjects.insert(subjects[i]);
      Fold f;
      for (const auto& q : d.sequences)
        (train_subjects.count(q.subject) ? f.train : f.test).push_back(q.id);
      s.folds.push_back(std::move(f));
    } while (std::prev_permutation(pick.begin(), pick.end()));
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
    throw std::invalid_argument(fmt::format(
        "unknown protocol '{}' (known: rand25, rand25-cv10, cs, cs-all, loso)", protocol));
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
