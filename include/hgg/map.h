// What the growing grid and the SOM have in common: a rectangular grid of neurons with weight
// vectors, the winner search, the activity map, the training data they see, and their statistics.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <functional>
#include <new>
#include <string>
#include <utility>
#include <vector>

namespace hgg {

// Allocates on 64-byte boundaries, so that a weight block, a row of distances and a cache line
// coincide and no vector load or store is split across two lines (the default allocator gives 16).
template <class T>
struct CacheLineAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlignment{64};
  CacheLineAllocator() = default;
  template <class U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}
  T* allocate(std::size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), kAlignment)); }
  void deallocate(T* p, std::size_t) { ::operator delete(p, kAlignment); }
  template <class U>
  bool operator==(const CacheLineAllocator<U>&) const {
    return true;
  }
};
using AlignedFloats = std::vector<float, CacheLineAllocator<float>>;

// Training inputs: `rows` vectors of `dim` floats, row-major. An epoch presents the blocks in a
// seeded random order and the rows of each block in order (a block is one sequence's frames for
// layer 1, one pattern vector for layer 2).
struct TrainingSet {
  const float* data = nullptr;
  std::size_t rows = 0;
  int dim = 0;
  std::vector<std::pair<std::size_t, std::size_t>> blocks;  // [begin, end) row ranges
  const float* row(std::size_t r) const { return data + r * static_cast<std::size_t>(dim); }
};
// Requires: every block within [0, rows), non-empty; dim > 0. Throws std::invalid_argument.
void validate(const TrainingSet& set);
// Each row its own block (layer 2).
TrainingSet rows_as_blocks(const float* data, std::size_t rows, int dim);
// Each block's rows thinned (pyramid.map_frame_spacing), into `out`: the block's first row, then
// each row whose Euclidean distance from the last one kept is at least spacing x the median
// distance between consecutive rows over every block, and positive. Requires: a valid set,
// spacing >= 0. Ensures: the same blocks in the same order, each non-empty, their rows the
// set's in order; `out` holds them (the result points into it).
TrainingSet thinned_frames(const TrainingSet& set, double spacing, std::vector<float>& out);

enum class InitMode { uniform, zeros, samples };
const char* init_mode_name(InitMode mode);
InitMode parse_init_mode(const std::string& text);

// How the activity map is computed from distances (docs/ALGORITHM.md §3).
struct ActivityParams {
  double sigma = 1e6;             // y = exp(-d / sigma)
  double exponent = 10.0;         // y is raised to this power ("Soft-Max Exp")
  bool squared_distance = false;  // d = ||x - w||^2 (the author's code) instead of ||x - w||
};

struct Winner {
  int index = -1;         // neuron index (row * cols + col); ties go to the lowest index
  float distance_sq = 0;  // ||x - w||^2 of the winner
  int second = -1;        // runner-up, for the topographic error (-1 with a single neuron)
};

// Statistics of one training epoch.
struct EpochStats {
  int epoch = 0;                  // 1-based
  int rows = 0, cols = 0;         // grid shape at the end of the epoch
  bool growing = false;           // growth phase still on at the end of the epoch
  long max_local_counter = 0;     // largest local counter seen in the epoch (growing grid)
  double quantisation_error = 0;  // mean ||x - w_winner|| at presentation
  double topographic_error = 0;   // fraction of inputs whose two best neurons are not adjacent
  double learning_rate = 0;       // at the end of the epoch
  double radius = 0;              // SOM neighbourhood radius at the end of the epoch (0 for GG)
  double seconds = 0;
};

class NeuronGrid;

// What an epoch of any map accumulates, input by input, and the EpochStats it comes to: the one
// place that says how the statistics are computed (growing grid, SOM online and batch).
struct EpochTally {
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();
  double distance_sum = 0;      // sum over inputs of ||x - w_winner||
  long topographic_errors = 0;  // inputs whose best two neurons are not grid neighbours
  long max_local_counter = 0;   // growing grid only
  // One input's winner (neuron index), its squared distance and the runner-up (-1: none).
  void add(const NeuronGrid& grid, int winner, float distance_sq, int second);
  void add(const NeuronGrid& grid, const Winner& w) { add(grid, w.index, w.distance_sq, w.second); }
  void local_counter(long value) { max_local_counter = std::max(max_local_counter, value); }
  // Epoch number, the grid's shape now, the means over `inputs`, the seconds since start; the
  // caller sets growing, learning_rate and radius.
  EpochStats finish(int epoch, const NeuronGrid& grid, std::size_t inputs) const;
};

// One insertion of the growing grid: the paper's local-counter figure plots max_local_counter.
struct InsertionEvent {
  long step = 0;               // inputs presented so far
  long max_local_counter = 0;  // LC of the neuron q that triggered it
  bool row = false;            // a row (true) or a column (false) was inserted
  int rows = 0, cols = 0;      // shape after the insertion
};

using EpochCallback = std::function<void(const EpochStats&)>;

// The reference ||x - w||^2: float, summed in index order, s += d * d (no fused multiply-add: the
// build uses -ffp-contract=off). The maps' vectorised kernels give bit-identical values.
float squared_distance(const float* x, const float* w, int dim);

// A rectangular grid of neurons: neuron (r, c) has index r * cols + c. The weights are stored in
// blocks of kBlock neurons, dimension-major inside a block ([block][k][lane]), so that the winner
// search runs over kBlock neurons per vector instruction; use the accessors, not the layout.
class NeuronGrid {
 public:
  static constexpr int kBlock = 16;

