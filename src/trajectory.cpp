#include "hgg/trajectory.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <stdexcept>
#include <utility>

namespace hgg {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<float> distance_table(const NeuronGrid& map) {
  const int n = map.size(), dim = map.dim();
  const std::vector<float> w = map.weights();
  std::vector<float> t(static_cast<std::size_t>(n) * static_cast<std::size_t>(n), 0.0f);
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b) {
      const float d = std::sqrt(squared_distance(&w[static_cast<std::size_t>(a) * dim],
                                                 &w[static_cast<std::size_t>(b) * dim], dim));
      t[static_cast<std::size_t>(a) * n + b] = d;
      t[static_cast<std::size_t>(b) * n + a] = d;
    }
  return t;
}

// The class of the largest score, ties to the lowest index.
std::size_t argmax(const double* v, std::size_t n) {
  std::size_t best = 0;
  for (std::size_t j = 1; j < n; ++j)
    if (v[j] > v[best]) best = j;
  return best;
}
}  // namespace

TrajectoryTables trajectory_tables(const NeuronGrid& posture, const NeuronGrid& motion) {
  if (posture.size() < 1) throw std::invalid_argument("trajectories: an empty posture map");
  TrajectoryTables t;
  t.posture = distance_table(posture);
  t.posture_neurons = posture.size();
  if (motion.size() > 0) {
    t.motion = distance_table(motion);
    t.motion_neurons = motion.size();
  }
  return t;
}

namespace {
// The table rows of `frames` winners, one after another: frames x neurons costs.
std::vector<float> table_rows(const std::vector<float>& table, int neurons, const int* winners,
                              std::size_t frames) {
  const auto n = static_cast<std::size_t>(neurons);
  std::vector<float> out;
  out.reserve(frames * n);
  for (std::size_t i = 0; i < frames; ++i) {
    const auto row =
        table.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(winners[i]) * n);
    out.insert(out.end(), row, row + static_cast<std::ptrdiff_t>(n));
  }
  return out;
}
}  // namespace

