// The generic dataset format (docs/DATA_FORMAT.md): topology.json, manifest.csv, classes.txt,
// one text file per sequence with one frame (J x 3 numbers) per line.
#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;

namespace {

// One CSV line (RFC 4180 quoting, no embedded newlines).
std::vector<std::string> split_csv(std::string_view line, const std::string& file, int line_no) {
  std::vector<std::string> out;
  std::string field;
  bool quoted = false, was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"' && detail::trim(field).empty()) {
      quoted = was_quoted = true;
      field.clear();
    } else if (c == ',') {
      out.push_back(was_quoted ? field : std::string(detail::trim(field)));
      field.clear();
      was_quoted = false;
    } else {
      field += c;
    }
  }
  if (quoted) throw DataError(file, line_no, "unterminated quoted field");
  out.push_back(was_quoted ? field : std::string(detail::trim(field)));
  return out;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos && detail::trim(s) == s) return s;
  std::string q = "\"";
  for (char c : s) q += (c == '"') ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string safe_file_stem(const std::string& id) {
  std::string out;
  for (char c : id)
    out +=
        (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.') ? c : '_';
  if (out.empty() || out[0] == '.') out = "_" + out;
  return out;
}

}  // namespace

Dataset read_generic(const fs::path& dir, const CleanParams& clean) {
  if (!fs::is_directory(dir))
    throw DataError(dir.string(), 0, "generic dataset directory does not exist");
  Dataset d;
  d.name = "generic";
  d.topology = read_topology(dir / "topology.json");
  const int joints = d.topology.joint_count();

  std::map<std::string, int> class_index;
  const fs::path classes_file = dir / "classes.txt";
  const bool fixed_classes = fs::exists(classes_file);
  if (fixed_classes) {
    const std::string text = detail::read_text_file(classes_file);
    detail::require_utf8(text, classes_file.string());  // class names go into JSON outputs
    detail::LineCursor cursor(text);
    std::string_view line;
    while (cursor.next(line)) {
      std::string c(detail::trim(line));
      if (c.empty()) continue;
      if (!class_index.emplace(c, static_cast<int>(d.class_names.size())).second)
        throw DataError(classes_file.string(), cursor.line_number(),
                        fmt::format("class '{}' is listed twice", c));
      d.class_names.push_back(c);
    }
    if (d.class_names.empty()) throw DataError(classes_file.string(), 0, "no classes listed");
  }

  const fs::path manifest = dir / "manifest.csv";
  const std::string mname = manifest.string();
  const std::string text = detail::read_text_file(manifest);
  detail::require_utf8(text, mname);  // ids and labels go into JSON outputs
  detail::LineCursor cursor(text);
  std::string_view line;
  std::map<std::string, int> column;
  bool have_header = false;
  std::set<std::string> ids;
  std::map<fs::path, detail::NumericTable> tables;  // a file may hold several sequences
  while (cursor.next(line)) {
    if (detail::is_blank(line) || detail::trim(line).front() == '#') continue;
    auto fields = split_csv(line, mname, cursor.line_number());
    if (!have_header) {
      for (std::size_t i = 0; i < fields.size(); ++i) {
        static const std::set<std::string> known{"id",         "file",  "label", "subject",
                                                 "repetition", "start", "end"};
        if (!known.count(fields[i]))
          throw DataError(mname, cursor.line_number(),
                          fmt::format("unknown column '{}' (columns: id, file, label, subject, "
                                      "repetition, start, end)",
                                      fields[i]));
        // A column named twice once left the rows' field count checked against the names
        // alone, and a row then read past its fields (found by fuzz_generic_manifest).
        if (!column.emplace(fields[i], static_cast<int>(i)).second)
          throw DataError(mname, cursor.line_number(),
                          fmt::format("column '{}' appears twice in the header", fields[i]));
      }
      for (const char* need : {"id", "file", "label", "subject"})
        if (!column.count(need))
          throw DataError(mname, cursor.line_number(),
                          fmt::format("the header has no '{}' column", need));
      if (column.count("start") != column.count("end"))
        throw DataError(mname, cursor.line_number(), "'start' and 'end' go together");
      have_header = true;
      continue;
    }
    const int ln = cursor.line_number();
    if (fields.size() != column.size())
      throw DataError(mname, ln,
                      fmt::format("{} fields, the header has {}", fields.size(), column.size()));
    auto get = [&](const char* key) { return fields[column.at(key)]; };
    auto integer = [&](const char* key) {  // not wrapped: 9999999999 was once 1410065407
      return detail::parse_int_in(get(key), std::numeric_limits<int>::min(),
                                  std::numeric_limits<int>::max(), mname, ln, key);
    };
    Sequence s;
    s.id = get("id");
    if (s.id.empty()) throw DataError(mname, ln, "empty id");
    if (!ids.insert(s.id).second)
      throw DataError(mname, ln, fmt::format("id '{}' appears twice", s.id));
    const std::string label = get("label");
    if (detail::trim(label).empty()) throw DataError(mname, ln, "empty label");
    auto it = class_index.find(label);
    if (it == class_index.end()) {
      if (fixed_classes)
        throw DataError(mname, ln, fmt::format("label '{}' is not in classes.txt", label));
      it = class_index.emplace(label, static_cast<int>(d.class_names.size())).first;
      d.class_names.push_back(label);
    }
    s.label = it->second;
    s.subject = integer("subject");
    s.repetition = column.count("repetition") ? integer("repetition") : 1;
    const fs::path file = dir / get("file");
    if (!fs::exists(file))
      throw DataError(mname, ln, fmt::format("file '{}' does not exist", file.string()));
    // Inside the dataset's directory (symbolic links resolved): a manifest naming ../ or an
    // absolute path elsewhere was once read without a word.
    {
      const fs::path inside = fs::weakly_canonical(file), root = fs::weakly_canonical(dir);
      const auto rel = inside.lexically_relative(root);
      if (rel.empty() || *rel.begin() == "..")
        throw DataError(mname, ln,
                        fmt::format("file '{}' is outside the dataset directory {}", get("file"),
                                    dir.string()));
    }
    auto table_it = tables.find(file);
    if (table_it == tables.end()) {
      const std::string data = detail::read_text_file(file);
      table_it = tables
                     .emplace(file, detail::parse_numeric_table(
                                        data, file.string(), 3 * joints,
                                        fmt::format("x y z of {} joints per frame", joints), ","))
                     .first;
    }
    const auto& table = table_it->second;
    const int rows = static_cast<int>(table.rows());
    int start = 0, end = rows - 1;
    if (column.count("start")) {
      start = integer("start");
      end = integer("end");
      if (start < 0 || end < start || end >= rows)
        throw DataError(mname, ln,
                        fmt::format("frames {}..{} are not within the {} frames of {}", start, end,
                                    rows, file.string()));
    }
    s.source = file.string();
    s.frames.resize(end - start + 1, 3 * joints);
    for (int r = start; r <= end; ++r) {
      for (int c = 0; c < 3 * joints; ++c)
        s.frames(r - start, c) =
            table.values[static_cast<std::size_t>(r) * 3 * joints + c] * d.topology.metres_per_unit;
      s.source_frames.push_back(r);
    }
    ++d.files_read;
    if (clean_sequence(s, clean, d.drops)) d.sequences.push_back(std::move(s));
  }
  if (!have_header) throw DataError(mname, 0, "empty manifest: no header line");
  mark_converted_to_metres(d);
  return d;
}