  NeuronGrid() = default;
  NeuronGrid(int rows, int cols, int dim);
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int dim() const { return dim_; }
  int size() const { return rows_ * cols_; }
  // size() rounded up to a whole block.
  int padded_size() const { return (size() + kBlock - 1) / kBlock * kBlock; }

  float weight(int index, int k) const { return data_[offset(index, k)]; }
  void get(int index, float* out) const;
  void set(int index, const float* w);
  // All weights as a neuron-major (size() x dim()) array, and back.
  std::vector<float> weights() const;
  void set_weights(const std::vector<float>& neuron_major);

  // w_index += rate * (x - w_index), lane by lane as written (no fused multiply-add).
  void pull(int index, const float* x, float rate);
  // pull(neurons[c], x, rates[c]) for c in [0, count), with the same values: the neurons that
  // share a block (a growing-grid winner and its row neighbours, mostly) are updated in one
  // vector pass over it, lane by lane, instead of one strided pass each. Requires: the neurons
  // distinct and valid.
  void pull_some(const int* neurons, const float* rates, int count, const float* x);
  // The same for every neuron, neuron i at rates[i]. Requires rates of padded_size() values
  // (the padding's are ignored).
  void pull_all(const float* x, const float* rates);
  // pull_all(x, rates), then winner(next), in one pass over the weights: each block's updated
  // weights are scored against `next` while they are in registers. The same values as the two
  // calls, with half the memory traffic.
  Winner pull_all_then_winner(const float* x, const float* rates, const float* next);

  // Requires: x has dim() floats. Ensures: the exact argmin of ||x - w||^2 over all neurons
  // (ties: lowest index), and the runner-up. Every distance is bit-identical to
  // squared_distance(x, w, dim) on the neuron's weights.
  Winner winner(const float* x) const;
  // The winners of `count` inputs stored row after row (input r at x + r * dim()): out[r] is
  // exactly what winner(x + r * dim()) returns. Sixteen inputs at a time share one pass over the
  // weights (the many-input kernel, then winner_of on each row of distances), which at 900
  // neurons or more takes about half the time of as many winner() calls. For inputs that do not
  // depend on each other: batch training, evaluation. Runs on the calling thread.
  void winners(const float* x, std::size_t count, Winner* out) const;
  float distance_sq(const float* x, int index) const;
  // ||x - w_i||^2 for every neuron into out[0 .. size()).
  void distances_sq(const float* x, float* out) const;
  // The distances of `count` inputs to every neuron: input j's into out[j * padded_size() + i]
  // (the padding's entries are unspecified). Each weight is loaded once for up to eight inputs,
  // and the neurons are split between `threads` OpenMP threads (0: all cores) when the map is
  // large enough to repay it. Requires: xs[0 .. count) each hold dim() floats. Ensures: every
  // value is bit-identical to squared_distance(x_j, w_i, dim), whatever the thread count.
  void distances_sq_many(const float* const* xs, int count, float* out, int threads = 1) const;
  // The same for the neurons of blocks [first_block, end_block) only, on the calling thread:
  // threads that own disjoint block ranges fill disjoint entries of `out`.
  void distances_sq_many_blocks(const float* const* xs, int count, float* out, int first_block,
                                int end_block) const;
  // For each of the neurons[0 .. count), its distances to the inputs of `lanes` (see InputLanes):
  // out[n * kBlock + j] for input j; lanes past lanes.count are unspecified. The neurons' sums
  // run side by side, so that a handful of them cost little more than one. Ensures: every value
  // is bit-identical to squared_distance(x_j, w_neuron, dim).
  void distances_to_lanes(const int* neurons, int count, const struct InputLanes& lanes,
                          float* out) const;
  // The winner and runner-up among d[0 .. n) by (distance, index), as winner() finds them.
  static Winner winner_of(const float* d, int n) { return winner_of(d, 0, n); }
  // The same among d[begin .. end) (indices stay absolute; index -1 where there is none, and
  // distance_sq +inf if every value is NaN or +inf).
  static Winner winner_of(const float* d, int begin, int end);
  // ||w_a - w_b||^2.
  float distance_sq_between(int a, int b) const;
  // The activity map y_i = exp(-d_i/sigma)^exponent / max_j(...), computed in the log domain in
  // double precision so that it neither underflows nor saturates. Values in (0, 1], max 1.
  void activity(const float* x, const ActivityParams& params, double* out) const;
  // True if neurons a and b are direct (4-)neighbours on the grid.
  bool adjacent(int a, int b) const;

  // Inserts a column between columns c and c+1 (or a row between rows r and r+1); the new
  // neurons are the means of their two neighbours across the insertion.
  void insert_column_after(int c);
  void insert_row_after(int r);

 private:
  std::size_t offset(int index, int k) const {
    return (static_cast<std::size_t>(index / kBlock) * dim_ + k) * kBlock + index % kBlock;
  }
  int rows_ = 0, cols_ = 0, dim_ = 0;
  AlignedFloats data_;  // padded_size() * dim_ floats
};

// Up to NeuronGrid::kBlock inputs stored dimension-major (data[k * kBlock + j] is input j's k-th
// value): the layout in which one neuron is scored against all of them in one vector sum.
struct InputLanes {
  int dim = 0, count = 0;
  AlignedFloats data;
  // Requires: 0 < count <= kBlock, each xs[j] holds dim floats. Unused lanes are zero.
  void assign(const float* const* xs, int count, int dim);
};

// Initial weights for a grid (the same for GG and SOM): U[0,1], zeros, or rows of the training
// set drawn at random (with replacement).
void initialise(NeuronGrid& grid, InitMode mode, const TrainingSet& data, std::uint64_t seed);

}  // namespace hgg
