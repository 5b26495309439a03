// MSRAction3D: aXX_sYY_eZZ_skeleton3D.txt (real world, "x y z c" per joint row) and
// screen_coordinates/aXX_sYY_eZZ_skeleton.txt ("u v d c", CRLF, %e notation).
#include <fmt/format.h>

#include <algorithm>
#include <regex>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;

namespace {

const std::vector<std::string>& msr_class_names() {
  static const std::vector<std::string> names{
      "high arm wave", "horizontal arm wave", "hammer",        "hand catch",
      "forward punch", "high throw",          "draw x",        "draw tick",
      "draw circle",   "hand clap",           "two hand wave", "side boxing",
      "bend",          "forward kick",        "side kick",     "jogging",
      "tennis swing",  "tennis serve",        "golf swing",    "pick up & throw"};
  return names;
}

Sequence read_msr_file(const fs::path& file, const Topology& topology, int action, int subject,
                       int repetition) {
  const std::string name = file.string();
  const std::string text = detail::read_text_file(file);
  const int joints = topology.joint_count();
  auto table = detail::parse_numeric_table(text, name, 4, "x y z confidence per joint");
  if (table.rows() % joints != 0) {
    const std::size_t complete = table.rows() / joints;
    throw DataError(name, table.line_of_row[complete * joints],
                    fmt::format("truncated frame: {} joint rows is not a multiple of {} joints; "
                                "frame {} starts here and has only {} rows",
                                table.rows(), joints, complete, table.rows() % joints));
  }
  Sequence s;
  s.id = fmt::format("a{:02}_s{:02}_e{:02}", action, subject, repetition);
  s.label = action - 1;
  s.subject = subject;
  s.repetition = repetition;
  s.source = name;
  const auto frames = static_cast<Eigen::Index>(table.rows() / joints);
  s.frames.resize(frames, 3 * joints);
  for (Eigen::Index f = 0; f < frames; ++f) {
    for (int j = 0; j < joints; ++j) {
      const double* row = &table.values[4 * (f * joints + j)];
      for (int c = 0; c < 3; ++c) s.frames(f, 3 * j + c) = row[c] * topology.metres_per_unit;
    }
    s.source_frames.push_back(static_cast<int>(f));
  }
  return s;
}

}  // namespace

Dataset read_msr(const fs::path& dir_in, MsrVariant variant, const CleanParams& clean) {
  fs::path dir = dir_in;
  const bool screen = variant == MsrVariant::screen;
  if (screen && fs::is_directory(dir / "screen_coordinates")) dir /= "screen_coordinates";
  if (!fs::is_directory(dir))
    throw DataError(dir.string(), 0, "MSRAction3D directory does not exist");
  static const std::regex screen_pattern(R"(a(\d\d)_s(\d\d)_e(\d\d)_skeleton\.txt)");
  static const std::regex world_pattern(R"(a(\d\d)_s(\d\d)_e(\d\d)_skeleton3D\.txt)");
  const std::regex& pattern = screen ? screen_pattern : world_pattern;
  struct Entry {
    fs::path path;
    int action, subject, repetition;
  };
  std::vector<Entry> entries;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::smatch m;
    const std::string fname = e.path().filename().string();
    if (!std::regex_match(fname, m, pattern)) continue;
    entries.push_back({e.path(), std::stoi(m[1]), std::stoi(m[2]), std::stoi(m[3])});
  }
  if (entries.empty())
    throw DataError(
        dir.string(), 0,
        fmt::format("no MSRAction3D files named {} in this directory",
                    screen ? "aXX_sYY_eZZ_skeleton.txt" : "aXX_sYY_eZZ_skeleton3D.txt"));
  std::sort(entries.begin(), entries.end(),
            [](const Entry& a, const Entry& b) { return a.path.filename() < b.path.filename(); });

  Dataset d;
  d.name = screen ? "msr-screen" : "msr";
  d.topology = screen ? msr_screen_topology() : msr_topology();
  d.class_names = msr_class_names();
  for (const auto& e : entries) {
    if (e.action < 1 || e.action > 20)
      throw DataError(e.path.string(), 0, fmt::format("action {} is outside 1..20", e.action));
    Sequence s = read_msr_file(e.path, d.topology, e.action, e.subject, e.repetition);
    ++d.files_read;
    if (clean_sequence(s, clean, d.drops)) d.sequences.push_back(std::move(s));
  }
  mark_converted_to_metres(d);
  return d;
}

Sequence read_msr_sequence(const fs::path& file, std::vector<DropRecord>* drops) {
  static const std::regex pattern(R"(a(\d\d)_s(\d\d)_e(\d\d)_skeleton3D\.txt)");
  std::smatch m;
  const std::string fname = file.filename().string();
  int action = 1, subject = 0, repetition = 0;
  if (std::regex_match(fname, m, pattern)) {
    action = std::stoi(m[1]);
    subject = std::stoi(m[2]);
    repetition = std::stoi(m[3]);
  }
  Sequence s = read_msr_file(file, msr_topology(), action, subject, repetition);
  if (!std::regex_match(fname, m, pattern)) s.id = file.stem().string();
  std::vector<DropRecord> local;
  CleanParams clean;
  clean.min_frames = 1;
  clean_sequence(s, clean, drops ? *drops : local);
  return s;
}

std::vector<std::string> read_msr_cvpr12_list(const fs::path& dir) {
  fs::path file = dir / "meta" / "files_used_in_cvpr12_paper.txt";
  if (!fs::exists(file) &&
      fs::exists(dir.parent_path() / "meta" / "files_used_in_cvpr12_paper.txt"))
    file = dir.parent_path() / "meta" / "files_used_in_cvpr12_paper.txt";
  const std::string text = detail::read_text_file(file);
  std::vector<std::string> names;
  detail::LineCursor cursor(text);
  std::string_view line;
  static const std::regex pattern(R"(a\d\d_s\d\d_e\d\d)");
  while (cursor.next(line)) {
    auto t = detail::trim(line);
    if (t.empty()) continue;
    std::string name(t);
    // Entries may carry a file suffix in other copies of the list; keep the sequence name.
    if (name.size() > 11) name = name.substr(0, 11);
    if (!std::regex_match(name, pattern))
      throw DataError(file.string(), cursor.line_number(),
                      fmt::format("'{}' is not a sequence name like a01_s01_e01", t));
    names.push_back(name);
  }
  return names;
}

}  // namespace hgg
