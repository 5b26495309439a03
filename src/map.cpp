#include "hgg/map.h"

#include <fmt/format.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <utility>

#include "enum_names.h"
#include "hgg/map_layer.h"
#include "hgg/random.h"
#include "simd/simd.h"

namespace hgg {

void validate(const TrainingSet& set) {
  if (set.dim <= 0) throw std::invalid_argument("training set: dimension must be positive");
  if (set.rows == 0 || set.blocks.empty()) throw std::invalid_argument("training set: no inputs");
  if (!set.data) throw std::invalid_argument("training set: no data");
  for (const auto& [b, e] : set.blocks)
    if (b >= e || e > set.rows)
      throw std::invalid_argument(
          fmt::format("training set: block [{}, {}) is empty or outside {} rows", b, e, set.rows));
}

const std::vector<InsertionEvent>& MapLayer::insertions() const {
  static const std::vector<InsertionEvent> none;
  return none;
}

void EpochTally::add(const NeuronGrid& grid, int winner, float distance_sq, int second) {
  distance_sum += std::sqrt(static_cast<double>(distance_sq));
  if (second >= 0 && !grid.adjacent(winner, second)) ++topographic_errors;
}

EpochStats EpochTally::finish(int epoch, const NeuronGrid& grid, std::size_t inputs) const {
  EpochStats s;
  s.epoch = epoch;
  s.rows = grid.rows();
  s.cols = grid.cols();
  s.max_local_counter = max_local_counter;
  s.quantisation_error = distance_sum / static_cast<double>(inputs);
  s.topographic_error = static_cast<double>(topographic_errors) / static_cast<double>(inputs);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

TrainingSet thinned_frames(const TrainingSet& set, double spacing, std::vector<float>& out) {
  if (!(spacing >= 0) || !std::isfinite(spacing))
    throw std::invalid_argument("thinned_frames: the spacing must be >= 0 and finite");
  validate(set);
  const auto dim = static_cast<std::size_t>(set.dim);
  std::vector<float> steps;
  for (const auto& [b, e] : set.blocks)
    for (std::size_t r = b + 1; r < e; ++r)
      steps.push_back(std::sqrt(squared_distance(set.row(r), set.row(r - 1), set.dim)));
  float median = 0;
  if (!steps.empty()) {
    std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2),
                     steps.end());
    median = steps[steps.size() / 2];
  }
  const float least = static_cast<float>(spacing) * median;
  TrainingSet thin;
  thin.dim = set.dim;
  out.clear();
  for (const auto& [b, e] : set.blocks) {
    const std::size_t begin = out.size() / dim;
    std::size_t last = b;
    out.insert(out.end(), set.row(b), set.row(b) + dim);
    for (std::size_t r = b + 1; r < e; ++r) {
      const float d = std::sqrt(squared_distance(set.row(r), set.row(last), set.dim));
      if (d >= least && d > 0) {
        out.insert(out.end(), set.row(r), set.row(r) + dim);
        last = r;
      }
    }
    thin.blocks.emplace_back(begin, out.size() / dim);
  }
  thin.data = out.data();
  thin.rows = out.size() / dim;
  return thin;
}

TrainingSet rows_as_blocks(const float* data, std::size_t rows, int dim) {
  TrainingSet set{data, rows, dim, {}};
  set.blocks.reserve(rows);
  for (std::size_t r = 0; r < rows; ++r) set.blocks.emplace_back(r, r + 1);
  return set;
}

namespace {
constexpr detail::NamedValue<InitMode> kInitModes[] = {
    {InitMode::uniform, "uniform"}, {InitMode::zeros, "zeros"}, {InitMode::samples, "samples"}};
}  // namespace

const char* init_mode_name(InitMode mode) { return detail::name_of(kInitModes, mode); }
InitMode parse_init_mode(const std::string& text) {
  return detail::value_named(kInitModes, text, "init");
}

float squared_distance(const float* x, const float* w, int dim) {
  float s = 0;
  for (int k = 0; k < dim; ++k) {
    const float d = x[k] - w[k];
    s += d * d;
  }
  return s;
}

