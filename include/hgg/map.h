// What the growing grid and the SOM have in common: a rectangular grid of neurons with weight
// vectors, the winner search, the activity map, the training data they see, and their statistics.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace hgg {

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

enum class InitMode { uniform, zeros, samples };
const char* init_mode_name(InitMode mode);
InitMode parse_init_mode(const std::string& text);

// How the activity map is computed from distances (ALGORITHM.md §3).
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

// One insertion of the growing grid: the paper's local-counter figure plots max_local_counter.
struct InsertionEvent {
  long step = 0;               // inputs presented so far
  long max_local_counter = 0;  // LC of the neuron q that triggered it
  bool row = false;            // a row (true) or a column (false) was inserted
  int rows = 0, cols = 0;      // shape after the insertion
};

using EpochCallback = std::function<void(const EpochStats&)>;

// ||x - w||^2 in float, summed in a fixed order (the same on every machine). Every distance in
// the maps goes through this function, so a brute-force check that calls it agrees exactly.
float squared_distance(const float* x, const float* w, int dim);

// A rectangular grid of neurons, row-major: neuron (r, c) has index r * cols + c and weights
// weights[index * dim ... + dim).
class NeuronGrid {
 public:
  NeuronGrid() = default;
  NeuronGrid(int rows, int cols, int dim);
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int dim() const { return dim_; }
  int size() const { return rows_ * cols_; }
  float* neuron(int index) { return weights_.data() + static_cast<std::size_t>(index) * dim_; }
  const float* neuron(int index) const {
    return weights_.data() + static_cast<std::size_t>(index) * dim_;
  }
  const std::vector<float>& weights() const { return weights_; }
  std::vector<float>& weights() { return weights_; }

  // Requires: x has dim() floats. Ensures: the exact argmin of ||x - w||^2 over all neurons
  // (ties: lowest index), and the runner-up.
  Winner winner(const float* x) const;
  // ||x - w_index||^2.
  float distance_sq(const float* x, int index) const;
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
  int rows_ = 0, cols_ = 0, dim_ = 0;
  std::vector<float> weights_;
};

// Initial weights for a grid (the same for GG and SOM): U[0,1], zeros, or rows of the training
// set drawn at random (with replacement).
void initialise(NeuronGrid& grid, InitMode mode, const TrainingSet& data, std::uint64_t seed);

}  // namespace hgg
