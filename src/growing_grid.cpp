#include "hgg/growing_grid.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "hgg/random.h"

namespace hgg {

void validate(const GrowingGridParams& p) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("growing grid: " + what); };
  if (p.max_neurons < 4)
    bad(fmt::format("max_neurons {} is below the initial 2x2 grid", p.max_neurons));
  if (p.insertion_interval < 0) bad("insertion_interval must be >= 0 (0: use insertion_fraction)");
  if (p.insertion_interval == 0 && !(p.insertion_fraction > 0))
    bad("insertion_fraction must be positive");
  if (!(p.learning_rate > 0 && p.learning_rate <= 1)) bad("learning_rate must be in (0, 1]");
  if (!(p.neighbour_factor >= 0 && p.neighbour_factor <= 1))
    bad("neighbour_factor must be in [0, 1]");
  if (!(p.fine_tune_decay > 0 && p.fine_tune_decay <= 1)) bad("fine_tune_decay must be in (0, 1]");
  if (!(p.min_learning_rate >= 0 && p.min_learning_rate <= p.learning_rate))
    bad("min_learning_rate must be in [0, learning_rate]");
  if (p.epochs < 1) bad("epochs must be at least 1");
}

GrowingGrid::GrowingGrid(GrowingGridParams params) : params_(params) { validate(params_); }

bool GrowingGrid::grow(std::vector<long>& lc) {
  NeuronGrid& g = grid_;
  const int q = static_cast<int>(std::max_element(lc.begin(), lc.end()) - lc.begin());
  const int qr = q / g.cols(), qc = q % g.cols();
  // The direct neighbour farthest from q in weight space (ties: lowest index).
  int f = -1;
  float best = -1;
  for (int nb : {q - g.cols(), q - 1, q + 1, q + g.cols()}) {
    if (nb < 0 || nb >= g.size() || !g.adjacent(q, nb)) continue;
    const float d = g.distance_sq_between(q, nb);
    if (d > best) {
      best = d;
      f = nb;
    }
  }
  const bool same_row = (f / g.cols() == qr);
  const int after_rows = same_row ? g.rows() : g.rows() + 1;
  const int after_cols = same_row ? g.cols() + 1 : g.cols();
  if (after_rows * after_cols > params_.max_neurons) return false;
  const long max_lc = lc[q];
  if (same_row)
    g.insert_column_after(std::min(qc, f % g.cols()));
  else
    g.insert_row_after(std::min(qr, f / g.cols()));
  lc.assign(static_cast<std::size_t>(g.size()), 0);
  insertions_.push_back({step_, max_lc, !same_row, g.rows(), g.cols()});
  return true;
}

void GrowingGrid::fit(const TrainingSet& set, const EpochCallback& on_epoch) {
  validate(set);
  grid_ = NeuronGrid(2, 2, set.dim);
  initialise(grid_, params_.init, set, derive_seed(params_.seed, 1));
  stats_.clear();
  insertions_.clear();
  growth_epochs_ = 0;
  step_ = 0;
  Random order_rng(derive_seed(params_.seed, 2));

  const long lambda = params_.insertion_interval > 0
                          ? params_.insertion_interval
                          : std::max<long>(1, std::lround(params_.insertion_fraction *
                                                          static_cast<double>(set.rows)));
  std::vector<long> lc(4, 0);
  bool growing = true;
  double alpha = params_.learning_rate;
  long since_insertion = 0;
  std::vector<std::size_t> order(set.blocks.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;

  for (int epoch = 1; epoch <= params_.epochs; ++epoch) {
    const auto start = std::chrono::steady_clock::now();
    order_rng.shuffle(order);
    double qe = 0;
    long topo_errors = 0, max_lc = 0;
    for (std::size_t b : order) {
      for (std::size_t r = set.blocks[b].first; r < set.blocks[b].second; ++r) {
        const float* x = set.row(r);
        const Winner w = grid_.winner(x);
        qe += std::sqrt(static_cast<double>(w.distance_sq));
        if (w.second >= 0 && !grid_.adjacent(w.index, w.second)) ++topo_errors;
        const long c_lc = ++lc[w.index];
        max_lc = std::max(max_lc, c_lc);
        const int cols = grid_.cols(), cr = w.index / cols, cc = w.index % cols;
        const float a = static_cast<float>(alpha);
        const float an = static_cast<float>(alpha * params_.neighbour_factor);
        grid_.pull(w.index, x, a);
        if (cr > 0) grid_.pull(w.index - cols, x, an);
        if (cr + 1 < grid_.rows()) grid_.pull(w.index + cols, x, an);
        if (cc > 0) grid_.pull(w.index - 1, x, an);
        if (cc + 1 < cols) grid_.pull(w.index + 1, x, an);
        ++step_;
        if (growing) {
          if (++since_insertion == lambda) {
            since_insertion = 0;
            if (!grow(lc)) {
              growing = false;  // the next insertion would exceed gamma: fine-tuning starts
              growth_epochs_ = epoch;
            }
          }
        } else {
          alpha = std::max(params_.min_learning_rate, params_.fine_tune_decay * alpha);
        }
      }
    }
    EpochStats s;
    s.epoch = epoch;
    s.rows = grid_.rows();
    s.cols = grid_.cols();
    s.growing = growing;
    s.max_local_counter = max_lc;
    s.quantisation_error = qe / static_cast<double>(set.rows);
    s.topographic_error = static_cast<double>(topo_errors) / static_cast<double>(set.rows);
    s.learning_rate = alpha;
    s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    stats_.push_back(s);
    if (on_epoch) on_epoch(s);
  }
}

}  // namespace hgg
