// The Python module `wmscene` (pybind11): thin calls of the library (docs/python.md).
// Frames are BGR uint8 numpy arrays (height x width x 3), as cv2 gives them; a C-contiguous
// one is read in place. Bad input raises ValueError with the library's one-line message
// (util::InputError), a stop signal KeyboardInterrupt, other failures RuntimeError. The GIL is
// released while features are extracted and frames processed.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "eval/cli_options.hpp"
#include "eval/conditions.hpp"
#include "eval/evaluate.hpp"
#include "features/extract.hpp"
#include "features/keypoints.hpp"
#include "features/features_file.hpp"
#include "io/image.hpp"
#include "model/model.hpp"
#include "pipeline/builder.hpp"
#include "pipeline/cli_options.hpp"
#include "pipeline/runtime.hpp"
#include "util/error.hpp"
#include "util/log.hpp"

namespace py = pybind11;
using namespace wmscene;

namespace {

// A std::vector handed to numpy without a copy: the array owns the vector through a capsule.
template <class T>
py::array_t<T> share(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<T>(std::move(v));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owned->data(), free_when_done);
}

// A frame argument as a cv::Mat over the array's memory (copied only when not C-contiguous).
// ValueError (through InputError) for anything but an H x W x 3 uint8 array.
struct FrameView {
  py::array array;  // keeps the memory alive
  cv::Mat mat;
};

FrameView frame_view(const py::handle& obj, const std::string& what) {
  if (!py::isinstance<py::array>(obj))
    throw util::InputError(what + ": expected a numpy array (BGR uint8, height x width x 3), not " +
                           std::string(py::str(obj.get_type().attr("__name__"))));
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<uint8_t>()))
    throw util::InputError(what + ": dtype must be uint8 (8-bit BGR), not " + std::string(py::str(a.dtype())));
  if (a.ndim() != 3 || a.shape(2) != 3) {
    std::string shape;
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? " x " : "") + std::to_string(a.shape(i));
    throw util::InputError(what + ": expected height x width x 3 (BGR), not " + (shape.empty() ? "a scalar" : shape));
  }
  FrameView v;
  v.array = py::array_t<uint8_t, py::array::c_style>::ensure(a);
  if (!v.array) throw util::InputError(what + ": cannot read the array");
  v.mat = cv::Mat(static_cast<int>(v.array.shape(0)), static_cast<int>(v.array.shape(1)), CV_8UC3,
                  const_cast<void*>(v.array.data()));
  return v;
}

// An 8-bit BGR image as a new H x W x 3 uint8 array (a copy).
py::array_t<uint8_t> bgr_array(const cv::Mat& img) {
  py::array_t<uint8_t> out({img.rows, img.cols, 3});
  img.copyTo(cv::Mat(img.rows, img.cols, CV_8UC3, out.mutable_data()));
  return out;
}

