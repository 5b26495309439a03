#include <fmt/format.h>

#include <limits>
#include <nlohmann/json.hpp>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
using nlohmann::json;

void write_split(const Split& split, const std::filesystem::path& file) {
  json folds = json::array();
  for (const auto& f : split.folds) {
    json fold{{"train", f.train}, {"test", f.test}};
    if (!f.validation.empty()) fold["validation"] = f.validation;
    folds.push_back(std::move(fold));
  }
  json doc{{"format", "hgg-split"},
           {"version", 1},
           {"dataset", split.dataset},
           {"subset", split.subset},
           {"protocol", split.protocol},
           {"seed", split.seed},
           {"folds", folds}};
  write_file_atomically(file, doc.dump(1) + "\n");
}

Split read_split(const std::filesystem::path& file) {
  const std::string name = file.string();
  const json doc = read_json_file(file);
  try {
    if (doc.at("format") != "hgg-split")
      throw DataError(name, 0, "not a split file (format is not hgg-split)");
    if (doc.at("version") != 1)
      throw DataError(name, 0,
                      fmt::format("split version {} is not supported", doc["version"].dump()));
    Split s;
    s.dataset = doc.at("dataset").get<std::string>();
    s.subset = doc.at("subset").get<std::string>();
    s.protocol = doc.at("protocol").get<std::string>();
    if (!doc.at("seed").is_number_unsigned())  // -1 would otherwise become 2^64 - 1
      throw DataError(name, 0,
                      fmt::format("seed {}: expected an integer in 0..{}", doc["seed"].dump(),
                                  std::numeric_limits<std::uint64_t>::max()));
    s.seed = doc.at("seed").get<std::uint64_t>();
    for (const auto& f : doc.at("folds"))
      s.folds.push_back({f.at("train").get<std::vector<std::string>>(),
                         f.at("test").get<std::vector<std::string>>(),
                         f.contains("validation")
                             ? f.at("validation").get<std::vector<std::string>>()
                             : std::vector<std::string>{}});
    if (s.folds.empty()) throw DataError(name, 0, "the split has no folds");
    for (std::size_t i = 0; i < s.folds.size(); ++i)
      if (s.folds[i].train.empty())
        throw DataError(name, 0, fmt::format("fold {} has no training sequences", i));
    return s;
  } catch (const json::exception& e) {
    throw DataError(name, 0, fmt::format("malformed split file: {}", e.what()));
  }
}

}  // namespace hgg
