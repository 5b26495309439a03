#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "hgg/config.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "io_text.h"

namespace hgg {
using nlohmann::json;

namespace {

constexpr char kMagic[8] = {'H', 'G', 'G', 'M', 'O', 'D', 'E', 'L'};
constexpr std::size_t kHeader = 8 + 4 + 4 + 8;

std::uint64_t fnv1a(const std::string& s, std::size_t begin, std::size_t size) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = begin; i < begin + size; ++i) {
    h ^= static_cast<unsigned char>(s[i]);
    h *= 0x100000001b3ull;
  }
  return h;
}

void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out += static_cast<char>((v >> (8 * i)) & 0xff);
}
void put_u64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out += static_cast<char>((v >> (8 * i)) & 0xff);
}
std::uint64_t get_u(const std::string& s, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i)
    v |= static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + i])) << (8 * i);
  return v;
}

template <class T>
json blob(const std::vector<T>& v) {
  std::vector<std::uint8_t> bytes(v.size() * sizeof(T));
  if (!v.empty()) std::memcpy(bytes.data(), v.data(), bytes.size());  // little-endian hosts only
  return json::binary(std::move(bytes));
}
template <class T>
std::vector<T> unblob(const json& j, std::size_t expected, const std::string& what) {
  const auto& bytes = j.get_binary();
  if (bytes.size() != expected * sizeof(T))
    throw std::invalid_argument(
        fmt::format("{}: {} bytes, expected {}", what, bytes.size(), expected * sizeof(T)));
  std::vector<T> v(expected);
  if (expected) std::memcpy(v.data(), bytes.data(), bytes.size());
  // A checksum proves the bytes are the ones written, not that they are sound: NaN weights
  // would predict nan for every sequence.
  for (const T x : v)
    if (!std::isfinite(x))
      throw std::invalid_argument(fmt::format("{}: a value is not finite", what));
  return v;
}

json grid_json(const NeuronGrid& g) {
  return {{"rows", g.rows()}, {"cols", g.cols()}, {"dim", g.dim()}, {"weights", blob(g.weights())}};
}
NeuronGrid grid_from(const json& j, const std::string& what) {
  // The declared shape must match the weights the file holds before anything is allocated: a
  // small file declaring a 5000 x 5000 grid once allocated gigabytes before being refused.
  auto size_field = [&](const char* key) {
    const json& v = j.at(key);
    if (!v.is_number_unsigned() || v.get<std::uint64_t>() < 1 ||
        v.get<std::uint64_t>() > (1u << 20))
      throw std::invalid_argument(fmt::format("{}: {} = {} is not a size", what, key, v.dump()));
    return v.get<std::uint64_t>();
  };
  const std::uint64_t rows = size_field("rows"), cols = size_field("cols"), dim = size_field("dim");
  const auto bytes = static_cast<unsigned __int128>(j.at("weights").get_binary().size());
  if (static_cast<unsigned __int128>(rows) * cols * dim * sizeof(float) != bytes)
    throw std::invalid_argument(
        fmt::format("{}: a {} x {} grid of {} features does not fit its "
                    "{} bytes of weights",
                    what, rows, cols, dim, static_cast<std::uint64_t>(bytes)));
  NeuronGrid g(static_cast<int>(rows), static_cast<int>(cols), static_cast<int>(dim));
  g.set_weights(unblob<float>(j.at("weights"), static_cast<std::size_t>(g.size()) * g.dim(), what));
  return g;
}

// Counts how deep arrays and objects nest, and stops the parse (returns false) past the limit.
// nlohmann's CBOR reader recurses once per level, so a small payload nested a million deep
// once overflowed the stack; this pass stops it at kMaxJsonDepth, before the document is built.
struct DepthLimit : nlohmann::json_sax<json> {
  int depth = 0;
  bool too_deep = false;
  bool open() {
    too_deep = ++depth > kMaxJsonDepth;
    return !too_deep;
  }
  bool close() {
    --depth;
    return true;
  }
  bool null() override { return true; }
  bool boolean(bool) override { return true; }
  bool number_integer(number_integer_t) override { return true; }
  bool number_unsigned(number_unsigned_t) override { return true; }
  bool number_float(number_float_t, const string_t&) override { return true; }
  bool string(string_t&) override { return true; }
  bool binary(binary_t&) override { return true; }
  bool start_object(std::size_t) override { return open(); }
  bool key(string_t&) override { return true; }
  bool end_object() override { return close(); }
  bool start_array(std::size_t) override { return open(); }
  bool end_array() override { return close(); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;
  }
};

}  // namespace