// FeatureParams from keyword arguments (the names of build-model's options, '_' for '-').
features::FeatureParams feature_params(features::FeatureParams p, const py::kwargs& kw, std::string* device,
                                       std::vector<std::string>* used) {
  for (auto item : kw) {
    const std::string k = py::str(item.first);
    const py::handle v = item.second;
    bool known = true;
    if (k == "units") p.units = v.cast<std::string>();
    else if (k == "keypoints") p.keypoints = v.cast<int>();
    else if (k == "keypoint_side") p.keypoint_side = v.cast<int>();
    else if (k == "fast_threshold") p.fast_threshold = v.cast<int>();
    else if (k == "orb_levels") p.orb_levels = v.cast<int>();
    else if (k == "orb_scale") p.orb_scale = v.cast<double>();
    else if (k == "window") p.window = v.cast<int>();
    else if (k == "shift") p.shift = v.cast<int>();
    else if (k == "bins") features::parse_bins(v.cast<std::string>(), p);
    else if (k == "achromatic") p.achromatic = v.cast<bool>();
    else if (k == "colour_norm") p.colour_norm = v.cast<std::string>();
    else if (k == "segments") p.segments = v.cast<std::string>();
    else if (k == "segment_k") p.segment.k = v.cast<double>();
    else if (k == "segment_sigma") p.segment.sigma = v.cast<double>();
    else if (k == "segment_min") p.segment.min_size = v.cast<int>();
    else if (k == "segment_scale") p.segment.scale = v.cast<int>();
    else if (k == "segment_pool") p.segment.pool = v.cast<std::string>();
    else if (k == "gabor_set") p.gabor_set = v.cast<int>();
    else if (k == "gradient") p.gradient.kind = v.cast<std::string>();
    else if (k == "gradient_cells") p.gradient.cells = v.cast<int>();
    else if (k == "gradient_bins") p.gradient.bins = v.cast<int>();
    else if (k == "gradient_patch") p.gradient.patch = v.cast<int>();
    else if (k == "gradient_weight") p.gradient.weight = v.cast<double>();
    else if (k == "gradient_floor") p.gradient.floor = v.cast<double>();
    else if (k == "device" && device) *device = v.cast<std::string>();
    else known = false;
    if (known && used) used->push_back(k);
    else if (!known && !used) throw util::InputError(k + ": not a feature parameter (units, keypoints, window, shift, bins, achromatic, colour_norm, segments, segment_k, segment_sigma, segment_min, segment_scale, segment_pool, gabor_set, gradient, gradient_cells, gradient_bins, gradient_patch, gradient_weight, gradient_floor, device)");
  }
  p.Check();
  return p;
}

// (indptr, indices, values) and texture (windows x T) of a frame's features.
py::tuple features_tuple(features::FrameFeatures&& f) {
  features::FeatureSet& s = f.set;
  const auto rows = static_cast<py::ssize_t>(s.rows());
  std::vector<float> values(s.hist_counts.size());
  for (size_t k = 0; k < values.size(); ++k) values[k] = s.hist_value(k);
  const auto nnz = static_cast<py::ssize_t>(values.size());
  py::tuple hist = py::make_tuple(share(std::move(s.hist_indptr), {rows + 1}), share(std::move(s.hist_indices), {nnz}),
                                  share(std::move(values), {nnz}));
  return py::make_tuple(hist, share(std::move(s.texture), {rows, static_cast<py::ssize_t>(s.texture_dims)}));
}

// One extractor per parameters and device, kept for the next call (an OpenCL extractor
// builds its kernels once); calls on the same extractor run one after the other.
struct CachedExtractor {
  std::mutex mutex;
  features::Extractor extractor;
  CachedExtractor(const features::FeatureParams& p, const std::string& device)
      : extractor(p, features::DeviceSpec::parse(device)) {}
};

std::shared_ptr<CachedExtractor> cached_extractor(const features::FeatureParams& p, const std::string& device) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<CachedExtractor>> cache;
  const std::string key = p.describe() + "|" + std::to_string(p.h_bins) + "x" + std::to_string(p.s_bins) + "x" +
                          std::to_string(p.v_bins) + "|" + std::to_string(p.achromatic) + "|" + p.colour_norm + "|" +
                          std::to_string(p.gabor_set) + "|" + p.radius_rule + "|" + p.border + "|" + p.texture_norm +
                          "|" + device;
  std::lock_guard<std::mutex> lock(mutex);
  auto& entry = cache[key];
  if (!entry) entry = std::make_shared<CachedExtractor>(p, device);
  return entry;
}

py::object to_python(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null: return py::none();
    case nlohmann::json::value_t::boolean: return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer: return py::int_(j.get<int64_t>());
    case nlohmann::json::value_t::number_unsigned: return py::int_(j.get<uint64_t>());
    case nlohmann::json::value_t::number_float: return py::float_(j.get<double>());
    case nlohmann::json::value_t::string: return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list l;
      for (const auto& e : j) l.append(to_python(e));
      return std::move(l);
    }
    case nlohmann::json::value_t::object: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return std::move(d);
    }
    default: return py::none();
  }
}