Frames read_frames_file(const fs::path& file, int joints, double metres_per_unit) {
  const std::string text = detail::read_text_file(file);
  const auto table = detail::parse_numeric_table(
      text, file.string(), 3 * joints, fmt::format("x y z of {} joints per frame", joints), ",");
  Frames f(static_cast<Eigen::Index>(table.rows()), 3 * joints);
  for (std::size_t i = 0; i < table.values.size(); ++i)
    f.data()[i] = table.values[i] * metres_per_unit;
  return f;
}

void write_generic(const Dataset& dataset, const fs::path& dir_in) {
  // "out/" is the directory "out": without this its name was empty, its parent "out" itself,
  // and the temporary directory went inside the output (issue 16).
  fs::path dir = dir_in.lexically_normal();
  while (!dir.has_filename() && dir.has_relative_path()) dir = dir.parent_path();
  if (dir.empty() || !dir.has_relative_path())
    throw DataError(dir_in.string(), 0, "not a directory one can write a dataset into");
  std::error_code ec;
  if (fs::exists(dir, ec) && !(fs::is_directory(dir) && fs::is_empty(dir)))
    throw DataError(dir.string(), 0,
                    "output exists and is not an empty directory; not overwriting");
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  fs::create_directories(parent, ec);  // a missing parent is made, as mkdir -p would
  if (!fs::is_directory(parent))
    throw DataError(dir.string(), 0,
                    fmt::format("parent directory {} cannot be made{}", parent.string(),
                                ec ? ": " + ec.message() : std::string()));
  // A directory a killed run was writing goes now; the new one is written beside it.
  detail::remove_stale_temporaries(dir);
  const fs::path tmp = detail::temporary_beside(dir);
  try {
    fs::create_directories(tmp / "sequences");
    const Topology& t = dataset.topology;  // already in metres after loading
    auto write = [&](const fs::path& p, const std::string& content) {
      std::ofstream out(p, std::ios::binary);
      out << content;
      out.close();
      if (!out) throw DataError(p.string(), 0, "write failed (disk full?)");
    };
    write(tmp / "topology.json", topology_json(t));
    std::string classes;
    for (const auto& c : dataset.class_names) classes += c + "\n";
    write(tmp / "classes.txt", classes);
    std::string manifest = "id,file,label,subject,repetition\n";
    std::set<std::string> used;
    for (const auto& s : dataset.sequences) {
      std::string stem = safe_file_stem(s.id);
      for (int k = 2; !used.insert(stem).second; ++k)
        stem = fmt::format("{}_{}", safe_file_stem(s.id), k);
      const std::string rel = "sequences/" + stem + ".txt";
      fmt::memory_buffer buf;
      for (Eigen::Index r = 0; r < s.frames.rows(); ++r) {
        for (Eigen::Index c = 0; c < s.frames.cols(); ++c)
          fmt::format_to(std::back_inserter(buf), "{}{}", c ? " " : "", s.frames(r, c));
        buf.push_back('\n');
      }
      write(tmp / rel, fmt::to_string(buf));
      manifest += fmt::format("{},{},{},{},{}\n", csv_field(s.id), rel,
                              csv_field(dataset.class_names.at(s.label)), s.subject, s.repetition);
    }
    write(tmp / "manifest.csv", manifest);
    if (fs::exists(dir)) fs::remove(dir);  // empty, checked above
    fs::rename(tmp, dir);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

FrameLineReader::FrameLineReader(std::string source, int joints, double metres_per_unit)
    : source_(std::move(source)), joints_(joints), factor_(metres_per_unit) {
  if (joints < 1) throw std::invalid_argument("frame reader: joints must be >= 1");
}

FrameLineReader::Line FrameLineReader::parse(std::string_view line, std::vector<double>& frame) {
  ++line_;
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  detail::split_fields(line, fields_, ",");
  if (fields_.empty()) return Line::blank;
  const auto coordinates = static_cast<std::size_t>(3 * joints_);
  if (layout_ == 0) {
    if (fields_.size() == coordinates)
      layout_ = 1;
    else if (fields_.size() == coordinates + 1)
      layout_ = 2;
    else
      throw DataError(source_, line_,
                      fmt::format("{} values; a frame of the model's {} joints is {} (x y z each), "
                                  "or {} with a frame number first",
                                  fields_.size(), joints_, coordinates, coordinates + 1));
  }
  const std::size_t expected = coordinates + (layout_ == 2 ? 1 : 0);
  if (fields_.size() != expected)
    throw DataError(source_, line_,
                    fmt::format("{} values, expected {} ({}x y z of {} joints, as the stream's "
                                "first frame)",
                                fields_.size(), expected,
                                layout_ == 2 ? "a frame number, then " : "", joints_));
  std::size_t at = 0;
  if (layout_ == 2) {
    const double n = detail::parse_double(fields_[0], source_, line_);
    if (!(n >= -9.0e15 && n <= 9.0e15) || n != std::floor(n))
      throw DataError(source_, line_, fmt::format("frame number {} is not an integer", fields_[0]));
    const long number = static_cast<long>(n);
    const bool repeated = any_number_ && number == number_;
    number_ = number;
    any_number_ = true;
    if (repeated) return Line::repeated;
    at = 1;
  }
  frame.resize(coordinates);
  for (std::size_t i = 0; i < coordinates; ++i)
    frame[i] = detail::parse_double(fields_[at + i], source_, line_) * factor_;
  return Line::frame;
}

}  // namespace hgg
