#include "hgg/som.h"

#include <fmt/format.h>

#include <chrono>
#ifdef _OPENMP
#include <omp.h>

#include "float_env.h"
#endif
#include <cmath>
#include <stdexcept>

#include "enum_names.h"
#include "hgg/random.h"

namespace hgg {

namespace {
constexpr detail::NamedValue<SomSchedule> kSchedules[] = {{SomSchedule::exponential, "exponential"},
                                                          {SomSchedule::linear, "linear"}};
constexpr detail::NamedValue<SomMode> kModes[] = {{SomMode::online, "online"},
                                                  {SomMode::batch, "batch"}};
}  // namespace

const char* som_schedule_name(SomSchedule s) { return detail::name_of(kSchedules, s); }
SomSchedule parse_som_schedule(const std::string& text) {
  return detail::value_named(kSchedules, text, "schedule");
}
const char* som_mode_name(SomMode m) { return detail::name_of(kModes, m); }
SomMode parse_som_mode(const std::string& text) {
  return detail::value_named(kModes, text, "mode");
}

void validate(const SomParams& p) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("som: " + what); };
  if (p.rows < 1 || p.cols < 1) bad(fmt::format("grid {}x{} is empty", p.rows, p.cols));
  if (!(p.initial_learning_rate > 0 && p.initial_learning_rate <= 1))
    bad("initial_learning_rate must be in (0, 1]");
  if (!(p.final_learning_rate > 0 && p.final_learning_rate <= p.initial_learning_rate))
    bad("final_learning_rate must be in (0, initial_learning_rate]");
  if (!(p.initial_radius >= 0)) bad("initial_radius must be >= 0 (0: half the larger side)");
  if (!(p.final_radius > 0)) bad("final_radius must be positive");
  if (p.epochs < 1) bad("epochs must be at least 1");
  if (p.threads < 0) bad("threads must be >= 0 (0: all cores)");
}

Som::Som(SomParams params) : params_(params) { validate(params_); }

double Som::learning_rate_at(const SomParams& p, double step, double total) {
  const double f = total > 0 ? step / total : 0.0;
  if (p.schedule == SomSchedule::linear)
    return p.initial_learning_rate - (p.initial_learning_rate - p.final_learning_rate) * f;
  return p.initial_learning_rate * std::pow(p.final_learning_rate / p.initial_learning_rate, f);
}

double Som::radius_at(const SomParams& p, double step, double total) {
  const double r0 = p.initial_radius > 0 ? p.initial_radius : 0.5 * std::max(p.rows, p.cols);
  const double r1 = std::min(p.final_radius, r0);
  const double f = total > 0 ? step / total : 0.0;
  if (p.schedule == SomSchedule::linear) return r0 - (r0 - r1) * f;
  return r0 * std::pow(r1 / r0, f);
}

void Som::fit(const TrainingSet& set, const EpochCallback& on_epoch) {
  validate(set);
  NeuronGrid initial(params_.rows, params_.cols, set.dim);
  initialise(initial, params_.init, set, derive_seed(params_.seed, 1));
  fit_from(set, initial, on_epoch);
}

