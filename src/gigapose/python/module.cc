// gigapose._gigapose: the pybind11 extension behind `import gigapose` (docs/PYTHON.md). Thin bindings over the
// library that do what the CLI does (exe/onboard_command.cc, exe/estimate_command.cc), so that the Python results
// equal the CLI's bit for bit. The pure-Python package (python/gigapose/) resolves the default weights, turns the
// result dicts into objects and wraps the BOP functions.
//
// Errors: gigapose::Error -> gigapose.Error (a RuntimeError) with the library's message; bad arrays raise TypeError
// (type, dtype) or ValueError (shape, strides, emptiness, size mismatch) before any work. The GIL is released while
// the library works; one Model runs one call at a time (a mutex), so a Model may be shared between threads.

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "gigapose/exe/cli_io.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/pipeline/estimator_options.h"
#include "gigapose/pipeline/network_backend.h"
#include "gigapose/pipeline/onboarding.h"
#include "gigapose/pipeline/pose_estimator.h"
#include "gigapose/pipeline/pose_refiner.h"
#include "gigapose/pipeline/report_json.h"
#include "gigapose/pipeline/template_bank.h"
#include "gigapose/python/convert.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/option_registry.h"

namespace gigapose::python {

void BindBop(py::module_& m);  // bop_bindings.cc

namespace {

// A template bank held by Python (immutable once made; shared with the estimates that use it).
struct PyBank {
  std::shared_ptr<const TemplateBank> bank;
  std::optional<OnboardingReport> onboarding;  // set when made by Model.onboard
};

class PyModel {
 public:
  PyModel(const std::string& weights, bool bf16, bool force_fp32, int threads, const std::string& device,
          const py::object& options) {
    GP_CHECK(!weights.empty()) << "Model: no weight file given";
    options_.weights = weights;
    options_.network.bf16 = bf16;
    options_.network.force_fp32 = force_fp32;
    options_.network.num_threads = threads;
    options_.network.device = device;
    if (!options.is_none()) {
      OptionRegistry registry;
      RegisterOptions(&options_, &registry);
      registry.FromJson(OptionsToJson(options, "options"), "Model(options=...)");
    }
    py::gil_scoped_release release;
    options_.Check();
    backend_ = std::make_shared<NetworkBackend>(options_.weights, options_.network);
    estimator_ = PoseEstimator::Create(options_, backend_);
  }

  const std::string& weights() const { return options_.weights; }
  std::string description() const { return backend_->Description(); }
  std::string features_id() const { return backend_->Id(); }
  int query_rotations() const { return estimator_->query_rotations(); }
  py::object options() {
    OptionRegistry registry;
    RegisterOptions(&options_, &registry);
    return JsonToPython(registry.ToJson());
  }

  // `gigapose onboard` (exe/onboard_command.cc) without the file: the mesh loaded with `units`, its templates at
  // `level` (None = the model's, 1 by default), the bank's mesh_units = units. `progress`: None (silent), True
  // (the library's stderr bars) or a callable(done, total).
  PyBank Onboard(const std::string& mesh_path, const std::string& units, const py::object& level,
                 const py::object& progress) {
    OnboardingOptions onboarding = options_.onboarding;
    if (!level.is_none()) onboarding.render.level = level.cast<int>();
    const bool bars = py::isinstance<py::bool_>(progress) && progress.cast<bool>();
    onboarding.show_progress = bars;
    py::function callback;
    if (!progress.is_none() && !py::isinstance<py::bool_>(progress)) {
      if (!PyCallable_Check(progress.ptr())) {
        throw py::type_error("progress must be None, True or a callable(done, total), got " +
                             py::repr(progress).cast<std::string>());
      }
      callback = py::reinterpret_borrow<py::function>(progress);
    }
    // The hook holds no Python object (it runs without the GIL until it takes it); it also lets Ctrl-C stop.
    const py::function* hook = callback ? &callback : nullptr;
    onboarding.progress = [hook](int done, int total) {
      py::gil_scoped_acquire acquire;
      if (PyErr_CheckSignals() != 0) throw py::error_already_set();
      if (hook) (*hook)(done, total);
    };
    auto bank = std::make_shared<TemplateBank>();
    OnboardingReport report;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      MeshLoadOptions load;
      load.units = ParseMeshUnits(units);
      const TriangleMesh mesh = LoadMesh(mesh_path, load);
      *bank = OnboardObject(mesh, mesh_path, *backend_, onboarding, &report);
      bank->mesh_units = units;
    }
    return PyBank{bank, report};
  }

