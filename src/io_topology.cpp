// Topology files (JSON). Joints are referred to by name so a file reads like the skeleton it is.
#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "hgg/io.h"
#include "io_text.h"

namespace hgg {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* const kPartKeys[kBodyPartCount] = {"torso", "left_arm", "right_arm", "left_leg",
                                               "right_leg"};

double metres_per_unit_for(const std::string& units) {
  if (units == "m") return 1.0;
  if (units == "cm") return 0.01;
  if (units == "mm") return 0.001;
  return 0.0;  // unknown: the file must say metres_per_unit
}

}  // namespace

Topology read_topology(const fs::path& file) {
  return topology_from_json(read_json_file(file), file.string());
}

Topology topology_from_json(const json& doc, const std::string& name) {
  auto fail = [&](const std::string& why) { throw DataError(name, 0, why); };
  if (!doc.is_object()) fail("a topology file holds a JSON object");
  static const std::set<std::string> known{"format", "version",         "name",    "joints",
                                           "bones",  "parts",           "ego",     "neck",
                                           "units",  "metres_per_unit", "vertical"};
  for (const auto& [key, value] : doc.items())
    if (!known.count(key)) fail(fmt::format("unknown key '{}'", key));
  for (const char* key : {"joints", "bones", "parts", "ego"})
    if (!doc.contains(key)) fail(fmt::format("missing key '{}'", key));
  if (doc.contains("version") && doc["version"] != 1)
    fail(fmt::format("topology format version {} is not supported (this hgg reads version 1)",
                     doc["version"].dump()));
  Topology t;
  try {
    t.name = doc.value("name", fs::path(name).stem().string());
    t.joint_names = doc["joints"].get<std::vector<std::string>>();
    std::map<std::string, int> index;
    for (int j = 0; j < t.joint_count(); ++j) {
      if (!index.emplace(t.joint_names[j], j).second)
        fail(fmt::format("joint name '{}' appears twice", t.joint_names[j]));
    }
    auto joint = [&](const json& v, const std::string& where) {
      const std::string n = v.get<std::string>();
      auto it = index.find(n);
      if (it == index.end())
        fail(fmt::format("{} names joint '{}', which is not in 'joints'", where, n));
      return it->second;
    };
    for (const auto& bone : doc["bones"]) {
      if (!bone.is_array() || bone.size() != 2)
        fail(fmt::format("bone {} is not a pair of joint names", bone.dump()));
      t.bones.emplace_back(joint(bone[0], "a bone"), joint(bone[1], "a bone"));
    }
    const json& parts = doc["parts"];
    if (!parts.is_object()) fail("'parts' must be an object with the five body parts");
    for (const auto& [key, value] : parts.items())
      if (std::find(std::begin(kPartKeys), std::end(kPartKeys), key) == std::end(kPartKeys))
        fail(
            fmt::format("unknown body part '{}' (the parts are torso, left_arm, right_arm, "
                        "left_leg, right_leg)",
                        key));
    for (int p = 0; p < kBodyPartCount; ++p) {
      if (!parts.contains(kPartKeys[p])) fail(fmt::format("missing body part '{}'", kPartKeys[p]));
      for (const auto& j : parts[kPartKeys[p]])
        t.parts[p].push_back(joint(j, fmt::format("part '{}'", kPartKeys[p])));
    }
    const json& ego = doc["ego"];
    for (const char* key : {"stomach", "left_hip", "right_hip"})
      if (!ego.contains(key)) fail(fmt::format("'ego' needs '{}'", key));
    t.stomach = joint(ego["stomach"], "ego.stomach");
    t.left_hip = joint(ego["left_hip"], "ego.left_hip");
    t.right_hip = joint(ego["right_hip"], "ego.right_hip");
    if (ego.contains("up")) t.ego_up = joint(ego["up"], "ego.up");
    if (doc.contains("neck")) t.neck = joint(doc["neck"], "neck");
    if (doc.contains("vertical")) {
      const json& v = doc["vertical"];
      if (!v.is_array() || v.size() != 3 ||
          !std::all_of(v.begin(), v.end(), [](const json& x) { return x.is_number(); }))
        fail("'vertical' must be a list of three numbers (the world's up direction)");
      for (int k = 0; k < 3; ++k) t.vertical[static_cast<std::size_t>(k)] = v[k].get<double>();
      if (!t.has_vertical()) fail("'vertical' must not be [0, 0, 0]");
    }
    t.units = doc.value("units", std::string("m"));
    t.metres_per_unit = doc.contains("metres_per_unit") ? doc["metres_per_unit"].get<double>()
                                                        : metres_per_unit_for(t.units);
    if (!(t.metres_per_unit > 0))
      fail(fmt::format("units '{}' are not m, cm or mm: give 'metres_per_unit'", t.units));
  } catch (const json::exception& e) {
    fail(fmt::format("malformed topology: {}", e.what()));
  }
  try {
    validate_topology(t);
  } catch (const std::invalid_argument& e) {
    fail(e.what());
  }
  return t;
}

json topology_to_json(const Topology& t) {
  json doc;
  doc["format"] = "hgg-topology";
  doc["version"] = 1;
  doc["name"] = t.name;
  doc["joints"] = t.joint_names;
  json bones = json::array();
  for (auto [a, b] : t.bones) bones.push_back({t.joint_names[a], t.joint_names[b]});
  doc["bones"] = bones;
  json parts = json::object();
  for (int p = 0; p < kBodyPartCount; ++p) {
    json names = json::array();
    for (int j : t.parts[p]) names.push_back(t.joint_names[j]);
    parts[kPartKeys[p]] = names;
  }
  doc["parts"] = parts;
  json ego{{"stomach", t.joint_names[t.stomach]},
           {"left_hip", t.joint_names[t.left_hip]},
           {"right_hip", t.joint_names[t.right_hip]}};
  if (t.ego_up >= 0) ego["up"] = t.joint_names[t.ego_up];
  doc["ego"] = ego;
  if (t.neck >= 0) doc["neck"] = t.joint_names[t.neck];
  if (t.has_vertical()) doc["vertical"] = t.vertical;
  doc["units"] = t.units;
  doc["metres_per_unit"] = t.metres_per_unit;
  return doc;
}

std::string topology_json(const Topology& t) { return topology_to_json(t).dump(2) + "\n"; }

void write_topology(const Topology& t, const fs::path& file) {
  validate_topology(t);
  write_file_atomically(file, topology_json(t));
}

}  // namespace hgg
