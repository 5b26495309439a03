#include "hgg/baselines.h"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>
#include <stdexcept>
#include <thread>

#include "enum_names.h"
#include "hgg/random.h"

namespace hgg {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Bounds are compared with this much room, so that a candidate is skipped only when its true
// distance is certainly above the best one: rounding can then never change the neighbour.
constexpr double kSafety = 1e-9;

int resolve_threads(int threads) {
  if (threads > 0) return threads;
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

// Runs body(i) for i in [0, n) on `threads` threads; results must not depend on the order.
template <class F>
void parallel_for(std::size_t n, int threads, F&& body) {
  threads = std::min<int>(resolve_threads(threads), static_cast<int>(std::max<std::size_t>(n, 1)));
  if (threads <= 1) {
    for (std::size_t i = 0; i < n; ++i) body(i);
    return;
  }
  std::atomic<std::size_t> next{0};
  std::exception_ptr error;
  std::mutex mutex;
  auto worker = [&] {
    for (std::size_t i; (i = next++) < n;) {
      try {
        body(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

void check_pair(const Frames& a, const Frames& b) {
  if (a.rows() == 0 || b.rows() == 0) throw std::invalid_argument("dtw: empty sequence");
  if (a.cols() != b.cols())
    throw std::invalid_argument(
        fmt::format("dtw: sequences of {} and {} features", a.cols(), b.cols()));
}

// A sequence laid out for the search: rows as given, the same values transposed (one run per
// feature, padded to whole blocks of kLanes frames, so that a row's costs against all frames
// vectorise across frames), and the box that holds all its rows.
constexpr int kLanes = 8;
constexpr std::ptrdiff_t kLaneStride = kLanes;
struct Prepared {
  const Frames* rows = nullptr;
  std::vector<double> columns;  // feature k of frame j at k * stride + j
  std::vector<double> lower, upper;
  int n = 0, d = 0, stride = 0;
};

Prepared prepare(const Frames& f) {
  Prepared p;
  p.rows = &f;
  p.n = static_cast<int>(f.rows());
  p.d = static_cast<int>(f.cols());
  p.stride = (p.n + kLanes - 1) / kLanes * kLanes;
  p.columns.assign(static_cast<std::size_t>(p.stride) * static_cast<std::size_t>(p.d), 0.0);
  p.lower.assign(static_cast<std::size_t>(p.d), kInf);
  p.upper.assign(static_cast<std::size_t>(p.d), -kInf);
  for (int j = 0; j < p.n; ++j)
    for (int k = 0; k < p.d; ++k) {
      const double v = f(j, k);
      p.columns[static_cast<std::size_t>(k) * p.stride + j] = v;
      p.lower[static_cast<std::size_t>(k)] = std::min(p.lower[static_cast<std::size_t>(k)], v);
      p.upper[static_cast<std::size_t>(k)] = std::max(p.upper[static_cast<std::size_t>(k)], v);
    }
  return p;
}

// Scratch space of one search, reused from pair to pair.
struct Scratch {
  std::vector<double> prev, cur, cost, suffix;
};

// Eight doubles in one value, for GCC and Clang to keep in vector registers (split into
// narrower registers, or scalars, where the target has none this wide).
typedef double Lanes __attribute__((vector_size(kLanes * sizeof(double))));

Lanes load_lanes(const double* p) {
  Lanes v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// The Euclidean costs of row i of a against rows lo..hi of b, into cost[lo..hi] (cost must
// hold whole blocks of kLanes past hi). Each cost sums the features in order, the same whatever
// the window, so every search computes the same numbers. Four blocks at a time give four
// independent chains of additions.
void row_costs(const Prepared& a, int i, const Prepared& b, int lo, int hi, double* cost) {
  const double* x = a.rows->row(i).data();
  const int first = lo / kLanes * kLanes, end = (hi / kLanes + 1) * kLanes;
  const auto stride = static_cast<std::size_t>(b.stride);
  auto finish = [&](const Lanes& acc, int j0) {
    for (int l = 0; l < kLanes; ++l) cost[j0 + l] = std::sqrt(acc[l]);
  };
  int j0 = first;
  for (; j0 + 4 * kLanes <= end; j0 += 4 * kLanes) {
    Lanes a0 = {}, a1 = {}, a2 = {}, a3 = {};
    const double* col = &b.columns[static_cast<std::size_t>(j0)];
    for (int k = 0; k < a.d; ++k, col += stride) {
      const double v = x[k];
      const Lanes e0 = v - load_lanes(col), e1 = v - load_lanes(col + kLaneStride);
      const Lanes e2 = v - load_lanes(col + 2 * kLaneStride);
      const Lanes e3 = v - load_lanes(col + 3 * kLaneStride);
      a0 += e0 * e0;
      a1 += e1 * e1;
      a2 += e2 * e2;
      a3 += e3 * e3;
    }
    finish(a0, j0);
    finish(a1, j0 + kLanes);
    finish(a2, j0 + 2 * kLanes);
    finish(a3, j0 + 3 * kLanes);
  }
  for (; j0 < end; j0 += kLanes) {
    Lanes acc = {};
    const double* col = &b.columns[static_cast<std::size_t>(j0)];
    for (int k = 0; k < a.d; ++k, col += stride) {
      const Lanes e = x[k] - load_lanes(col);
      acc += e * e;
    }
    finish(acc, j0);
  }
}

// The DTW recursion, stopped as soon as every cell of a row, plus `suffix[i]` (a lower bound
// of what the rows after row i must still add; null: none), exceeds `threshold`. Returns the
// unnormalised cost, or infinity when stopped. The arithmetic of a completed run does not
// depend on the threshold, so the exhaustive and the pruned search compute the same sums.
double dtw_core(const Prepared& a, const Prepared& b, double band, double threshold,
                const double* suffix, bool* abandoned, Scratch& s) {
  const int n = a.n, m = b.n;
  // Two rows of the cost table suffice: row i depends on row i - 1 only. Index 0 is the
  // virtual column before the first frame.
  s.prev.assign(static_cast<std::size_t>(m) + 1, kInf);
  s.cur.assign(static_cast<std::size_t>(m) + 1, kInf);
  s.cost.resize(static_cast<std::size_t>(b.stride));
  s.prev[0] = 0;
  for (int i = 0; i < n; ++i) {
    const DtwWindow w = dtw_window(n, m, band, i);
    row_costs(a, i, b, w.lo, w.hi, s.cost.data());
    std::fill(s.cur.begin(), s.cur.end(), kInf);
    double row_min = kInf;
    for (int j = w.lo + 1; j <= w.hi + 1; ++j) {
      const auto u = static_cast<std::size_t>(j);
      const double c = s.cost[u - 1] + std::min({s.prev[u - 1], s.prev[u], s.cur[u - 1]});
      s.cur[u] = c;
      row_min = std::min(row_min, c);
    }
    if (threshold < kInf && row_min + (suffix ? suffix[i] : 0.0) > threshold) {
      if (abandoned) *abandoned = true;
      return kInf;
    }
    std::swap(s.prev, s.cur);
  }
  return s.prev[static_cast<std::size_t>(m)];
}

// Distance between row i of a and row j of b.
double frame_distance(const Prepared& a, int i, const Prepared& b, int j) {
  return std::sqrt((a.rows->row(i) - b.rows->row(j)).squaredNorm());
}

// Distance from x to the box [lower, upper], feature by feature.
double box_distance(const double* x, const double* lower, const double* upper, int d) {
  double sum = 0;
  for (int k = 0; k < d; ++k) {
    const double e = std::max({x[k] - upper[k], lower[k] - x[k], 0.0});
    sum += e * e;
  }
  return std::sqrt(sum);
}

// The lower bound of a pair, unnormalised, whatever the band (a band only removes alignments):
// per row of a (into `rows`, for early abandoning) and in total, the larger of the two
// directions' sums. Every alignment holds the first and the last pair of frames, so those rows
// cost at least their corner; every other row is aligned with some row of the other sequence,
// so it costs at least its distance to the box that holds all of them (LB_Keogh with the whole
// sequence as its window, taken both ways, for sequences of any lengths). A window per row
// would give a tighter box for banded searches, but computing it cost ten times the alignment
// it might save at these lengths (measured; docs/PERFORMANCE.md).
double pair_bound(const Prepared& a, const Prepared& b, std::vector<double>& rows) {
  rows.resize(static_cast<std::size_t>(a.n));
  const double start = frame_distance(a, 0, b, 0), end = frame_distance(a, a.n - 1, b, b.n - 1);
  double forward = 0, backward = 0;
  for (int i = 0; i < a.n; ++i)
    forward += rows[static_cast<std::size_t>(i)] =
        i == 0         ? start
        : i == a.n - 1 ? end
                       : box_distance(a.rows->row(i).data(), b.lower.data(), b.upper.data(), a.d);
  for (int j = 0; j < b.n; ++j)
    backward += j == 0 ? start
                : j == b.n - 1
                    ? end
                    : box_distance(b.rows->row(j).data(), a.lower.data(), a.upper.data(), a.d);
  return std::max(forward, backward);
}

}  // namespace

DtwWindow dtw_window(int n, int m, double band, int i) {
  if (band < 0) return {0, m - 1};
  const double slope = static_cast<double>(m) / static_cast<double>(n);
  const int width = std::max(static_cast<int>(std::ceil(band * std::max(n, m))),
                             static_cast<int>(std::ceil(slope)));
  const int centre = static_cast<int>(std::llround(static_cast<double>(i + 1) * slope)) - 1;
  return {std::max(0, centre - width), std::min(m - 1, centre + width)};
}

double dtw_distance(const Frames& a, const Frames& b, double band, bool normalise) {
  check_pair(a, b);
  Scratch s;
  const double raw = dtw_core(prepare(a), prepare(b), band, kInf, nullptr, nullptr, s);
  return normalise ? raw / static_cast<double>(a.rows() + b.rows()) : raw;
}

double dtw_lower_bound(const Frames& a, const Frames& b, bool normalise) {
  check_pair(a, b);
  std::vector<double> rows;
  const double total = pair_bound(prepare(a), prepare(b), rows);
  return normalise ? total / static_cast<double>(a.rows() + b.rows()) : total;
}

const std::vector<double>& dtw_band_candidates() {
  static const std::vector<double> bands{-1, 0.05, 0.1, 0.2, 0.3};
  return bands;
}

struct DtwNearestNeighbour::Index {
  std::vector<Frames> frames;
  std::vector<Prepared> prepared;  // point into frames
  std::vector<int> labels, subjects;
};

DtwNearestNeighbour::DtwNearestNeighbour(DtwParams params) : params_(params) {
  if (!std::isfinite(params_.band))
    throw std::invalid_argument("dtw: band must be a number (negative: none)");
  if (params_.threads < 0) throw std::invalid_argument("dtw: threads must be >= 0");
}

void DtwNearestNeighbour::fit(const std::vector<Frames>& training, const std::vector<int>& labels,
                              const std::vector<int>& subjects) {
  if (training.empty() || training.size() != labels.size())
    throw std::invalid_argument("dtw 1-nn: needs as many labels as training sequences");
  if (!subjects.empty() && subjects.size() != training.size())
    throw std::invalid_argument("dtw 1-nn: needs one subject per training sequence");
  for (const auto& f : training) {
    if (f.rows() == 0) throw std::invalid_argument("dtw 1-nn: an empty training sequence");
    if (f.cols() != training[0].cols())
      throw std::invalid_argument("dtw 1-nn: training sequences of different feature counts");
  }
  auto index = std::make_shared<Index>();
  index->frames = training;
  for (const auto& f : index->frames) index->prepared.push_back(prepare(f));
  index->labels = labels;
  index->subjects = subjects;
  index_ = index;
  band_ = params_.band;
  band_accuracy_.clear();
  if (!params_.choose_band) return;
  std::vector<int> distinct = subjects;
  std::sort(distinct.begin(), distinct.end());
  distinct.erase(std::unique(distinct.begin(), distinct.end()), distinct.end());
  if (distinct.size() < 2)
    throw std::invalid_argument(
        "dtw 1-nn: choosing the band needs training sequences of at least two subjects");
  // Leave one subject out: each training sequence's neighbour among the other subjects'.
  const auto& bands = dtw_band_candidates();
  const std::size_t n = training.size();
  std::vector<char> correct(bands.size() * n, 0);
  parallel_for(bands.size() * n, params_.threads, [&](std::size_t k) {
    const std::size_t b = k / n, i = k % n;
    const Neighbour nn = nearest(index->frames[i], bands[b], subjects[i]);
    correct[k] = nn.index >= 0 && labels[static_cast<std::size_t>(nn.index)] == labels[i];
  });
  double best = -1;
  for (std::size_t b = 0; b < bands.size(); ++b) {
    const auto first = correct.begin() + static_cast<std::ptrdiff_t>(b * n);
    const double acc =
        static_cast<double>(std::count(first, first + static_cast<std::ptrdiff_t>(n), 1)) /
        static_cast<double>(n);
    band_accuracy_.push_back(acc);
    if (acc > best) best = acc, band_ = bands[b];
  }
}

DtwNearestNeighbour::Neighbour DtwNearestNeighbour::nearest(const Frames& query, double band,
                                                            int exclude_subject,
                                                            DtwSearchStats* stats) const {
  if (!index_) throw std::logic_error("dtw 1-nn: predict before fit");
  const Index& ix = *index_;
  if (query.rows() == 0) throw std::invalid_argument("dtw 1-nn: an empty sequence");
  if (query.cols() != ix.frames[0].cols())
    throw std::invalid_argument(fmt::format("dtw 1-nn: a sequence of {} features, training had {}",
                                            query.cols(), ix.frames[0].cols()));
  const Prepared q = prepare(query);
  auto excluded = [&](std::size_t k) {
    return exclude_subject >= 0 && !ix.subjects.empty() && ix.subjects[k] == exclude_subject;
  };
  auto scale = [&](std::size_t k) {
    return params_.normalise ? static_cast<double>(query.rows() + ix.frames[k].rows()) : 1.0;
  };
  Neighbour best{-1, kInf};
  DtwSearchStats local;
  Scratch scratch;
  if (!params_.lower_bounds) {
    for (std::size_t k = 0; k < ix.frames.size(); ++k) {
      if (excluded(k)) continue;
      ++local.pairs;
      const double d =
          dtw_core(q, ix.prepared[k], band, kInf, nullptr, nullptr, scratch) / scale(k);
      if (d < best.distance) best = {static_cast<int>(k), d};
    }
  } else {
    // Candidates in order of their lower bound, so that a near neighbour is found early and
    // the threshold that prunes and abandons the others is tight.
    std::vector<std::pair<double, std::size_t>> order;
    std::vector<std::vector<double>> rows(ix.frames.size());
    for (std::size_t k = 0; k < ix.frames.size(); ++k) {
      if (excluded(k)) continue;
      order.emplace_back(pair_bound(q, ix.prepared[k], rows[k]) / scale(k), k);
    }
    std::sort(order.begin(), order.end());
    local.pairs = order.size();
    for (std::size_t at = 0; at < order.size(); ++at) {
      const auto [lb, k] = order[at];
      if (lb > best.distance * (1 + kSafety)) {
        local.pruned += order.size() - at;  // every later candidate's bound is at least this
        break;
      }
      // What the rows after each row must still add, at least.
      const auto& r = rows[k];
      scratch.suffix.assign(r.size(), 0.0);
      for (std::size_t i = r.size() - 1; i > 0; --i)
        scratch.suffix[i - 1] = scratch.suffix[i] + r[i];
      bool abandoned = false;
      const double threshold =
          best.distance < kInf ? best.distance * scale(k) * (1 + kSafety) : kInf;
      const std::vector<double> suffix = scratch.suffix;
      const double raw =
          dtw_core(q, ix.prepared[k], band, threshold, suffix.data(), &abandoned, scratch);
      if (abandoned) {
        ++local.abandoned;
        continue;
      }
      const double d = raw / scale(k);
      if (d < best.distance || (d == best.distance && static_cast<int>(k) < best.index))
        best = {static_cast<int>(k), d};
    }
  }
  if (stats) {
    stats->pairs += local.pairs;
    stats->pruned += local.pruned;
    stats->abandoned += local.abandoned;
  }
  return best;
}

int DtwNearestNeighbour::predict(const Frames& sequence) const {
  const Neighbour nn = nearest(sequence, band_);
  return index_->labels[static_cast<std::size_t>(nn.index)];
}

std::vector<int> DtwNearestNeighbour::predict(const std::vector<Frames>& sequences) const {
  std::vector<int> out(sequences.size(), -1);
  std::vector<DtwSearchStats> stats(sequences.size());
  parallel_for(sequences.size(), params_.threads, [&](std::size_t i) {
    const Neighbour nn = nearest(sequences[i], band_, -1, &stats[i]);
    out[i] = index_->labels[static_cast<std::size_t>(nn.index)];
  });
  stats_ = {};
  for (const auto& s : stats) {
    stats_.pairs += s.pairs;
    stats_.pruned += s.pruned;
    stats_.abandoned += s.abandoned;
  }
  return out;
}

// ---- Linear / RBF SVM ---------------------------------------------------------------------------

std::vector<double> resample_flat(const Frames& s, int length) {
  if (s.rows() == 0 || length < 1) throw std::invalid_argument("resample: empty sequence");
  const Eigen::Index d = s.cols();
  std::vector<double> out(static_cast<std::size_t>(length) * static_cast<std::size_t>(d));
  for (int t = 0; t < length; ++t) {
    const double at = length == 1 ? 0.0
                                  : static_cast<double>(t) * static_cast<double>(s.rows() - 1) /
                                        static_cast<double>(length - 1);
    const auto lo = static_cast<Eigen::Index>(std::floor(at));
    const Eigen::Index hi = std::min<Eigen::Index>(lo + 1, s.rows() - 1);
    const double w = at - static_cast<double>(lo);
    for (Eigen::Index k = 0; k < d; ++k)
      out[static_cast<std::size_t>(t * d + k)] = (1 - w) * s(lo, k) + w * s(hi, k);
  }
  return out;
}

std::vector<double> sequence_features(const Frames& s, const LinearParams& p) {
  std::vector<double> out = resample_flat(s, p.length);
  if (!p.differences) return out;
  const auto d = static_cast<std::size_t>(s.cols());
  for (std::size_t t = 1; t < static_cast<std::size_t>(p.length); ++t)
    for (std::size_t k = 0; k < d; ++k) out.push_back(out[t * d + k] - out[(t - 1) * d + k]);
  return out;
}

void LinearClassifier::fit(const std::vector<Frames>& training, const std::vector<int>& labels,
                           const std::vector<int>& subjects) {
  if (training.empty() || training.size() != labels.size())
    throw std::invalid_argument("linear: needs as many labels as training sequences");
  if (params_.length < 1) throw std::invalid_argument("linear: length must be >= 1");
  FeatureRows x;
  for (const auto& s : training) {
    const std::vector<double> v = sequence_features(s, params_);
    if (x.features == 0) x.features = static_cast<int>(v.size());
    if (static_cast<int>(v.size()) != x.features)
      throw std::invalid_argument("linear: training sequences of different feature counts");
    x.values.insert(x.values.end(), v.begin(), v.end());
  }
  readout_ = LinearReadout(params_.readout);
  readout_.fit(x, labels, subjects);
}

int LinearClassifier::predict(const Frames& sequence) const {
  if (!readout_.fitted()) throw std::logic_error("linear: predict before fit");
  const std::vector<double> v = sequence_features(sequence, params_);
  if (static_cast<int>(v.size()) != readout_.state().features)
    throw std::invalid_argument("linear: sequence features differ from training");
  return readout_.predict(v.data());
}

BaselineParams default_baseline_params() {
  BaselineParams p;
  p.preprocess.frame = BodyFrame::heading;
  p.preprocess.scale = ScaleMode::body;
  return p;
}

BaselineParams default_baseline_params(const std::string& method) {
  BaselineParams p = default_baseline_params();
  if (method == "dtw-1nn")
    p.preprocess.joint_weight_power = 1;
  else if (method != "linear")
    throw std::invalid_argument(
        fmt::format("baselines: no method '{}' (dtw-1nn or linear)", method));
  return p;
}

}  // namespace hgg