  // `gigapose estimate` (exe/estimate_command.cc): returns EstimateJson (WithRefinement when refining) as a dict.
  py::object Estimate(const py::object& rgb_object, const py::object& k_object, const PyBank& bank,
                      const py::object& mask_object, const py::object& bbox_object, int refine_iterations,
                      int hypotheses, const py::object& mesh_object, const py::object& refine_options) {
    const cv::Mat rgb = RgbView(rgb_object, "rgb");
    if (mask_object.is_none() && bbox_object.is_none()) {
      throw py::value_error("give a detection: mask and/or bbox (x, y, w, h)");
    }
    Detection detection;
    if (!mask_object.is_none()) {
      detection.mask = MaskView(mask_object, "mask");
      if (detection.mask.size() != rgb.size()) {
        throw py::value_error("mask is " + std::to_string(detection.mask.cols) + "x" +
                              std::to_string(detection.mask.rows) + " (W x H) but rgb is " + std::to_string(rgb.cols) +
                              "x" + std::to_string(rgb.rows));
      }
    }
    if (!bbox_object.is_none()) {
      const Eigen::Vector4d b = Vector4FromPython(bbox_object, "bbox");
      if (!(b[2] > 0 && b[3] > 0)) {
        throw py::value_error("bbox (x, y, w, h) must have a positive width and height, got " +
                              py::repr(bbox_object).cast<std::string>());
      }
      detection.box_xywh = cv::Rect2d(b[0], b[1], b[2], b[3]);
    }
    const Eigen::Matrix3d K = Matrix3FromPython(k_object, "K");
    if (K(0, 1) != 0 || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1) {
      throw py::value_error("K must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (pixels, no skew), got " +
                            py::repr(k_object).cast<std::string>());
    }
    const CameraIntrinsics camera(K(0, 0), K(1, 1), K(0, 2), K(1, 2), rgb.cols, rgb.rows);
    RefinementOptions refine;
    refine.iterations = 0;
    if (!refine_options.is_none()) {
      const nlohmann::json json = OptionsToJson(refine_options, "refine_options");
      for (const char* key : {"iterations", "hypotheses"}) {
        if (json.contains(key)) {
          throw py::value_error(std::string("refine_options: give '") + key + "' as estimate(refine=..., hypotheses=...)");
        }
      }
      OptionRegistry registry;
      RegisterOptions(&refine, &registry, "");
      registry.FromJson(json, "estimate(refine_options=...)");
    }
    refine.iterations = refine_iterations;
    refine.hypotheses = hypotheses;
    const std::string mesh_file = mesh_object.is_none() ? bank.bank->mesh_path : mesh_object.cast<std::string>();

    nlohmann::json out;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      refine.Check();
      try {
        camera.Check();
      } catch (const Error& e) {
        GP_THROW() << "K: " << e.what();
      }
      EstimateReport report = EstimatorFor(bank.bank).Estimate(rgb, detection, camera, *bank.bank);
      out = EstimateJson(report);
      const bool refining = refine.iterations > 0 || refine.hypotheses > 1;
      if (refining && !report.hypotheses.empty()) {
        GP_CHECK(FileExists(mesh_file)) << "refine / hypotheses need the object's mesh: '" << mesh_file
                                        << "' does not exist (give mesh=...)";
        MeshLoadOptions load;
        load.units = ParseMeshUnits(bank.bank->mesh_units);  // the units the bank was onboarded with
        const TriangleMesh mesh = LoadMesh(mesh_file, load);
        PoseRefiner refiner(mesh, *backend_, refine);
        const MultiHypothesisReport refined =
            refiner.RefineHypotheses(report, RefinementMask(detection, rgb.size()), camera);
        out = WithRefinement(out, report, refined);
      }
    }
    return JsonToPython(out);
  }

