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

std::vector<LabelledSegment> segments_of(const std::vector<int>& frame_labels) {
  std::vector<LabelledSegment> out;
  for (std::size_t t = 0; t < frame_labels.size(); ++t) {
    if (frame_labels[t] < 0) continue;
    if (!out.empty() && out.back().label == frame_labels[t] && out.back().end + 1 == t)
      out.back().end = t;
    else
      out.push_back({t, t, frame_labels[t]});
  }
  return out;
}

std::vector<int> frames_of(const std::vector<LabelledSegment>& segments, std::size_t frames) {
  std::vector<int> out(frames, -1);
  for (const auto& s : segments) {
    if (s.end >= frames || s.start > s.end)
      throw std::invalid_argument("frames_of: a segment outside the stream");
    std::fill(out.begin() + static_cast<long>(s.start), out.begin() + static_cast<long>(s.end) + 1,
              s.label);
  }
  return out;
}

F1Counts& F1Counts::operator+=(const F1Counts& o) {
  true_positives += o.true_positives;
  false_positives += o.false_positives;
  false_negatives += o.false_negatives;
  return *this;
}

double F1Counts::f1() const {
  const double tp = static_cast<double>(true_positives);
  const double denominator = 2 * tp + static_cast<double>(false_positives + false_negatives);
  return denominator > 0 ? 100.0 * 2 * tp / denominator : 0.0;
}

F1Counts segmental_f1(const std::vector<LabelledSegment>& truth,
                      const std::vector<LabelledSegment>& predicted, double iou_threshold) {
  F1Counts c;
  std::vector<bool> used(truth.size(), false);
  for (const auto& p : predicted) {
    double best = -1;
    std::size_t best_j = 0;
    for (std::size_t j = 0; j < truth.size(); ++j) {
      const auto& t = truth[j];
      if (t.label != p.label) continue;
      const std::size_t lo = std::max(t.start, p.start), hi = std::min(t.end, p.end);
      const double inter = hi >= lo ? static_cast<double>(hi - lo + 1) : 0.0;
      const double uni = static_cast<double>(t.end - t.start + 1 + p.end - p.start + 1) - inter;
      const double iou = inter / uni;
      if (iou > best) best = iou, best_j = j;
    }
    if (best >= iou_threshold && !used[best_j]) {
      ++c.true_positives;
      used[best_j] = true;
    } else {
      ++c.false_positives;
    }
  }
  c.false_negatives = static_cast<long>(std::count(used.begin(), used.end(), false));
  return c;
}

double edit_score(const std::vector<LabelledSegment>& truth,
                  const std::vector<LabelledSegment>& predicted) {
  const std::size_t n = truth.size(), m = predicted.size();
  if (n == 0 && m == 0) return 100.0;
  std::vector<std::size_t> row(m + 1), next(m + 1);
  for (std::size_t j = 0; j <= m; ++j) row[j] = j;
  for (std::size_t i = 1; i <= n; ++i) {
    next[0] = i;
    for (std::size_t j = 1; j <= m; ++j)
      next[j] = std::min({row[j] + 1, next[j - 1] + 1,
                          row[j - 1] + (truth[i - 1].label == predicted[j - 1].label ? 0 : 1)});
    row.swap(next);
  }
  return 100.0 * (1.0 - static_cast<double>(row[m]) / static_cast<double>(std::max(n, m)));
}

std::vector<long> detection_delays(const std::vector<LabelledSegment>& truth,
                                   const std::vector<int>& decided) {
  std::vector<long> out;
  for (const auto& t : truth) {
    if (t.end >= decided.size())
      throw std::invalid_argument("detection_delays: a segment past the decided frames");
    long delay = -1;
    for (std::size_t f = t.start; f <= t.end; ++f)
      if (decided[f] == t.label) {
        delay = static_cast<long>(f - t.start);
        break;
      }
    out.push_back(delay);
  }
  return out;
}

}  // namespace hgg
