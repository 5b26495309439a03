// hgg preprocess: the label-free preprocessing chain, written out for people to look at.
#include <fmt/format.h>
#include <fmt/ostream.h>

#include <CLI/CLI.hpp>
#include <memory>

#include "cli.h"
#include "hgg/io.h"
#include "hgg/preprocess.h"

namespace hgg::cli {
namespace fs = std::filesystem;

namespace {

std::vector<std::string> feature_names(const Preprocessor& p) {
  const Topology& t = p.topology();
  std::vector<std::string> base;
  if (p.params().attention == AttentionMode::part) {
    for (std::size_t k = 0; k < t.parts[0].size(); ++k)
      for (const char* axis : {"x", "y", "z"}) base.push_back(fmt::format("part{}_{}", k, axis));
  } else {
    for (const auto& j : t.joint_names)
      for (const char* axis : {"x", "y", "z"}) base.push_back(fmt::format("{}_{}", j, axis));
  }
  std::vector<std::string> names = base;
  for (int order = 1; order <= p.params().dynamics_order; ++order)
    for (const auto& b : base) names.push_back((order == 1 ? "v_" : "a_") + b);
  return names;
}

std::string csv_escape(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

}  // namespace

void add_preprocess(CLI::App& app, std::ostream& out, std::ostream& err) {
  struct Options {
    DatasetOptions data;
    std::string output;
    bool force = false;
    bool no_ego = false, no_scale = false;
    std::string frame = "ego", scale = "links";
    std::string attention = "none";
    std::string ego_up;
    PreprocessParams params;
  };
  auto o = std::make_shared<Options>();
  auto* sub = app.add_subcommand(
      "preprocess",
      "Run the label-free preprocessing (clean, body frame, scaling, attention, dynamics, "
      "standardisation) and write the feature frames as CSV or .npy. Statistics (bone lengths, "
      "standardisation) are learned from the sequences selected here.");
  o->data.add_to(*sub);
  sub->add_option("-o,--output", o->output,
                  "Output file: .csv (one row per frame, with sequence id, label and frame) or "
                  ".npy (float64 frames x features, plus FILE.index.csv locating each sequence)")
      ->required();
  sub->add_flag("--force", o->force, "Replace an existing output file");
  sub->add_option("--frame", o->frame,
                  "ego: the paper's torso-fixed frame (eqs 1-5); heading: origin at the hips, "
                  "turned about the vertical so the hips lie along +x (leaning and bending "
                  "stay); camera: the sensor's coordinates")
      ->check(CLI::IsMember({"ego", "heading", "camera"}))
      ->capture_default_str();
  sub->add_flag("--no-ego", o->no_ego, "The same as --frame camera");
  sub->add_option(
      "--ego-up", o->ego_up,
      "Ego up reference joint: z_E follows stomach -> this joint, orthogonal to the hip "
      "line (default: the topology's: spine for MSR, else the paper's hip line -> "
      "stomach; name the stomach joint to force the paper's construction)");
  sub->add_option("--ego-epsilon", o->params.ego_params.epsilon,
                  "Frames with hip width or up offset (ego), or a hip vector this near the "
                  "vertical (heading), below this (m) are dropped")
      ->capture_default_str();
  sub->add_option("--scale", o->scale,
                  "links: every bone to its mean training length (eq 6); body: each sequence "
                  "divided by its mean hips-to-neck distance; none")
      ->check(CLI::IsMember({"links", "body", "none"}))
      ->capture_default_str();
  sub->add_flag("--no-scale", o->no_scale, "The same as --scale none");
  sub->add_option("--attention", o->attention, "none | part | mask")
      ->check(CLI::IsMember({"none", "part", "mask"}))
      ->capture_default_str();
  sub->add_option("--dynamics", o->params.dynamics_order,
                  "0: positions; 1: + velocity; 2: + velocity and acceleration")
      ->check(CLI::Range(0, 2))
      ->capture_default_str();
  sub->add_option("--velocity-gain", o->params.velocity_gain, "Factor applied to velocities")
      ->capture_default_str();
  sub->add_option("--acceleration-gain", o->params.acceleration_gain,
                  "Factor applied to accelerations")
      ->capture_default_str();
  sub->add_flag("--standardise", o->params.standardise,
                "Per-feature z-score with statistics of the selected sequences");
  sub->add_flag("--canonical-side", o->params.canonical_side,
                "Mirror each sequence whose left side moves more than its right, so that every "
                "sequence's more-moving side is its right (column 'mirrored' of the index)");
  sub->add_option("--joint-weights", o->params.joint_weight_power,
                  "Multiply each joint by its positional spread over the selected sequences to "
                  "this power (mirror partners alike, the total variance kept); 0: off")
      ->check(CLI::Range(0.0, 4.0))
      ->capture_default_str();
  sub->callback([o, &out, &err] {
    const fs::path output = o->output;
    const std::string ext = output.extension().string();
    if (ext != ".csv" && ext != ".npy")
      throw UsageError(fmt::format("-o {}: the output must end in .csv or .npy", o->output));
    check_output_free(output, o->force);
    const fs::path index = output.string() + ".index.csv";
    if (ext == ".npy") check_output_free(index, o->force);

    const Dataset d = o->data.load();
    if (d.sequences.empty()) throw UsageError("no sequences to preprocess");
    PreprocessParams params = o->params;
    if (o->no_ego && o->frame != "ego" && o->frame != "camera")
      throw UsageError("--no-ego contradicts --frame " + o->frame);
    if (o->no_scale && o->scale != "links" && o->scale != "none")
      throw UsageError("--no-scale contradicts --scale " + o->scale);
    params.frame = o->no_ego ? BodyFrame::camera : parse_body_frame(o->frame);
    params.scale = o->no_scale ? ScaleMode::none : parse_scale_mode(o->scale);
    params.attention = parse_attention_mode(o->attention);
    Topology topology = d.topology;
    if (!o->ego_up.empty()) {
      auto it = std::find(topology.joint_names.begin(), topology.joint_names.end(), o->ego_up);
      if (it == topology.joint_names.end())
        throw UsageError(
            fmt::format("--ego-up: no joint named '{}' in {}", o->ego_up, topology.name));
      topology.ego_up = static_cast<int>(it - topology.joint_names.begin());
    }
    Preprocessor pre(topology, params);
    std::vector<const Frames*> frames;
    for (const auto& s : d.sequences) frames.push_back(&s.frames);
    pre.fit(frames);

    const auto names = feature_names(pre);
    fmt::memory_buffer csv, index_csv;
    std::vector<double> matrix;
    std::size_t rows = 0, dropped = 0, empty = 0;
    // The column 'mirrored' (1: canonical_side mirrored the sequence) only when it is on.
    const std::string side_column = params.canonical_side ? ",mirrored" : "";
    if (ext == ".csv") {
      fmt::format_to(std::back_inserter(csv), "sequence,label,subject,attended{},frame",
                     side_column);
      for (const auto& n : names) fmt::format_to(std::back_inserter(csv), ",{}", n);
      csv.push_back('\n');
    } else {
      fmt::format_to(std::back_inserter(index_csv),
                     "sequence,label,subject,attended{},first_row,rows\n", side_column);
    }
    for (const auto& s : d.sequences) {
      const Preprocessed p = pre.transform(s.frames);
      dropped += static_cast<std::size_t>(s.frames.rows() - p.features.rows());
      if (p.features.rows() == 0) ++empty;
      const std::string label = csv_escape(d.class_names[s.label]);
      std::string attended =
          params.attention == AttentionMode::none ? "" : body_part_name(p.attended);
      if (params.canonical_side) attended += p.mirrored ? ",1" : ",0";
      if (ext == ".csv") {
        for (Eigen::Index r = 0; r < p.features.rows(); ++r) {
          const int frame =
              s.source_frames.empty() ? p.kept_rows[r] : s.source_frames[p.kept_rows[r]];
          fmt::format_to(std::back_inserter(csv), "{},{},{},{},{}", csv_escape(s.id), label,
                         s.subject, attended, frame);
          for (Eigen::Index c = 0; c < p.features.cols(); ++c)
            fmt::format_to(std::back_inserter(csv), ",{}", p.features(r, c));
          csv.push_back('\n');
        }
      } else {
        fmt::format_to(std::back_inserter(index_csv), "{},{},{},{},{},{}\n", csv_escape(s.id),
                       label, s.subject, attended, rows, p.features.rows());
        matrix.insert(matrix.end(), p.features.data(), p.features.data() + p.features.size());
      }
      rows += static_cast<std::size_t>(p.features.rows());
    }
    if (ext == ".csv") {
      write_file_atomically(output, fmt::to_string(csv));
    } else {
      write_npy(output, matrix.data(), rows, static_cast<std::size_t>(pre.feature_count()));
      write_file_atomically(index, fmt::to_string(index_csv));
    }
    fmt::print(out, "wrote {} frames x {} features of {} sequences to {}{}\n", rows,
               pre.feature_count(), d.sequences.size(), output.string(),
               ext == ".npy" ? fmt::format(" (index: {})", index.string()) : "");
    if (dropped)
      fmt::print(err, "note: the {} frame dropped {} degenerate frames ({} sequences left empty)\n",
                 body_frame_name(params.frame), dropped, empty);
    if (params.frame == BodyFrame::heading) {
      const auto& v = pre.stats().vertical;
      fmt::print(err, "note: vertical ({:.4f}, {:.4f}, {:.4f}), {}\n", v[0], v[1], v[2],
                 topology.has_vertical() ? "given by the topology"
                                         : "estimated from the selected sequences");
    }
  });
}

}  // namespace hgg::cli