namespace {

using simd::broadcast;
using simd::IndexLanes;
using simd::Lanes;
using simd::load;
using simd::minus;
using simd::store;

// Squared distances of x to the kBlock * G neurons of G consecutive blocks starting at w, into
// acc (one Lanes per block). Every neuron's sum runs over k in order, as the reference does.
template <int G>
inline void accumulate_distances(const float* x, const float* w, int dim, Lanes (&acc)[G]) {
  for (int g = 0; g < G; ++g) acc[g] = Lanes{};
  const std::size_t stride = static_cast<std::size_t>(dim) * NeuronGrid::kBlock;
  for (int k = 0; k < dim; ++k) {
    const float xk = x[k];
    for (int g = 0; g < G; ++g) {
      const Lanes d = xk - load(w + g * stride + static_cast<std::size_t>(k) * NeuronGrid::kBlock);
      acc[g] += d * d;
    }
  }
}

template <int G>
inline void block_distances(const float* x, const float* w, int dim, float* out) {
  Lanes acc[G];
  accumulate_distances<G>(x, w, dim, acc);
  for (int g = 0; g < G; ++g) store(out + g * NeuronGrid::kBlock, acc[g]);
}

}  // namespace

NeuronGrid::NeuronGrid(int rows, int cols, int dim) : rows_(rows), cols_(cols), dim_(dim) {
  if (rows < 1 || cols < 1 || dim < 1)
    throw std::invalid_argument(
        fmt::format("grid {}x{} of dimension {} is empty", rows, cols, dim));
  data_.assign(static_cast<std::size_t>(padded_size()) * dim_, 0.0f);
}

void NeuronGrid::get(int index, float* out) const {
  for (int k = 0; k < dim_; ++k) out[k] = data_[offset(index, k)];
}

void NeuronGrid::set(int index, const float* w) {
  for (int k = 0; k < dim_; ++k) data_[offset(index, k)] = w[k];
}

std::vector<float> NeuronGrid::weights() const {
  std::vector<float> out(static_cast<std::size_t>(size()) * dim_);
  for (int i = 0; i < size(); ++i) get(i, out.data() + static_cast<std::size_t>(i) * dim_);
  return out;
}

void NeuronGrid::set_weights(const std::vector<float>& w) {
  if (w.size() != static_cast<std::size_t>(size()) * dim_)
    throw std::invalid_argument(fmt::format("set_weights: {} values for {} neurons of dimension {}",
                                            w.size(), size(), dim_));
  std::fill(data_.begin(), data_.end(), 0.0f);
  for (int i = 0; i < size(); ++i) set(i, w.data() + static_cast<std::size_t>(i) * dim_);
}

void NeuronGrid::pull(int index, const float* x, float rate) {
  float* w = data_.data() + offset(index, 0);  // dimension k sits k * kBlock floats further
  for (int k = 0; k < dim_; ++k) {
    float& v = w[static_cast<std::size_t>(k) * kBlock];
    v += rate * (x[k] - v);
  }
}

void NeuronGrid::pull_some(const int* neurons, const float* rates, int count, const float* x) {
  typedef std::int32_t Mask __attribute__((vector_size(64)));
  constexpr int kMaxBlocks = 8;
  for (int first = 0; first < count;) {
    // The distinct blocks of the next neurons, each with its lanes' rates and which lanes move.
    int block[kMaxBlocks], blocks = 0, c = first;
    Lanes rate[kMaxBlocks];
    Mask moves[kMaxBlocks];
    for (; c < count; ++c) {
      const int b = neurons[c] / kBlock, lane = neurons[c] % kBlock;
      int q = 0;
      while (q < blocks && block[q] != b) ++q;
      if (q == blocks) {
        if (blocks == kMaxBlocks) break;
        block[blocks] = b;
        rate[blocks] = Lanes{};
        moves[blocks] = Mask{};
        ++blocks;
      }
      rate[q][lane] = rates[c];
      moves[q][lane] = -1;
    }
    for (int q = 0; q < blocks; ++q) {
      float* w = data_.data() + static_cast<std::size_t>(block[q]) * dim_ * kBlock;
      for (int k = 0; k < dim_; ++k) {
        const Lanes v = load(w + static_cast<std::size_t>(k) * kBlock);
        const Lanes pulled = v + rate[q] * (x[k] - v);  // pull()'s arithmetic, lane by lane
        store(w + static_cast<std::size_t>(k) * kBlock, moves[q] ? pulled : v);
      }
    }
    first = c;
  }
}