std::string serialise_model(const Model& m, const ModelInfo& info) {
  // The document is dropped as soon as it is encoded, and both buffers are sized up front:
  // growing them by doubling held several copies of the weights at the peak.
  std::vector<std::uint8_t> cbor;
  {
    json doc;
    doc["format"] = "hgg-model";
    doc["params"] = to_json(m.params);
    doc["topology"] = topology_to_json(m.topology);
    doc["classes"] = {{"labels", m.class_labels}, {"names", m.class_names}};
    doc["preprocess_stats"] = {{"bone_lengths", blob(m.preprocess_stats.bone_lengths)},
                               {"feature_mean", blob(m.preprocess_stats.feature_mean)},
                               {"feature_scale", blob(m.preprocess_stats.feature_scale)}};
    if (!m.preprocess_stats.vertical.empty())
      doc["preprocess_stats"]["vertical"] = blob(m.preprocess_stats.vertical);
    if (!m.preprocess_stats.joint_weights.empty())
      doc["preprocess_stats"]["joint_weights"] = blob(m.preprocess_stats.joint_weights);
    doc["layer1"] = grid_json(m.layer1);
    if (m.params.architecture == Architecture::pyramid) {
      const ReadoutState& r = m.readout.state();
      doc["readout"] = {{"classes", r.classes},
                        {"features", r.features},
                        {"c", r.c},
                        {"support_count", r.support_count},
                        {"mean", blob(r.mean)},
                        {"scale", blob(r.scale)},
                        {"weights", blob(r.weights)},
                        {"bias", blob(r.bias)},
                        {"support", blob(r.support)},
                        {"temperature", r.temperature},
                        {"uniform", r.uniform}};
      // Only a read-out fitted with modes (pyramid.side_modes) has targets beside its classes.
      if (!r.target_class.empty()) doc["readout"]["target_class"] = r.target_class;
      if (!m.length_percentiles.empty()) doc["length_percentiles"] = m.length_percentiles;
      if (m.params.pyramid.motion) {
        doc["motion_map"] = grid_json(m.motion_map);
        doc["motion_temperature"] = m.motion_temperature;
      }
      if (m.params.pyramid.hand_map > 0) {
        doc["hand_map"] = grid_json(m.hand_map);
        doc["hand_temperature"] = m.hand_temperature;
      }
      if (!m.trajectories.empty()) {
        const TrajectoryMemory& t = m.trajectories;
        std::vector<int> lengths;
        for (std::size_t i = 0; i < t.sequences(); ++i)
          lengths.push_back(static_cast<int>(t.starts[i + 1] - t.starts[i]));
        doc["trajectories"] = {{"lengths", lengths},
                               {"classes", t.classes},
                               {"posture", blob(t.posture)},
                               {"motion", blob(t.motion)},
                               {"weight", t.weight},
                               {"scale", t.scale},
                               {"temperature", t.calibration.temperature},
                               {"uniform", t.calibration.uniform}};
        // Only a layer whose neighbours were chosen (choose_trajectory_neighbours) may differ
        // from the parameters' count.
        if (t.neighbours != m.params.pyramid.trajectory_neighbours)
          doc["trajectories"]["neighbours"] = t.neighbours;
        // Likewise the band (choose_trajectory_band).
        if (t.band != m.params.pyramid.trajectory_band) doc["trajectories"]["band"] = t.band;
        if (!t.radius.empty()) doc["trajectories"]["radius"] = blob(t.radius);
        if (!t.joint_weights.empty()) doc["trajectories"]["joint_weights"] = blob(t.joint_weights);
      }
      // An ensemble's other members, each a whole model file of its own (checked on loading as
      // any file is).
      if (!m.members.empty()) {
        doc["ensemble"] = json::array();
        for (const Model& member : m.members) {
          const std::string bytes = serialise_model(member);
          doc["ensemble"].push_back(
              json::binary(std::vector<std::uint8_t>(bytes.begin(), bytes.end())));
        }
      }
    } else {
      doc["k_max"] = m.k_max;
      doc["layer2"] = grid_json(m.layer2);
      doc["labeller"] = {{"classes", m.labeller.classes()},
                         {"dim", m.labeller.dim()},
                         {"learning_rate", m.labeller.params().learning_rate},
                         {"epochs", m.labeller.params().epochs},
                         {"weights", blob(m.labeller.weights())}};
    }
    doc["info"] = {{"dataset", info.dataset},       {"subset", info.subset},
                   {"protocol", info.protocol},     {"split_file", info.split_file},
                   {"split_seed", info.split_seed}, {"fold", info.fold},
                   {"test_ids", info.test_ids}};
    const std::size_t weights = static_cast<std::size_t>(m.layer1.size()) * m.layer1.dim() +
                                static_cast<std::size_t>(m.layer2.size()) * m.layer2.dim() +
                                static_cast<std::size_t>(m.motion_map.size()) * m.motion_map.dim() +
                                static_cast<std::size_t>(m.hand_map.size()) * m.hand_map.dim();
    cbor.reserve(weights * sizeof(float) + m.labeller.weights().size() * sizeof(double) +
                 (std::size_t{1} << 16));
    json::to_cbor(doc, cbor);
  }
  std::string out;
  out.reserve(8 + 4 + 4 + 8 + cbor.size() + 8);
  out.append(kMagic, 8);
  put_u32(out, kModelFormatVersion);
  put_u32(out, 0);
  put_u64(out, cbor.size());
  const std::size_t at = out.size();
  out.append(reinterpret_cast<const char*>(cbor.data()), cbor.size());
  put_u64(out, fnv1a(out, at, cbor.size()));
  return out;
}

