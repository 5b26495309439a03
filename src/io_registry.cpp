// Datasets by name, and where each lives under a data root.
#include <fmt/format.h>

#include <cstdlib>
#include <set>
#include <stdexcept>

#include "hgg/io.h"

namespace hgg {
namespace fs = std::filesystem;

fs::path find_data_root(const std::string& given, const std::string& what) {
  if (!given.empty()) {
    if (!fs::is_directory(given))
      throw std::invalid_argument(fmt::format("{} {}: no such directory", what, given));
    return given;
  }
  if (const char* env = std::getenv("HGG_DATA"); env && *env) {
    if (!fs::is_directory(env))
      throw std::invalid_argument(fmt::format("HGG_DATA={}: no such directory", env));
    return env;
  }
  std::vector<fs::path> candidates{fs::path("..") / "shared" / "datasets"};
#ifdef HGG_SOURCE_DIR
  candidates.push_back(fs::path(HGG_SOURCE_DIR) / ".." / "shared" / "datasets");
#endif
  std::string looked;
  for (const auto& c : candidates) {
    std::error_code ec;
    if (fs::is_directory(c, ec)) return fs::weakly_canonical(c);
    looked += fmt::format("\n  {} (from the default list: not found)", fs::absolute(c).string());
  }
  throw std::invalid_argument(fmt::format(
      "no data directory. Looked at:\n  {} (not given)\n  $HGG_DATA (not set){}\nPoint hgg at "
      "the datasets with {} DIR or HGG_DATA=DIR.",
      what, looked, what));
}

std::vector<std::string> dataset_names() {
  return {"msr", "msr-screen", "utkinect", "florence", "generic"};
}

namespace {
struct Layout {
  const char* subdir;
  bool (*looks_like)(const fs::path&);
};
bool has_msr_files(const fs::path& p) {
  if (!fs::is_directory(p)) return false;
  for (const auto& e : fs::directory_iterator(p))
    if (e.path().filename().string().ends_with("_skeleton3D.txt")) return true;
  return false;
}
bool has_msr_screen(const fs::path& p) {
  return fs::is_directory(p / "screen_coordinates") ||
         (fs::is_directory(p) && p.filename() == "screen_coordinates");
}
bool has_utkinect(const fs::path& p) {
  return fs::is_directory(p / "joints") || fs::exists(p / "actionLabel.txt");
}
bool has_florence(const fs::path& p) {
  return fs::exists(p / "Florence_dataset_WorldCoordinates.txt") ||
         fs::exists(p / "Florence_dataset_WorldCoordinates_reconstructed.txt");
}
bool has_generic(const fs::path& p) { return fs::exists(p / "manifest.csv"); }

Layout layout_of(const std::string& name) {
  if (name == "msr") return {"msr_action3d", has_msr_files};
  if (name == "msr-screen") return {"msr_action3d", has_msr_screen};
  if (name == "utkinect") return {"utkinect", has_utkinect};
  if (name == "florence") return {"florence3d", has_florence};
  if (name == "generic") return {nullptr, has_generic};
  throw std::invalid_argument(fmt::format(
      "unknown dataset '{}' (known: msr, msr-screen, utkinect, florence, generic)", name));
}
}  // namespace

fs::path dataset_directory(const std::string& name, const fs::path& root) {
  const Layout layout = layout_of(name);
  if (layout.looks_like(root)) return root;
  if (layout.subdir && layout.looks_like(root / layout.subdir)) return root / layout.subdir;
  if (!fs::exists(root)) throw DataError(root.string(), 0, "data directory does not exist");
  throw DataError(
      root.string(), 0,
      layout.subdir
          ? fmt::format("no {} data here or in {}/", name, (root / layout.subdir).string())
          : std::string("no manifest.csv here: not a generic-format dataset"));
}

Dataset load_dataset(const DatasetQuery& q) {
  const fs::path dir = dataset_directory(q.name, q.root);
  Dataset d;
  if (q.name == "msr")
    d = read_msr(dir, MsrVariant::real_world);
  else if (q.name == "msr-screen")
    d = read_msr(dir, MsrVariant::screen);
  else if (q.name == "utkinect")
    d = read_utkinect(dir, q.labels.empty() ? "actionLabel.txt" : q.labels);
  else if (q.name == "florence")
    d = read_florence(dir);
  else
    d = read_generic(dir);
  // Every reader gives distinct ids (each checks its own format); this is the guard that no
  // reader can miss, since splits and models name sequences by id.
  std::set<std::string> ids;
  for (const Sequence& s : d.sequences)
    if (!ids.insert(s.id).second)
      throw DataError(dir.string(), 0, fmt::format("two sequences have the id '{}'", s.id));
  // Nothing loaded is an error, never an empty success (an empty manifest, or a subset whose
  // list names only absent files, once gave 0 sequences and exit 0).
  auto non_empty = [&](Dataset x) {
    if (x.sequences.empty())
      throw DataError(dir.string(), 0,
                      fmt::format("no sequences{}", q.subset.empty() || q.subset == "all"
                                                        ? std::string()
                                                        : " in subset '" + q.subset + "'"));
    return x;
  };
  if (q.subset.empty() || q.subset == "all") return non_empty(std::move(d));
  std::vector<std::string> cvpr12;
  if (q.subset == "cvpr12") cvpr12 = read_msr_cvpr12_list(dir);
  return non_empty(select_subset(std::move(d), q.subset, cvpr12));
}

}  // namespace hgg