void NeuronGrid::pull_all(const float* x, const float* rates) {
  const int blocks = padded_size() / kBlock;
  for (int b = 0; b < blocks; ++b) {
    const Lanes r = load(rates + static_cast<std::size_t>(b) * kBlock);
    float* w = data_.data() + static_cast<std::size_t>(b) * dim_ * kBlock;
    for (int k = 0; k < dim_; ++k) {
      Lanes v = load(w + static_cast<std::size_t>(k) * kBlock);
      v += r * (x[k] - v);
      store(w + static_cast<std::size_t>(k) * kBlock, v);
    }
  }
}

void NeuronGrid::distances_sq(const float* x, float* out) const {
  const int blocks = padded_size() / kBlock;
  const std::size_t stride = static_cast<std::size_t>(dim_) * kBlock;
  alignas(64) float tail[4 * kBlock];
  int b = 0;
  for (; b + 4 <= blocks; b += 4) {
    block_distances<4>(x, data_.data() + b * stride, dim_, tail);
    const int count = std::min(4 * kBlock, size() - b * kBlock);
    std::copy_n(tail, count, out + b * kBlock);
  }
  for (; b < blocks; ++b) {
    block_distances<1>(x, data_.data() + b * stride, dim_, tail);
    const int count = std::min(kBlock, size() - b * kBlock);
    std::copy_n(tail, count, out + b * kBlock);
  }
}

float NeuronGrid::distance_sq(const float* x, int index) const {
  float s = 0;
  for (int k = 0; k < dim_; ++k) {
    const float d = x[k] - data_[offset(index, k)];
    s += d * d;
  }
  return s;
}

float NeuronGrid::distance_sq_between(int a, int b) const {
  std::vector<float> wa(dim_);
  get(a, wa.data());
  return distance_sq(wa.data(), b);
}

namespace {

// The indices first .. first + kBlock - 1, one per lane: one broadcast and one add (a loop of
// lane stores compiles to sixteen masked broadcasts per block).
inline IndexLanes lane_indices(int first) {
  constexpr IndexLanes kIota = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15};
  return kIota + first;
}

// Per lane, the best and second-best (distance, index) seen so far; ties keep the earlier index,
// exactly as a scalar scan in index order would.
struct LaneTop2 {
  Lanes best, second;
  IndexLanes best_index, second_index;
  LaneTop2() {
    const float inf = std::numeric_limits<float>::infinity();
    for (int l = 0; l < NeuronGrid::kBlock; ++l) {
      best[l] = second[l] = inf;
      best_index[l] = second_index[l] = -1;
    }
  }
  void add(Lanes d, IndexLanes index) {
    const IndexLanes below_best = d < best;
    const IndexLanes below_second = d < second;
    second = below_best ? best : (below_second ? d : second);
    second_index = below_best ? best_index : (below_second ? index : second_index);
    best = below_best ? d : best;
    best_index = below_best ? index : best_index;
  }
};

// G consecutive blocks of distances, each handed to `top` as it is finished.
template <int G>
inline void scan_blocks(const float* x, const float* w, int dim, int first_index, int size,
                        LaneTop2& top) {
  Lanes acc[G];
  accumulate_distances<G>(x, w, dim, acc);
  IndexLanes index = lane_indices(first_index);
  const Lanes inf = Lanes{} + std::numeric_limits<float>::infinity();
  for (int g = 0; g < G; ++g) {
    // Padding lanes past the last neuron never win.
    const Lanes d = index < size ? acc[g] : inf;
    top.add(d, index);
    index += NeuronGrid::kBlock;
  }
}

}  // namespace

