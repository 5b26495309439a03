#include "hgg/ordered_vector.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hgg {

std::vector<Activation> collapse_repeats(const std::vector<Activation>& winners) {
  std::vector<Activation> out;
  for (const auto& a : winners)
    if (out.empty() || out.back() != a) out.push_back(a);
  return out;
}

std::vector<float> resample_pattern(const std::vector<Activation>& a, int k) {
  if (a.empty()) throw std::invalid_argument("ordered vector: no activations");
  if (k < 1) throw std::invalid_argument("ordered vector: K_max must be at least 1");
  std::vector<float> out;
  out.reserve(2 * static_cast<std::size_t>(k));
  // Cumulative arc length at each activation.
  std::vector<double> arc(a.size(), 0.0);
  for (std::size_t i = 1; i < a.size(); ++i)
    arc[i] = arc[i - 1] + std::hypot(a[i].first - a[i - 1].first, a[i].second - a[i - 1].second);
  const double total = arc.back();
  if (a.size() == 1 || total == 0 || k == 1) {
    for (int i = 0; i < k; ++i) {
      out.push_back(static_cast<float>(a[0].first));
      out.push_back(static_cast<float>(a[0].second));
    }
    return out;
  }
  std::size_t seg = 0;
  for (int i = 0; i < k; ++i) {
    if (i == k - 1) {  // the last activation exactly, free of rounding
      out.push_back(static_cast<float>(a.back().first));
      out.push_back(static_cast<float>(a.back().second));
      break;
    }
    const double s = total * static_cast<double>(i) / static_cast<double>(k - 1);
    while (seg + 2 < a.size() && arc[seg + 1] < s) ++seg;
    const double len = arc[seg + 1] - arc[seg];
    const double t = len > 0 ? std::clamp((s - arc[seg]) / len, 0.0, 1.0) : 0.0;
    out.push_back(static_cast<float>(a[seg].first + t * (a[seg + 1].first - a[seg].first)));
    out.push_back(static_cast<float>(a[seg].second + t * (a[seg + 1].second - a[seg].second)));
  }
  return out;
}

void OrderedVector::fit(const std::vector<std::vector<Activation>>& training) {
  std::size_t k = 0;
  for (const auto& w : training) k = std::max(k, collapse_repeats(w).size());
  if (k == 0) throw std::invalid_argument("ordered vector: no training activations");
  k_max_ = static_cast<int>(k);
}

std::vector<float> OrderedVector::transform(const std::vector<Activation>& winners) const {
  return resample_pattern(collapse_repeats(winners), k_max_);
}

}  // namespace hgg
