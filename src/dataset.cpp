#include "hgg/dataset.h"

#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "enum_names.h"

namespace hgg {

namespace {
constexpr detail::NamedValue<DropRecord::Kind> kDropKinds[] = {
    {DropRecord::Kind::frames_dropped, "frames dropped"},
    {DropRecord::Kind::sequence_skipped, "sequence skipped"},
    {DropRecord::Kind::note, "note"}};
}  // namespace

const char* drop_kind_name(DropRecord::Kind kind) { return detail::name_of(kDropKinds, kind); }

bool clean_sequence(Sequence& s, const CleanParams& params, std::vector<DropRecord>& drops) {
  const Eigen::Index rows = s.frames.rows();
  std::vector<Eigen::Index> keep;
  keep.reserve(rows);
  // Count each reason once per frame, in priority order: a NaN frame is "non-finite" even if it
  // also holds zeros.
  int zero = 0, non_finite = 0, sentinel = 0;
  std::vector<int> zero_rows, non_finite_rows, sentinel_rows;
  for (Eigen::Index r = 0; r < rows; ++r) {
    auto row = s.frames.row(r);
    bool finite = row.allFinite();
    if (!finite && params.drop_non_finite) {
      ++non_finite;
      non_finite_rows.push_back(static_cast<int>(r));
      continue;
    }
    const bool has_sentinel =
        params.sentinel_abs > 0 && std::any_of(row.data(), row.data() + row.size(), [&](double v) {
          return std::abs(v) >= params.sentinel_abs;
        });
    if (finite && has_sentinel) {
      ++sentinel;
      sentinel_rows.push_back(static_cast<int>(r));
      continue;
    }
    if (params.drop_all_zero && (row.array() == 0.0).all()) {
      ++zero;
      zero_rows.push_back(static_cast<int>(r));
      continue;
    }
    keep.push_back(r);
  }
  auto frame_list = [&](const std::vector<int>& rs) {
    // Compact "3-7, 9" style list of source frames.
    std::string out;
    for (std::size_t i = 0; i < rs.size();) {
      std::size_t j = i;
      while (j + 1 < rs.size() && rs[j + 1] == rs[j] + 1) ++j;
      int a = s.source_frames.empty() ? rs[i] : s.source_frames[rs[i]];
      int b = s.source_frames.empty() ? rs[j] : s.source_frames[rs[j]];
      if (!out.empty()) out += ", ";
      out += (i == j) ? fmt::format("{}", a) : fmt::format("{}-{}", a, b);
      i = j + 1;
    }
    return out;
  };
  auto record = [&](int count, const char* reason, const std::vector<int>& rs) {
    if (count == 0) return;
    drops.push_back({DropRecord::Kind::frames_dropped, s.id, s.source, reason, count,
                     fmt::format("frames {} of {}", frame_list(rs), rows), s.label});
  };
  record(zero, "all-zero frame", zero_rows);
  record(non_finite, "non-finite value", non_finite_rows);
  record(sentinel, "sentinel value", sentinel_rows);

  if (static_cast<Eigen::Index>(keep.size()) != rows) {
    Frames kept(static_cast<Eigen::Index>(keep.size()), s.frames.cols());
    std::vector<int> kept_source;
    for (std::size_t i = 0; i < keep.size(); ++i) {
      kept.row(static_cast<Eigen::Index>(i)) = s.frames.row(keep[i]);
      if (!s.source_frames.empty()) kept_source.push_back(s.source_frames[keep[i]]);
    }
    s.frames = std::move(kept);
    s.source_frames = std::move(kept_source);
  }
  if (s.frames.rows() < params.min_frames) {
    drops.push_back({DropRecord::Kind::sequence_skipped, s.id, s.source, "too few frames",
                     static_cast<int>(s.frames.rows()),
                     fmt::format("{} usable frame(s) of {}; at least {} needed", s.frames.rows(),
                                 rows, params.min_frames),
                     s.label});
    return false;
  }
  return true;
}

void mark_converted_to_metres(Dataset& d) {
  d.file_units = d.topology.units;
  const std::string& u = d.topology.units;
  if (u == "m" || u == "cm" || u == "mm" || d.topology.metres_per_unit != 1.0) {
    d.topology.units.assign(1, 'm');  // (assigning "m" trips a false GCC 12 -Wrestrict)
    d.topology.metres_per_unit = 1.0;
  }
}

namespace {

std::vector<int> parse_id_list(const std::string& spec, int class_count) {
  std::vector<int> ids;
  std::size_t pos = 0;
  auto bad = [&](const std::string& why) {
    throw std::invalid_argument(fmt::format("subset '{}': {}", spec, why));
  };
  auto number = [&](std::string_view t) {
    while (!t.empty() && (t.front() == 'a' || t.front() == 'A')) t.remove_prefix(1);
    int v = 0;
    auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
    if (ec != std::errc() || p != t.data() + t.size() || t.empty())
      bad(fmt::format("'{}' is not an action id", t));
    if (v < 1 || v > class_count) bad(fmt::format("action id {} is outside 1..{}", v, class_count));
    return v;
  };
  while (pos <= spec.size()) {
    std::size_t comma = spec.find(',', pos);
    if (comma == std::string::npos) comma = spec.size();
    std::string_view item(spec.data() + pos, comma - pos);
    if (item.empty()) bad("empty item in the list");
    std::size_t dash = item.find('-');
    if (dash == std::string_view::npos) {
      ids.push_back(number(item));
    } else {
      int a = number(item.substr(0, dash)), b = number(item.substr(dash + 1));
      if (a > b) bad(fmt::format("range {}-{} is empty", a, b));
      for (int v = a; v <= b; ++v) ids.push_back(v);
    }
    pos = comma + 1;
  }
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  return ids;
}

const std::map<std::string, std::vector<int>>& msr_named_subsets() {
  static const std::map<std::string, std::vector<int>> subsets{
      {"P1", {10, 11, 12, 13, 14, 15, 16, 18, 19, 20}},
      {"AS1", {2, 3, 5, 6, 10, 13, 18, 20}},
      {"AS2", {1, 4, 7, 8, 9, 11, 12, 14}},
      {"AS3", {6, 14, 15, 16, 17, 18, 19, 20}},
  };
  return subsets;
}

bool is_msr(const std::string& name) { return name == "msr" || name == "msr-screen"; }

}  // namespace

std::vector<std::string> subset_names(const std::string& dataset_name) {
  std::vector<std::string> names{"all"};
  if (is_msr(dataset_name)) names = {"all", "P1", "P2", "AS1", "AS2", "AS3", "cvpr12"};
  return names;
}

std::vector<int> subset_action_ids(const std::string& dataset_name, const std::string& spec,
                                   int class_count) {
  std::vector<int> all(class_count);
  for (int i = 0; i < class_count; ++i) all[i] = i + 1;
  if (spec.empty() || spec == "all") return all;
  if (is_msr(dataset_name)) {
    if (spec == "P2" || spec == "cvpr12") return all;
    auto it = msr_named_subsets().find(spec);
    if (it != msr_named_subsets().end()) return it->second;
  }
  if (spec.find_first_not_of("0123456789,-aA ") != std::string::npos) {
    std::string known;
    for (const auto& n : subset_names(dataset_name)) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument(fmt::format(
        "unknown subset '{}' for dataset '{}'; known: {}, or a list of action ids like 1,3,5-7",
        spec, dataset_name, known));
  }
  return parse_id_list(spec, class_count);
}

Dataset select_subset(Dataset dataset, const std::string& spec,
                      const std::vector<std::string>& cvpr12_names) {
  const std::vector<int> ids =
      subset_action_ids(dataset.name, spec, static_cast<int>(dataset.class_names.size()));
  std::set<int> labels;
  for (int id : ids) labels.insert(id - 1);
  std::set<std::string> listed;
  const bool by_list = is_msr(dataset.name) && spec == "cvpr12";
  if (by_list) {
    if (cvpr12_names.empty())
      throw std::invalid_argument("subset 'cvpr12' needs the list of sequence names");
    listed.insert(cvpr12_names.begin(), cvpr12_names.end());
  }
  Dataset out;
  out.name = dataset.name;
  out.topology = dataset.topology;
  out.class_names = dataset.class_names;
  std::set<std::string> kept_ids;
  for (auto& s : dataset.sequences) {
    if (!labels.count(s.label)) continue;
    if (by_list && !listed.count(s.id)) continue;
    kept_ids.insert(s.id);
    out.sequences.push_back(std::move(s));
  }
  for (const auto& d : dataset.drops) {
    bool keep = kept_ids.count(d.sequence_id) > 0 ||
                (d.kind != DropRecord::Kind::frames_dropped && labels.count(d.label) &&
                 (!by_list || listed.count(d.sequence_id)));
    if (keep) out.drops.push_back(d);
  }
  out.files_read = static_cast<int>(out.sequences.size());
  for (const auto& d : out.drops)
    if (d.kind == DropRecord::Kind::sequence_skipped) ++out.files_read;
  return out;
}

}  // namespace hgg