namespace {

// G blocks updated towards x at their lanes' rates, then scored against `next`.
template <int G>
inline void pull_and_scan_blocks(const float* x, const float* rates, const float* next, float* w,
                                 int dim, int first_index, int size, LaneTop2& top) {
  Lanes acc[G], r[G];
  for (int g = 0; g < G; ++g) {
    acc[g] = Lanes{};
    r[g] = load(rates + g * NeuronGrid::kBlock);
  }
  const std::size_t stride = static_cast<std::size_t>(dim) * NeuronGrid::kBlock;
  for (int k = 0; k < dim; ++k) {
    const float xk = x[k], nk = next[k];
    for (int g = 0; g < G; ++g) {
      float* p = w + g * stride + static_cast<std::size_t>(k) * NeuronGrid::kBlock;
      Lanes v = load(p);
      v += r[g] * (xk - v);
      store(p, v);
      const Lanes d = nk - v;
      acc[g] += d * d;
    }
  }
  IndexLanes index = lane_indices(first_index);
  const Lanes inf = Lanes{} + std::numeric_limits<float>::infinity();
  for (int g = 0; g < G; ++g) {
    top.add(index < size ? acc[g] : inf, index);
    index += NeuronGrid::kBlock;
  }
}

Winner finish(const LaneTop2& top);

}  // namespace

Winner NeuronGrid::pull_all_then_winner(const float* x, const float* rates, const float* next) {
  const int n = size(), blocks = padded_size() / kBlock;
  const std::size_t stride = static_cast<std::size_t>(dim_) * kBlock;
  LaneTop2 top;
  int b = 0;
  for (; b + 4 <= blocks; b += 4)
    pull_and_scan_blocks<4>(x, rates + b * kBlock, next, data_.data() + b * stride, dim_,
                            b * kBlock, n, top);
  for (; b < blocks; ++b)
    pull_and_scan_blocks<1>(x, rates + b * kBlock, next, data_.data() + b * stride, dim_,
                            b * kBlock, n, top);
  return finish(top);
}

namespace {

constexpr int kManyInputs = 8;  // inputs per pass over a group of weights

// Distances of B inputs to the kBlock * G neurons of G consecutive blocks starting at w, input j's
// stored at rows[j]. The G blocks' weights for one dimension are loaded once and used for all B
// inputs; each sum still runs over k in order, as the reference does. The stores take every
// row from a table, with no branch: when they skipped the rows past the last input, GCC kept
// the sums in stack slots at the join and copied them out through memory, which cost a quarter
// of the time at dimension 12.
template <int G, int B>
inline void many_to_out(const float* const* xs, const float* w, int dim, float* const* rows) {
  Lanes acc[G][B];
  const std::size_t stride = static_cast<std::size_t>(dim) * NeuronGrid::kBlock;
  // The reference's first step, 0 + d * d, is d * d bit for bit (a square is never -0), so the
  // sums start from the first dimension's squares, not from zero.
  {
    Lanes wv[G];
    for (int g = 0; g < G; ++g) wv[g] = load(w + g * stride);
    for (int j = 0; j < B; ++j) {
      const Lanes xk = broadcast(xs[j][0]);
      for (int g = 0; g < G; ++g) {
        const Lanes d = (j + g) % 2 ? minus<true>(xk, wv[g]) : minus<false>(xk, wv[g]);
        acc[g][j] = d * d;
      }
    }
  }
  for (int k = 1; k < dim; ++k) {
    Lanes wv[G];
    for (int g = 0; g < G; ++g)
      wv[g] = load(w + g * stride + static_cast<std::size_t>(k) * NeuronGrid::kBlock);
    for (int j = 0; j < B; ++j) {
      const Lanes xk = broadcast(xs[j][k]);
      for (int g = 0; g < G; ++g) {
        const Lanes d = (j + g) % 2 ? minus<true>(xk, wv[g]) : minus<false>(xk, wv[g]);
        acc[g][j] += d * d;
      }
    }
  }
  for (int j = 0; j < B; ++j)
    for (int g = 0; g < G; ++g) store(rows[j] + g * NeuronGrid::kBlock, acc[g][j]);
}

// All inputs against the G blocks starting at block b: the weights stay in L1 across the chunks.
template <int G>
inline void group_distances_many(const float* const* xs, int count, const float* w, int dim,
                                 float* out, std::size_t out_stride, int b) {
  alignas(64) float unused[G * NeuronGrid::kBlock];  // where the rows past the last input go
  for (int j0 = 0; j0 < count; j0 += kManyInputs) {
    const int c = std::min(kManyInputs, count - j0);
    const float* chunk[kManyInputs];
    float* rows[kManyInputs];
    for (int j = 0; j < kManyInputs; ++j) {
      chunk[j] = xs[j0 + std::min(j, c - 1)];
      rows[j] = j < c
                    ? out + (j0 + j) * out_stride + static_cast<std::size_t>(b) * NeuronGrid::kBlock
                    : unused;
    }
    many_to_out<G, kManyInputs>(chunk, w, dim, rows);
  }
}

}  // namespace

