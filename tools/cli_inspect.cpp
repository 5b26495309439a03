// hgg inspect: what a dataset holds and what loading dropped.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/preprocess.h"

namespace hgg::cli {
namespace {

struct InspectOptions {
  DatasetOptions data;
  bool json = false;
  bool details = false;
  bool ego = false;
  std::string ego_up;
};

struct Summary {
  std::size_t min = 0, median = 0, max = 0, total = 0;
};
Summary frame_summary(const Dataset& d) {
  std::vector<std::size_t> n;
  for (const auto& s : d.sequences) n.push_back(static_cast<std::size_t>(s.frames.rows()));
  Summary out;
  if (n.empty()) return out;
  std::sort(n.begin(), n.end());
  out.min = n.front();
  out.max = n.back();
  out.median = n.size() % 2 ? n[n.size() / 2] : (n[n.size() / 2 - 1] + n[n.size() / 2]) / 2;
  for (auto v : n) out.total += v;
  return out;
}

// Drops grouped by (kind, reason), in first-seen order.
struct DropGroup {
  DropRecord::Kind kind;
  std::string reason;
  std::vector<const DropRecord*> records;
  long frames = 0;
};
std::vector<DropGroup> group_drops(const Dataset& d) {
  std::vector<DropGroup> groups;
  for (const auto& r : d.drops) {
    auto it = std::find_if(groups.begin(), groups.end(), [&](const DropGroup& g) {
      return g.kind == r.kind && g.reason == r.reason;
    });
    if (it == groups.end()) it = groups.insert(groups.end(), DropGroup{r.kind, r.reason, {}, 0});
    it->records.push_back(&r);
    it->frames += r.frames;
  }
  return groups;
}

HeadingDiagnostics heading(const Dataset& d) {
  std::vector<const Frames*> frames;
  for (const auto& s : d.sequences) frames.push_back(&s.frames);
  return heading_diagnostics(frames, d.topology);
}

EgoDiagnostics diagnostics(const Dataset& d, const std::string& up) {
  Topology t = d.topology;
  if (!up.empty()) {
    auto it = std::find(t.joint_names.begin(), t.joint_names.end(), up);
    if (it == t.joint_names.end())
      throw UsageError(fmt::format("--ego-up: no joint named '{}' in {}", up, t.name));
    t.ego_up = static_cast<int>(it - t.joint_names.begin());
  }
  std::vector<const Frames*> frames;
  for (const auto& s : d.sequences) frames.push_back(&s.frames);
  return ego_diagnostics(frames, t);
}

void print_text(const InspectOptions& o, const Dataset& d, std::ostream& out) {
  const Summary fs = frame_summary(d);
  std::map<int, int> per_class, per_subject;
  for (const auto& s : d.sequences) {
    ++per_class[s.label];
    ++per_subject[s.subject];
  }
  fmt::print(out, "dataset    {} ({})\n", d.name, o.data.directory().string());
  if (o.data.subset != "all") fmt::print(out, "subset     {}\n", o.data.subset);
  fmt::print(out, "topology   {}: {} joints, {} bones; files in {}{}\n", d.topology.name,
             d.topology.joint_count(), d.topology.bones.size(), d.file_units,
             d.file_units != d.topology.units ? " (converted to m on load)" : "");
  fmt::print(out, "sequences  {} usable of {} read\n", d.sequences.size(), d.files_read);
  fmt::print(out, "frames     per sequence min {}, median {}, max {}; total {}\n", fs.min,
             fs.median, fs.max, fs.total);
  fmt::print(out, "classes    {}\n", per_class.size());
  for (auto [label, count] : per_class)
    fmt::print(out, "  {:>3}  {:<22} {:>4}\n", label + 1, d.class_names[label], count);
  fmt::print(out, "subjects   {}:", per_subject.size());
  for (auto [subject, count] : per_subject) fmt::print(out, " s{:02} {}", subject, count);
  fmt::print(out, "\n");
  const auto groups = group_drops(d);
  if (groups.empty()) {
    fmt::print(out, "dropped    nothing\n");
  } else {
    fmt::print(out, "dropped and noted\n");
    for (const auto& g : groups) {
      std::string what = g.kind == DropRecord::Kind::frames_dropped
                             ? fmt::format("{} frames in {} sequences", g.frames, g.records.size())
                             : fmt::format("{} sequences", g.records.size());
      fmt::print(out, "  {:<16} {:<32} {}\n", drop_kind_name(g.kind), g.reason, what);
      if (o.details) {
        for (const auto* r : g.records)
          fmt::print(out, "      {:<22} {}\n", r->sequence_id, r->detail);
      } else {
        std::string ids;
        std::size_t shown = 0;
        for (const auto* r : g.records) {
          if (shown == 8) {
            ids += fmt::format(" ... (+{})", g.records.size() - shown);
            break;
          }
          ids += " " + r->sequence_id;
          ++shown;
        }
        fmt::print(out, "      {}\n", ids);
      }
    }
    if (!o.details) fmt::print(out, "  (--details lists every record with its frames)\n");
  }
  if (o.ego) {
    const auto e = diagnostics(d, o.ego_up);
    const Topology& t = d.topology;
    const std::string up = !o.ego_up.empty()                         ? o.ego_up
                           : (t.ego_up < 0 || t.ego_up == t.stomach) ? std::string("stomach")
                                                                     : t.joint_names[t.ego_up];
    fmt::print(out, "ego frame  over {} frames (up reference: {}{})\n", e.frames, up,
               up == "stomach" || up == t.joint_names[t.stomach] ? ", as in the paper" : "");
    fmt::print(out, "  up offset from hip line  median {:.4f} m, 5th pct {:.4f} m, min {:.4f} m\n",
               e.median_up_offset, e.p5_up_offset, e.min_up_offset);
    fmt::print(out, "  hip width                median {:.4f} m\n", e.median_hip_width);
    fmt::print(out, "  z_E change per frame     median {:.2f} deg, 95th pct {:.2f} deg\n",
               e.median_axis_jitter_deg, e.p95_axis_jitter_deg);
    fmt::print(out, "  z_E angle from vertical  median {:.2f} deg, 95th pct {:.2f} deg\n",
               e.median_tilt_deg, e.p95_tilt_deg);
    fmt::print(out, "  degenerate frames        {}\n", e.degenerate);
    const auto h = heading(d);
    const int top = upper_reference(t);
    fmt::print(out, "heading frame  over {} frames (upper reference: {})\n", h.frames,
               t.joint_names[top]);
    if (h.estimated)
      fmt::print(out,
                 "  vertical estimate        ({:.4f}, {:.4f}, {:.4f}), {:.2f} deg from +y (mean "
                 "hips -> {} over all sequences, no labels)\n",
                 h.estimate.x(), h.estimate.y(), h.estimate.z(), h.vertical_tilt_deg,
                 t.joint_names[top]);
    fmt::print(out, "  vertical used            ({:.4f}, {:.4f}, {:.4f}) {}\n", h.vertical.x(),
               h.vertical.y(), h.vertical.z(),
               !h.estimated ? "given by the topology"
               : h.snapped  ? fmt::format("the sensor axis nearest the estimate (within {} deg)",
                                          PreprocessParams{}.vertical_snap_deg)
                            : fmt::format("the estimate (no sensor axis within {} deg)",
                                          PreprocessParams{}.vertical_snap_deg));
    fmt::print(out, "  trunk angle from it      median {:.2f} deg, 95th pct {:.2f} deg\n",
               h.median_trunk_tilt_deg, h.p95_trunk_tilt_deg);
    fmt::print(out, "  hip vector, horizontal   median {:.4f} m\n", h.median_hip_horizontal);
    fmt::print(out, "  body size (hips-neck)    median {:.4f} m over sequences\n",
               h.median_body_size);
    fmt::print(out, "  degenerate frames        {} (hip vector on the vertical)\n", h.degenerate);
  }
}

void print_json(const InspectOptions& o, const Dataset& d, std::ostream& out) {
  using nlohmann::json;
  const Summary fs = frame_summary(d);
  json j;
  j["dataset"] = d.name;
  j["directory"] = o.data.directory().string();
  j["subset"] = o.data.subset;
  j["topology"] = {{"name", d.topology.name},
                   {"joints", d.topology.joint_names},
                   {"bones", d.topology.bones.size()},
                   {"file_units", d.file_units},
                   {"units", d.topology.units}};
  j["read"] = d.files_read;
  j["sequences"] = d.sequences.size();
  j["frames"] = {{"min", fs.min}, {"median", fs.median}, {"max", fs.max}, {"total", fs.total}};
  std::map<int, int> per_class, per_subject;
  for (const auto& s : d.sequences) {
    ++per_class[s.label];
    ++per_subject[s.subject];
  }
  json classes = json::array();
  for (auto [label, count] : per_class)
    classes.push_back({{"id", label + 1}, {"name", d.class_names[label]}, {"sequences", count}});
  j["classes"] = classes;
  json subjects = json::array();
  for (auto [subject, count] : per_subject)
    subjects.push_back({{"subject", subject}, {"sequences", count}});
  j["subjects"] = subjects;
  json drops = json::array();
  for (const auto& r : d.drops)
    drops.push_back({{"kind", drop_kind_name(r.kind)},
                     {"reason", r.reason},
                     {"sequence", r.sequence_id},
                     {"file", r.file},
                     {"frames", r.frames},
                     {"detail", r.detail}});
  j["dropped"] = drops;
  if (o.ego) {
    const auto e = diagnostics(d, o.ego_up);
    const Topology& t = d.topology;
    j["ego"] = {
        {"up_reference", !o.ego_up.empty()                         ? o.ego_up
                         : (t.ego_up < 0 || t.ego_up == t.stomach) ? std::string("stomach")
                                                                   : t.joint_names[t.ego_up]},
        {"frames", e.frames},
        {"median_up_offset_m", e.median_up_offset},
        {"p5_up_offset_m", e.p5_up_offset},
        {"min_up_offset_m", e.min_up_offset},
        {"median_hip_width_m", e.median_hip_width},
        {"median_axis_jitter_deg", e.median_axis_jitter_deg},
        {"p95_axis_jitter_deg", e.p95_axis_jitter_deg},
        {"median_tilt_deg", e.median_tilt_deg},
        {"p95_tilt_deg", e.p95_tilt_deg},
        {"degenerate_frames", e.degenerate}};
    const auto h = heading(d);
    j["heading"] = {{"upper_reference", t.joint_names[upper_reference(t)]},
                    {"frames", h.frames},
                    {"vertical", {h.vertical.x(), h.vertical.y(), h.vertical.z()}},
                    {"vertical_estimated", h.estimated},
                    {"vertical_estimate", {h.estimate.x(), h.estimate.y(), h.estimate.z()}},
                    {"vertical_snapped", h.snapped},
                    {"vertical_tilt_deg", h.vertical_tilt_deg},
                    {"median_trunk_tilt_deg", h.median_trunk_tilt_deg},
                    {"p95_trunk_tilt_deg", h.p95_trunk_tilt_deg},
                    {"median_hip_horizontal_m", h.median_hip_horizontal},
                    {"median_body_size_m", h.median_body_size},
                    {"degenerate_frames", h.degenerate}};
  }
  out << j.dump(2) << "\n";
}

}  // namespace

void add_inspect(CLI::App& app, std::ostream& out, std::ostream&) {
  auto o = std::make_shared<InspectOptions>();
  auto* sub = app.add_subcommand(
      "inspect",
      "Show a dataset's sequences, classes, subjects, frame counts and what was dropped");
  o->data.add_to(*sub);
  sub->add_flag("--json", o->json, "Machine-readable output");
  sub->add_flag("--details", o->details, "List every dropped or noted record with its frames");
  sub->add_flag("--ego", o->ego,
                "Measure how well-defined the ego-centred frame is on this data, and the heading "
                "frame's vertical (estimated from every sequence, as training would)");
  sub->add_option("--ego-up", o->ego_up,
                  "With --ego: measure with this ego up reference joint instead of the topology's "
                  "(name the stomach joint for the paper's construction)");
  sub->callback([o, &out] {
    const Dataset d = o->data.load();
    if (o->json)
      print_json(*o, d, out);
    else
      print_text(*o, d, out);
  });
}

}  // namespace hgg::cli