void Som::fit_from(const TrainingSet& set, const NeuronGrid& initial,
                   const EpochCallback& on_epoch) {
  validate(set);
  if (initial.rows() != params_.rows || initial.cols() != params_.cols || initial.dim() != set.dim)
    throw std::invalid_argument("som: the initial codebook does not match the grid and the data");
  grid_ = initial;
  stats_.clear();
  if (params_.mode == SomMode::batch) {
    fit_batch(set, on_epoch);
    return;
  }
  const detail::SubnormalsAsZero subnormals_as_zero;  // float_env.h: why, and why it is exact
  Random order_rng(derive_seed(params_.seed, 2));
  std::vector<std::size_t> order(set.blocks.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
  const double total = static_cast<double>(params_.epochs) * static_cast<double>(set.rows);
  double step = 0;
  // The Gaussian is separable over rows and columns: exp(-(dr^2 + dc^2) / 2r^2).
  std::vector<float> hr(params_.rows), hc(params_.cols);
  std::vector<float> rates(static_cast<std::size_t>(grid_.padded_size()), 0.0f);
  double alpha = params_.initial_learning_rate, radius = 0;
  // The presentation order of an epoch: blocks shuffled, rows of a block in order. The next
  // epoch's order is drawn before this epoch ends, so the last update can already score the
  // next epoch's first input (the shuffles happen in the same sequence either way).
  auto presentation = [&](std::vector<std::size_t>& rows_out) {
    order_rng.shuffle(order);
    rows_out.clear();
    for (std::size_t b : order)
      for (std::size_t r = set.blocks[b].first; r < set.blocks[b].second; ++r)
        rows_out.push_back(r);
  };
  std::vector<std::size_t> rows_now, rows_next;
  presentation(rows_now);
  Winner w = grid_.winner(set.row(rows_now.front()));
  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    EpochTally tally;
    if (epoch < params_.epochs) presentation(rows_next);
    for (std::size_t t = 0; t < rows_now.size(); ++t) {
      const float* x = set.row(rows_now[t]);
      tally.add(grid_, w);
      alpha = learning_rate_at(params_, step, total);
      radius = radius_at(params_, step, total);
      const double inv = 1.0 / (2.0 * radius * radius);
      const int wr = w.index / params_.cols, wc = w.index % params_.cols;
      for (int i = 0; i < params_.rows; ++i)
        hr[i] = static_cast<float>(alpha * std::exp(-(i - wr) * (i - wr) * inv));
      for (int j = 0; j < params_.cols; ++j)
        hc[j] = static_cast<float>(std::exp(-(j - wc) * (j - wc) * inv));
      for (int i = 0; i < params_.rows; ++i)
        for (int j = 0; j < params_.cols; ++j) rates[i * params_.cols + j] = hr[i] * hc[j];
      // Update for this input and find the next input's winner in the same pass.
      const float* next = t + 1 < rows_now.size()  ? set.row(rows_now[t + 1])
                          : epoch < params_.epochs ? set.row(rows_next.front())
                                                   : nullptr;
      if (next)
        w = grid_.pull_all_then_winner(x, rates.data(), next);
      else
        grid_.pull_all(x, rates.data());
      step += 1;
    }
    std::swap(rows_now, rows_next);
    EpochStats s = tally.finish(epoch, grid_, set.rows);
    s.learning_rate = alpha;
    s.radius = radius;
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

void Som::fit_batch(const TrainingSet& set, const EpochCallback& on_epoch) {
  const int rows = params_.rows, cols = params_.cols, n = rows * cols, dim = set.dim;
  const auto inputs = static_cast<std::ptrdiff_t>(set.rows);
  std::vector<int> winner(set.rows), second(set.rows);
  std::vector<float> distance(set.rows);
  std::vector<double> sums(static_cast<std::size_t>(n) * dim), counts(n);
  std::vector<float> next(static_cast<std::size_t>(n) * dim);
  std::vector<double> hr(rows), hc(cols);
#ifdef _OPENMP
  const int threads = params_.threads > 0 ? params_.threads : omp_get_max_threads();
#endif
  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    EpochTally tally;
    const double radius = radius_at(params_, epoch - 1, params_.epochs);
    // 1. Winners, independent per input: sixteen at a time share a pass over the weights.
    const std::ptrdiff_t chunks = (inputs + NeuronGrid::kBlock - 1) / NeuronGrid::kBlock;
#pragma omp parallel num_threads(threads)
    {
      const detail::SubnormalsAsZero subnormals_as_zero;  // on every thread of the team
#pragma omp for schedule(static)
      for (std::ptrdiff_t c = 0; c < chunks; ++c) {
        const std::ptrdiff_t i0 = c * NeuronGrid::kBlock;
        const auto count =
            static_cast<std::size_t>(std::min<std::ptrdiff_t>(NeuronGrid::kBlock, inputs - i0));
        Winner w[NeuronGrid::kBlock];
        grid_.winners(set.row(static_cast<std::size_t>(i0)), count, w);
        for (std::size_t j = 0; j < count; ++j) {
          winner[i0 + j] = w[j].index;
          second[i0 + j] = w[j].second;
          distance[i0 + j] = w[j].distance_sq;
        }
      }
    }  // the winners' team; step 3 below runs in double precision, without the guard
    // 2. Per winner: the sum and count of its inputs, in input order.
    std::fill(sums.begin(), sums.end(), 0.0);
    std::fill(counts.begin(), counts.end(), 0.0);
    for (std::size_t i = 0; i < set.rows; ++i) {
      double* s = &sums[static_cast<std::size_t>(winner[i]) * dim];
      const float* x = set.row(i);
      for (int k = 0; k < dim; ++k) s[k] += x[k];
      counts[winner[i]] += 1;
      tally.add(grid_, winner[i], distance[i], second[i]);
    }
    // 3. Every neuron: the neighbourhood-weighted mean over the winners (fixed order per neuron).
    const double inv = 1.0 / (2.0 * radius * radius);
    std::vector<int> used;
    for (int c = 0; c < n; ++c)
      if (counts[c] > 0) used.push_back(c);
    // Each thread's numerator, allocated out here: nothing inside the region may throw (an
    // exception leaving an OpenMP region would end the process).
    std::vector<double> numerators(static_cast<std::size_t>(threads) * dim);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int m = 0; m < n; ++m) {
      const int mr = m / cols, mc = m % cols;
      double* num = &numerators[static_cast<std::size_t>(omp_get_thread_num()) * dim];
      std::fill(num, num + dim, 0.0);
      double den = 0;
      for (int c : used) {
        const int dr = c / cols - mr, dc = c % cols - mc;
        const double h = std::exp(-(dr * dr + dc * dc) * inv);
        den += h * counts[c];
        const double* s = &sums[static_cast<std::size_t>(c) * dim];
        for (int k = 0; k < dim; ++k) num[k] += h * s[k];
      }
      float* out = &next[static_cast<std::size_t>(m) * dim];
      if (den > 0) {
        for (int k = 0; k < dim; ++k) out[k] = static_cast<float>(num[k] / den);
      } else {
        grid_.get(m, out);
      }
    }
    grid_.set_weights(next);
    EpochStats s = tally.finish(epoch, grid_, set.rows);
    s.radius = radius;
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

}  // namespace hgg
