#include "hgg/map.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "hgg/random.h"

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

TrainingSet rows_as_blocks(const float* data, std::size_t rows, int dim) {
  TrainingSet set{data, rows, dim, {}};
  set.blocks.reserve(rows);
  for (std::size_t r = 0; r < rows; ++r) set.blocks.emplace_back(r, r + 1);
  return set;
}

const char* init_mode_name(InitMode mode) {
  switch (mode) {
    case InitMode::uniform:
      return "uniform";
    case InitMode::zeros:
      return "zeros";
    case InitMode::samples:
      return "samples";
  }
  return "?";
}

InitMode parse_init_mode(const std::string& text) {
  if (text == "uniform") return InitMode::uniform;
  if (text == "zeros") return InitMode::zeros;
  if (text == "samples") return InitMode::samples;
  throw std::invalid_argument(fmt::format("init '{}' is not one of uniform, zeros, samples", text));
}

NeuronGrid::NeuronGrid(int rows, int cols, int dim)
    : rows_(rows),
      cols_(cols),
      dim_(dim),
      weights_(static_cast<std::size_t>(rows) * cols * dim, 0.0f) {
  if (rows < 1 || cols < 1 || dim < 1)
    throw std::invalid_argument(
        fmt::format("grid {}x{} of dimension {} is empty", rows, cols, dim));
}

float squared_distance(const float* x, const float* w, int dim) {
  // Sixteen independent partial sums, combined in a fixed tree: the compiler vectorises the lane
  // loop, and the order of every addition is set here, not by the instruction set, so results
  // are identical on every x86-64 (and with -ffp-contract=off, which -std=c++20 implies, no FMA
  // contraction changes them either).
  constexpr int kLanes = 16;
  float acc[kLanes] = {};
  int k = 0;
  for (; k + kLanes <= dim; k += kLanes)
    for (int l = 0; l < kLanes; ++l) {
      const float d = x[k + l] - w[k + l];
      acc[l] += d * d;
    }
  for (int l = 0; k < dim; ++k, ++l) {
    const float d = x[k] - w[k];
    acc[l] += d * d;
  }
  for (int width = kLanes / 2; width > 0; width /= 2)
    for (int l = 0; l < width; ++l) acc[l] += acc[l + width];
  return acc[0];
}

float NeuronGrid::distance_sq(const float* x, int index) const {
  return squared_distance(x, neuron(index), dim_);
}

Winner NeuronGrid::winner(const float* x) const {
  Winner best;
  float d1 = std::numeric_limits<float>::infinity(), d2 = d1;
  const int n = size();
  for (int i = 0; i < n; ++i) {
    const float d = distance_sq(x, i);
    if (d < d1) {
      d2 = d1;
      best.second = best.index;
      d1 = d;
      best.index = i;
    } else if (d < d2) {
      d2 = d;
      best.second = i;
    }
  }
  if (best.index < 0) best.index = 0;  // only if every distance is NaN: keep a valid index
  best.distance_sq = d1;
  return best;
}

void NeuronGrid::activity(const float* x, const ActivityParams& p, double* out) const {
  const int n = size();
  double dmin = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const double d2 = distance_sq(x, i);
    out[i] = p.squared_distance ? d2 : std::sqrt(d2);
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

void NeuronGrid::insert_column_after(int c) {
  if (c < 0 || c + 1 >= cols_) throw std::out_of_range("insert_column_after: no column pair there");
  std::vector<float> w(static_cast<std::size_t>(rows_) * (cols_ + 1) * dim_);
  for (int r = 0; r < rows_; ++r) {
    for (int j = 0, k = 0; j <= cols_; ++j) {
      float* dst = w.data() + (static_cast<std::size_t>(r) * (cols_ + 1) + j) * dim_;
      if (j == c + 1) {
        const float* a = neuron(r * cols_ + c);
        const float* b = neuron(r * cols_ + c + 1);
        for (int d = 0; d < dim_; ++d) dst[d] = 0.5f * (a[d] + b[d]);
      } else {
        std::copy_n(neuron(r * cols_ + k), dim_, dst);
        ++k;
      }
    }
  }
  weights_ = std::move(w);
  ++cols_;
}

void NeuronGrid::insert_row_after(int r) {
  if (r < 0 || r + 1 >= rows_) throw std::out_of_range("insert_row_after: no row pair there");
  const std::size_t row_floats = static_cast<std::size_t>(cols_) * dim_;
  std::vector<float> w(static_cast<std::size_t>(rows_ + 1) * row_floats);
  std::copy_n(weights_.data(), (r + 1) * row_floats, w.data());
  const float* a = weights_.data() + r * row_floats;
  const float* b = a + row_floats;
  float* mid = w.data() + (r + 1) * row_floats;
  for (std::size_t k = 0; k < row_floats; ++k) mid[k] = 0.5f * (a[k] + b[k]);
  std::copy_n(weights_.data() + (r + 1) * row_floats, (rows_ - r - 1) * row_floats,
              w.data() + (r + 2) * row_floats);
  weights_ = std::move(w);
  ++rows_;
}

void initialise(NeuronGrid& grid, InitMode mode, const TrainingSet& data, std::uint64_t seed) {
  Random rng(seed);
  auto& w = grid.weights();
  switch (mode) {
    case InitMode::zeros:
      std::fill(w.begin(), w.end(), 0.0f);
      break;
    case InitMode::uniform:
      for (auto& v : w) v = static_cast<float>(rng.uniform());
      break;
    case InitMode::samples:
      for (int i = 0; i < grid.size(); ++i)
        std::copy_n(data.row(rng.below(data.rows)), grid.dim(), grid.neuron(i));
      break;
  }
}

}  // namespace hgg
