// Florence3D-Actions: one line per frame, "idvideo idactor idcategory" then 15 joints x y z (mm).
#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <map>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;

namespace {
const std::vector<std::string>& florence_class_names() {
  static const std::vector<std::string> names{"wave",     "drink from a bottle", "answer phone",
                                              "clap",     "tight lace",          "sit down",
                                              "stand up", "read watch",          "bow"};
  return names;
}

fs::path florence_file(const fs::path& dir) {
  if (fs::is_regular_file(dir)) return dir;
  if (!fs::is_directory(dir))
    throw DataError(dir.string(), 0, "Florence3D directory does not exist");
  // The official single file if present, else the reconstruction shipped in shared/.
  for (const char* name : {"Florence_dataset_WorldCoordinates.txt",
                           "Florence_dataset_WorldCoordinates_reconstructed.txt"})
    if (fs::exists(dir / name)) return dir / name;
  throw DataError(dir.string(), 0,
                  "no Florence_dataset_WorldCoordinates.txt (or _reconstructed.txt) here");
}
}  // namespace

Dataset read_florence(const fs::path& dir, const CleanParams& clean) {
  const fs::path file = florence_file(dir);
  const std::string name = file.string();
  Dataset d;
  d.name = "florence";
  d.topology = florence_topology();
  d.class_names = florence_class_names();
  const int joints = d.topology.joint_count();
  const int cols = 3 + 3 * joints;
  const std::string text = detail::read_text_file(file);
  auto table = detail::parse_numeric_table(text, name, cols,
                                           "idvideo idactor idcategory, then x y z of 15 joints");
  auto integer_at = [&](std::size_t r, int c, const char* what) {
    const double v = table.values[r * cols + c];
    // Range first: converting a double past int's range to an integer is undefined.
    constexpr double kLargest = std::numeric_limits<int>::max();
    if (!(v >= 1 && v <= kLargest) || v != std::floor(v))
      throw DataError(name, table.line_of_row[r],
                      fmt::format("{} {} is not an integer in 1..{}", what, v, kLargest));
    return static_cast<int>(v);
  };
  std::map<int, std::size_t> index_of_video;  // idvideo -> index in d.sequences (pre-clean)
  std::vector<Sequence> sequences;
  std::vector<std::vector<std::size_t>> rows_of;
  std::map<std::pair<int, int>, int> repetitions;  // (actor, category) -> videos so far
  int previous_video = -1;
  for (std::size_t r = 0; r < table.rows(); ++r) {
    const int video = integer_at(r, 0, "idvideo");
    const int actor = integer_at(r, 1, "idactor");
    const int category = integer_at(r, 2, "idcategory");
    if (category > static_cast<int>(d.class_names.size()))
      throw DataError(
          name, table.line_of_row[r],
          fmt::format("idcategory {} is outside 1..{}", category, d.class_names.size()));
    auto it = index_of_video.find(video);
    if (it == index_of_video.end()) {
      Sequence s;
      s.label = category - 1;
      s.subject = actor;
      s.repetition = ++repetitions[{actor, category}];
      s.id = fmt::format("a{:02}_s{:02}_v{:03}", category, actor, video);
      s.source = name;
      it = index_of_video.emplace(video, sequences.size()).first;
      sequences.push_back(std::move(s));
      rows_of.emplace_back();
    } else {
      const Sequence& s = sequences[it->second];
      if (video != previous_video)
        throw DataError(name, table.line_of_row[r],
                        fmt::format("idvideo {} appears again after other videos; the frames of "
                                    "a video must be consecutive lines",
                                    video));
      if (s.subject != actor || s.label != category - 1)
        throw DataError(name, table.line_of_row[r],
                        fmt::format("idvideo {} changes actor/category ({}/{} here, {}/{} before)",
                                    video, actor, category, s.subject, s.label + 1));
    }
    rows_of[it->second].push_back(r);
    previous_video = video;
  }
  for (std::size_t i = 0; i < sequences.size(); ++i) {
    Sequence& s = sequences[i];
    const auto& rows = rows_of[i];
    s.frames.resize(static_cast<Eigen::Index>(rows.size()), 3 * joints);
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const double* v = &table.values[rows[k] * cols + 3];
      for (int c = 0; c < 3 * joints; ++c)
        s.frames(static_cast<Eigen::Index>(k), c) = v[c] * d.topology.metres_per_unit;
      s.source_frames.push_back(static_cast<int>(k));
    }
    ++d.files_read;
    if (clean_sequence(s, clean, d.drops)) d.sequences.push_back(std::move(s));
  }
  mark_converted_to_metres(d);
  return d;
}

}  // namespace hgg
