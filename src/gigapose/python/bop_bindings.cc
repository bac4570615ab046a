// gigapose._gigapose._bop: the BOP files and the BOP'19 evaluation (wrapped by python/gigapose/bop.py).
//   read_detections / write_detections   CNOS detections JSON (bop/detections.h), RLE kept as counts
//   encode_rle / decode_rle              COCO RLE <-> H x W bool mask
//   read_results / write_results / format_results   BOP results CSV (bop/results_csv.h)
//   evaluate                             EvaluateBopResultsFile (pipeline/bop_evaluation.h) = `gigapose bop-eval`

#include <string>
#include <vector>

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "gigapose/bop/detections.h"
#include "gigapose/bop/results_csv.h"
#include "gigapose/eval/bop19_evaluator.h"
#include "gigapose/pipeline/bop_evaluation.h"
#include "gigapose/python/convert.h"
#include "gigapose/util/check.h"

namespace gigapose::python {
namespace {

py::array_t<uint32_t> CountsToNumpy(const std::vector<uint32_t>& counts) {
  py::array_t<uint32_t> out(static_cast<py::ssize_t>(counts.size()));
  std::copy(counts.begin(), counts.end(), out.mutable_data());
  return out;
}

std::vector<uint32_t> CountsFromPython(const py::handle& object, const std::string& what) {
  if (py::isinstance<py::str>(object)) return RleCountsFromString(object.cast<std::string>(), what);
  const auto values = py::array_t<int64_t, py::array::c_style | py::array::forcecast>::ensure(object);
  if (!values || values.ndim() != 1) {
    PyErr_Clear();
    throw py::type_error(what + " must be a 1-D sequence of run lengths or the compressed RLE string");
  }
  std::vector<uint32_t> counts(values.size());
  for (py::ssize_t i = 0; i < values.size(); ++i) {
    if (values.data()[i] < 0) throw py::value_error(what + ": run lengths must be non-negative");
    counts[i] = static_cast<uint32_t>(values.data()[i]);
  }
  return counts;
}

py::dict DetectionToPython(const BopDetection& d) {
  py::dict out;
  out["scene_id"] = d.scene_id;
  out["image_id"] = d.image_id;
  out["category_id"] = d.category_id;
  out["bbox"] = py::make_tuple(d.bbox[0], d.bbox[1], d.bbox[2], d.bbox[3]);
  out["score"] = d.score;
  out["time"] = d.time;
  out["index"] = d.index;
  if (d.has_segmentation) {
    py::dict segmentation;
    segmentation["size"] = py::make_tuple(d.segmentation.height, d.segmentation.width);
    segmentation["counts"] = CountsToNumpy(d.segmentation.counts);
    out["segmentation"] = segmentation;
  } else {
    out["segmentation"] = py::none();
  }
  return out;
}

BopDetection DetectionFromPython(const py::handle& object, size_t index) {
  const std::string what = "detections[" + std::to_string(index) + "]";
  if (!py::isinstance<py::dict>(object)) throw py::type_error(what + " must be a dict");
  const py::dict d = py::reinterpret_borrow<py::dict>(object);
  for (const char* key : {"scene_id", "image_id", "category_id", "bbox", "score"}) {
    if (!d.contains(key)) throw py::value_error(what + " has no '" + key + "'");
  }
  BopDetection out;
  out.scene_id = d["scene_id"].cast<int>();
  out.image_id = d["image_id"].cast<int>();
  out.category_id = d["category_id"].cast<int>();
  out.bbox = Vector4FromPython(d["bbox"], what + "['bbox']");
  out.score = d["score"].cast<double>();
  out.time = d.contains("time") && !d["time"].is_none() ? d["time"].cast<double>() : -1.0;
  out.index = static_cast<int>(index);
  if (d.contains("segmentation") && !d["segmentation"].is_none()) {
    const py::dict s = d["segmentation"].cast<py::dict>();
    const std::vector<int> size = s["size"].cast<std::vector<int>>();
    if (size.size() != 2) throw py::value_error(what + "['segmentation']['size'] must be [height, width]");
    out.has_segmentation = true;
    out.segmentation.height = size[0];
    out.segmentation.width = size[1];
    out.segmentation.counts = CountsFromPython(s["counts"], what + "['segmentation']['counts']");
  }
  return out;
}

py::dict EstimateToPython(const BopEstimate& e) {
  py::dict out;
  out["scene_id"] = e.scene_id;
  out["im_id"] = e.im_id;
  out["obj_id"] = e.obj_id;
  out["score"] = e.score;
  out["R"] = ToNumpy(e.R);
  out["t"] = ToNumpy(e.t);
  out["time"] = e.time;
  out["instance_id"] = e.instance_id;
  out["line"] = e.line;
  return out;
}

BopEstimate EstimateFromPython(const py::handle& object, size_t index) {
  const std::string what = "results[" + std::to_string(index) + "]";
  if (!py::isinstance<py::dict>(object)) throw py::type_error(what + " must be a dict");
  const py::dict d = py::reinterpret_borrow<py::dict>(object);
  for (const char* key : {"scene_id", "im_id", "obj_id", "score", "R", "t"}) {
    if (!d.contains(key)) throw py::value_error(what + " has no '" + key + "'");
  }
  BopEstimate out;
  out.scene_id = d["scene_id"].cast<int>();
  out.im_id = d["im_id"].cast<int>();
  out.obj_id = d["obj_id"].cast<int>();
  out.score = d["score"].cast<double>();
  out.R = Matrix3FromPython(d["R"], what + "['R']");
  out.t = Vector3FromPython(d["t"], what + "['t']");
  out.time = d.contains("time") && !d["time"].is_none() ? d["time"].cast<double>() : -1.0;
  out.instance_id = d.contains("instance_id") && !d["instance_id"].is_none() ? d["instance_id"].cast<int>() : -1;
  return out;
}

std::vector<BopEstimate> EstimatesFromPython(const py::iterable& rows) {
  std::vector<BopEstimate> estimates;
  for (const py::handle row : rows) estimates.push_back(EstimateFromPython(row, estimates.size()));
  return estimates;
}

}  // namespace

void BindBop(py::module_& parent) {
  py::module_ m = parent.def_submodule("_bop", "BOP files and evaluation (use gigapose.bop)");

  m.def(
      "read_detections",
      [](const std::string& path) {
        DetectionsReadReport report;
        {
          py::gil_scoped_release release;
          report = ReadDetections(path);
        }
        py::list detections;
        for (const BopDetection& d : report.detections) detections.append(DetectionToPython(d));
        return py::make_tuple(detections, report.warnings, report.empty_masks);
      },
      py::arg("path"));
  m.def(
      "write_detections",
      [](const std::string& path, const py::iterable& detections, bool compressed) {
        std::vector<BopDetection> list;
        for (const py::handle d : detections) list.push_back(DetectionFromPython(d, list.size()));
        py::gil_scoped_release release;
        WriteDetections(path, list, compressed);
      },
      py::arg("path"), py::arg("detections"), py::arg("compressed") = true);
  m.def(
      "encode_rle",
      [](const py::object& mask) {
        const CocoRle rle = EncodeRle(MaskView(mask, "mask"));
        return py::make_tuple(rle.height, rle.width, CountsToNumpy(rle.counts));
      },
      py::arg("mask"));
  m.def(
      "decode_rle",
      [](int height, int width, const py::object& counts) {
        CocoRle rle;
        rle.height = height;
        rle.width = width;
        rle.counts = CountsFromPython(counts, "counts");
        return ImageToNumpy(DecodeRle(rle), /*as_bool=*/true);
      },
      py::arg("height"), py::arg("width"), py::arg("counts"));
  m.def(
      "read_results",
      [](const std::string& path, bool check_times) {
        BopResultsReadOptions options;
        options.check_times = check_times;
        BopResults results;
        {
          py::gil_scoped_release release;
          results = ReadBopResults(path, options);
        }
        py::list rows;
        for (const BopEstimate& e : results.estimates) rows.append(EstimateToPython(e));
        return py::make_tuple(rows, results.has_header, results.has_instance_id);
      },
      py::arg("path"), py::arg("check_times") = true);
  m.def(
      "write_results",
      [](const std::string& path, const py::iterable& rows, bool header, bool with_instance_id) {
        const std::vector<BopEstimate> estimates = EstimatesFromPython(rows);
        py::gil_scoped_release release;
        WriteBopResults(path, estimates, header, with_instance_id);
      },
      py::arg("path"), py::arg("rows"), py::arg("header") = true, py::arg("with_instance_id") = false);
  m.def(
      "format_results",
      [](const py::iterable& rows, bool header, bool with_instance_id) {
        return FormatBopResults(EstimatesFromPython(rows), header, with_instance_id);
      },
      py::arg("rows"), py::arg("header") = true, py::arg("with_instance_id") = false);
  m.def(
      "evaluate",
      [](const std::string& dataset, const std::string& results, const std::vector<std::string>& errors,
         const std::string& split, const std::string& targets, double vsd_delta, int image_width) {
        std::string error_text;
        for (const std::string& e : errors) error_text += (error_text.empty() ? "" : ",") + e;
        const BopEvaluationRequest request =
            MakeBopEvaluationRequest(dataset, results, split, targets, error_text, vsd_delta, image_width);
        nlohmann::json report;
        {
          py::gil_scoped_release release;
          report = EvaluateBopResultsFile(request);
        }
        return JsonToPython(report);
      },
      py::arg("dataset"), py::arg("results"), py::arg("errors"), py::arg("split"), py::arg("targets"),
      py::arg("vsd_delta"), py::arg("image_width"));
}

}  // namespace gigapose::python