 private:
  // The estimator caches a search index per bank, keyed by the address of the bank's features. A bank freed by
  // Python may leave its address to a new bank; whenever a bank this model has seen is gone, the estimator is
  // re-made over the same networks (cheap: the indices are rebuilt on use), so a stale index is never used.
  PoseEstimator& EstimatorFor(const std::shared_ptr<const TemplateBank>& bank) {
    bool stale = false;
    for (auto it = seen_.begin(); it != seen_.end();) {
      if (it->second.expired()) {
        stale = true;
        it = seen_.erase(it);
      } else {
        ++it;
      }
    }
    const float* key = bank->ae_features.data();
    auto found = seen_.find(key);
    if (found != seen_.end() && found->second.lock() != bank) stale = true;
    if (stale) estimator_ = PoseEstimator::Create(options_, backend_);
    seen_[key] = bank;
    return *estimator_;
  }

  PoseEstimatorOptions options_;
  std::shared_ptr<NetworkBackend> backend_;
  std::unique_ptr<PoseEstimator> estimator_;
  std::map<const float*, std::weak_ptr<const TemplateBank>> seen_;
  std::mutex mutex_;
};

py::object BankPoses(const TemplateBank& bank) {
  py::array_t<double> rotations({bank.num_templates, 3, 3}), translations({bank.num_templates, 3});
  auto r = rotations.mutable_unchecked<3>();
  auto t = translations.mutable_unchecked<2>();
  for (int n = 0; n < bank.num_templates; ++n) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(n, i, j) = bank.poses[n].rotation(i, j);
      t(n, i) = bank.poses[n].translation(i);
    }
  }
  return py::make_tuple(rotations, translations);
}

}  // namespace
}  // namespace gigapose::python