void NeuronGrid::distances_sq_many_blocks(const float* const* xs, int count, float* out,
                                          int first_block, int end_block) const {
  constexpr int G = 2;
  const std::size_t stride = static_cast<std::size_t>(dim_) * kBlock;
  const std::size_t out_stride = static_cast<std::size_t>(padded_size());
  for (int b = first_block; b < end_block; b += G) {
    if (b + G <= end_block)
      group_distances_many<G>(xs, count, data_.data() + b * stride, dim_, out, out_stride, b);
    else
      group_distances_many<1>(xs, count, data_.data() + b * stride, dim_, out, out_stride, b);
  }
}

void NeuronGrid::distances_sq_many(const float* const* xs, int count, float* out,
                                   int threads) const {
  if (count <= 0) return;
  constexpr int G = 2;
  const int blocks = padded_size() / kBlock, groups = (blocks + G - 1) / G;
  const int nthreads = threads > 0 ? threads : omp_get_max_threads();
  // Below about 10^5 multiply-adds a parallel region costs more than it saves.
  const bool parallel =
      nthreads > 1 && static_cast<double>(count) * padded_size() * dim_ >= 1e5 && groups > 1;
  if (!parallel) {  // not even a one-thread region: entering one costs 5 % at dimension 12
    distances_sq_many_blocks(xs, count, out, 0, blocks);
    return;
  }
#pragma omp parallel for schedule(static) num_threads(nthreads)
  for (int gi = 0; gi < groups; ++gi)
    distances_sq_many_blocks(xs, count, out, gi * G, std::min(blocks, gi * G + G));
}

void InputLanes::assign(const float* const* xs, int n, int d) {
  constexpr int kBlock = NeuronGrid::kBlock;
  if (n < 1 || n > kBlock || d < 1)
    throw std::invalid_argument(fmt::format("InputLanes: {} inputs of dimension {}", n, d));
  dim = d;
  count = n;
  data.assign(static_cast<std::size_t>(d) * kBlock, 0.0f);
  for (int j = 0; j < n; ++j)
    for (int k = 0; k < d; ++k) data[static_cast<std::size_t>(k) * kBlock + j] = xs[j][k];
}

namespace {

// G neurons' distances to the inputs in lanes, the G sums interleaved to hide their latency.
template <int G>
inline void neurons_to_lanes(const float* const (&w)[G], const float* lanes, int dim, float* out) {
  Lanes acc[G];
  for (int g = 0; g < G; ++g) acc[g] = Lanes{};
  for (int k = 0; k < dim; ++k) {
    const Lanes x = load(lanes + static_cast<std::size_t>(k) * NeuronGrid::kBlock);
    for (int g = 0; g < G; ++g) {
      const Lanes d = x - w[g][static_cast<std::size_t>(k) * NeuronGrid::kBlock];
      acc[g] += d * d;
    }
  }
  for (int g = 0; g < G; ++g) store(out + g * NeuronGrid::kBlock, acc[g]);
}

}  // namespace

void NeuronGrid::distances_to_lanes(const int* neurons, int count, const InputLanes& lanes,
                                    float* out) const {
  if (lanes.dim != dim_)
    throw std::invalid_argument(
        fmt::format("distances_to_lanes: inputs of dimension {}, grid of {}", lanes.dim, dim_));
  // A neuron's weight for dimension k sits kBlock floats after its weight for k - 1.
  auto base = [&](int i) { return data_.data() + offset(i, 0); };
  int n = 0;
  for (; n + 4 <= count; n += 4) {
    const float* const w[4] = {base(neurons[n]), base(neurons[n + 1]), base(neurons[n + 2]),
                               base(neurons[n + 3])};
    neurons_to_lanes<4>(w, lanes.data.data(), dim_, out + n * kBlock);
  }
  for (; n + 2 <= count; n += 2) {
    const float* const w[2] = {base(neurons[n]), base(neurons[n + 1])};
    neurons_to_lanes<2>(w, lanes.data.data(), dim_, out + n * kBlock);
  }
  for (; n < count; ++n) {
    const float* const w[1] = {base(neurons[n])};
    neurons_to_lanes<1>(w, lanes.data.data(), dim_, out + n * kBlock);
  }
}

