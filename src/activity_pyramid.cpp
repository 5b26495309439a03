#include "hgg/activity_pyramid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace hgg {

void validate(const PyramidParams& p) {
  if (p.levels < 1 || p.levels > 8)
    throw std::invalid_argument("pyramid: levels must be in [1, 8]");
  if (!(p.temperature > 0) || !std::isfinite(p.temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  if (!(p.motion_temperature > 0) || !std::isfinite(p.motion_temperature))
    throw std::invalid_argument("pyramid: motion_temperature must be positive and finite");
  if (p.motion_lag < 1 || p.motion_lag > 100)
    throw std::invalid_argument("pyramid: motion_lag must be in [1, 100]");
  if (!(p.motion_gain > 0) || !std::isfinite(p.motion_gain))
    throw std::invalid_argument("pyramid: motion_gain must be positive and finite");
  if (!(p.level_weight > 0) || !(p.level_weight <= 1))
    throw std::invalid_argument("pyramid: level_weight must be in (0, 1]");
  if (p.ensemble < 1 || p.ensemble > 64)
    throw std::invalid_argument("pyramid: ensemble must be in [1, 64]");
  if (p.trajectory_stride < 1 || p.trajectory_stride > 16)
    throw std::invalid_argument("pyramid: trajectory_stride must be in [1, 16]");
  if (!(p.side_mode_share >= 0) || !(p.side_mode_share < 1))
    throw std::invalid_argument("pyramid: side_mode_share must be in [0, 1)");
  if (p.trajectory_stride > 1 && p.trajectory_frames)
    throw std::invalid_argument(
        "pyramid: trajectory_frames aligns every frame: it needs trajectory_stride 1 (the "
        "stride thins paths)");
  if (p.shared_trajectories && p.trajectory_frames)
    throw std::invalid_argument(
        "pyramid: trajectory_frames needs shared_trajectories off (the ensemble's shared layer "
        "aligns paths)");
  if (p.trajectory_mirror && p.mirror)
    throw std::invalid_argument(
        "pyramid: trajectory_mirror needs mirror off (with mirror the paths already include "
        "every mirror image's)");
}

int pyramid_level(int s) {
  int level = 0;
  while (s >= (2 << level) - 1) ++level;
  return level;
}

int pyramid_segments(const PyramidParams& p) { return (1 << p.levels) - 1; }

int pyramid_values_per_neuron(const PyramidParams& p) {
  return 1 + (p.pool_max ? 1 : 0) + (p.pool_time ? 1 : 0);
}

std::pair<std::size_t, std::size_t> pyramid_segment(std::size_t frames, int s,
                                                    const PyramidParams& p) {
  if (frames == 0 || s < 0 || s >= pyramid_segments(p))
    throw std::invalid_argument("pyramid: no such segment, or an empty sequence");
  const int level = pyramid_level(s);
  const auto parts = std::size_t{1} << level;
  const auto i = static_cast<std::size_t>(s - ((1 << level) - 1));
  const std::size_t begin = i * frames / parts, end = (i + 1) * frames / parts;
  if (end > begin) return {begin, end};
  const std::size_t at = std::min(frames - 1, (2 * i + 1) * frames / (2 * parts));
  return {at, at + 1};
}

namespace {

// The soft activity of one frame from its squared distances d2[0 .. n).
void activity_from_distances(const float* d2, int n, double temperature, double* out) {
  float dmin = std::numeric_limits<float>::infinity();
  for (int k = 0; k < n; ++k) dmin = std::min(dmin, d2[k]);
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    out[k] = std::exp(-(static_cast<double>(d2[k]) - dmin) / temperature);
    sum += out[k];
  }
  if (!(sum > 0) || !std::isfinite(sum)) {  // a non-finite input: no neuron is nearer than another
    for (int k = 0; k < n; ++k) out[k] = 1.0 / n;
    return;
  }
  for (int k = 0; k < n; ++k) out[k] /= sum;
}

}  // namespace

void soft_activity(const NeuronGrid& map, const float* x, double temperature, double* out) {
  thread_local std::vector<float> d2;
  d2.resize(static_cast<std::size_t>(map.padded_size()));
  map.distances_sq(x, d2.data());
  activity_from_distances(d2.data(), map.size(), temperature, out);
}

std::vector<double> frame_activities(const NeuronGrid& map, const float* x, std::size_t frames,
                                     double temperature) {
  if (!(temperature > 0) || !std::isfinite(temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  const auto n = static_cast<std::size_t>(map.size());
  const auto dim = static_cast<std::size_t>(map.dim());
  std::vector<double> activity(frames * n);
  if (frames == 0) return activity;
  // Every frame's distances in one pass of the many-input kernel (each weight loaded once for
  // eight frames; the same values as soft_activity's one frame at a time, bit for bit), on the
  // calling thread: a sequence's prediction is one core's work.
  const auto padded = static_cast<std::size_t>(map.padded_size());
  thread_local std::vector<float> d2;
  thread_local std::vector<const float*> rows;
  d2.resize(frames * padded);
  rows.resize(frames);
  for (std::size_t t = 0; t < frames; ++t) rows[t] = x + t * dim;
  map.distances_sq_many(rows.data(), static_cast<int>(frames), d2.data(), 1);
  for (std::size_t t = 0; t < frames; ++t)
    activity_from_distances(&d2[t * padded], map.size(), temperature, &activity[t * n]);
  return activity;
}

void pool_activities(const double* activity, std::size_t frames, std::size_t n,
                     const PyramidParams& p, double* out) {
  if (frames == 0) throw std::invalid_argument("pyramid: an empty sequence");
  const int segments = pyramid_segments(p);
  const auto width = static_cast<std::size_t>(pyramid_values_per_neuron(p)) * n;
  std::fill(out, out + static_cast<std::size_t>(segments) * width, 0.0);
  for (int s = 0; s < segments; ++s) {
    const auto [b, e] = pyramid_segment(frames, s, p);
    double* o = &out[static_cast<std::size_t>(s) * width];
    for (std::size_t t = b; t < e; ++t)
      for (std::size_t k = 0; k < n; ++k) o[k] += activity[t * n + k];
    const double inv = 1.0 / static_cast<double>(e - b);
    for (std::size_t k = 0; k < n; ++k) o[k] *= inv;
    if (p.pool_max) {
      double* mx = o + n;  // activities are positive: 0 is below every one
      for (std::size_t t = b; t < e; ++t)
        for (std::size_t k = 0; k < n; ++k) mx[k] = std::max(mx[k], activity[t * n + k]);
    }
    if (p.pool_time) {
      double* moment = o + (p.pool_max ? 2 : 1) * n;
      for (std::size_t t = b; t < e; ++t) {
        const double when = (static_cast<double>(t - b) + 0.5) / static_cast<double>(e - b) - 0.5;
        for (std::size_t k = 0; k < n; ++k) moment[k] += activity[t * n + k] * when;
      }
      for (std::size_t k = 0; k < n; ++k) moment[k] *= inv;
    }
  }
}

std::size_t pyramid_size(const PyramidParams& p, std::size_t neurons) {
  return static_cast<std::size_t>(pyramid_segments(p)) *
         static_cast<std::size_t>(pyramid_values_per_neuron(p)) * neurons;
}

std::vector<double> activity_pyramid(const NeuronGrid& map, const float* x, std::size_t frames,
                                     const PyramidParams& p, double temperature) {
  validate(p);
  if (temperature < 0 || !std::isfinite(temperature))
    throw std::invalid_argument("pyramid: temperature must be positive and finite");
  if (frames == 0) throw std::invalid_argument("pyramid: an empty sequence");
  const auto activity =
      frame_activities(map, x, frames, temperature > 0 ? temperature : p.temperature);
  const auto n = static_cast<std::size_t>(map.size());
  std::vector<double> out(pyramid_size(p, n));
  pool_activities(activity.data(), frames, n, p, out.data());
  return out;
}

std::vector<float> motion_frames(const float* x, std::size_t frames, int dim, int lag,
                                 double gain) {
  if (frames == 0 || dim < 1 || lag < 1)
    throw std::invalid_argument("motion: an empty sequence, or a bad dimension or lag");
  const auto d = static_cast<std::size_t>(dim), l = static_cast<std::size_t>(lag);
  std::vector<float> out(frames * d);
  for (std::size_t t = 0; t < frames; ++t) {
    const float* next = x + std::min(t + l, frames - 1) * d;
    const float* prev = x + (t >= l ? t - l : 0) * d;
    for (std::size_t k = 0; k < d; ++k)
      out[t * d + k] = static_cast<float>((static_cast<double>(next[k]) - prev[k]) * gain);
  }
  return out;
}

double mean_quantisation_error(const NeuronGrid& map, const float* x, std::size_t rows) {
  if (rows == 0) throw std::invalid_argument("quantisation error: no rows");
  std::vector<Winner> w(rows);
  map.winners(x, rows, w.data());
  double sum = 0;
  for (const Winner& a : w) sum += a.distance_sq;
  return sum / static_cast<double>(rows);
}

}  // namespace hgg
