#include <fmt/format.h>

#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
using nlohmann::json;

void write_split(const Split& split, const std::filesystem::path& file, Replace replace) {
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
  write_file_atomically(file, doc.dump(1) + "\n", replace);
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
    // Unknown keys are refused, not ignored: a misspelt "folds" or "test" would drop a part.
    const std::set<std::string> known{"format",   "version", "dataset", "subset",
                                      "protocol", "seed",    "folds"};
    for (const auto& [key, value] : doc.items())
      if (!known.count(key)) throw DataError(name, 0, fmt::format("unknown key '{}'", key));
    for (const auto& f : doc.at("folds"))
      for (const auto& [key, value] : f.items())
        if (key != "train" && key != "test" && key != "validation")
          throw DataError(name, 0,
                          fmt::format("unknown key '{}' in a fold (train, test, validation)", key));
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
    for (std::size_t i = 0; i < s.folds.size(); ++i) {
      const Fold& f = s.folds[i];
      if (f.train.empty())
        throw DataError(name, 0, fmt::format("fold {} has no training sequences", i));
      // No id twice within a fold, and none on two of its sides: a test sequence that is
      // also trained on (or validated on) would leak into its own score.
      std::map<std::string, const char*> side;
      for (const auto& [ids, what] : {std::pair{&f.train, "train"}, std::pair{&f.test, "test"},
                                      std::pair{&f.validation, "validation"}})
        for (const std::string& id : *ids) {
          const auto [at, fresh] = side.emplace(id, what);
          if (!fresh)
            throw DataError(name, 0,
                            at->second == std::string(what)
                                ? fmt::format("fold {}: id '{}' appears twice in {}", i, id, what)
                                : fmt::format("fold {}: id '{}' is in both {} and {}", i, id,
                                              at->second, what));
        }
    }
    return s;
  } catch (const json::exception& e) {
    throw DataError(name, 0, fmt::format("malformed split file: {}", e.what()));
  }
}

}  // namespace hgg