PYBIND11_MODULE(_gigapose, m) {
  using namespace gigapose;
  using namespace gigapose::python;
  m.doc() = "GigaPose novel-object 6D pose estimation (C++ extension; use the `gigapose` package, docs/PYTHON.md)";
  m.attr("__version__") = GIGAPOSE_VERSION;
  m.attr("SOURCE_DIR") = GIGAPOSE_SOURCE_DIR;  // the repository this extension was built from
  py::register_exception<Error>(m, "Error", PyExc_RuntimeError);

  py::class_<PyBank>(m, "Bank", "A template bank: an onboarded object (Model.onboard or Bank.load).")
      .def_static(
          "load",
          [](const py::object& path_object) {
            const std::string path = PathText(path_object, "path");
            auto bank = std::make_shared<TemplateBank>();
            {
              py::gil_scoped_release release;
              *bank = TemplateBank::Load(path);
            }
            return PyBank{bank, std::nullopt};
          },
          py::arg("path"), "Reads a bank file (written by Bank.save or `gigapose onboard`).")
      .def(
          "save",
          [](const PyBank& self, const py::object& path_object, bool half) {
            const std::string path = PathText(path_object, "path");
            py::gil_scoped_release release;
            self.bank->Save(path, half);
          },
          py::arg("path"), py::arg("half") = true,
          "Writes the bank (atomically). half=True stores the features as float16, as `gigapose onboard` does.")
      .def_property_readonly("num_templates", [](const PyBank& b) { return b.bank->num_templates; })
      .def_property_readonly("level", [](const PyBank& b) { return b.bank->level; })
      .def_property_readonly("object_name", [](const PyBank& b) { return b.bank->object_name; })
      .def_property_readonly("mesh_path", [](const PyBank& b) { return b.bank->mesh_path; })
      .def_property_readonly("mesh_units", [](const PyBank& b) { return b.bank->mesh_units; })
      .def_property_readonly("mesh_hash", [](const PyBank& b) { return b.bank->mesh_hash; })
      .def_property_readonly("features_id", [](const PyBank& b) { return b.bank->features_id; })
      .def_property_readonly("features_description", [](const PyBank& b) { return b.bank->features_description; })
      .def_property_readonly("diameter_mm", [](const PyBank& b) { return b.bank->diameter_mm; })
      .def_property_readonly("template_distance_mm", [](const PyBank& b) { return b.bank->template_distance_mm; })
      .def_property_readonly("template_K", [](const PyBank& b) { return ToNumpy(b.bank->template_camera.K()); })
      .def_property_readonly("template_poses", [](const PyBank& b) { return BankPoses(*b.bank); },
                             "(R [N, 3, 3], t [N, 3] mm): cam_from_obj of every template")
      .def_property_readonly(
          "onboarding_seconds",
          [](const PyBank& b) -> py::object {
            if (!b.onboarding) return py::none();
            const OnboardingReport& r = *b.onboarding;
            py::dict d;
            d["render"] = r.render_seconds;
            d["crop"] = r.crop_seconds;
            d["f_ae"] = r.ae_seconds;
            d["f_ist"] = r.ist_seconds;
            d["angle_search_index"] = r.search_index_seconds;
            d["total"] = r.total_seconds;
            return std::move(d);
          },
          "seconds per onboarding stage (None for a loaded bank)")
      .def("__repr__", [](const PyBank& b) {
        return "<gigapose.Bank '" + b.bank->object_name + "': " + std::to_string(b.bank->num_templates) +
               " templates (level " + std::to_string(b.bank->level) + "), diameter " +
               std::to_string(b.bank->diameter_mm) + " mm>";
      });

  py::class_<PyModel>(m, "_Model", "The networks of one weight file (use gigapose.Model).")
      .def(py::init<const std::string&, bool, bool, int, const std::string&, const py::object&>(), py::arg("weights"),
           py::arg("bf16") = false, py::arg("force_fp32") = false, py::arg("threads") = 0,
           py::arg("device") = "cpu", py::arg("options") = py::none())
      .def_property_readonly("weights", &PyModel::weights)
      .def_property_readonly("description", &PyModel::description)
      .def_property_readonly("features_id", &PyModel::features_id)
      .def_property_readonly("query_rotations", &PyModel::query_rotations)
      .def("options", &PyModel::options, "every estimator option (OptionRegistry names, nested) with its value")
      .def("_onboard", &PyModel::Onboard, py::arg("mesh_path"), py::arg("units"), py::arg("level"),
           py::arg("progress"))
      .def("_estimate", &PyModel::Estimate, py::arg("rgb"), py::arg("K"), py::arg("bank"), py::arg("mask"),
           py::arg("bbox"), py::arg("refine"), py::arg("hypotheses"), py::arg("mesh"), py::arg("refine_options"));

  m.def(
      "read_image", [](const py::object& path) { return ImageToNumpy(ReadImageRgb(PathText(path, "path"))); }, py::arg("path"),
      "An image file as an H x W x 3 uint8 RGB array (what `gigapose estimate --image` reads).");
  m.def(
      "read_mask",
      [](const py::object& path) { return ImageToNumpy(ReadMask(PathText(path, "path")), /*as_bool=*/true); },
      py::arg("path"), "A mask image as an H x W bool array, non-zero = object (what `--mask` reads).");
  m.def(
      "read_camera",
      [](const py::object& spec) { return ToNumpy(ParseCamera(PathText(spec, "spec")).K()); }, py::arg("spec"),
      "The 3x3 intrinsics of a camera spec as `gigapose estimate --camera` takes it: 'fx,fy,cx,cy', a BOP "
      "camera.json, scene_camera.json[:IM_ID] or any JSON with cam_K.");

  BindBop(m);
}
