// UTKinect-Action3D: joints/joints_sXX_eYY.txt (frame number + 20 x 3 per line), segmented into
// actions by a label file (blocks of "sXX_eYY" and ten "action: start end" lines).
#include <fmt/format.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <limits>
#include <map>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;

namespace {

const std::vector<std::string>& utkinect_class_names() {
  static const std::vector<std::string> names{"walk",      "sitDown",  "standUp", "pickUp",
                                              "carry",     "throw",    "push",    "pull",
                                              "waveHands", "clapHands"};
  return names;
}

struct Segment {
  int label;
  bool labelled;
  long start, end;
  int line;
};
struct LabelRecording {
  int subject, repetition;
  int line;
  std::vector<Segment> segments;
};

// A recording's header "s<digits>_e<digits>": its two numbers' digits. Not std::regex, whose
// matcher recurses once per character and overflowed the stack on a header line of 200,000
// digits.
bool recording_header(std::string_view t, std::string_view& subject, std::string_view& repetition) {
  const auto digits = [](std::string_view d) {
    return !d.empty() &&
           std::all_of(d.begin(), d.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (t.size() < 5 || t[0] != 's') return false;
  const std::size_t sep = t.find("_e");
  if (sep == std::string_view::npos) return false;
  subject = t.substr(1, sep - 1);
  repetition = t.substr(sep + 2);
  return digits(subject) && digits(repetition);
}

std::vector<LabelRecording> parse_labels(const fs::path& file) {
  const std::string name = file.string();
  const std::string text = detail::read_text_file(file);
  std::vector<LabelRecording> recordings;
  detail::LineCursor cursor(text);
  std::string_view line;
  std::vector<std::string_view> fields;
  const auto& classes = utkinect_class_names();
  while (cursor.next(line)) {
    auto t = detail::trim(line);
    if (t.empty()) continue;
    std::string_view subject, repetition;
    if (recording_header(t, subject, repetition)) {
      const int at = cursor.line_number();
      // Not std::stoi: s99999999999 once ended in "hgg: error: stoi".
      recordings.push_back(
          {detail::parse_int_in(subject, 0, std::numeric_limits<int>::max(), name, at, "subject"),
           detail::parse_int_in(repetition, 0, std::numeric_limits<int>::max(), name, at,
                                "repetition"),
           at,
           {}});
      // A recording listed twice would give its actions twice, under the same ids, and a
      // random split could then put one copy on each side.
      for (std::size_t r = 0; r + 1 < recordings.size(); ++r)
        if (recordings[r].subject == recordings.back().subject &&
            recordings[r].repetition == recordings.back().repetition)
          throw DataError(
              name, at,
              fmt::format("recording {} appears again (first at line {})", t, recordings[r].line));
      continue;
    }
    std::size_t colon = t.find(':');
    if (colon == std::string_view::npos)
      throw DataError(name, cursor.line_number(),
                      fmt::format("'{}' is neither a recording name like s01_e01 nor a line "
                                  "'action: start end'",
                                  t));
    if (recordings.empty())
      throw DataError(name, cursor.line_number(), "action line before any recording name");
    std::string action(detail::trim(t.substr(0, colon)));
    auto it = std::find(classes.begin(), classes.end(), action);
    if (it == classes.end())
      throw DataError(name, cursor.line_number(), fmt::format("unknown action '{}'", action));
    detail::split_fields(t.substr(colon + 1), fields);
    if (fields.size() != 2)
      throw DataError(name, cursor.line_number(),
                      fmt::format("{} values after '{}:', expected start and end frame numbers",
                                  fields.size(), action));
    Segment seg{static_cast<int>(it - classes.begin()), true, 0, 0, cursor.line_number()};
    if (fields[0] == "NaN" || fields[1] == "NaN") {
      seg.labelled = false;
    } else {
      seg.start = detail::parse_integer(fields[0], name, cursor.line_number());
      seg.end = detail::parse_integer(fields[1], name, cursor.line_number());
      if (seg.end < seg.start)
        throw DataError(name, cursor.line_number(),
                        fmt::format("segment ends ({}) before it starts ({})", seg.end, seg.start));
    }
    recordings.back().segments.push_back(seg);
  }
  if (recordings.empty()) throw DataError(name, 0, "no recordings in the label file");
  return recordings;
}

// Where the label file and the joint files are: `label_file` as given, else inside `dir`, else
// inside dir/joints; the joint files in dir/joints when it exists, else in dir.
std::pair<fs::path, fs::path> locate(const fs::path& dir, const std::string& label_file) {
  if (!fs::is_directory(dir)) throw DataError(dir.string(), 0, "UTKinect directory does not exist");
  fs::path labels = label_file.empty() ? fs::path("actionLabel.txt") : fs::path(label_file);
  if (labels.is_relative() && !fs::exists(labels)) labels = dir / labels;
  if (!fs::exists(labels) && fs::exists(dir / "joints" / labels.filename()))
    labels = dir / "joints" / labels.filename();
  return {labels, fs::is_directory(dir / "joints") ? dir / "joints" : dir};
}

// Row r's frame number (its first column). Checked before any cast: 1e309 (inf) once went
// straight into a long (undefined behaviour, found by fuzz_utkinect_joints), and a number past
// int's range would wrap in a sequence's source_frames.
int frame_number(const detail::NumericTable& table, std::size_t r, int cols, const fs::path& file) {
  const double v = table.values[r * static_cast<std::size_t>(cols)];
  constexpr double lo = std::numeric_limits<int>::min(), hi = std::numeric_limits<int>::max();
  if (!(v >= lo && v <= hi) || v != std::floor(v))
    throw DataError(file.string(), table.line_of_row[r],
                    fmt::format("frame number {} is not an integer in {}..{}", v, lo, hi));
  return static_cast<int>(v);
}

}  // namespace

Dataset read_utkinect(const fs::path& dir, const std::string& label_file,
                      const CleanParams& clean) {
  const auto located = locate(dir, label_file);  // not a structured binding: clang 14's lambdas
  const fs::path& labels = located.first;
  const fs::path& joints_dir = located.second;
  const auto recordings = parse_labels(labels);

  Dataset d;
  d.name = "utkinect";
  d.topology = utkinect_topology();
  d.class_names = utkinect_class_names();
  const int joints = d.topology.joint_count();
  const int cols = 1 + 3 * joints;
  for (const auto& rec : recordings) {
    const fs::path file =
        joints_dir / fmt::format("joints_s{:02}_e{:02}.txt", rec.subject, rec.repetition);
    if (!fs::exists(file))
      throw DataError(labels.string(), rec.line,
                      fmt::format("recording s{:02}_e{:02} has no joints file {}", rec.subject,
                                  rec.repetition, file.string()));
    const std::string text = detail::read_text_file(file);
    auto table = detail::parse_numeric_table(text, file.string(), cols,
                                             "frame number, then x y z of 20 joints");
    std::vector<long> frame_numbers(table.rows());
    for (std::size_t r = 0; r < table.rows(); ++r) {
      frame_numbers[r] = frame_number(table, r, cols, file);
    }
    auto present = [&](long fn) {
      return std::find(frame_numbers.begin(), frame_numbers.end(), fn) != frame_numbers.end();
    };
    const std::string rec_name = fmt::format("s{:02}_e{:02}", rec.subject, rec.repetition);
    for (std::size_t i = 0; i < rec.segments.size(); ++i) {
      const Segment& seg = rec.segments[i];
      const std::string id = fmt::format("{}_{}", rec_name, d.class_names[seg.label]);
      ++d.files_read;
      if (!seg.labelled) {
        d.drops.push_back({DropRecord::Kind::sequence_skipped, id, labels.string(),
                           "unlabelled segment", 0,
                           fmt::format("line {}: start and end are NaN", seg.line), seg.label});
        continue;
      }
      for (long boundary : {seg.start, seg.end})
        if (!present(boundary))
          d.drops.push_back({DropRecord::Kind::note, id, labels.string(),
                             "label boundary absent from file", 0,
                             fmt::format("line {}: frame {} is not in {}; range semantics used",
                                         seg.line, boundary, file.filename().string()),
                             seg.label});
      for (std::size_t k = i + 1; k < rec.segments.size(); ++k) {
        const Segment& other = rec.segments[k];
        if (!other.labelled) continue;
        long lo = std::max(seg.start, other.start), hi = std::min(seg.end, other.end);
        if (lo > hi) continue;
        long shared_rows = std::count_if(frame_numbers.begin(), frame_numbers.end(),
                                         [&](long fn) { return fn >= lo && fn <= hi; });
        const bool boundary_only = (lo == hi);
        d.drops.push_back(
            {DropRecord::Kind::note, id, labels.string(),
             boundary_only ? "segments share a boundary frame" : "overlapping segments", 0,
             fmt::format("frames {}-{} ({} rows) are also in {}_{}; both keep them", lo, hi,
                         shared_rows, rec_name, d.class_names[other.label]),
             seg.label});
      }
      Sequence s;
      s.id = id;
      s.label = seg.label;
      s.subject = rec.subject;
      s.repetition = rec.repetition;
      s.source = file.string();
      std::vector<std::size_t> rows;
      int repeated = 0;
      std::vector<long> repeated_numbers;
      for (std::size_t r = 0; r < table.rows(); ++r) {
        long fn = frame_numbers[r];
        if (fn < seg.start || fn > seg.end) continue;
        if (!rows.empty() && std::any_of(rows.begin(), rows.end(),
                                         [&](std::size_t q) { return frame_numbers[q] == fn; })) {
          ++repeated;  // keep the first row of a repeated frame number (docs/ALGORITHM.md §2, step
                       // 1)
          repeated_numbers.push_back(fn);
          continue;
        }
        rows.push_back(r);
      }
      if (repeated > 0) {
        std::string list;
        for (long fn : repeated_numbers) list += (list.empty() ? "" : ", ") + std::to_string(fn);
        d.drops.push_back(
            {DropRecord::Kind::frames_dropped, id, file.string(), "repeated frame number", repeated,
             fmt::format("later rows of frame numbers {} (first row kept)", list), seg.label});
      }
      s.frames.resize(static_cast<Eigen::Index>(rows.size()), 3 * joints);
      for (std::size_t i2 = 0; i2 < rows.size(); ++i2) {
        const double* v = &table.values[rows[i2] * cols + 1];
        for (int c = 0; c < 3 * joints; ++c)
          s.frames(static_cast<Eigen::Index>(i2), c) = v[c] * d.topology.metres_per_unit;
        s.source_frames.push_back(static_cast<int>(frame_numbers[rows[i2]]));
      }
      if (clean_sequence(s, clean, d.drops)) d.sequences.push_back(std::move(s));
    }
  }
  mark_converted_to_metres(d);
  return d;
}

std::vector<Recording> read_utkinect_recordings(const fs::path& dir,
                                                const std::string& label_file) {
  const auto located = locate(dir, label_file);  // not a structured binding: clang 14's lambdas
  const fs::path& labels = located.first;
  const fs::path& joints_dir = located.second;
  const auto recordings = parse_labels(labels);
  std::vector<Recording> out;
  for (const auto& rec : recordings) {
    Recording r;
    r.id = fmt::format("s{:02}_e{:02}", rec.subject, rec.repetition);
    r.subject = rec.subject;
    r.repetition = rec.repetition;
    const fs::path file = joints_dir / fmt::format("joints_{}.txt", r.id);
    if (!fs::exists(file))
      throw DataError(labels.string(), rec.line,
                      fmt::format("recording {} has no joints file {}", r.id, file.string()));
    r.source = file.string();
    const auto frames = read_utkinect_recording(file);
    r.frames = frames.first;
    r.source_frames = frames.second;
    for (const Segment& seg : rec.segments) {
      if (!seg.labelled) continue;  // s10_e02 carry: where it is, nobody knows
      const auto first = std::lower_bound(r.source_frames.begin(), r.source_frames.end(),
                                          static_cast<int>(std::max<long>(seg.start, INT_MIN)));
      const auto last = std::upper_bound(r.source_frames.begin(), r.source_frames.end(),
                                         static_cast<int>(std::min<long>(seg.end, INT_MAX)));
      if (last - first < 1) continue;  // no row inside: nothing to find
      r.actions.push_back({static_cast<std::size_t>(first - r.source_frames.begin()),
                           static_cast<std::size_t>(last - r.source_frames.begin()) - 1,
                           seg.label});
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::pair<Frames, std::vector<int>> read_utkinect_recording(const fs::path& file) {
  const Topology topology = utkinect_topology();  // once: it is built afresh on every call
  const int joints = topology.joint_count();
  const int cols = 1 + 3 * joints;
  const std::string text = detail::read_text_file(file);
  auto table = detail::parse_numeric_table(text, file.string(), cols,
                                           "frame number, then x y z of 20 joints");
  std::vector<std::size_t> rows;
  std::vector<int> numbers;
  for (std::size_t r = 0; r < table.rows(); ++r) {
    const int fn = frame_number(table, r, cols, file);
    if (!numbers.empty() && fn < numbers.back())
      throw DataError(file.string(), table.line_of_row[r],
                      fmt::format("frame number {} after {}: a recording's frame numbers must not "
                                  "decrease",
                                  fn, numbers.back()));
    if (!numbers.empty() && fn == numbers.back()) continue;  // a repeated number: the first row
    rows.push_back(r);
    numbers.push_back(fn);
  }
  Frames f(static_cast<Eigen::Index>(rows.size()), 3 * joints);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const double* v = &table.values[rows[i] * cols + 1];
    for (int c = 0; c < 3 * joints; ++c)
      f(static_cast<Eigen::Index>(i), c) = v[c] * topology.metres_per_unit;
  }
  return {std::move(f), std::move(numbers)};
}

}  // namespace hgg