py::dict params_dict(const features::FeatureParams& p) {
  py::dict d;
  d["units"] = p.units;
  if (p.keypoint_units()) {
    d["keypoints"] = p.keypoints;
    d["keypoint_side"] = p.keypoint_side;
    d["fast_threshold"] = p.fast_threshold;
    d["orb_levels"] = p.orb_levels;
    d["orb_scale"] = p.orb_scale;
  }
  d["window"] = p.window, d["shift"] = p.shift;
  d["bins"] = std::to_string(p.h_bins) + "x" + std::to_string(p.s_bins) + "x" + std::to_string(p.v_bins);
  d["achromatic"] = p.achromatic, d["colour_norm"] = p.colour_norm, d["gabor_set"] = p.gabor_set;
  d["segments"] = p.segments;
  if (p.segments != "none")
    d["segment_k"] = p.segment.k, d["segment_sigma"] = p.segment.sigma, d["segment_min"] = p.segment.min_size,
    d["segment_scale"] = p.segment.scale, d["segment_pool"] = p.segment.pool;
  d["gradient"] = p.gradient.kind;
  if (p.gradient.kind != "none")
    d["gradient_cells"] = p.gradient.cells, d["gradient_bins"] = p.gradient.bins, d["gradient_patch"] = p.gradient.patch,
    d["gradient_weight"] = p.gradient.weight, d["gradient_floor"] = p.gradient.floor;
  d["radius_rule"] = p.radius_rule, d["border"] = p.border, d["texture_norm"] = p.texture_norm;
  d["texture_dims"] = p.texture_dims(), d["dims"] = p.dims();
  return d;
}

// A loaded model, shared by the Runtimes made from it (each takes its own copy of the WM).
struct PyModel {
  std::shared_ptr<const model::Model> m;
};

class PyRuntime {
 public:
  PyRuntime(const PyModel& model, const pipeline::RuntimeOptions& o) : rt_(model::Model(*model.m), o) {}
  py::dict process(const py::handle& frame, const std::string& source, std::optional<bool> label) {
    FrameView v = frame_view(frame, source);
    {
      py::gil_scoped_release nogil;
      last_ = rt_.process(v.mat, source, label);
      json_ = rt_.to_json(last_);
    }
    return to_python(json_);
  }
  py::array overlay(const py::handle& frame) {
    FrameView v = frame_view(frame, last_.source);
    cv::Mat img;
    {
      py::gil_scoped_release nogil;
      img = rt_.overlay(v.mat, last_);
    }
    return bgr_array(img);
  }
  pipeline::Runtime rt_;
  pipeline::FrameResult last_;
  nlohmann::json json_;
};

}  // namespace

