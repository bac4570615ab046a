#pragma once

// Conversions between Python objects and the library's types for the gigapose Python module: JSON <-> Python,
// NumPy arrays <-> cv::Mat / Eigen. The array checks raise TypeError (wrong type or dtype) or ValueError (shape,
// non-contiguous, empty) naming the argument, the expected form and what was given; they never copy or convert an
// image silently.

#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

namespace gigapose::python {

namespace py = pybind11;

// JSON -> dict / list / float / int / bool / str / None (floats keep their exact value, NaN included).
py::object JsonToPython(const nlohmann::json& json);
// dict / list / tuple / float / int / bool / str / None -> JSON; raises TypeError naming `what` otherwise.
nlohmann::json PythonToJson(const py::handle& object, const std::string& what);
// {"similarity.k": 5, "ransac": {"pixel_threshold": 14}} -> nested JSON for OptionRegistry::FromJson (dotted keys
// are expanded into nesting).
nlohmann::json OptionsToJson(const py::handle& options, const std::string& what);

// A str or os.PathLike as a path string (TypeError naming `what` otherwise).
std::string PathText(const py::handle& object, const std::string& what);

// "uint8", "float64", ... of an array.
std::string DtypeName(const py::array& array);
// "(480, 640, 3)".
std::string ShapeText(const py::array& array);

// An H x W x 3 uint8 C-contiguous array as a CV_8UC3 header over its data (no copy; `array` must outlive the Mat).
cv::Mat RgbView(const py::handle& object, const std::string& what);
// An H x W bool or uint8 C-contiguous array as a CV_8U header over its data (no copy).
cv::Mat MaskView(const py::handle& object, const std::string& what);
// A 3x3 intrinsic matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (any real dtype or nested sequence).
Eigen::Matrix3d Matrix3FromPython(const py::handle& object, const std::string& what);
// Four finite numbers.
Eigen::Vector4d Vector4FromPython(const py::handle& object, const std::string& what);
// A 3-vector / 3x3 matrix of finite numbers (results CSV rows).
Eigen::Vector3d Vector3FromPython(const py::handle& object, const std::string& what);

// Copies to new NumPy arrays (float64).
py::array_t<double> ToNumpy(const Eigen::Matrix3d& matrix);
py::array_t<double> ToNumpy(const Eigen::Vector3d& vector);
// A CV_8UC3 / CV_8UC1 image as a new uint8 array (H x W x 3 / H x W); `as_bool` gives a bool array (non-zero = True).
py::array ImageToNumpy(const cv::Mat& image, bool as_bool = false);

}  // namespace gigapose::python