Winner NeuronGrid::winner_of(const float* d, int begin, int n) {
  // Values first, then where they are (simd::SmallestTwo). The winner is the first position
  // holding the smallest value; the runner-up's position is the first other one holding the
  // smallest of the rest. The same winner and runner-up as a scan in index order with strict
  // comparisons, NaN and +inf never counting.
  const float inf = std::numeric_limits<float>::infinity();
  Winner w;
  w.distance_sq = inf;
  if (n <= begin) return w;
  const simd::SmallestTwo values(d, begin, n);
  const float d1 = values.smallest();
  if (!(d1 < inf)) {              // every distance is NaN or infinite
    if (begin == 0) w.index = 0;  // over a whole map, keep a valid index
    return w;
  }
  w.index = simd::find_first(d, begin, n, d1);
  w.distance_sq = d[w.index];
  const float d2 = values.smallest_without(w.index);
  // Below the winner no value equals d1, so a runner-up tied with it lies above the winner.
  if (d2 < inf) w.second = simd::find_first(d, d2 == d1 ? w.index + 1 : begin, n, d2);
  return w;
}

Winner NeuronGrid::winner(const float* x) const {
  const int n = size(), blocks = padded_size() / kBlock;
  const std::size_t stride = static_cast<std::size_t>(dim_) * kBlock;
  LaneTop2 top;
  int b = 0;
  // Four blocks per step: their sums hide the additions' latency, and L2 feeds four streams of
  // weights faster than eight (a load-only loop: 117-147 GB/s against 108).
  for (; b + 4 <= blocks; b += 4)
    scan_blocks<4>(x, data_.data() + b * stride, dim_, b * kBlock, n, top);
  for (; b < blocks; ++b) scan_blocks<1>(x, data_.data() + b * stride, dim_, b * kBlock, n, top);
  return finish(top);
}

void NeuronGrid::winners(const float* x, std::size_t count, Winner* out) const {
  // One scratch row set per thread, kept between calls: evaluation calls this once per sequence.
  thread_local AlignedFloats rows;
  const auto stride = static_cast<std::size_t>(padded_size());
  if (rows.size() < kBlock * stride) rows.resize(kBlock * stride);
  const int blocks = padded_size() / kBlock;
  const float* xs[kBlock];
  for (std::size_t r0 = 0; r0 < count; r0 += kBlock) {
    const int c = static_cast<int>(std::min<std::size_t>(kBlock, count - r0));
    for (int j = 0; j < c; ++j) xs[j] = x + (r0 + static_cast<std::size_t>(j)) * dim_;
    distances_sq_many_blocks(xs, c, rows.data(), 0, blocks);
    for (int j = 0; j < c; ++j)
      out[r0 + static_cast<std::size_t>(j)] =
          winner_of(rows.data() + static_cast<std::size_t>(j) * stride, size());
  }
}

namespace {
Winner finish(const LaneTop2& top) {
  constexpr int kBlock = NeuronGrid::kBlock;
  // The overall top two by (distance, index) are among the lanes' top twos: what a scalar scan in
  // index order with strict comparisons finds.
  Winner best;
  float d1 = std::numeric_limits<float>::infinity(), d2 = d1;
  auto better = [](float v, int i, float w, int j) { return v < w || (v == w && i < j); };
  for (int l = 0; l < kBlock; ++l) {
    const int i = top.best_index[l];
    if (i >= 0 && (best.index < 0 || better(top.best[l], i, d1, best.index)))
      d1 = top.best[l], best.index = i;
  }
  for (int l = 0; l < kBlock; ++l)
    for (const auto& [v, i] : {std::pair<float, int>{top.best[l], top.best_index[l]},
                               std::pair<float, int>{top.second[l], top.second_index[l]}})
      if (i >= 0 && i != best.index && (best.second < 0 || better(v, i, d2, best.second)))
        d2 = v, best.second = i;
  if (best.index < 0) best.index = 0;  // only if every distance is NaN: keep a valid index
  best.distance_sq = d1;
  return best;
}
}  // namespace