TrajectoryQuery query_from_path(const TrajectoryView& path, const TrajectoryTables& t) {
  if (path.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  TrajectoryQuery q;
  q.frames = path.frames;
  q.posture_neurons = t.posture_neurons;
  q.posture = table_rows(t.posture, t.posture_neurons, path.posture, path.frames);
  if (path.motion && t.motion_neurons > 0) {
    q.motion_neurons = t.motion_neurons;
    q.motion = table_rows(t.motion, t.motion_neurons, path.motion, path.frames);
  }
  return q;
}

namespace {
// Each of `frames` rows' Euclidean distances to every neuron of the map, frames x size().
std::vector<float> frame_costs(const NeuronGrid& map, const float* x, std::size_t frames) {
  const auto n = static_cast<std::size_t>(map.size());
  std::vector<float> out(frames * n);
  for (std::size_t i = 0; i < frames; ++i) {
    map.distances_sq(x + i * static_cast<std::size_t>(map.dim()), out.data() + i * n);
    for (std::size_t k = 0; k < n; ++k) out[i * n + k] = std::sqrt(out[i * n + k]);
  }
  return out;
}
}  // namespace

TrajectoryQuery query_from_frames(const NeuronGrid& posture_map, const float* x,
                                  const NeuronGrid& motion_map, const float* m,
                                  std::size_t frames) {
  if (frames == 0) throw std::invalid_argument("trajectories: a sequence of no frames");
  TrajectoryQuery q;
  q.frames = frames;
  q.posture_neurons = posture_map.size();
  q.posture = frame_costs(posture_map, x, frames);
  if (m && motion_map.size() > 0) {
    q.motion_neurons = motion_map.size();
    q.motion = frame_costs(motion_map, m, frames);
  }
  return q;
}

double trajectory_dtw(const TrajectoryQuery& q, const TrajectoryView& b, double threshold) {
  if (q.frames == 0 || b.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  const std::size_t n = q.frames, m = b.frames;
  const bool motion = b.motion && q.motion_neurons > 0;
  const double limit = threshold >= 0 ? threshold * static_cast<double>(n + m) : kInf;
  // Two rows of cumulative costs, reused across calls on one thread.
  thread_local std::vector<float> prev, cur;
  prev.resize(m);
  cur.resize(m);
  const auto pn = static_cast<std::size_t>(q.posture_neurons);
  const auto mn = static_cast<std::size_t>(q.motion_neurons);
  for (std::size_t i = 0; i < n; ++i) {
    const float* pr = q.posture.data() + i * pn;
    const float* mr = motion ? q.motion.data() + i * mn : nullptr;
    float row_min = std::numeric_limits<float>::infinity();
    for (std::size_t j = 0; j < m; ++j) {
      const float c = pr[b.posture[j]] + (mr ? mr[b.motion[j]] : 0.0f);
      float best;
      if (i == 0)
        best = j == 0 ? 0.0f : cur[j - 1];
      else if (j == 0)
        best = prev[0];
      else
        best = std::min({prev[j], prev[j - 1], cur[j - 1]});
      cur[j] = best + c;
      row_min = std::min(row_min, cur[j]);
    }
    // Every alignment passes through row i, and costs never decrease along one.
    if (static_cast<double>(row_min) > limit) return kInf;
    std::swap(prev, cur);
  }
  return static_cast<double>(prev[m - 1]) / static_cast<double>(n + m);
}

double trajectory_dtw(const TrajectoryView& a, const TrajectoryView& b, const TrajectoryTables& t,
                      double threshold) {
  if (a.frames == 0 || b.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  return trajectory_dtw(query_from_path(a, t), b, threshold);
}

TrajectoryView TrajectoryMemory::view(std::size_t i) const {
  TrajectoryView v;
  v.posture = posture.data() + starts[i];
  v.motion = motion.empty() ? nullptr : motion.data() + starts[i];
  v.frames = starts[i + 1] - starts[i];
  return v;
}

std::vector<double> TrajectoryMemory::class_distances(const TrajectoryQuery& query,
                                                      const std::vector<char>& exclude) const {
  std::vector<double> best(static_cast<std::size_t>(class_count), kInf);
  for (std::size_t i = 0; i < sequences(); ++i) {
    if (!exclude.empty() && exclude[i]) continue;
    double& b = best[static_cast<std::size_t>(classes[i])];
    b = std::min(b, trajectory_dtw(query, view(i), std::isfinite(b) ? b : -1));
  }
  return best;
}

std::vector<double> TrajectoryMemory::fused_scores(const std::vector<double>& readout_scores,
                                                   const Calibration& readout_calibration,
                                                   const std::vector<double>& distances) const {
  const std::vector<double> p = calibrated_probabilities(readout_scores, readout_calibration);
  std::vector<double> f(p.size());
  for (std::size_t c = 0; c < p.size(); ++c) {
    f[c] = std::log(std::max(p[c], 1e-300));
    if (weight > 0) f[c] -= weight * distances[c] / scale;  // +inf distance: -inf
  }
  return f;
}

const std::vector<double>& trajectory_weight_candidates() {
  static const std::vector<double> w{0, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 64, 128};
  return w;
}

TrajectoryChoice choose_trajectory_weight(
    TrajectoryMemory& memory, const std::function<TrajectoryQuery(std::size_t)>& query_of,
    const std::vector<double>& held_out_scores, const Calibration& readout_calibration,
    const std::vector<int>& labels, const std::vector<int>& fold, int threads) {
  const std::size_t n = labels.size();
  const auto k = static_cast<std::size_t>(memory.class_count);
  if (n == 0 || memory.sequences() != n || fold.size() != n || held_out_scores.size() != n * k)
    throw std::invalid_argument("trajectories: one sequence, fold and row of scores per label");
  // Each row's distances to the other folds' sequences, class by class.
  std::vector<double> d(n * k);
  std::exception_ptr failure;
  const int t = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, t))
  for (std::size_t r = 0; r < n; ++r) {
    try {
      std::vector<char> exclude(n);
      for (std::size_t j = 0; j < n; ++j) exclude[j] = fold[j] == fold[r];
      const auto row = memory.class_distances(query_of(r), exclude);
      std::copy(row.begin(), row.end(), d.begin() + static_cast<std::ptrdiff_t>(r * k));
    } catch (...) {
#pragma omp critical(hgg_trajectory_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  // The unit of distance: the median row's nearest class.
  std::vector<double> nearest;
  for (std::size_t r = 0; r < n; ++r) {
    const double v = *std::min_element(d.begin() + static_cast<std::ptrdiff_t>(r * k),
                                       d.begin() + static_cast<std::ptrdiff_t>((r + 1) * k));
    if (std::isfinite(v)) nearest.push_back(v);
  }
  memory.scale = 1;
  if (!nearest.empty()) {
    std::nth_element(nearest.begin(),
                     nearest.begin() + static_cast<std::ptrdiff_t>(nearest.size() / 2),
                     nearest.end());
    const double median = nearest[nearest.size() / 2];
    if (median > 0) memory.scale = median;
  }
  TrajectoryChoice choice;
  long best = -1;
  std::vector<double> fused(n * k), best_fused;
  for (const double w : trajectory_weight_candidates()) {
    memory.weight = w;
    long correct = 0;
    for (std::size_t r = 0; r < n; ++r) {
      const std::vector<double> s(
          held_out_scores.begin() + static_cast<std::ptrdiff_t>(r * k),
          held_out_scores.begin() + static_cast<std::ptrdiff_t>((r + 1) * k));
      const std::vector<double> dr(d.begin() + static_cast<std::ptrdiff_t>(r * k),
                                   d.begin() + static_cast<std::ptrdiff_t>((r + 1) * k));
      const auto f = memory.fused_scores(s, readout_calibration, dr);
      std::copy(f.begin(), f.end(), fused.begin() + static_cast<std::ptrdiff_t>(r * k));
      correct += static_cast<int>(argmax(f.data(), k)) == labels[r];
    }
    choice.accuracy.push_back(static_cast<double>(correct) / static_cast<double>(n));
    if (correct > best) best = correct, choice.weight = w, best_fused = fused;  // ties: smaller
  }
  memory.weight = choice.weight;
  memory.calibration = {};
  if (choice.weight > 0) {
    // A class no other fold holds scores -inf; calibration needs finite scores, and 200 below
    // the row's lowest finite one is a probability of nothing.
    for (std::size_t r = 0; r < n; ++r) {
      const auto b = best_fused.begin() + static_cast<std::ptrdiff_t>(r * k);
      double lo = kInf;
      for (std::size_t c = 0; c < k; ++c)
        if (std::isfinite(b[static_cast<std::ptrdiff_t>(c)]))
          lo = std::min(lo, b[static_cast<std::ptrdiff_t>(c)]);
      for (std::size_t c = 0; c < k; ++c)
        if (!std::isfinite(b[static_cast<std::ptrdiff_t>(c)]))
          b[static_cast<std::ptrdiff_t>(c)] = std::isfinite(lo) ? lo - 200 : -200;
    }
    memory.calibration = calibrate(best_fused, static_cast<int>(k), labels);
  }
  return choice;
}

}  // namespace hgg
