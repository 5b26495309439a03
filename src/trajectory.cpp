#include "hgg/trajectory.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>
#include <stdexcept>
#include <utility>

#include "simd/simd.h"

namespace hgg {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

std::vector<float> distance_table(const NeuronGrid& map, const std::vector<float>& scale) {
  const int n = map.size(), dim = map.dim();
  std::vector<float> w = map.weights();
  if (!scale.empty()) {
    if (static_cast<int>(scale.size()) != dim)
      throw std::invalid_argument(fmt::format(
          "trajectories: {} feature factors for a map of {} features", scale.size(), dim));
    for (std::size_t i = 0; i < w.size(); ++i) w[i] *= scale[i % static_cast<std::size_t>(dim)];
  }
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

std::vector<float> joint_feature_scale(const std::vector<double>& joint_weights, int dim) {
  if (joint_weights.empty()) return {};
  if (dim != 3 * static_cast<int>(joint_weights.size()))
    throw std::invalid_argument(fmt::format(
        "trajectories: joint weights for {} joints, features of {} values (not 3 a joint)",
        joint_weights.size(), dim));
  std::vector<float> s;
  s.reserve(static_cast<std::size_t>(dim));
  for (const double w : joint_weights)
    for (int k = 0; k < 3; ++k) s.push_back(static_cast<float>(w));
  return s;
}

TrajectoryTables trajectory_tables(const NeuronGrid& posture, const NeuronGrid& motion,
                                   double motion_weight, const std::vector<float>& feature_scale) {
  if (posture.size() < 1) throw std::invalid_argument("trajectories: an empty posture map");
  if (!(motion_weight >= 0) || !std::isfinite(motion_weight))
    throw std::invalid_argument("trajectories: the motion weight must be >= 0 and finite");
  TrajectoryTables t;
  t.posture = distance_table(posture, feature_scale);
  t.posture_neurons = posture.size();
  if (motion.size() > 0) {
    std::vector<float> motion_scale = feature_scale;
    if (!feature_scale.empty() && motion.dim() == 2 * posture.dim())
      motion_scale.insert(motion_scale.end(), feature_scale.begin(), feature_scale.end());
    t.motion = distance_table(motion, motion_scale);
    if (motion_weight != 1)
      for (float& d : t.motion) d *= static_cast<float>(motion_weight);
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
                                  const NeuronGrid& motion_map, const float* m, std::size_t frames,
                                  double motion_weight) {
  if (frames == 0) throw std::invalid_argument("trajectories: a sequence of no frames");
  if (!(motion_weight >= 0) || !std::isfinite(motion_weight))
    throw std::invalid_argument("trajectories: the motion weight must be >= 0 and finite");
  TrajectoryQuery q;
  q.frames = frames;
  q.posture_neurons = posture_map.size();
  q.posture = frame_costs(posture_map, x, frames);
  if (m && motion_map.size() > 0) {
    q.motion_neurons = motion_map.size();
    q.motion = frame_costs(motion_map, m, frames);
    if (motion_weight != 1)
      for (float& d : q.motion) d *= static_cast<float>(motion_weight);
  }
  return q;
}

BandColumns band_columns(std::size_t i, std::size_t n, std::size_t m, double band) {
  if (band <= 0 || n <= 1) return {0, m - 1};
  const double slope = static_cast<double>(m - 1) / static_cast<double>(n - 1);
  const double r = std::max({band * static_cast<double>(std::max(n, m)), slope, 1.0});
  const double centre = static_cast<double>(i) * slope;
  BandColumns c;
  c.lo = centre - r <= 0 ? 0 : static_cast<std::size_t>(std::ceil(centre - r));
  c.hi = std::min(m - 1, static_cast<std::size_t>(std::floor(centre + r)));
  return c;
}

double trajectory_dtw(const TrajectoryQuery& q, const TrajectoryView& b, double threshold,
                      double band) {
  if (q.frames == 0 || b.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  if (!(band >= 0)) throw std::invalid_argument("trajectories: the band must be >= 0");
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
    const BandColumns cols = band_columns(i, n, m, band);
    for (std::size_t j = 0; j < m; ++j) {
      if (j < cols.lo || j > cols.hi) {  // outside the band: no alignment passes here
        cur[j] = std::numeric_limits<float>::infinity();
        continue;
      }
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
                      double threshold, double band) {
  if (a.frames == 0 || b.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  return trajectory_dtw(query_from_path(a, t), b, threshold, band);
}

TrajectoryView TrajectoryMemory::view(std::size_t i) const {
  TrajectoryView v;
  v.posture = posture.data() + starts[i];
  v.motion = motion.empty() ? nullptr : motion.data() + starts[i];
  v.frames = starts[i + 1] - starts[i];
  return v;
}

namespace {
using simd::IndexLanes;
using simd::Lanes;
constexpr int kLanes = NeuronGrid::kBlock;

// The smallest float f with f >= x (x finite and non-negative, or +inf): a row minimum above f is
// above x, so that a lane abandoned against f is one trajectory_dtw abandons against x.
float float_at_or_above(double x) {
  if (!std::isfinite(x)) return std::numeric_limits<float>::infinity();
  float f = static_cast<float>(x);
  if (static_cast<double>(f) < x) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

// Each class's least trajectory_dtw from q to the stored paths in `order`, sixteen paths at a time,
// one per vector lane: one path's row of cumulative costs is a chain (each cell waits on its left
// neighbour), and sixteen chains side by side keep the vector units busy where one keeps a scalar
// unit waiting. Each lane runs its own path a row at a time, at its own row of q, and takes the
// next path in `order` as soon as its own is finished or abandoned, with its class's least
// distance so far as its limit, so that abandoning prunes as it does path by path. A lane's cells
// are trajectory_dtw's, by the same float operations, so that every finished path's distance is
// its own call's bit for bit: a lane past the end of its path costs +inf (no cell of the path
// reads a cell to its right), and row 0's cells follow from a column -1 that holds 0 in row 0
// and +inf below it, and from a row -1 of +inf. A path is abandoned when a row's every cell is
// above limit x (n + m), the limit rounded up to a float, so that no path trajectory_dtw would
// keep is abandoned.
// `best` holds each class's k least distances so far, ascending (class c's at [c k, c k + k)),
// and a path's limit is its class's k-th: with k = 1 the class's least.
void lane_distances(const TrajectoryQuery& q, const TrajectoryMemory& memory,
                    const std::vector<std::size_t>& order, std::size_t k,
                    std::vector<double>& best) {
  const std::size_t n = q.frames;
  const float inf = std::numeric_limits<float>::infinity();
  const bool motion = !memory.motion.empty() && q.motion_neurons > 0;
  const auto pn = q.posture_neurons, mn = q.motion_neurons;
  // The lanes' gathers index q's costs with 32-bit offsets.
  if (n * static_cast<std::size_t>(std::max(pn, mn)) >
      static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw std::invalid_argument("trajectories: a sequence too long to align (frames x neurons)");
  std::size_t longest = 0;
  for (const std::size_t s : order)
    longest = std::max(longest, memory.starts[s + 1] - memory.starts[s]);
  // Per column c: each lane's winners and its padding cost, 0 inside its path and +inf past its
  // end (winner 0 there); column c + 1 of prev and cur is the path's frame c, column 0 is
  // column -1.
  thread_local std::vector<IndexLanes> posture_index, motion_index;
  thread_local std::vector<Lanes> padding, prev, cur;
  posture_index.assign(longest, IndexLanes{});
  motion_index.assign(longest, IndexLanes{});
  padding.assign(longest, simd::broadcast(inf));
  prev.assign(longest + 1, simd::broadcast(inf));
  cur.assign(longest + 1, simd::broadcast(inf));
  std::size_t path[kLanes] = {}, length[kLanes] = {};
  bool active[kLanes] = {};
  // Each lane's row of q; live is -1 in a lane that runs a path (an idle lane stays at row 0,
  // inside q).
  IndexLanes row{}, live{};
  Lanes limit = simd::broadcast(inf);
  std::size_t next = 0, width = 0;
  // Lane l takes the next path (columns written as far as its own or its last path reached),
  // or stays idle, every column +inf, when none is left.
  auto load = [&](int l) {
    const std::size_t old = length[l];
    active[l] = next < order.size();
    length[l] = 0;
    if (active[l]) {
      path[l] = order[next++];
      length[l] = memory.starts[path[l] + 1] - memory.starts[path[l]];
    }
    const std::size_t first = active[l] ? memory.starts[path[l]] : 0;
    for (std::size_t j = 0; j < std::max(old, length[l]); ++j) {
      const bool inside = j < length[l];
      posture_index[j][l] = inside ? memory.posture[first + j] : 0;
      motion_index[j][l] = inside && motion ? memory.motion[first + j] : 0;
      padding[j][l] = inside ? 0.0f : inf;
    }
    for (std::size_t j = 1; j <= length[l]; ++j) prev[j][l] = inf;  // row -1
    row[l] = 0;
    live[l] = active[l] ? -1 : 0;
    double b =
        active[l] ? best[static_cast<std::size_t>(memory.classes[path[l]]) * k + k - 1] : kInf;
    if (active[l] && !memory.radius.empty()) b *= memory.radius[path[l]];  // in its own units
    limit[l] = std::isfinite(b) ? float_at_or_above(b * static_cast<double>(n + length[l])) : inf;
  };
  auto widest = [&] {
    width = 0;
    for (int l = 0; l < kLanes; ++l) width = std::max(width, length[l]);
  };
  for (int l = 0; l < kLanes; ++l) load(l);
  widest();
  const Lanes zero = simd::broadcast(0.0f), infs = simd::broadcast(inf);
  const IndexLanes ones = IndexLanes{} + 1, last_row = IndexLanes{} + static_cast<int>(n - 1);
  // memory.band: each lane's columns of its own row; a cell outside them costs +inf, added as
  // the padding is (the bits of +inf where outside, of +0 inside: c + 0 is c).
  const bool banded = memory.band > 0;
  const auto inf_bits = std::bit_cast<IndexLanes>(infs);
  IndexLanes band_lo{}, band_hi{};
  while (width > 0) {                  // until every lane is idle
    prev[0] = row == 0 ? zero : infs;  // column -1: 0 in row 0, +inf below
    const IndexLanes posture_row = row * pn, motion_row = row * mn;  // the rows' first costs
    // The columns some lane's band holds, [first, last): outside them every cell is +inf, so
    // they are only written, not computed (every column without a band).
    std::size_t first = 0, last = width;
    if (banded) {
      first = width, last = 0;
      for (int l = 0; l < kLanes; ++l) {
        const BandColumns cols =
            active[l] ? band_columns(static_cast<std::size_t>(row[l]), n, length[l], memory.band)
                      : BandColumns{0, longest};  // idle: +inf everywhere by its padding
        band_lo[l] = static_cast<std::int32_t>(cols.lo);
        band_hi[l] = static_cast<std::int32_t>(cols.hi);
        if (active[l]) first = std::min(first, cols.lo), last = std::max(last, cols.hi + 1);
      }
      last = std::min(last, width);
      first = std::min(first, last);
      for (std::size_t j = 0; j < first; ++j) cur[j + 1] = infs;
      for (std::size_t j = last; j < width; ++j) cur[j + 1] = infs;
    }
    Lanes left = infs, row_min = infs;
    for (std::size_t j = first; j < last; ++j) {
      Lanes c = simd::gather(q.posture.data(), posture_row + posture_index[j]);
      c = motion ? c + simd::gather(q.motion.data(), motion_row + motion_index[j]) : c + zero;
      c = c + padding[j];
      if (banded) {
        const IndexLanes column = IndexLanes{} + static_cast<std::int32_t>(j);
        const IndexLanes outside = (column < band_lo) | (column > band_hi);
        const IndexLanes add = outside & inf_bits;
        c = c + std::bit_cast<Lanes>(add);
      }
      left = simd::lane_min(simd::lane_min(prev[j + 1], prev[j]), left) + c;
      cur[j + 1] = left;
      row_min = simd::lane_min(row_min, left);
    }
    std::swap(prev, cur);
    // A lane ends where its path is abandoned or its last row done; idle lanes never do.
    const IndexLanes abandoned = row_min > limit;
    const IndexLanes ended = abandoned | (row == last_row);
    bool any = false;
    for (int l = 0; l < kLanes; ++l) any = any || (active[l] && ended[l] != 0);
    row += ones & live;
    if (!any) continue;
    for (int l = 0; l < kLanes; ++l) {
      if (!active[l] || ended[l] == 0) continue;
      double d = abandoned[l] != 0
                     ? kInf
                     : static_cast<double>(prev[length[l]][l]) / static_cast<double>(n + length[l]);
      if (!memory.radius.empty()) d /= memory.radius[path[l]];
      // Into its class's k least, kept ascending (with k = 1: the least).
      double* b = best.data() + static_cast<std::size_t>(memory.classes[path[l]]) * k;
      if (d < b[k - 1]) {
        std::size_t at = k - 1;
        for (; at > 0 && b[at - 1] > d; --at) b[at] = b[at - 1];
        b[at] = d;
      }
      load(l);
    }
    widest();
  }
}
}  // namespace

namespace {
// Per class into mean[c], the mean of the finite ones among the first k of its `stride` least
// distances (class_nearest's layout), or +inf when it has none; with k = 1 the least itself.
void mean_of_nearest(const double* nearest, std::size_t classes, std::size_t stride, std::size_t k,
                     double* mean) {
  for (std::size_t c = 0; c < classes; ++c) {
    double sum = 0;
    std::size_t found = 0;
    for (std::size_t j = 0; j < k && std::isfinite(nearest[c * stride + j]); ++j, ++found)
      sum += nearest[c * stride + j];
    mean[c] = found > 0 ? sum / static_cast<double>(found) : kInf;
  }
}

// The unit of distance: the median over rows of their nearest class's distance (d: rows x k),
// or 1 when no row has a finite one or the median is 0.
double median_nearest_distance(const std::vector<double>& d, std::size_t rows, std::size_t k) {
  std::vector<double> nearest;
  for (std::size_t r = 0; r < rows; ++r) {
    const double v = *std::min_element(d.begin() + static_cast<std::ptrdiff_t>(r * k),
                                       d.begin() + static_cast<std::ptrdiff_t>((r + 1) * k));
    if (std::isfinite(v)) nearest.push_back(v);
  }
  if (nearest.empty()) return 1;
  std::nth_element(nearest.begin(),
                   nearest.begin() + static_cast<std::ptrdiff_t>(nearest.size() / 2),
                   nearest.end());
  const double median = nearest[nearest.size() / 2];
  return median > 0 ? median : 1;
}
}  // namespace

std::vector<double> TrajectoryMemory::class_distances(const TrajectoryQuery& query,
                                                      const std::vector<char>& exclude) const {
  const std::vector<double> best = class_nearest(query, exclude, neighbours);
  if (neighbours == 1) return best;
  const auto k = static_cast<std::size_t>(neighbours);
  std::vector<double> mean(static_cast<std::size_t>(class_count));
  mean_of_nearest(best.data(), mean.size(), k, k, mean.data());
  return mean;
}

std::vector<double> TrajectoryMemory::class_nearest(const TrajectoryQuery& query,
                                                    const std::vector<char>& exclude,
                                                    int neighbours_wanted) const {
  if (query.frames == 0) throw std::invalid_argument("trajectories: an empty path");
  if (neighbours_wanted < 1)
    throw std::invalid_argument("trajectories: neighbours must be at least 1");
  const auto k = static_cast<std::size_t>(neighbours_wanted);
  std::vector<double> best(static_cast<std::size_t>(class_count) * k, kInf);
  // First each class's path nearest the query's length, so that every class soon has a distance
  // to abandon its other paths against; then the others from the shortest, so that the sixteen
  // lanes, which start and end their paths together, run paths of about one length (a step
  // runs to the longest). The order decides how much work is done, never the distances: a
  // class's least is the same in any order.
  std::vector<std::size_t> length(sequences()),
      nearest(static_cast<std::size_t>(class_count), SIZE_MAX);
  auto gap = [&](std::size_t i) {
    return length[i] > query.frames ? length[i] - query.frames : query.frames - length[i];
  };
  for (std::size_t i = 0; i < sequences(); ++i) {
    if (!exclude.empty() && exclude[i]) continue;
    length[i] = starts[i + 1] - starts[i];
    if (length[i] == 0) throw std::invalid_argument("trajectories: an empty path");
    std::size_t& k = nearest[static_cast<std::size_t>(classes[i])];
    if (k == SIZE_MAX || gap(i) < gap(k)) k = i;  // ties: the first
  }
  std::vector<std::size_t> firsts, others;
  for (std::size_t i = 0; i < sequences(); ++i)
    if (exclude.empty() || !exclude[i])
      (nearest[static_cast<std::size_t>(classes[i])] == i ? firsts : others).push_back(i);
  const auto by_length = [&](std::size_t a, std::size_t b) { return length[a] < length[b]; };
  std::stable_sort(firsts.begin(), firsts.end(), by_length);
  std::stable_sort(others.begin(), others.end(), by_length);
  std::vector<std::size_t> order = std::move(firsts);
  order.insert(order.end(), others.begin(), others.end());
  lane_distances(query, *this, order, k, best);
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

namespace {

// Fused scores as calibration takes them: a class no other fold holds scores -inf, and 200 below
// the row's lowest finite score is a probability of nothing.
void finite_scores(std::vector<double>& fused, std::size_t n, std::size_t k) {
  for (std::size_t r = 0; r < n; ++r) {
    const auto b = fused.begin() + static_cast<std::ptrdiff_t>(r * k);
    double lo = kInf;
    for (std::size_t c = 0; c < k; ++c)
      if (std::isfinite(b[static_cast<std::ptrdiff_t>(c)]))
        lo = std::min(lo, b[static_cast<std::ptrdiff_t>(c)]);
    for (std::size_t c = 0; c < k; ++c)
      if (!std::isfinite(b[static_cast<std::ptrdiff_t>(c)]))
        b[static_cast<std::ptrdiff_t>(c)] = std::isfinite(lo) ? lo - 200 : -200;
  }
}

}  // namespace

namespace {
// Every pair of stored paths' trajectory_dtw at the memory's band where their classes are the
// same (same_class: the prototypes' distances, a path and itself 0) or differ (otherwise: the
// radii's), +inf for every other pair: n x n, symmetric.
std::vector<double> pair_distances(const TrajectoryMemory& memory, bool same_class, int threads) {
  const std::size_t n = memory.sequences();
  std::vector<double> d(n * n, kInf);
  std::exception_ptr failure;
  const int t = threads > 0 ? threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, t))
  for (std::size_t i = 0; i < n; ++i) {
    try {
      if (same_class) d[i * n + i] = 0;
      const TrajectoryQuery q = query_from_path(memory.view(i), memory.tables);
      for (std::size_t j = i + 1; j < n; ++j)
        if ((memory.classes[i] == memory.classes[j]) == same_class)
          d[i * n + j] = trajectory_dtw(q, memory.view(j), -1, memory.band);
    } catch (...) {
#pragma omp critical(hgg_trajectory_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < i; ++j) d[i * n + j] = d[j * n + i];
  return d;
}

// Each path's radius from pair_distances(..., false), among the paths use marks (empty: all);
// trajectory_radii's rules for 0 and for a path without a neighbour of another class.
std::vector<double> radii_from(const std::vector<double>& d, std::size_t n,
                               const std::vector<char>& use) {
  std::vector<double> r(n, kInf);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      if (use.empty() || use[j]) r[i] = std::min(r[i], d[i * n + j]);
  double least = kInf;
  std::vector<double> finite;
  for (const double v : r)
    if (std::isfinite(v)) {
      finite.push_back(v);
      if (v > 0) least = std::min(least, v);
    }
  double median = 1;
  if (!finite.empty()) {
    std::nth_element(finite.begin(),
                     finite.begin() + static_cast<std::ptrdiff_t>(finite.size() / 2), finite.end());
    median = finite[finite.size() / 2];
  }
  if (!(median > 0)) median = std::isfinite(least) ? least : 1;
  for (double& v : r) {
    if (!std::isfinite(v)) v = median;
    if (!(v > 0)) v = std::isfinite(least) ? least : 1;
  }
  return r;
}

// One class's prototypes (trajectory_prototypes) among its paths `paths`, from pair_distances(...,
// true).
std::vector<std::size_t> class_prototypes(const std::vector<double>& d, std::size_t n,
                                          const std::vector<std::size_t>& paths, double share) {
  const std::size_t m = paths.size();
  const auto wanted = static_cast<std::size_t>(std::lround(share * static_cast<double>(m)));
  const std::size_t p = std::clamp<std::size_t>(wanted, 1, m);
  if (p >= m) return paths;
  const auto dist = [&](std::size_t a, std::size_t b) { return d[paths[a] * n + paths[b]]; };
  // The medoid first, then each next the path furthest from those chosen (ties: the first).
  std::vector<std::size_t> neuron;  // per neuron: an index into paths
  {
    std::size_t medoid = 0;
    double least = kInf;
    for (std::size_t a = 0; a < m; ++a) {
      double sum = 0;
      for (std::size_t b = 0; b < m; ++b) sum += dist(a, b);
      if (sum < least) least = sum, medoid = a;
    }
    neuron.push_back(medoid);
    std::vector<double> nearest(m);
    for (std::size_t a = 0; a < m; ++a) nearest[a] = dist(a, medoid);
    while (neuron.size() < p) {
      std::size_t far = 0;
      for (std::size_t a = 1; a < m; ++a)
        if (nearest[a] > nearest[far]) far = a;
      neuron.push_back(far);
      for (std::size_t a = 0; a < m; ++a) nearest[a] = std::min(nearest[a], dist(a, far));
    }
  }
  constexpr int kEpochs = 8;
  const double wide = std::max(0.3, static_cast<double>(p) / 4), narrow = 0.3;
  std::vector<std::size_t> winner(m);
  for (int e = 0; e < kEpochs; ++e) {
    const double sigma = wide * std::pow(narrow / wide, static_cast<double>(e) / (kEpochs - 1));
    for (std::size_t a = 0; a < m; ++a) {
      std::size_t best = 0;
      for (std::size_t k = 1; k < p; ++k)
        if (dist(a, neuron[k]) < dist(a, neuron[best])) best = k;
      winner[a] = best;
    }
    for (std::size_t k = 0; k < p; ++k) {
      std::vector<double> h(m);
      for (std::size_t a = 0; a < m; ++a) {
        const double gap = static_cast<double>(k) - static_cast<double>(winner[a]);
        h[a] = std::exp(-gap * gap / (2 * sigma * sigma));
      }
      std::size_t best = neuron[k];
      double least = kInf;
      for (std::size_t b = 0; b < m; ++b) {
        double sum = 0;
        for (std::size_t a = 0; a < m; ++a) sum += h[a] * dist(a, b);
        if (sum < least) least = sum, best = b;
      }
      neuron[k] = best;
    }
  }
  std::vector<std::size_t> kept;
  for (const std::size_t k : neuron) kept.push_back(paths[k]);
  std::sort(kept.begin(), kept.end());
  kept.erase(std::unique(kept.begin(), kept.end()), kept.end());
  return kept;
}

std::vector<std::size_t> prototypes_from(const std::vector<double>& d,
                                         const TrajectoryMemory& memory,
                                         const std::vector<char>& use, double share) {
  const std::size_t n = memory.sequences();
  std::vector<std::vector<std::size_t>> by_class(static_cast<std::size_t>(memory.class_count));
  for (std::size_t j = 0; j < n; ++j)
    if (use.empty() || use[j]) by_class[static_cast<std::size_t>(memory.classes[j])].push_back(j);
  std::vector<std::size_t> kept;
  for (const auto& paths : by_class) {
    if (paths.empty()) continue;
    const auto c = class_prototypes(d, n, paths, share);
    kept.insert(kept.end(), c.begin(), c.end());
  }
  std::sort(kept.begin(), kept.end());
  return kept;
}
}  // namespace

std::vector<std::size_t> trajectory_prototypes(const TrajectoryMemory& memory,
                                               const std::vector<char>& use, double share,
                                               int threads) {
  if (!(share > 0)) throw std::invalid_argument("trajectories: the prototypes' share must be > 0");
  if (!use.empty() && use.size() != memory.sequences())
    throw std::invalid_argument("trajectories: a use flag per stored path");
  if (memory.classes.size() != memory.sequences())
    throw std::invalid_argument("trajectories: a class per stored path");
  return prototypes_from(pair_distances(memory, true, threads), memory, use, share);
}

TrajectoryMemory memory_subset(const TrajectoryMemory& memory,
                               const std::vector<std::size_t>& keep) {
  TrajectoryMemory out = memory;
  out.posture.clear();
  out.motion.clear();
  out.classes.clear();
  out.radius.clear();
  out.starts.assign(1, 0);
  for (const std::size_t i : keep) {
    if (i >= memory.sequences()) throw std::invalid_argument("trajectories: no such stored path");
    const std::size_t b = memory.starts[i], e = memory.starts[i + 1];
    out.posture.insert(out.posture.end(), memory.posture.begin() + static_cast<std::ptrdiff_t>(b),
                       memory.posture.begin() + static_cast<std::ptrdiff_t>(e));
    if (!memory.motion.empty())
      out.motion.insert(out.motion.end(), memory.motion.begin() + static_cast<std::ptrdiff_t>(b),
                        memory.motion.begin() + static_cast<std::ptrdiff_t>(e));
    out.starts.push_back(out.posture.size());
    out.classes.push_back(memory.classes[i]);
    if (!memory.radius.empty()) out.radius.push_back(memory.radius[i]);
  }
  return out;
}

std::vector<double> trajectory_radii(const TrajectoryMemory& memory, const std::vector<char>& use,
                                     int threads) {
  if (!use.empty() && use.size() != memory.sequences())
    throw std::invalid_argument("trajectories: a use flag per stored path");
  return radii_from(pair_distances(memory, false, threads), memory.sequences(), use);
}

TrajectoryChoice choose_trajectory_weight(
    TrajectoryMemory& memory, const std::function<TrajectoryQuery(std::size_t)>& query_of,
    const std::vector<double>& held_out_scores, const Calibration& readout_calibration,
    const std::vector<int>& labels, const std::vector<int>& fold, int threads, int max_neighbours,
    bool by_log_loss, bool choose_band, bool radius, double prototypes) {
  const std::size_t n = labels.size();
  const std::size_t stored = memory.sequences();
  const auto k = static_cast<std::size_t>(memory.class_count);
  if (n == 0 || stored < n || fold.size() != stored || held_out_scores.size() != n * k)
    throw std::invalid_argument(
        "trajectories: a stored sequence and a row of scores per label, a fold per stored "
        "sequence");
  if (max_neighbours < 0 || memory.neighbours < 1)
    throw std::invalid_argument("trajectories: neighbours must be at least 1");
  if (!(prototypes >= 0) || (prototypes > 0 && radius))
    throw std::invalid_argument(
        "trajectories: the prototypes' share must be >= 0, and prototypes need radius off");
  // The neighbours tried: 1 .. max_neighbours, or the memory's own.
  const int widest = max_neighbours > 0 ? max_neighbours : memory.neighbours;
  const auto nk = static_cast<std::size_t>(widest);
  // The bands tried: none first (ties keep it), then the set one; or the set one alone.
  const double set_band = memory.band;
  std::vector<double> bands{set_band};
  if (choose_band && set_band > 0) bands = {0.0, set_band};
  TrajectoryChoice choice;
  long best = -1;
  double best_loss = kInf;  // with by_log_loss
  double best_scale = 1;
  std::vector<double> fused(n * k), best_fused;
  std::vector<double> all_radii;  // with radius: every path's, from all the others
  // With radius, the memory each fold's rows meet: the other folds' paths' radii among
  // themselves, so that a held-out row never sets the radius of a path it is measured against.
  std::vector<TrajectoryMemory> fold_memory;
  std::vector<double> friends;  // with prototypes: the distances of every pair of one class
  int folds = 0;
  for (const int f : fold) {
    if (f < 0) throw std::invalid_argument("trajectories: a negative fold");
    folds = std::max(folds, f + 1);
  }
  // The paths outside fold f: those its rows meet.
  const auto outside = [&](int f) {
    std::vector<char> use(stored);
    for (std::size_t j = 0; j < stored; ++j) use[j] = fold[j] != f;
    return use;
  };
  memory.radius.clear();
  for (const double band : bands) {
    memory.band = band;
    const int t = threads > 0 ? threads : omp_get_max_threads();
    fold_memory.clear();
    if (prototypes > 0) {
      friends = pair_distances(memory, true, t);
      for (int f = 0; f < folds; ++f)
        fold_memory.push_back(
            memory_subset(memory, prototypes_from(friends, memory, outside(f), prototypes)));
    }
    if (radius) {
      const std::vector<double> d = pair_distances(memory, false, t);
      all_radii = radii_from(d, stored, {});
      for (int f = 0; f < folds; ++f) {
        fold_memory.push_back(memory);
        fold_memory.back().radius = radii_from(d, stored, outside(f));
      }
    }
    // Each row's least distances to the other folds' sequences, class by class (widest of them).
    std::vector<double> near(n * k * nk);
    std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic) num_threads(std::max(1, t))
    for (std::size_t r = 0; r < n; ++r) {
      try {
        // A fold's prototypes hold no path of the fold: nothing to leave out.
        std::vector<char> exclude(prototypes > 0 ? 0 : stored);
        for (std::size_t j = 0; j < exclude.size(); ++j) exclude[j] = fold[j] == fold[r];
        const TrajectoryMemory& meet =
            radius || prototypes > 0 ? fold_memory[static_cast<std::size_t>(fold[r])] : memory;
        const auto row = meet.class_nearest(query_of(r), exclude, widest);
        std::copy(row.begin(), row.end(), near.begin() + static_cast<std::ptrdiff_t>(r * k * nk));
      } catch (...) {
#pragma omp critical(hgg_trajectory_failure)
        if (!failure) failure = std::current_exception();
      }
    }
    if (failure) std::rethrow_exception(failure);
    for (int kk = max_neighbours > 0 ? 1 : memory.neighbours; kk <= widest; ++kk) {
      // The rows' class distances with kk neighbours, and their unit.
      std::vector<double> d(n * k);
      for (std::size_t r = 0; r < n; ++r)
        mean_of_nearest(near.data() + r * k * nk, k, nk, static_cast<std::size_t>(kk),
                        d.data() + r * k);
      memory.scale = median_nearest_distance(d, n, k);
      std::vector<double> accuracy, losses;
      bool chosen = false;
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
        accuracy.push_back(static_cast<double>(correct) / static_cast<double>(n));
        // Ties: no band, then fewer neighbours, then the smaller weight.
        bool better = correct > best;
        if (by_log_loss) {
          std::vector<double> finite = fused;
          finite_scores(finite, n, k);
          const double loss = least_softmax_log_loss(finite, static_cast<int>(k), labels);
          losses.push_back(loss);
          better = loss < best_loss;
          if (better) best_loss = loss;
        }
        if (better) {
          best = correct, choice.weight = w, choice.neighbours = kk, best_fused = fused;
          choice.band = band;
          best_scale = memory.scale;
          chosen = true;
        }
      }
      if (chosen) {
        choice.accuracy = std::move(accuracy);
        choice.log_loss = std::move(losses);
      }
    }
  }
  memory.band = choice.band;
  if (radius) {  // the final radii, at the band kept, from every path
    if (bands.size() > 1 && choice.band != bands.back())
      all_radii = trajectory_radii(memory, {}, threads);
    memory.radius = std::move(all_radii);
  }
  if (prototypes > 0) {  // the prototypes of every path, at the band kept
    if (bands.size() > 1 && choice.band != bands.back())
      friends = pair_distances(memory, true, threads);
    memory = memory_subset(memory, prototypes_from(friends, memory, {}, prototypes));
  }
  memory.neighbours = choice.neighbours;
  memory.scale = best_scale;
  memory.weight = choice.weight;
  memory.calibration = {};
  if (choice.weight > 0) {
    finite_scores(best_fused, n, k);  // calibration needs finite scores
    memory.calibration = calibrate(best_fused, static_cast<int>(k), labels);
  }
  return choice;
}

}  // namespace hgg