Model deserialise_model(const std::string& bytes, const std::string& source, ModelInfo* info) {
  auto fail = [&](const std::string& why) { throw DataError(source, 0, why); };
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0)
    fail("not an hgg model file (bad magic)");
  if (bytes.size() < kHeader) fail("truncated model file (incomplete header)");
  const auto version = get_u(bytes, 8, 4);
  if (version != kModelFormatVersion)
    fail(fmt::format("model format version {}; this hgg reads version {}", version,
                     kModelFormatVersion));
  if (get_u(bytes, 12, 4) != 0) fail("header bytes 12-15 are reserved and must be 0");
  const auto size = get_u(bytes, 16, 8);
  if (bytes.size() < kHeader + size + 8)
    fail(fmt::format("truncated model file: {} bytes, expected {}", bytes.size(),
                     kHeader + size + 8));
  if (bytes.size() > kHeader + size + 8)
    fail("trailing bytes after the model: not a valid model file");
  if (fnv1a(bytes, kHeader, size) != get_u(bytes, kHeader + size, 8))
    fail("checksum mismatch: the model file is corrupted");
  Model m;
  {
    DepthLimit limit;
    json::sax_parse(bytes.begin() + kHeader,
                    bytes.begin() + static_cast<std::ptrdiff_t>(kHeader + size), &limit,
                    json::input_format_t::cbor);
    if (limit.too_deep)
      fail(fmt::format("malformed model contents: nested more than {} levels deep", kMaxJsonDepth));
  }
  try {
    const json doc = json::from_cbor(bytes.begin() + kHeader,
                                     bytes.begin() + static_cast<std::ptrdiff_t>(kHeader + size));
    if (doc.at("format") != "hgg-model") fail("not an hgg model payload");
    m.params = apply_config(PipelineParams{}, doc.at("params"));
    validate(m.params);  // what training requires: a sigma <= 0 or NaN is no model
    // Pyramid models written before the motion pathway have none, those written before max
    // pooling pooled means alone, and those before the time moments had none (all three
    // defaults are on now).
    if (m.params.architecture == Architecture::pyramid) {
      const json& written = doc.at("params").at("pyramid");
      if (!written.contains("motion")) m.params.pyramid.motion = false;
      if (!written.contains("pool_max")) m.params.pyramid.pool_max = false;
      if (!written.contains("pool_time")) m.params.pyramid.pool_time = false;
    }
    m.topology = topology_from_json(doc.at("topology"), source + " (topology)");
    m.class_labels = doc.at("classes").at("labels").get<std::vector<int>>();
    m.class_names = doc.at("classes").at("names").get<std::vector<std::string>>();
    const auto& ps = doc.at("preprocess_stats");
    auto doubles = [&](const json& j) {
      const auto& b = j.get_binary();
      return unblob<double>(j, b.size() / sizeof(double), "preprocess_stats");
    };
    m.preprocess_stats.bone_lengths = doubles(ps.at("bone_lengths"));
    m.preprocess_stats.feature_mean = doubles(ps.at("feature_mean"));
    m.preprocess_stats.feature_scale = doubles(ps.at("feature_scale"));
    if (ps.contains("vertical")) m.preprocess_stats.vertical = doubles(ps.at("vertical"));
    if (ps.contains("joint_weights"))
      m.preprocess_stats.joint_weights = doubles(ps.at("joint_weights"));
    m.layer1 = grid_from(doc.at("layer1"), "layer1");
    if (m.params.architecture == Architecture::pyramid) {
      const auto& rj = doc.at("readout");
      ReadoutState r;
      r.classes = rj.at("classes").get<std::vector<int>>();
      r.features = rj.at("features").get<int>();
      r.c = rj.at("c").get<double>();
      r.support_count = rj.at("support_count").get<int>();
      if (r.features < 1 || r.support_count < 0 || r.classes.empty()) fail("read-out: bad sizes");
      const auto f = static_cast<std::size_t>(r.features);
      if (rj.contains("target_class")) {
        r.target_class = rj.at("target_class").get<std::vector<int>>();
        if (!valid_target_classes(r.target_class, r.classes.size()))
          fail("read-out: its targets' classes must ascend and cover every class");
      }
      const std::size_t classes = r.target_count();
      const auto support = static_cast<std::size_t>(r.support_count);
      const bool linear = m.params.readout.kernel == LinearKernel::linear;
      r.mean = unblob<double>(rj.at("mean"), f, "read-out mean");
      r.scale = unblob<double>(rj.at("scale"), f, "read-out scale");
      r.weights = unblob<double>(rj.at("weights"), linear ? classes * f : support * classes,
                                 "read-out weights");
      r.bias = unblob<double>(rj.at("bias"), classes, "read-out bias");
      r.support = unblob<double>(rj.at("support"), linear ? 0 : support * f, "read-out support");
      // Files written before the read-out calibrated its scores have neither: the softmax.
      r.temperature = rj.contains("temperature") ? rj.at("temperature").get<double>() : 1.0;
      r.uniform = rj.contains("uniform") ? rj.at("uniform").get<double>() : 0.0;
      if (!valid_calibration(r.temperature, r.uniform))
        fail("read-out: its calibration needs a temperature > 0 and a uniform share in [0, 1)");
      m.readout = LinearReadout(m.params.readout);
      m.readout.set_state(std::move(r));
      if (doc.contains("length_percentiles")) {
        m.length_percentiles = doc.at("length_percentiles").get<std::vector<int>>();
        if (m.length_percentiles.size() != 5 ||
            !std::is_sorted(m.length_percentiles.begin(), m.length_percentiles.end()) ||
            m.length_percentiles.front() < 1)
          fail("length_percentiles: expected five ascending frame counts of at least 1");
      }
      if (m.params.pyramid.motion) {
        m.motion_map = grid_from(doc.at("motion_map"), "motion_map");
        m.motion_temperature = doc.at("motion_temperature").get<double>();
        if (!(m.motion_temperature > 0) || !std::isfinite(m.motion_temperature))
          fail("the motion map's temperature is not positive and finite");
      }
      if (m.params.pyramid.hand_map > 0) {
        m.hand_map = grid_from(doc.at("hand_map"), "hand_map");
        m.hand_temperature = doc.at("hand_temperature").get<double>();
        if (!(m.hand_temperature > 0) || !std::isfinite(m.hand_temperature))
          fail("the hand map's temperature is not positive and finite");
      }
      if (doc.contains("trajectories")) {
        if (!m.params.pyramid.trajectories)
          fail("trajectories in a model whose pyramid.trajectories is off");
        const auto& tj = doc.at("trajectories");
        TrajectoryMemory t;
        const auto lengths = tj.at("lengths").get<std::vector<int>>();
        t.classes = tj.at("classes").get<std::vector<int>>();
        t.class_count = static_cast<int>(m.readout.state().classes.size());
        if (lengths.empty() || t.classes.size() != lengths.size())
          fail("trajectories: expected one class per path, and at least one path");
        t.starts.push_back(0);
        for (const int l : lengths) {
          if (l < 1) fail("trajectories: a path of no frames");
          t.starts.push_back(t.starts.back() + static_cast<std::size_t>(l));
        }
        for (const int c : t.classes)
          if (c < 0 || c >= t.class_count)
            fail("trajectories: a path's class is not the read-out's");
        const std::size_t frames = t.starts.back();
        t.posture = unblob<int>(tj.at("posture"), frames, "trajectories: posture winners");
        t.motion = unblob<int>(tj.at("motion"), m.params.pyramid.motion ? frames : 0,
                               "trajectories: motion winners");
        for (const int w : t.posture)
          if (w < 0 || w >= m.layer1.size()) fail("trajectories: a posture winner off the map");
        for (const int w : t.motion)
          if (w < 0 || w >= m.motion_map.size()) fail("trajectories: a motion winner off the map");
        t.weight = tj.at("weight").get<double>();
        t.scale = tj.at("scale").get<double>();
        t.calibration = {tj.at("temperature").get<double>(), tj.at("uniform").get<double>()};
        if (!(t.weight > 0) || !std::isfinite(t.weight) || !(t.scale > 0) ||
            !std::isfinite(t.scale))
          fail("trajectories: the weight and the scale must be positive and finite");
        if (!valid_calibration(t.calibration.temperature, t.calibration.uniform))
          fail("trajectories: its calibration needs T > 0 and a uniform share in [0, 1)");
        if (m.params.pyramid.trajectory_joint_weights > 0) {
          t.joint_weights = unblob<double>(tj.at("joint_weights"),
                                           static_cast<std::size_t>(m.topology.joint_count()),
                                           "trajectories: joint weights");
          for (const double w : t.joint_weights)
            if (!(w >= 0) || !std::isfinite(w))
              fail("trajectories: a joint weight is negative or not finite");
        } else if (tj.contains("joint_weights")) {
          fail("trajectories: joint weights without pyramid.trajectory_joint_weights");
        }
        t.tables =
            trajectory_tables(m.layer1, m.motion_map, m.params.pyramid.trajectory_motion_weight,
                              joint_feature_scale(t.joint_weights, m.layer1.dim()));
        t.neighbours = tj.value("neighbours", m.params.pyramid.trajectory_neighbours);
        t.band = tj.value("band", m.params.pyramid.trajectory_band);
        if (!(t.band >= 0) || !(t.band <= 1)) fail("trajectories: band must be in [0, 1]");
        if (t.neighbours < 1 || t.neighbours > 16)
          fail("trajectories: neighbours must be in [1, 16]");
        if (m.params.pyramid.trajectory_radius) {
          t.radius = unblob<double>(tj.at("radius"), t.sequences(), "trajectories: radii");
          for (const double r : t.radius)
            if (!(r > 0) || !std::isfinite(r))
              fail("trajectories: a path's radius must be positive and finite");
        }
        m.trajectories = std::move(t);
      }
      const int ensemble = m.params.pyramid.ensemble;
      if (ensemble > 1) {
        const auto& members = doc.at("ensemble");
        if (!members.is_array() || members.size() != static_cast<std::size_t>(ensemble - 1))
          fail(fmt::format("pyramid.ensemble is {}, and the file holds {} other members", ensemble,
                           members.is_array() ? members.size() : 0));
        for (std::size_t k = 0; k < members.size(); ++k) {
          const auto& b = members[k].get_binary();
          Model member = deserialise_model(std::string(b.begin(), b.end()),
                                           fmt::format("{} (ensemble member {})", source, k + 2));
          if (member.params.architecture != Architecture::pyramid ||
              member.params.pyramid.ensemble != 1 || member.class_labels != m.class_labels ||
              member.topology.joint_count() != m.topology.joint_count() ||
              member.readout.state().classes != m.readout.state().classes)
            fail(fmt::format("ensemble member {} is not a single pyramid model of the same classes",
                             k + 2));
          m.members.push_back(std::move(member));
        }
      } else if (doc.contains("ensemble")) {
        fail("ensemble members in a model whose pyramid.ensemble is 1");
      }
    } else {
      m.k_max = doc.at("k_max").get<int>();
      m.layer2 = grid_from(doc.at("layer2"), "layer2");
      const auto& lj = doc.at("labeller");
      const int classes = lj.at("classes").get<int>(), dim = lj.at("dim").get<int>();
      LabellerParams lp;
      lp.learning_rate = lj.at("learning_rate").get<double>();
      lp.epochs = lj.at("epochs").get<int>();
      m.labeller = Labeller(
          lp, classes, dim,
          unblob<double>(lj.at("weights"), static_cast<std::size_t>(classes) * dim, "labeller"));
    }
    if (info) {
      const auto& ij = doc.at("info");
      info->dataset = ij.at("dataset").get<std::string>();
      info->subset = ij.at("subset").get<std::string>();
      info->protocol = ij.at("protocol").get<std::string>();
      info->split_file = ij.at("split_file").get<std::string>();
      info->split_seed = ij.at("split_seed").get<std::uint64_t>();
      info->fold = ij.at("fold").get<int>();
      info->test_ids = ij.at("test_ids").get<std::vector<std::string>>();
    }
  } catch (const DataError&) {
    throw;
  } catch (const std::exception& e) {
    fail(fmt::format("malformed model contents: {}", e.what()));
  }
  // The parts must fit together.
  if (m.class_labels.size() != m.class_names.size()) fail("class labels do not match their names");
  if (!std::is_sorted(m.class_labels.begin(), m.class_labels.end()) ||
      std::adjacent_find(m.class_labels.begin(), m.class_labels.end()) != m.class_labels.end())
    fail("class labels are not ascending and distinct");
  if (m.params.architecture == Architecture::pyramid) {
    const auto& own = m.readout.state().classes;
    for (int c : own)
      if (!std::binary_search(m.class_labels.begin(), m.class_labels.end(), c))
        fail("the read-out's classes are not the model's");
    if (m.params.pyramid.motion &&
        m.motion_map.dim() != motion_input_dim(m.params.pyramid, m.layer1.dim()))
      fail("the motion map does not match layer 1");
    if (m.params.pyramid.hand_map > 0) {
      int arms_dim = 0;
      try {
        arms_dim = arm_joints(m.topology, m.params.pyramid).dim();
      } catch (const std::invalid_argument& e) {
        fail(e.what());
      }
      if (m.hand_map.dim() != arms_dim) fail("the hand map does not match the topology's arms");
    }
    const auto expected = static_cast<long>(pyramid_segments(m.params.pyramid)) *
                          pyramid_values_per_neuron(m.params.pyramid) *
                          (static_cast<long>(m.layer1.size()) + m.motion_map.size() +
                           static_cast<long>(hand_activity_width(m.params.pyramid, m.hand_map)));
    if (m.readout.state().features != expected)
      fail("the read-out does not match layer 1, the motion map and the hand map");
  } else {
    if (static_cast<int>(m.class_labels.size()) != m.labeller.classes())
      fail("classes do not match the labeller");
    if (m.labeller.dim() != m.layer2.size()) fail("labeller does not match layer 2");
    if (m.layer2.dim() != 2 * m.k_max) fail("layer 2 does not match K_max");
  }
  try {
    Preprocessor check(m.topology, m.params.preprocess, m.preprocess_stats);
    if (check.feature_count() != m.layer1.dim()) fail("layer 1 does not match the preprocessing");
  } catch (const std::invalid_argument& e) {
    fail(e.what());
  }
  return m;
}

void save_model(const Model& model, const std::filesystem::path& file, const ModelInfo& info,
                Replace replace) {
  write_file_atomically(file, serialise_model(model, info), replace);
}

Model load_model(const std::filesystem::path& file, ModelInfo* info) {
  return deserialise_model(detail::read_text_file(file), file.string(), info);
}

}  // namespace hgg