void NeuronGrid::activity(const float* x, const ActivityParams& p, double* out) const {
  const int n = size();
  std::vector<float> d2(static_cast<std::size_t>(n));
  distances_sq(x, d2.data());
  double dmin = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    out[i] =
        p.squared_distance ? static_cast<double>(d2[i]) : std::sqrt(static_cast<double>(d2[i]));
    dmin = std::min(dmin, out[i]);
  }
  // log y_i = -exponent * d_i / sigma; dividing by the max subtracts the max log.
  const double k = p.exponent / p.sigma;
  for (int i = 0; i < n; ++i) out[i] = std::exp(-k * (out[i] - dmin));
}

bool NeuronGrid::adjacent(int a, int b) const {
  const int ra = a / cols_, ca = a % cols_, rb = b / cols_, cb = b % cols_;
  return std::abs(ra - rb) + std::abs(ca - cb) == 1;
}

// Insertions are rare (about a hundred per training): they go through the neuron-major layout.
void NeuronGrid::insert_column_after(int c) {
  if (c < 0 || c + 1 >= cols_) throw std::out_of_range("insert_column_after: no column pair there");
  const std::vector<float> old = weights();
  auto at = [&](int r, int j) {
    return old.data() + (static_cast<std::size_t>(r) * cols_ + j) * dim_;
  };
  std::vector<float> w(static_cast<std::size_t>(rows_) * (cols_ + 1) * dim_);
  for (int r = 0; r < rows_; ++r) {
    for (int j = 0, k = 0; j <= cols_; ++j) {
      float* dst = w.data() + (static_cast<std::size_t>(r) * (cols_ + 1) + j) * dim_;
      if (j == c + 1) {
        for (int d = 0; d < dim_; ++d) dst[d] = 0.5f * (at(r, c)[d] + at(r, c + 1)[d]);
      } else {
        std::copy_n(at(r, k), dim_, dst);
        ++k;
      }
    }
  }
  ++cols_;
  data_.assign(static_cast<std::size_t>(padded_size()) * dim_, 0.0f);
  set_weights(w);
}

void NeuronGrid::insert_row_after(int r) {
  if (r < 0 || r + 1 >= rows_) throw std::out_of_range("insert_row_after: no row pair there");
  const std::vector<float> old = weights();
  const std::size_t row_floats = static_cast<std::size_t>(cols_) * dim_;
  std::vector<float> w(static_cast<std::size_t>(rows_ + 1) * row_floats);
  std::copy_n(old.data(), (r + 1) * row_floats, w.data());
  const float* a = old.data() + r * row_floats;
  const float* b = a + row_floats;
  float* mid = w.data() + (r + 1) * row_floats;
  for (std::size_t k = 0; k < row_floats; ++k) mid[k] = 0.5f * (a[k] + b[k]);
  std::copy_n(old.data() + (r + 1) * row_floats, (rows_ - r - 1) * row_floats,
              w.data() + (r + 2) * row_floats);
  ++rows_;
  data_.assign(static_cast<std::size_t>(padded_size()) * dim_, 0.0f);
  set_weights(w);
}

void initialise(NeuronGrid& grid, InitMode mode, const TrainingSet& data, std::uint64_t seed) {
  Random rng(seed);
  std::vector<float> w(static_cast<std::size_t>(grid.size()) * grid.dim(), 0.0f);
  switch (mode) {
    case InitMode::zeros:
      break;
    case InitMode::uniform:
      for (auto& v : w) v = static_cast<float>(rng.uniform());
      break;
    case InitMode::samples:
      for (int i = 0; i < grid.size(); ++i)
        std::copy_n(data.row(rng.below(data.rows)), grid.dim(),
                    w.data() + static_cast<std::size_t>(i) * grid.dim());
      break;
  }
  grid.set_weights(w);
}

}  // namespace hgg