PYBIND11_MODULE(wmscene, mod) {
  mod.doc() = "wmscene: landmark-based scene recognition (docs/python.md)";
  mod.attr("__version__") = WMSCENE_VERSION;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const util::Interrupted& e) {
      PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
    } catch (const util::InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const util::Error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  mod.def("set_log_level", &util::set_log_level, py::arg("level"), "quiet, info or debug (the library's messages on stderr)");

  mod.def(
      "extract_features",
      [](const py::handle& frame, const py::kwargs& kw) {
        std::string device = "auto";
        const features::FeatureParams library_defaults;  // named: GCC 12 warns of a temporary's strings
        const features::FeatureParams p = feature_params(library_defaults, kw, &device, nullptr);
        FrameView v = frame_view(frame, "frame");
        features::FrameFeatures f;
        {
          py::gil_scoped_release nogil;
          const std::shared_ptr<CachedExtractor> ex = cached_extractor(p, device);
          std::lock_guard<std::mutex> lock(ex->mutex);
          f = ex->extractor.extract(v.mat, "frame");
        }
        return features_tuple(std::move(f));
      },
      py::arg("frame"),
      "Features of a BGR uint8 frame: ((indptr, indices, values), texture), the colour histograms as CSR "
      "(one row per window in grid order; values = count / N^2) and the texture as windows x T. Keywords: "
      "window, shift, bins ('100x10x10'), achromatic, colour_norm, segments, segment_k, segment_sigma, segment_min, segment_scale, segment_pool, gabor_set, gradient (none|hog), gradient_cells, gradient_bins, gradient_patch, gradient_weight, gradient_floor, device (auto|opencl|opencl:N|scalar).");

  mod.def(
      "keypoints",
      [](const py::handle& frame, int keypoints, int keypoint_side, int fast_threshold, int orb_levels, double orb_scale) {
        features::FeatureParams p;
        p.units = "orb";
        p.keypoints = keypoints;
        p.keypoint_side = keypoint_side;
        p.fast_threshold = fast_threshold;
        p.orb_levels = orb_levels;
        p.orb_scale = orb_scale;
        p.Check();
        FrameView v = frame_view(frame, "frame");
        features::FrameFeatures f;
        {
          py::gil_scoped_release nogil;
          f = features::extract_keypoints(v.mat, p);
        }
        const std::vector<features::OrbBits> bits = features::pack_bits(f.set, "keypoints");
        const auto n = static_cast<py::ssize_t>(bits.size());
        py::array_t<float> points({n, py::ssize_t(2)});
        py::array_t<uint8_t> desc({n, py::ssize_t(features::FeatureParams::kOrbBits / 8)});
        auto pt = points.mutable_unchecked<2>();
        auto d = desc.mutable_unchecked<2>();
        for (py::ssize_t r = 0; r < n; ++r) {
          pt(r, 0) = f.points[size_t(2 * r)];
          pt(r, 1) = f.points[size_t(2 * r + 1)];
          for (int byte = 0; byte < features::FeatureParams::kOrbBits / 8; ++byte)
            d(r, byte) = static_cast<uint8_t>(bits[size_t(r)][size_t(byte / 8)] >> (8 * (byte % 8)));
        }
        return py::make_tuple(points, desc);
      },
      py::arg("frame"), py::arg("keypoints") = 500, py::arg("keypoint_side") = features::kDefaultKeypointSide,
      py::arg("fast_threshold") = features::kDefaultFastThreshold, py::arg("orb_levels") = features::kDefaultOrbLevels,
      py::arg("orb_scale") = features::kDefaultOrbScale,
      "The keypoint units of a BGR uint8 frame (units='orb'; a frame whose longer side is above keypoint_side is "
      "detected on its reduction to it, 0: as it is; fast_threshold: FAST's corner threshold in grey levels; orb_levels, orb_scale: ORB's scale pyramid): (points, descriptors), the keypoints' x, y in "
      "pixels (n x 2, float32) and their ORB descriptors (n x 32, uint8; bit b is bit b % 8 of byte b / 8), in "
      "the order of the rows extract_features(frame, units='orb') gives.");

  mod.def(
      "read_features",
      [](const std::string& path) { return features_tuple(features::read_features_file(path)); }, py::arg("path"),
      "A features file of `build-model features`, in the form of extract_features.");

  mod.def(
      "load_image",
      [](const std::string& path) {
        const cv::Mat img = features::to_bgr8(io::load_image(path), path);
        return bgr_array(img);
      },
      py::arg("path"), "An image file as the runtime reads it, as a BGR uint8 array.");

  mod.def(
      "apply_condition",
      [](const py::handle& frame, const std::string& condition, uint64_t seed) {
        const eval::Condition c = eval::Condition::parse(condition);
        FrameView v = frame_view(frame, "frame");
        cv::Mat img;
        {
          py::gil_scoped_release nogil;
          img = eval::apply_condition(v.mat, c, seed);
        }
        return bgr_array(img);
      },
      py::arg("frame"), py::arg("condition"), py::arg("seed") = 1,
      "A BGR uint8 frame under an imaging condition, as make-conditions writes it (none, dark, dark3, bright, "
      "blur, noise, warm, gain=G, gamma=E, blur=S, noise=S; seed: the noise's).");

  mod.def(
      "make_conditions",
      [](const std::string& labels, const std::string& out, const std::vector<std::string>& conditions,
         const std::string& rows, uint64_t seed) {
        std::vector<eval::Condition> cs;
        for (const auto& n : conditions.empty() ? eval::standard_conditions() : conditions)
          cs.push_back(eval::Condition::parse(n));
        const eval::RowSelection r = eval::parse_rows(rows);
        py::dict written;
        for (const auto& c : cs) {
          eval::ConditionSetResult res;
          {
            py::gil_scoped_release nogil;
            res = eval::write_condition_set(labels, out, c, r, seed);
          }
          written[py::str(c.name)] = res.labels_csv;
        }
        return written;
      },
      py::arg("labels"), py::arg("out"), py::arg("conditions") = std::vector<std::string>{}, py::arg("rows") = "all",
      py::arg("seed") = 1,
      "make-conditions: the frames of a label CSV under each condition (default: the six of the robustness "
      "protocol) into OUT/<condition>/ with a labels.csv; rows all, odd or even. Returns {condition: labels.csv}.");

  py::class_<PyModel>(mod, "Model", "A wmscene model (load_model)")
      .def_property_readonly("params", [](const PyModel& m) { return params_dict(m.m->params); })
      .def_property_readonly("percepts",
                             [](const PyModel& m) {
                               py::list l;
                               for (const auto& p : m.m->percepts) {
                                 py::dict d;
                                 d["id"] = p.id, d["name"] = p.name, d["size"] = p.size;
                                 d["colour_bgr"] = py::make_tuple(p.bgr[0], p.bgr[1], p.bgr[2]);
                                 l.append(d);
                               }
                               return l;
                             })
      .def_property_readonly("classifiers",
                             [](const PyModel& m) {
                               const model::Model& x = *m.m;
                               py::dict d;
                               d["wm_size"] = x.voter ? py::object(py::int_(x.voter->wm().options().capacity)) : py::object(py::none());
                               d["perceptron"] = x.perceptron.has_value(), d["svm"] = x.svm.has_value();
                               d["target_column"] = x.target_column, d["baseline_input"] = x.baseline_input;
                               d["chunks"] = x.chunks.merge_percepts ? "percepts" : "blobs";
                               d["connectivity"] = x.chunks.connectivity, d["min_blob_size"] = x.chunks.min_blob_size;
                               d["max_chunks"] = x.chunks.max_chunks;
                               return d;
                             })
      .def_property_readonly("database_rows", [](const PyModel& m) { return m.m->database_rows(); })
      .def_property_readonly("training_files", [](const PyModel& m) { return m.m->provenance.files; })
      .def("save", [](const PyModel& m, const std::string& path) { model::save_model(*m.m, path); }, py::arg("path"))
      .def("__repr__", [](const PyModel& m) {
        return "<wmscene.Model " + std::to_string(m.m->percepts.size()) + " percepts, " + m.m->params.describe() + ">";
      });

  mod.def(
      "load_model", [](const std::string& path) { return PyModel{std::make_shared<model::Model>(model::load_model(path))}; },
      py::arg("path"), "Loads and validates a model file (HDF5).");

  py::class_<PyRuntime>(mod, "Runtime", "The runtime: process(frame) -> the JSON Lines row of the frame as a dict")
      .def(py::init([](const PyModel& m, const std::string& device, bool learn, int wm_size, double epsilon, int threads) {
             pipeline::RuntimeOptions o;
             o.perceive.device = device;
             o.learn = learn;
             o.wm_size = wm_size;
             o.epsilon = epsilon;
             o.perceive.threads = threads;
             return std::make_unique<PyRuntime>(m, o);
           }),
           py::arg("model"), py::kw_only(), py::arg("device") = "auto", py::arg("learn") = false, py::arg("wm_size") = 0,
           py::arg("epsilon") = -1.0, py::arg("threads") = 2,
           "Chunks are made as the model's classifiers were trained (as the runtime executable without chunk options).")
      .def("process", &PyRuntime::process, py::arg("frame"), py::arg("source") = "frame", py::arg("label") = py::none(),
           "One frame: a dict with the keys of a JSON Lines row (frame, source, decision, votes, chunks, wm, ms, ...); "
           "label (True / False), when given, is the frame's truth (the reward when learning).")
      .def("feedback", [](PyRuntime& r, bool label) { r.rt_.feedback(label); }, py::arg("label"),
           "The truth of the last frame (processed without a label): its reward trains a learning runtime.")
      .def("overlay", &PyRuntime::overlay, py::arg("frame"), "The last processed frame's overlay (BGR uint8).")
      .def_property_readonly("device", [](const PyRuntime& r) { return r.rt_.device_name(); })
      .def("save_model", [](PyRuntime& r, const std::string& path) { model::save_model(r.rt_.model(), path); },
           py::arg("path"), "Writes the model with the runtime's current WM (atomic).");

  mod.def(
      "build_model",
      [](const std::string& images, const std::string& out, const py::kwargs& kw) {
        pipeline::BuildOptions o;
        o.images = images;
        o.out = out;
        std::vector<std::string> used;
        o.params.units = pipeline::kDefaultUnits;  // as build-model
        o.params = feature_params(o.params, kw, &o.device, &used);
        pipeline::refuse_window_options(o.params, [&kw](std::string opt) {
          opt = opt.substr(2);
          std::replace(opt.begin(), opt.end(), '-', '_');
          return kw.contains(opt);
        });
        for (auto item : kw) {
          const std::string k = py::str(item.first);
          const py::handle v = item.second;
          if (std::find(used.begin(), used.end(), k) != used.end()) continue;
          if (k == "seed") o.seed = v.cast<uint64_t>();
          else if (k == "keyframes") o.keyframes = v.cast<std::string>();
          else if (k == "features_cache") o.features_cache = v.cast<std::string>();
          else if (k == "threads") o.threads = v.cast<int>();
          else if (k == "clusters") o.cluster.clusters = v.cast<int>();
          else if (k == "min_cluster_size") o.cluster.min_cluster_size = v.cast<double>();
          else if (k == "min_cluster_rows") o.cluster.min_cluster_rows = v.cast<int>();
          else if (k == "labels") o.classifiers.labels_csv = v.cast<std::string>();
          else if (k == "target") o.classifiers.target_column = v.cast<std::string>();
          else if (k == "wm_size") o.classifiers.wm_size = v.cast<int>();
          else if (k == "epsilon") o.classifiers.epsilon = v.cast<double>();
          else if (k == "wm_mode") o.classifiers.wm_mode = v.cast<std::string>();
          else if (k == "wm_test_prior")  // a number, or "off" / None
            o.classifiers.wm_test_prior = v.is_none() ? std::numeric_limits<double>::quiet_NaN()
                                          : py::isinstance<py::str>(v) ? pipeline::parse_test_prior(v.cast<std::string>())
                                                                       : v.cast<double>();
          else if (k == "wm_vote_rule") o.classifiers.wm_vote_rule = v.cast<std::string>();
          else if (k == "wm_full_information") o.classifiers.wm_full_information = v.cast<bool>();
          else if (k == "wm_threshold") o.classifiers.wm_threshold = v.cast<std::string>();
          else if (k == "baseline_threshold") o.classifiers.baseline_threshold = v.cast<std::string>();
          else if (k == "wm_solver") o.classifiers.wm_solver = v.cast<std::string>();
          else if (k == "wm_ridge") o.classifiers.wm_ridge = v.cast<double>();
          else if (k == "wm_mean") o.classifiers.wm_mean = v.cast<std::string>();
          else if (k == "svm_c") o.classifiers.svm_c = v.cast<double>();
          else if (k == "min_blob_size") o.perceive.blobs.min_blob_size = v.cast<int>();
          else if (k == "max_chunks") o.perceive.max_chunks = v.cast<int>();
          else if (k == "max_df") o.max_df = v.cast<double>();
          else if (k == "min_persistence") o.min_persistence = v.cast<double>();
          else if (k == "match_ratio") o.match_ratio = v.cast<double>();
          else if (k == "landmark_share") o.landmarks.min_share = v.cast<double>();
          else if (k == "landmark_radius") o.landmarks.radius = v.cast<double>();
          else if (k == "percept_rows") o.percept_rows = v.cast<std::string>();
          else if (k == "chunks") {
            const std::string c = v.cast<std::string>();
            util::require(c == "blobs" || c == "percepts", "chunks", "must be blobs or percepts, not '" + c + "'");
            o.perceive.blobs.merge_percepts = c == "percepts";
          }
          else throw util::InputError(k + ": not an option of build_model (docs/python.md)");
        }
        if (o.cluster.clusters > 0) o.cluster.rule = "longest-edges";
        pipeline::apply_unit_defaults(o, kw.contains("min_cluster_size") || kw.contains("min_cluster_rows"),
                                      kw.contains("max_chunks"));
        std::shared_ptr<model::Model> m;
        {
          py::gil_scoped_release nogil;
          m = std::make_shared<model::Model>(pipeline::build_model(o));
        }
        return PyModel{std::move(m)};
      },
      py::arg("images"), py::arg("out"),
      "build-model --images IMAGES --out OUT with options as keywords (units, keypoints, window, shift, bins, achromatic, colour_norm, "
      "gabor_set, device, seed, threads, clusters, min_cluster_size, min_cluster_rows, labels, target, wm_size, epsilon, wm_mode, "
      "wm_test_prior, wm_vote_rule, wm_full_information, wm_threshold, wm_solver, wm_ridge, wm_mean, baseline_threshold, svm_c, min_blob_size, max_chunks, chunks, max_df, min_persistence, match_ratio, landmark_share, landmark_radius, percept_rows); "
      "returns the model it wrote.");

  mod.def(
      "evaluate",
      [](const py::kwargs& kw) {
        // The keywords are evaluate's options ('_' for '-'), parsed by the executable's own
        // declarations (eval/cli_options.hpp): True is a flag, a list is joined with commas.
        std::vector<std::string> args{"evaluate"};
        std::string report;  // the executable's --report DIR: report.md and the two plots
        for (auto item : kw) {
          std::string name = py::str(item.first);
          if (name == "report") {
            report = py::str(item.second);
            continue;
          }
          std::replace(name.begin(), name.end(), '_', '-');
          const py::handle v = item.second;
          if (py::isinstance<py::bool_>(v)) {
            if (v.cast<bool>()) args.push_back("--" + name);
            continue;
          }
          std::string value;
          if (py::isinstance<py::list>(v) || py::isinstance<py::tuple>(v)) {
            for (auto e : v) value += (value.empty() ? "" : ",") + std::string(py::str(e));
          } else {
            value = py::str(v);
          }
          args.push_back("--" + name);
          args.push_back(value);
        }
        CLI::App app{"evaluate"};
        eval::EvaluateCli cli;
        cli.bind(app);
        std::vector<std::string> reversed(args.rbegin(), args.rend() - 1);  // CLI11 takes them last first
        try {
          app.parse(reversed);
        } catch (const CLI::ParseError& e) {
          throw util::InputError(std::string("evaluate: ") + e.what());
        }
        cli.finish(app);
        eval::EvaluationResult r;
        {
          py::gil_scoped_release nogil;
          r = eval::evaluate(cli.o);
          if (!report.empty()) eval::write_report(r, report);
        }
        return py::module_::import("json").attr("loads")(r.to_json().dump());
      },
      "evaluate with its options as keywords (train_labels, test_labels, leave_one_out, labels, folds, target, "
      "wm_sizes, wm_seeds, peers, ... : `evaluate --help`, '_' for '-'; report=DIR writes report.md and the plots); "
      "returns the object `evaluate --json` prints.");
}
