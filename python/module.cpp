// The Python module's compiled core (hgg._core): datasets, splits, the hierarchical model, its
// parameters as JSON text, and one growing grid on its own. Arrays cross as numpy arrays; the
// package's __init__.py turns the JSON into dicts and adds the defaults a user expects.
#include <fmt/format.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "hgg/config.h"
#include "hgg/dataset.h"
#include "hgg/eval.h"
#include "hgg/growing_grid.h"
#include "hgg/io.h"
#include "hgg/model_io.h"
#include "hgg/pipeline.h"
#include "hgg/preprocess.h"
#include "hgg/stream.h"

namespace py = pybind11;
namespace fs = std::filesystem;

namespace {

// A dataset as loaded, with the subset it was cut to: the model's default parameters depend on
// it (the paper's gamma is 2500 for MSR's 20 classes and 900/1600 otherwise).
struct PyDataset {
  hgg::Dataset data;
  std::string subset = "all";
};

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using FloatArray = py::array_t<float, py::array::c_style | py::array::forcecast>;

// A read-only (rows x cols) view of `data`, kept alive by `owner`.
template <typename T>
py::array_t<T> view(const T* data, std::size_t rows, std::size_t cols, py::handle owner) {
  py::array_t<T> a({rows, cols}, {cols * sizeof(T), sizeof(T)}, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// Frames from a (T, 3J) array, or a (T, J, 3) one. Requires finite values: the library's
// readers clean their files, and an array from Python has had no such cleaning.
hgg::Frames frames_from(const DoubleArray& a, int joints, const char* what) {
  const auto cols = static_cast<py::ssize_t>(3 * joints);
  py::ssize_t rows = 0;
  if (a.ndim() == 2 && a.shape(1) == cols) {
    rows = a.shape(0);
  } else if (a.ndim() == 3 && a.shape(1) == joints && a.shape(2) == 3) {
    rows = a.shape(0);
  } else {
    std::string shape;
    for (py::ssize_t d = 0; d < a.ndim(); ++d)
      shape += (d ? ", " : "") + std::to_string(a.shape(d));
    throw std::invalid_argument(fmt::format(
        "{}: expected frames of shape (T, {}) or (T, {}, 3) for a topology of {} joints, got ({})",
        what, cols, joints, joints, shape));
  }
  if (rows < 1) throw std::invalid_argument(fmt::format("{}: no frames", what));
  hgg::Frames f(rows, cols);
  const double* p = a.data();
  for (py::ssize_t i = 0; i < rows * cols; ++i) {
    if (!std::isfinite(p[i]))
      throw std::invalid_argument(
          fmt::format("{}: frame {} has a non-finite value (column {})", what, i / cols, i % cols));
    f.data()[i] = p[i];
  }
  return f;
}

// Parameters given as JSON text, parsed as hgg parses its files (the depth checked first: a
// deeply nested text once overflowed the stack); a bad one raises DataError, a ValueError.
nlohmann::json parameters_json(const std::string& text) {
  return hgg::parse_json_text(text, "parameters");
}

hgg::PipelineParams params_from(const std::string& json_text) {
  const auto j = parameters_json(json_text);
  hgg::PipelineParams p = hgg::apply_config(hgg::PipelineParams{}, j);
  hgg::validate(p);
  return p;
}

const hgg::NeuronGrid& layer_of(const hgg::Model& model, int layer) {
  if (layer != 1 && layer != 2)
    throw std::invalid_argument(fmt::format("layer {}: the model has layers 1 and 2", layer));
  return layer == 1 ? model.layer1 : model.layer2;
}

// A map's weights as a (neurons, features) float32 array, neuron i at row i of the grid's
// row-major order.
py::array_t<float> weights_array(const hgg::NeuronGrid& g) {
  const std::vector<float> w = g.weights();
  py::array_t<float> out({static_cast<py::ssize_t>(g.size()), static_cast<py::ssize_t>(g.dim())});
  std::copy(w.begin(), w.end(), out.mutable_data());
  return out;
}

// A JSON value as the Python object json.loads would give.
py::object from_json(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

// One epoch's statistics: the library's JSON (to_json), and the neuron count.
py::dict epoch_dict(const hgg::EpochStats& e) {
  py::dict d = from_json(hgg::to_json(e));
  d["neurons"] = e.rows * e.cols;
  return d;
}

py::list epochs_list(const std::vector<hgg::EpochStats>& stats) {
  py::list epochs;
  for (const auto& e : stats) epochs.append(epoch_dict(e));
  return epochs;
}

// Called after every epoch of a fit that runs without the GIL (the library calls it on the
// fitting thread, outside its parallel regions). Takes the GIL, lets Ctrl-C through (a
// KeyboardInterrupt stops the fit), then calls `callback(layer, stats, total_epochs)` unless it
// is None; what the callback raises stops the fit too. The callback is a borrowed handle: the
// caller's argument keeps it alive, and copies of this function touch no reference count
// without the GIL.
hgg::ProgressCallback python_progress(py::handle callback) {
  return [callback](const std::string& layer, const hgg::EpochStats& s, int total) {
    py::gil_scoped_acquire locked;
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
    if (!callback.is_none()) callback(layer, epoch_dict(s), total);
  };
}

// One growing grid on its own, over the rows of a matrix: the algorithm of layers 1 and 2
// without the rest of the model.
class PyGrowingGrid {
 public:
  // `params_json`: keys of the layer1_gg section (hgg train --dry-run), checked as hgg train
  // checks them; the seed of the initial weights and the presentation order apart.
  PyGrowingGrid(const std::string& params_json, std::uint64_t seed)
      : params_json_(params_json), seed_(seed) {
    const auto j = parameters_json(params_json);
    hgg::PipelineParams p = hgg::apply_config(hgg::PipelineParams{}, {{"layer1_gg", j}});
    p.layer1_gg.seed = seed;
    hgg::validate(p.layer1_gg);
    grid_ = hgg::GrowingGrid(p.layer1_gg);
  }
  void fit(const FloatArray& x, py::object progress) {
    if (x.ndim() != 2 || x.shape(0) < 1 || x.shape(1) < 1)
      throw std::invalid_argument("GrowingGrid.fit: expected a non-empty (rows, features) array");
    for (py::ssize_t i = 0; i < x.size(); ++i)
      if (!std::isfinite(x.data()[i]))
        throw std::invalid_argument(
            fmt::format("GrowingGrid.fit: row {} has a non-finite value", i / x.shape(1)));
    const hgg::TrainingSet set = hgg::rows_as_blocks(x.data(), static_cast<std::size_t>(x.shape(0)),
                                                     static_cast<int>(x.shape(1)));
    const hgg::ProgressCallback report = python_progress(progress);
    const int epochs = grid_.params().epochs;
    py::gil_scoped_release unlocked;
    grid_.fit(set, [&](const hgg::EpochStats& s) { report("grid", s, epochs); });
    fitted_ = true;
  }
  // The trained grid and its record; both refuse before a fit.
  const hgg::GrowingGrid& model() const {
    if (!fitted_) throw std::invalid_argument("GrowingGrid: call fit first");
    return grid_;
  }
  const hgg::NeuronGrid& grid() const { return model().grid(); }
  int growth_epochs() const { return grid_.growth_epochs(); }  // 0 before a fit

  // Pickling: the constructor's arguments and, once fitted, the grid and its record, so that
  // the copy has the same weights, statistics and insertions and a later fit the same start.
  py::tuple state() const {
    if (!fitted_) return py::make_tuple(params_json_, seed_, false);
    const hgg::NeuronGrid& n = grid_.grid();
    const std::vector<float> w = n.weights();
    py::list stats, insertions;
    for (const auto& e : grid_.stats())
      stats.append(py::make_tuple(e.epoch, e.rows, e.cols, e.growing, e.max_local_counter,
                                  e.quantisation_error, e.topographic_error, e.learning_rate,
                                  e.radius, e.seconds));
    for (const auto& e : grid_.insertions())
      insertions.append(py::make_tuple(e.step, e.max_local_counter, e.row, e.rows, e.cols));
    return py::make_tuple(params_json_, seed_, true,
                          py::make_tuple(n.rows(), n.cols(), n.dim(),
                                         py::bytes(reinterpret_cast<const char*>(w.data()),
                                                   w.size() * sizeof(float))),
                          stats, insertions, grid_.growth_epochs());
  }
  static PyGrowingGrid from_state(const py::tuple& t) {
    if (t.size() != 3 && t.size() != 7)
      throw std::invalid_argument("not a pickled hgg.GrowingGrid");
    PyGrowingGrid g(t[0].cast<std::string>(), t[1].cast<std::uint64_t>());
    if (!t[2].cast<bool>()) return g;
    if (t.size() != 7) throw std::invalid_argument("not a pickled hgg.GrowingGrid");
    const auto shape = t[3].cast<py::tuple>();
    const int rows = shape[0].cast<int>(), cols = shape[1].cast<int>(), dim = shape[2].cast<int>();
    const std::string bytes = shape[3].cast<std::string>();
    if (rows < 1 || cols < 1 || dim < 1 ||
        bytes.size() != static_cast<std::size_t>(rows) * cols * dim * sizeof(float))
      throw std::invalid_argument("a pickled hgg.GrowingGrid whose weights do not fit its shape");
    std::vector<float> w(bytes.size() / sizeof(float));
    std::memcpy(w.data(), bytes.data(), bytes.size());
    hgg::NeuronGrid n(rows, cols, dim);
    n.set_weights(w);
    std::vector<hgg::EpochStats> stats;
    for (const auto& item : t[4].cast<py::list>()) {
      const auto e = item.cast<py::tuple>();
      stats.push_back({e[0].cast<int>(), e[1].cast<int>(), e[2].cast<int>(), e[3].cast<bool>(),
                       e[4].cast<long>(), e[5].cast<double>(), e[6].cast<double>(),
                       e[7].cast<double>(), e[8].cast<double>(), e[9].cast<double>()});
    }
    std::vector<hgg::InsertionEvent> insertions;
    for (const auto& item : t[5].cast<py::list>()) {
      const auto e = item.cast<py::tuple>();
      insertions.push_back({e[0].cast<long>(), e[1].cast<long>(), e[2].cast<bool>(),
                            e[3].cast<int>(), e[4].cast<int>()});
    }
    g.grid_.restore(std::move(n), std::move(stats), std::move(insertions), t[6].cast<int>());
    g.fitted_ = true;
    return g;
  }

 private:
  std::string params_json_;
  std::uint64_t seed_ = 0;
  hgg::GrowingGrid grid_;
  bool fitted_ = false;
};

// A copy of a double matrix as a (rows, cols) array.
py::array_t<double> matrix(const hgg::Frames& f) {
  py::array_t<double> out({static_cast<py::ssize_t>(f.rows()), static_cast<py::ssize_t>(f.cols())});
  std::copy(f.data(), f.data() + f.size(), out.mutable_data());
  return out;
}

py::dict preprocessed_dict(const hgg::Preprocessed& p, hgg::AttentionMode mode) {
  py::dict d;
  d["features"] = matrix(p.features);
  d["kept_rows"] = py::array_t<int>(p.kept_rows.size(), p.kept_rows.data());
  d["attended"] = mode == hgg::AttentionMode::none ? py::object(py::none())
                                                   : py::str(hgg::body_part_name(p.attended));
  d["mirrored"] = p.mirrored;  // canonical_side replaced the sequence by its mirror image
  return d;
}

// The label-free preprocessing chain on its own: statistics learned by fit from training
// sequences, then applied to any sequence by transform.
class PyPreprocessor {
 public:
  // `params_json`: keys of the preprocess section (hgg train --dry-run).
  PyPreprocessor(const hgg::Topology& topology, const std::string& params_json) {
    const auto j = parameters_json(params_json);
    const hgg::PipelineParams p = hgg::apply_config(hgg::PipelineParams{}, {{"preprocess", j}});
    hgg::validate(p.preprocess);
    hgg::validate_topology(topology);
    pre_.emplace(topology, p.preprocess);
  }
  void fit(const std::vector<DoubleArray>& sequences) {
    if (sequences.empty()) throw std::invalid_argument("Preprocessor.fit: no sequences");
    std::vector<hgg::Frames> frames;
    for (std::size_t i = 0; i < sequences.size(); ++i)
      frames.push_back(frames_from(sequences[i], pre_->topology().joint_count(),
                                   fmt::format("Preprocessor.fit: sequence {}", i).c_str()));
    std::vector<const hgg::Frames*> ptrs;
    for (const auto& f : frames) ptrs.push_back(&f);
    py::gil_scoped_release unlocked;
    pre_->fit(ptrs);
  }
  py::dict transform(const DoubleArray& sequence) const {
    if (!pre_->fitted()) throw std::invalid_argument("Preprocessor: call fit first");
    const hgg::Frames f = frames_from(sequence, pre_->topology().joint_count(), "transform");
    return preprocessed_dict(pre_->transform(f), pre_->params().attention);
  }
  int feature_count() const { return pre_->feature_count(); }
  py::dict stats() const {
    if (!pre_->fitted()) throw std::invalid_argument("Preprocessor: call fit first");
    py::dict d;
    d["bone_lengths"] = pre_->stats().bone_lengths;
    d["feature_mean"] = pre_->stats().feature_mean;
    d["feature_scale"] = pre_->stats().feature_scale;
    d["vertical"] = pre_->stats().vertical;
    d["joint_weights"] = pre_->stats().joint_weights;
    return d;
  }

 private:
  std::optional<hgg::Preprocessor> pre_;  // a Preprocessor has no empty state
};

// A fit's report: the library's JSON (to_json), each epoch with its neuron count.
py::dict report_dict(const hgg::TrainingReport& r) {
  py::dict d = from_json(hgg::to_json(r));
  for (const char* layer : {"layer1", "layer2"})
    for (auto epoch : d[layer]["epochs"]) {
      py::dict e = py::reinterpret_borrow<py::dict>(epoch);
      e["neurons"] = e["rows"].cast<int>() * e["cols"].cast<int>();
    }
  return d;
}

}  // namespace

// Pickling (joblib, multiprocessing): every object through a tuple of plain values; a model
// through its model file's bytes, the same bytes Model.save writes.
py::tuple sequence_state(const hgg::Sequence& s) {
  py::array_t<double> frames(
      {static_cast<py::ssize_t>(s.frames.rows()), static_cast<py::ssize_t>(s.frames.cols())});
  if (s.frames.size()) std::memcpy(frames.mutable_data(), s.frames.data(), s.frames.size() * 8);
  return py::make_tuple(s.id, s.label, s.subject, s.repetition, frames, s.source, s.source_frames);
}
hgg::Sequence sequence_from(const py::tuple& t) {
  if (t.size() != 7) throw std::invalid_argument("Sequence: not a pickled hgg.Sequence");
  hgg::Sequence s;
  s.id = t[0].cast<std::string>();
  s.label = t[1].cast<int>();
  s.subject = t[2].cast<int>();
  s.repetition = t[3].cast<int>();
  const auto frames = t[4].cast<py::array_t<double, py::array::c_style | py::array::forcecast>>();
  if (frames.ndim() != 2) throw std::invalid_argument("Sequence: frames must be 2-D");
  s.frames.resize(frames.shape(0), frames.shape(1));
  if (s.frames.size()) std::memcpy(s.frames.data(), frames.data(), s.frames.size() * 8);
  s.source = t[5].cast<std::string>();
  s.source_frames = t[6].cast<std::vector<int>>();
  return s;
}
hgg::Topology topology_from_text(const std::string& text) {
  return hgg::topology_from_json(hgg::parse_json_text(text, "pickled topology"),
                                 "pickled topology");
}

PYBIND11_MODULE(_core, m) {
  m.doc() = "hgg's compiled core; use the hgg package, which wraps it.";
  m.attr("__version__") = HGG_VERSION;  // the CMake project's, as `hgg --version`
  py::register_exception<hgg::DataError>(m, "DataError", PyExc_ValueError);

  py::class_<hgg::Topology>(m, "Topology", "A skeleton: joints, bones and body parts.")
      .def_readonly("name", &hgg::Topology::name)
      .def_readonly("joint_names", &hgg::Topology::joint_names)
      .def_readonly("bones", &hgg::Topology::bones)
      .def_property_readonly("joint_count", &hgg::Topology::joint_count)
      .def_readonly("stomach", &hgg::Topology::stomach,
                    "The ego origin and bone-tree root (0-based)")
      .def_readonly("left_hip", &hgg::Topology::left_hip, "0-based")
      .def_readonly("right_hip", &hgg::Topology::right_hip, "0-based")
      .def_property_readonly("neck", &hgg::upper_reference,
                             "The heading frame's upper torso joint (0-based): the topology's "
                             "'neck', else its ego up joint, else the torso joint farthest up")
      .def_property_readonly(
          "vertical",
          [](const hgg::Topology& t) -> py::object {
            if (!t.has_vertical()) return py::none();
            return py::cast(std::vector<double>(t.vertical.begin(), t.vertical.end()));
          },
          "The world's up direction the topology gives, or None (the heading frame then "
          "estimates it from training frames)")
      .def_property_readonly("parts",
                             [](const hgg::Topology& t) {
                               py::dict d;
                               for (int p = 0; p < hgg::kBodyPartCount; ++p)
                                 d[hgg::body_part_name(static_cast<hgg::BodyPart>(p))] = t.parts[p];
                               return d;
                             })
      .def_property_readonly("json", [](const hgg::Topology& t) { return hgg::topology_json(t); })
      .def(py::pickle([](const hgg::Topology& t) { return py::make_tuple(hgg::topology_json(t)); },
                      [](const py::tuple& t) {
                        if (t.size() != 1) throw std::invalid_argument("not a pickled Topology");
                        return topology_from_text(t[0].cast<std::string>());
                      }))
      .def("__repr__", [](const hgg::Topology& t) {
        return fmt::format("<hgg.Topology {} ({} joints)>", t.name, t.joint_count());
      });
  m.def("read_topology", &hgg::read_topology, py::arg("path"),
        "A topology from its JSON file (the generic format's topology.json).");
  m.def(
      "builtin_topology",
      [](const std::string& name) {
        if (name == "msr") return hgg::msr_topology();
        if (name == "msr-screen") return hgg::msr_screen_topology();
        if (name == "utkinect") return hgg::utkinect_topology();
        if (name == "florence") return hgg::florence_topology();
        throw std::invalid_argument(
            fmt::format("no built-in topology '{}': msr, msr-screen, utkinect or florence", name));
      },
      py::arg("name"), "The topology of a supported dataset.");

  py::class_<hgg::Sequence>(m, "Sequence", "One recorded action.")
      .def_readonly("id", &hgg::Sequence::id)
      .def_readonly("label", &hgg::Sequence::label)
      .def_readonly("subject", &hgg::Sequence::subject)
      .def_readonly("repetition", &hgg::Sequence::repetition)
      .def_readonly("source", &hgg::Sequence::source)
      .def_property_readonly(
          "frames",
          [](py::object self) {
            const auto& s = self.cast<const hgg::Sequence&>();
            return view<double>(s.frames.data(), s.frames.rows(), s.frames.cols(), self);
          },
          "(T, 3J) float64, metres, read-only (copy it to change it)")
      .def(py::pickle(&sequence_state, &sequence_from))
      .def("__repr__", [](const hgg::Sequence& s) {
        return fmt::format("<hgg.Sequence {} label {} subject {}, {} frames>", s.id, s.label,
                           s.subject, s.frames.rows());
      });

  py::class_<PyDataset>(m, "Dataset", "A dataset in memory, cut to a subset.")
      .def_property_readonly("name", [](const PyDataset& d) { return d.data.name; })
      .def_readonly("subset", &PyDataset::subset)
      .def_property_readonly("class_names", [](const PyDataset& d) { return d.data.class_names; })
      .def_property_readonly("topology", [](const PyDataset& d) { return d.data.topology; })
      .def_property_readonly("files_read", [](const PyDataset& d) { return d.data.files_read; })
      .def_property_readonly(
          "sequences",
          [](py::object self) {
            auto& d = self.cast<PyDataset&>();
            py::list out;
            for (auto& s : d.data.sequences)
              out.append(py::cast(&s, py::return_value_policy::reference_internal, self));
            return out;
          })
      .def_property_readonly(
          "drops",
          [](const PyDataset& d) {
            py::list out;
            for (const auto& r : d.data.drops) {
              py::dict x;
              x["kind"] = hgg::drop_kind_name(r.kind);
              x["sequence_id"] = r.sequence_id;
              x["file"] = r.file;
              x["reason"] = r.reason;
              x["frames"] = r.frames;
              x["detail"] = r.detail;
              out.append(x);
            }
            return out;
          },
          "What loading dropped or found unusual, one dict per record.")
      .def(py::pickle(
          [](const PyDataset& d) {
            py::list sequences, drops;
            for (const auto& q : d.data.sequences) sequences.append(sequence_state(q));
            for (const auto& r : d.data.drops)
              drops.append(py::make_tuple(static_cast<int>(r.kind), r.sequence_id, r.file, r.reason,
                                          r.frames, r.detail, r.label));
            return py::make_tuple(d.data.name, hgg::topology_json(d.data.topology),
                                  d.data.file_units, d.data.class_names, sequences, drops,
                                  d.data.files_read, d.subset);
          },
          [](const py::tuple& t) {
            if (t.size() != 8) throw std::invalid_argument("not a pickled hgg.Dataset");
            PyDataset d;
            d.data.name = t[0].cast<std::string>();
            d.data.topology = topology_from_text(t[1].cast<std::string>());
            d.data.file_units = t[2].cast<std::string>();
            d.data.class_names = t[3].cast<std::vector<std::string>>();
            for (const auto& q : t[4].cast<py::list>())
              d.data.sequences.push_back(sequence_from(q.cast<py::tuple>()));
            for (const auto& x : t[5].cast<py::list>()) {
              const auto r = x.cast<py::tuple>();
              hgg::DropRecord rec;
              rec.kind = static_cast<hgg::DropRecord::Kind>(r[0].cast<int>());
              rec.sequence_id = r[1].cast<std::string>();
              rec.file = r[2].cast<std::string>();
              rec.reason = r[3].cast<std::string>();
              rec.frames = r[4].cast<int>();
              rec.detail = r[5].cast<std::string>();
              rec.label = r[6].cast<int>();
              d.data.drops.push_back(std::move(rec));
            }
            d.data.files_read = t[6].cast<int>();
            d.subset = t[7].cast<std::string>();
            return d;
          }))
      .def("__len__", [](const PyDataset& d) { return d.data.sequences.size(); })
      .def("__repr__", [](const PyDataset& d) {
        return fmt::format("<hgg.Dataset {} subset {}: {} sequences, {} classes>", d.data.name,
                           d.subset, d.data.sequences.size(), d.data.class_names.size());
      });

  m.def(
      "load_dataset",
      [](const std::string& name, const fs::path& root, const std::string& subset,
         const std::string& option) {
        PyDataset d;
        {
          py::gil_scoped_release unlocked;
          d.data = hgg::load_dataset({name, root, subset, option});
        }
        d.subset = subset.empty() ? "all" : subset;
        return d;
      },
      py::arg("name"), py::arg("root"), py::arg("subset") = "all", py::arg("option") = "");
  m.def("dataset_names", &hgg::dataset_names);
  m.def(
      "find_data_root",
      [](const std::string& given) { return hgg::find_data_root(given, "data").string(); },
      py::arg("given"),
      "The data directory: `given`, else $HGG_DATA, else ../shared/datasets from the working "
      "directory, then beside the source tree (the CLI's lookup).");

  py::class_<hgg::Fold>(m, "Fold")
      .def_readonly("train", &hgg::Fold::train)
      .def_readonly("test", &hgg::Fold::test)
      .def_readonly("validation", &hgg::Fold::validation)
      .def(py::pickle(
          [](const hgg::Fold& f) { return py::make_tuple(f.train, f.test, f.validation); },
          [](const py::tuple& t) {
            if (t.size() != 3) throw std::invalid_argument("not a pickled hgg.Fold");
            return hgg::Fold{t[0].cast<std::vector<std::string>>(),
                             t[1].cast<std::vector<std::string>>(),
                             t[2].cast<std::vector<std::string>>()};
          }));
  py::class_<hgg::Split>(m, "Split", "Sequence ids per fold: a run's data selection.")
      .def_readonly("dataset", &hgg::Split::dataset)
      .def_readonly("subset", &hgg::Split::subset)
      .def_readonly("protocol", &hgg::Split::protocol)
      .def_readonly("seed", &hgg::Split::seed)
      .def_readonly("folds", &hgg::Split::folds)
      .def(py::pickle(
          [](const hgg::Split& x) {
            return py::make_tuple(x.dataset, x.subset, x.protocol, x.seed, x.folds);
          },
          [](const py::tuple& t) {
            if (t.size() != 5) throw std::invalid_argument("not a pickled hgg.Split");
            return hgg::Split{t[0].cast<std::string>(), t[1].cast<std::string>(),
                              t[2].cast<std::string>(), t[3].cast<std::uint64_t>(),
                              t[4].cast<std::vector<hgg::Fold>>()};
          }))
      .def(
          "write", [](const hgg::Split& s, const fs::path& p) { hgg::write_split(s, p); },
          py::arg("path"));
  m.def(
      "make_split",
      [](const PyDataset& d, const std::string& protocol, std::uint64_t seed) {
        return hgg::make_split(d.data, d.subset, protocol, seed);
      },
      py::arg("dataset"), py::arg("protocol"), py::arg("seed") = 0,
      "The folds of a protocol (protocol_names(): rand25, rand25-cv10, cs, loso, cs-all) on the "
      "dataset's sequences, seeded. Each fold lists train and test sequence ids.");
  m.def("read_split", &hgg::read_split, py::arg("path"),
        "A split written by `hgg split` or Split.write.");
  m.def("protocol_names", &hgg::protocol_names);

  m.def(
      "paper_params_json",
      [](const std::string& dataset, const std::string& subset, const std::string& arch) {
        return hgg::to_json(hgg::paper_params(dataset, subset, hgg::parse_architecture(arch)))
            .dump();
      },
      py::arg("dataset"), py::arg("subset"), py::arg("arch"));
  m.def(
      "apply_params_json",
      [](const std::string& base, const std::string& changes) {
        const auto j = parameters_json(changes);
        hgg::PipelineParams p = hgg::apply_config(params_from(base), j);
        hgg::validate(p);
        return hgg::to_json(p).dump();
      },
      py::arg("base"), py::arg("changes"));

  py::class_<hgg::Prediction>(m, "Prediction")
      .def_readonly("label", &hgg::Prediction::label)
      .def_readonly("name", &hgg::Prediction::name)
      .def_property_readonly("scores",
                             [](const hgg::Prediction& p) {
                               return py::array_t<double>(p.scores.size(), p.scores.data());
                             })
      .def_readonly("frames_used", &hgg::Prediction::frames_used)
      .def_property_readonly(
          "probabilities",
          [](const hgg::Prediction& p) {
            return py::array_t<double>(p.probabilities.size(), p.probabilities.data());
          },
          "the scores as probabilities: calibrated on the training subjects' held-out folds "
          "for a pyramid model, the plain softmax (not calibrated) for gg and som")
      .def(py::pickle(
          [](const hgg::Prediction& p) {
            return py::make_tuple(p.label, p.name, p.scores, p.frames_used, p.probabilities);
          },
          [](const py::tuple& t) {
            if (t.size() != 4 && t.size() != 5)
              throw std::invalid_argument("not a pickled hgg.Prediction");
            return hgg::Prediction{
                t[0].cast<int>(), t[1].cast<std::string>(), t[2].cast<std::vector<double>>(),
                t[3].cast<std::size_t>(),
                t.size() == 5 ? t[4].cast<std::vector<double>>() : std::vector<double>{}};
          }))
      .def("__repr__", [](const hgg::Prediction& p) {
        return fmt::format("<hgg.Prediction {} ({}), {} frames used>", p.label, p.name,
                           p.frames_used);
      });

  py::class_<hgg::Model>(m, "Model", "A trained hierarchical model.")
      .def(py::pickle(
          [](const hgg::Model& mo) { return py::make_tuple(py::bytes(hgg::serialise_model(mo))); },
          [](const py::tuple& t) {
            if (t.size() != 1) throw std::invalid_argument("not a pickled hgg.Model");
            return hgg::deserialise_model(t[0].cast<std::string>(), "pickled model");
          }))
      .def_property_readonly("params_json",
                             [](const hgg::Model& mo) { return hgg::to_json(mo.params).dump(); })
      .def_readonly("topology", &hgg::Model::topology)
      .def_readonly("class_labels", &hgg::Model::class_labels)
      .def_readonly("class_names", &hgg::Model::class_names)
      .def_readonly("k_max", &hgg::Model::k_max)
      .def_property_readonly("architecture",
                             [](const hgg::Model& mo) {
                               return std::string(hgg::architecture_name(mo.params.architecture));
                             })
      .def(
          "predict",
          [](const hgg::Model& mo, const DoubleArray& frames) {
            hgg::Frames f = frames_from(frames, mo.topology.joint_count(), "predict");
            py::gil_scoped_release unlocked;
            return mo.predict(f);
          },
          py::arg("frames"),
          "The class of one sequence: frames of shape (T, 3J) or (T, J, 3), metres, in the "
          "model's topology. Raises ValueError if no frame survives preprocessing.")
      .def(
          "layer_weights",
          [](const hgg::Model& mo, int layer) { return weights_array(layer_of(mo, layer)); },
          py::arg("layer"),
          "Layer 1's or 2's weights, (neurons, features) float32, neuron i at row i of the "
          "grid's row-major order.")
      .def_property_readonly(
          "motion_weights", [](const hgg::Model& mo) { return weights_array(mo.motion_map); },
          "A pyramid model's motion map, (neurons, features) float32 in row-major grid order; "
          "no rows without one (gg, som, or pyramid.motion off).")
      .def_readonly("motion_temperature", &hgg::Model::motion_temperature,
                    "The motion map's absolute tau (0 without one).")
      .def_property_readonly(
          "hand_weights", [](const hgg::Model& mo) { return weights_array(mo.hand_map); },
          "A pyramid model's hand map (pyramid.hand_map: both arms relative to the head, the "
          "left mirrored), (neurons, features) float32 in row-major grid order; no rows without "
          "one.")
      .def_readonly("hand_temperature", &hgg::Model::hand_temperature,
                    "The hand map's absolute tau (0 without one).")
      .def(
          "layer_shape",
          [](const hgg::Model& mo, int layer) {
            const hgg::NeuronGrid& g = layer_of(mo, layer);
            return py::make_tuple(g.rows(), g.cols(), g.dim());
          },
          py::arg("layer"), "(rows, cols, features) of layer 1 or 2.")
      .def(
          "features",
          [](const hgg::Model& mo, const DoubleArray& frames) {
            const hgg::Frames f = frames_from(frames, mo.topology.joint_count(), "features");
            const hgg::Preprocessor pre(mo.topology, mo.params.preprocess, mo.preprocess_stats);
            return preprocessed_dict(pre.transform(f), mo.params.preprocess.attention);
          },
          py::arg("frames"),
          "The model's preprocessing of one sequence, with its training statistics: a dict of "
          "features (kept frames x features), kept_rows (each row's frame in the input) and "
          "attended (the body part, or None without attention).")
      .def(
          "layer1_winners",
          [](const hgg::Model& mo, const DoubleArray& frames) {
            const hgg::Frames f = frames_from(frames, mo.topology.joint_count(), "layer1_winners");
            const std::vector<hgg::Activation> w = mo.layer1_winners(f);
            py::array_t<int> out({static_cast<py::ssize_t>(w.size()), py::ssize_t{2}});
            for (std::size_t i = 0; i < w.size(); ++i) {
              out.mutable_at(i, 0) = w[i].first;
              out.mutable_at(i, 1) = w[i].second;
            }
            return out;
          },
          py::arg("frames"),
          "The trajectory on layer 1: the (row, col) of each kept frame's winning neuron.")
      .def(
          "pattern",
          [](const hgg::Model& mo, const DoubleArray& frames) {
            const hgg::Frames f = frames_from(frames, mo.topology.joint_count(), "pattern");
            const std::vector<float> p = mo.pattern(f);
            return py::array_t<float>(p.size(), p.data());
          },
          py::arg("frames"),
          "The ordered vector of one sequence (2 K_max values): layer 2's input (gg, som).")
      .def(
          "pyramid_pattern",
          [](const hgg::Model& mo, const DoubleArray& frames) {
            const hgg::Frames f = frames_from(frames, mo.topology.joint_count(), "pyramid_pattern");
            const std::vector<double> p = mo.pyramid_pattern(f);
            return py::array_t<double>(p.size(), p.data());
          },
          py::arg("frames"),
          "The read-out's input of a pyramid model: each frame's soft activity over layer 1, "
          "averaged over the temporal pyramid's segments (segments x neurons values).")
      .def(
          "layer2_activity",
          [](const hgg::Model& mo, const FloatArray& pattern) {
            if (pattern.ndim() != 1)
              throw std::invalid_argument("layer2_activity: expected a 1-D pattern");
            const std::vector<float> p(pattern.data(), pattern.data() + pattern.size());
            const std::vector<double> a = mo.layer2_activity(p);
            return py::array_t<double>(a.size(), a.data());
          },
          py::arg("pattern"),
          "Layer 2's activity map for a pattern, one value in (0, 1] per neuron (max 1): the "
          "labeller's input.")
      .def(
          "save", [](const hgg::Model& mo, const fs::path& p) { hgg::save_model(mo, p); },
          py::arg("path"),
          "Writes the model file (atomically), readable by load_model, hgg eval and hgg predict.")
      .def("__repr__", [](const hgg::Model& mo) {
        return fmt::format("<hgg.Model {}: layer 1 {}x{}, layer 2 {}x{}, {} classes>",
                           hgg::architecture_name(mo.params.architecture), mo.layer1.rows(),
                           mo.layer1.cols(), mo.layer2.rows(), mo.layer2.cols(),
                           mo.class_names.size());
      });
  py::class_<hgg::StreamRecogniser>(
      m, "StreamRecogniser",
      "Online recognition of an unsegmented stream with a pyramid model, one frame at a time "
      "(docs/STREAMING.md): the decisions of `hgg stream`, frame for frame.")
      .def(py::init([](const hgg::Model& model, std::vector<int> windows, int stride,
                       int min_frames, double none_threshold, std::string none_class,
                       int segment_shift, int size_horizon, bool relabel, double confident,
                       double shift_fraction, double none_weight) {
             hgg::StreamParams p;
             p.windows = std::move(windows);
             p.stride = stride;
             p.min_frames = min_frames;
             p.none_threshold = none_threshold;
             p.none_class = std::move(none_class);
             p.segment_shift = segment_shift;
             p.size_horizon = size_horizon;
             p.relabel = relabel;
             p.confident = confident;
             p.shift_fraction = shift_fraction;
             p.none_weight = none_weight;
             return std::make_unique<hgg::StreamRecogniser>(model, p);
           }),
           py::arg("model"), py::arg("windows") = std::vector<int>{},
           py::arg("stride") = hgg::StreamParams{}.stride,
           py::arg("min_frames") = hgg::StreamParams{}.min_frames,
           py::arg("none_threshold") = hgg::StreamParams{}.none_threshold,
           py::arg("none_class") = hgg::StreamParams{}.none_class,
           py::arg("segment_shift") = hgg::StreamParams{}.segment_shift,
           py::arg("size_horizon") = hgg::StreamParams{}.size_horizon,
           py::arg("relabel") = hgg::StreamParams{}.relabel,
           py::arg("confident") = hgg::StreamParams{}.confident,
           py::arg("shift_fraction") = hgg::StreamParams{}.shift_fraction,
           py::arg("none_weight") = hgg::StreamParams{}.none_weight,
           py::keep_alive<1, 2>(),  // the recogniser reads the model it was given
           "Requires a pyramid model; the parameters are hgg stream's (windows empty: the "
           "model's training length percentiles 10, 25 and 50).")
      .def(
          "push",
          [](hgg::StreamRecogniser& r, const DoubleArray& frame) {
            if (frame.ndim() != 1 && frame.ndim() != 2)
              throw std::invalid_argument("push: one frame, of shape (3J,) or (J, 3)");
            return r.push(frame.data(), static_cast<std::size_t>(frame.size()));
          },
          py::arg("frame"),
          "One frame, (3J,) or (J, 3) metres; NaN, all-zero and sentinel frames are dropped (a "
          "decision marked dropped). Returns the decisions that became final: they come "
          "motion_lag frames late; finish() gives the rest.")
      .def(
          "push_many",
          [](hgg::StreamRecogniser& r, const DoubleArray& frames) {
            std::vector<hgg::StreamDecision> out;
            if (frames.ndim() < 2)
              throw std::invalid_argument("push_many: frames of shape (T, 3J) or (T, J, 3)");
            const auto rows = static_cast<std::size_t>(frames.shape(0));
            const std::size_t per = rows > 0 ? static_cast<std::size_t>(frames.size()) / rows : 0;
            py::gil_scoped_release unlocked;
            for (std::size_t t = 0; t < rows; ++t) {
              auto d = r.push(frames.data() + t * per, per);
              out.insert(out.end(), d.begin(), d.end());
            }
            return out;
          },
          py::arg("frames"), "push() for each frame of a (T, 3J) or (T, J, 3) array, in order.")
      .def("finish", &hgg::StreamRecogniser::finish,
           "The end of the stream: the remaining decisions; the open action is closed and the "
           "recogniser starts afresh.")
      .def("take_segments", &hgg::StreamRecogniser::take_segments,
           "The actions closed since the last call, each once.")
      .def_property_readonly("windows", &hgg::StreamRecogniser::windows)
      .def_property_readonly("frames_seen", &hgg::StreamRecogniser::frames_seen);
  py::class_<hgg::StreamDecision>(m, "StreamDecision")
      .def_readonly("frame", &hgg::StreamDecision::frame)
      .def_readonly("label", &hgg::StreamDecision::label, "dataset label, -1 for none")
      .def_readonly("name", &hgg::StreamDecision::name)
      .def_readonly("score", &hgg::StreamDecision::score)
      .def_readonly("dropped", &hgg::StreamDecision::dropped)
      .def("__repr__", [](const hgg::StreamDecision& d) {
        return fmt::format("<hgg.StreamDecision frame {}: {} ({:.3f}){}>", d.frame, d.name, d.score,
                           d.dropped ? ", dropped" : "");
      });
  py::class_<hgg::StreamSegment>(m, "StreamSegment")
      .def_readonly("start", &hgg::StreamSegment::start)
      .def_readonly("end", &hgg::StreamSegment::end, "inclusive")
      .def_readonly("label", &hgg::StreamSegment::label)
      .def_readonly("name", &hgg::StreamSegment::name)
      .def_readonly("score", &hgg::StreamSegment::score)
      .def("__repr__", [](const hgg::StreamSegment& s) {
        return fmt::format("<hgg.StreamSegment {}-{}: {} ({:.3f})>", s.start, s.end, s.name,
                           s.score);
      });
  m.def(
      "load_model", [](const fs::path& p) { return hgg::load_model(p); }, py::arg("path"),
      "A model file from Model.save or hgg train. Raises DataError naming the file if it is not "
      "one, or is truncated or corrupted.");

  py::class_<PyPreprocessor>(
      m, "Preprocessor",
      "The label-free preprocessing chain: body frame (ego, heading or camera), scaling, "
      "attention, dynamics, standardisation.")
      .def(py::init<const hgg::Topology&, const std::string&>(), py::arg("topology"),
           py::arg("params_json"))
      .def("fit", &PyPreprocessor::fit, py::arg("sequences"),
           "Learns bone lengths (and standardisation statistics) from training sequences only.")
      .def("transform", &PyPreprocessor::transform, py::arg("frames"),
           "One sequence preprocessed: a dict of features, kept_rows and attended.")
      .def_property_readonly("feature_count", &PyPreprocessor::feature_count)
      .def_property_readonly("stats", &PyPreprocessor::stats);

  py::class_<PyGrowingGrid>(m, "GrowingGrid",
                            "One growing grid (Fritzke) over the rows of a matrix: layers 1 and 2 "
                            "of the model, on their own.")
      .def(py::init<const std::string&, std::uint64_t>(), py::arg("params_json"),
           py::arg("seed") = 0)
      .def(py::pickle([](const PyGrowingGrid& g) { return g.state(); },
                      [](const py::tuple& t) { return PyGrowingGrid::from_state(t); }))
      .def("fit", &PyGrowingGrid::fit, py::arg("x"), py::arg("progress") = py::none(),
           "Trains from a fresh 2x2 grid on the rows of x, (rows, features); float32 inside.")
      .def_property_readonly(
          "shape",
          [](const PyGrowingGrid& g) { return py::make_tuple(g.grid().rows(), g.grid().cols()); })
      .def_property_readonly(
          "weights",
          [](const PyGrowingGrid& g) {
            const hgg::NeuronGrid& n = g.grid();
            const std::vector<float> w = n.weights();
            py::array_t<float> out({static_cast<py::ssize_t>(n.rows()),
                                    static_cast<py::ssize_t>(n.cols()),
                                    static_cast<py::ssize_t>(n.dim())});
            std::copy(w.begin(), w.end(), out.mutable_data());
            return out;
          },
          "(rows, cols, features) float32")
      .def_property_readonly("stats",
                             [](const PyGrowingGrid& g) { return epochs_list(g.model().stats()); })
      .def_property_readonly("growth_epochs", &PyGrowingGrid::growth_epochs)
      .def(
          "winners",
          [](const PyGrowingGrid& g, const FloatArray& x) {
            const hgg::NeuronGrid& n = g.grid();
            if (x.ndim() != 2 || x.shape(1) != n.dim())
              throw std::invalid_argument(
                  fmt::format("GrowingGrid.winners: expected (rows, {}) inputs", n.dim()));
            const auto rows = static_cast<std::size_t>(x.shape(0));
            std::vector<hgg::Winner> w(rows);
            {
              py::gil_scoped_release unlocked;
              n.winners(x.data(), rows, w.data());
            }
            py::array_t<std::int64_t> out(static_cast<py::ssize_t>(rows));
            for (std::size_t r = 0; r < rows; ++r) out.mutable_data()[r] = w[r].index;
            return out;
          },
          py::arg("x"), "The winning neuron of each row (index into the row-major grid).");

  m.def(
      "fit_sequences",
      [](const std::string& params_json, const PyDataset& d,
         const std::optional<std::vector<std::string>>& ids, py::object progress) {
        const hgg::PipelineParams params = params_from(params_json);
        std::vector<const hgg::Sequence*> chosen;
        if (!ids) {  // None: every sequence
          for (const auto& s : d.data.sequences) chosen.push_back(&s);
        } else {
          chosen = hgg::select(d.data, *ids);
        }
        if (chosen.empty()) throw std::invalid_argument("fit: no training sequences");
        std::vector<hgg::LabelledFrames> training;
        for (const auto* s : chosen) training.push_back({&s->frames, s->label, s->subject});
        hgg::TrainingReport report;
        hgg::Model model;
        {
          py::gil_scoped_release unlocked;
          model = hgg::fit_model(params, d.data.topology, training, d.data.class_names,
                                 python_progress(progress), &report);
        }
        return py::make_tuple(std::move(model), report_dict(report));
      },
      py::arg("params_json"), py::arg("dataset"), py::arg("ids"), py::arg("progress") = py::none());
  m.def(
      "fit_arrays",
      [](const std::string& params_json, const hgg::Topology& topology,
         const std::vector<DoubleArray>& sequences, const std::vector<int>& labels,
         const std::vector<std::string>& class_names, py::object progress,
         const std::vector<int>& subjects) {
        const hgg::PipelineParams params = params_from(params_json);
        hgg::validate_topology(topology);
        if (sequences.size() != labels.size())
          throw std::invalid_argument(
              fmt::format("fit: {} sequences but {} labels", sequences.size(), labels.size()));
        if (!subjects.empty() && subjects.size() != labels.size())
          throw std::invalid_argument(
              fmt::format("fit: {} sequences but {} subjects", sequences.size(), subjects.size()));
        if (sequences.empty()) throw std::invalid_argument("fit: no training sequences");
        std::vector<hgg::Frames> frames;
        frames.reserve(sequences.size());
        for (std::size_t i = 0; i < sequences.size(); ++i) {
          if (labels[i] < 0 || labels[i] >= static_cast<int>(class_names.size()))
            throw std::invalid_argument(
                fmt::format("fit: sequence {} has label {}, outside the {} class names", i,
                            labels[i], class_names.size()));
          frames.push_back(frames_from(sequences[i], topology.joint_count(),
                                       fmt::format("fit: sequence {}", i).c_str()));
        }
        std::vector<hgg::LabelledFrames> training;
        for (std::size_t i = 0; i < frames.size(); ++i)
          training.push_back({&frames[i], labels[i], subjects.empty() ? -1 : subjects[i]});
        hgg::TrainingReport report;
        hgg::Model model;
        {
          py::gil_scoped_release unlocked;
          model = hgg::fit_model(params, topology, training, class_names, python_progress(progress),
                                 &report);
        }
        return py::make_tuple(std::move(model), report_dict(report));
      },
      py::arg("params_json"), py::arg("topology"), py::arg("sequences"), py::arg("labels"),
      py::arg("class_names"), py::arg("progress") = py::none(),
      py::arg("subjects") = std::vector<int>{});
}
