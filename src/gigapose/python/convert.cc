#include "gigapose/python/convert.h"

#include <cmath>
#include <cstring>
#include <sstream>
#include <vector>

namespace gigapose::python {

py::object JsonToPython(const nlohmann::json& json) {
  using value_t = nlohmann::json::value_t;
  switch (json.type()) {
    case value_t::null:
      return py::none();
    case value_t::boolean:
      return py::bool_(json.get<bool>());
    case value_t::number_integer:
      return py::int_(json.get<int64_t>());
    case value_t::number_unsigned:
      return py::int_(json.get<uint64_t>());
    case value_t::number_float:
      return py::float_(json.get<double>());
    case value_t::string:
      return py::str(json.get_ref<const std::string&>());
    case value_t::array: {
      py::list list;
      for (const nlohmann::json& item : json) list.append(JsonToPython(item));
      return std::move(list);
    }
    case value_t::object: {
      py::dict dict;
      for (const auto& [key, value] : json.items()) dict[py::str(key)] = JsonToPython(value);
      return std::move(dict);
    }
    default:
      throw py::type_error("a JSON value of type '" + std::string(json.type_name()) + "' has no Python form");
  }
}

nlohmann::json PythonToJson(const py::handle& object, const std::string& what) {
  if (object.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(object)) return object.cast<bool>();
  if (py::isinstance<py::int_>(object)) return object.cast<int64_t>();
  if (py::isinstance<py::float_>(object)) return object.cast<double>();
  if (py::isinstance<py::str>(object)) return object.cast<std::string>();
  if (py::isinstance<py::dict>(object)) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& [key, value] : object.cast<py::dict>()) {
      if (!py::isinstance<py::str>(key)) {
        throw py::type_error(what + ": keys must be strings, got " + py::repr(key).cast<std::string>());
      }
      const std::string name = key.cast<std::string>();
      out[name] = PythonToJson(value, what + "['" + name + "']");
    }
    return out;
  }
  if (py::isinstance<py::list>(object) || py::isinstance<py::tuple>(object)) {
    nlohmann::json out = nlohmann::json::array();
    size_t i = 0;
    for (const py::handle item : object) out.push_back(PythonToJson(item, what + "[" + std::to_string(i++) + "]"));
    return out;
  }
  // NumPy scalars (np.int64, np.bool_, np.float32, ...).
  const py::module_ numpy = py::module_::import("numpy");
  if (py::isinstance(object, numpy.attr("bool_"))) return object.cast<bool>();
  const py::object value = py::reinterpret_borrow<py::object>(object);
  if (py::isinstance(value, numpy.attr("integer"))) return py::int_(value).cast<int64_t>();
  if (py::isinstance(value, numpy.attr("floating"))) return py::float_(value).cast<double>();
  throw py::type_error(what + ": expected a number, bool, string, list or dict, got " +
                       py::repr(object).cast<std::string>());
}

nlohmann::json OptionsToJson(const py::handle& options, const std::string& what) {
  nlohmann::json nested = nlohmann::json::object();
  if (options.is_none()) return nested;
  if (!py::isinstance<py::dict>(options)) {
    throw py::type_error(what + " must be a dict of option names to values (e.g. {'similarity.k': 5}), got " +
                         py::repr(options).cast<std::string>());
  }
  for (const auto& [key, value] : options.cast<py::dict>()) {
    if (!py::isinstance<py::str>(key)) {
      throw py::type_error(what + ": option names must be strings, got " + py::repr(key).cast<std::string>());
    }
    const std::string name = key.cast<std::string>();
    nlohmann::json* node = &nested;
    std::stringstream parts(name);
    std::string part;
    std::vector<std::string> path;
    while (std::getline(parts, part, '.')) path.push_back(part);
    if (path.empty()) throw py::value_error(what + ": empty option name");
    for (size_t i = 0; i + 1 < path.size(); ++i) {
      nlohmann::json& child = (*node)[path[i]];
      if (!child.is_null() && !child.is_object()) throw py::value_error(what + ": option '" + name + "' given twice");
      if (child.is_null()) child = nlohmann::json::object();
      node = &child;
    }
    nlohmann::json converted = PythonToJson(value, what + "['" + name + "']");
    nlohmann::json& leaf = (*node)[path.back()];
    if (leaf.is_object() && converted.is_object()) {
      leaf.update(converted);
    } else {
      leaf = std::move(converted);
    }
  }
  return nested;
}

std::string PathText(const py::handle& object, const std::string& what) {
  if (py::isinstance<py::str>(object)) return object.cast<std::string>();
  try {
    const py::object path = py::module_::import("os").attr("fspath")(object);
    if (py::isinstance<py::str>(path)) return path.cast<std::string>();
  } catch (const py::error_already_set&) {
  }
  throw py::type_error(what + " must be a path (str or os.PathLike), got " + py::repr(object).cast<std::string>());
}

std::string DtypeName(const py::array& array) { return py::str(array.dtype()).cast<std::string>(); }

std::string ShapeText(const py::array& array) {
  std::string text = "(";
  for (py::ssize_t i = 0; i < array.ndim(); ++i) text += (i > 0 ? ", " : "") + std::to_string(array.shape(i));
  return text + (array.ndim() == 1 ? ",)" : ")");
}

namespace {

std::string TypeName(const py::handle& object) {
  return py::str(py::type::handle_of(object).attr("__name__")).cast<std::string>();
}

py::array RequireArray(const py::handle& object, const std::string& what, const std::string& expected) {
  if (!py::isinstance<py::array>(object)) {
    throw py::type_error(what + " must be a numpy array (" + expected + "), got " + TypeName(object));
  }
  return py::reinterpret_borrow<py::array>(object);
}

void RequireContiguous(const py::array& array, const std::string& what) {
  if (!(array.flags() & py::array::c_style)) {
    throw py::value_error(what + " must be C-contiguous (row-major, no strides), got a strided view of shape " +
                          ShapeText(array) + ": pass np.ascontiguousarray(" + what + ")");
  }
}

py::array_t<double, py::array::c_style | py::array::forcecast> RealArray(const py::handle& object,
                                                                         const std::string& what,
                                                                         const std::string& expected) {
  py::array array = py::array::ensure(object);
  if (!array) {
    PyErr_Clear();
    throw py::type_error(what + " must be " + expected + ", got " + TypeName(object));
  }
  const char kind = array.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    throw py::type_error(what + " must be " + expected + " (real numbers), got dtype " + DtypeName(array));
  }
  auto values = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(array);
  if (!values) throw py::error_already_set();
  for (py::ssize_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values.data()[i])) throw py::value_error(what + " must hold finite numbers, got " +
                                                                py::repr(object).cast<std::string>());
  }
  return values;
}

}  // namespace

cv::Mat RgbView(const py::handle& object, const std::string& what) {
  const py::array array = RequireArray(object, what, "shape (H, W, 3), dtype uint8, RGB");
  if (array.dtype().kind() != 'u' || array.itemsize() != 1) {
    throw py::type_error(what + " must have dtype uint8 (8-bit RGB), got " + DtypeName(array));
  }
  if (array.ndim() != 3 || array.shape(2) != 3) {
    throw py::value_error(what + " must have shape (H, W, 3) (RGB), got shape " + ShapeText(array));
  }
  if (array.shape(0) == 0 || array.shape(1) == 0) {
    throw py::value_error(what + " is empty (shape " + ShapeText(array) + ")");
  }
  RequireContiguous(array, what);
  return cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_8UC3,
                 const_cast<void*>(array.data()));
}

cv::Mat MaskView(const py::handle& object, const std::string& what) {
  const py::array array = RequireArray(object, what, "shape (H, W), dtype bool or uint8, non-zero = object");
  const char kind = array.dtype().kind();
  if (!((kind == 'b' || kind == 'u') && array.itemsize() == 1)) {
    throw py::type_error(what + " must have dtype bool or uint8 (non-zero = object), got " + DtypeName(array));
  }
  if (array.ndim() != 2) throw py::value_error(what + " must have shape (H, W), got shape " + ShapeText(array));
  if (array.shape(0) == 0 || array.shape(1) == 0) {
    throw py::value_error(what + " is empty (shape " + ShapeText(array) + ")");
  }
  RequireContiguous(array, what);
  return cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)), CV_8U,
                 const_cast<void*>(array.data()));
}

Eigen::Matrix3d Matrix3FromPython(const py::handle& object, const std::string& what) {
  const auto values = RealArray(object, what, "a 3x3 matrix");
  if (values.ndim() != 2 || values.shape(0) != 3 || values.shape(1) != 3) {
    throw py::value_error(what + " must be a 3x3 matrix, got shape " + ShapeText(values));
  }
  Eigen::Matrix3d matrix;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) matrix(r, c) = values.at(r, c);
  return matrix;
}

Eigen::Vector4d Vector4FromPython(const py::handle& object, const std::string& what) {
  const auto values = RealArray(object, what, "4 numbers");
  if (values.ndim() != 1 || values.shape(0) != 4) {
    throw py::value_error(what + " must be 4 numbers, got shape " + ShapeText(values));
  }
  return Eigen::Vector4d(values.at(0), values.at(1), values.at(2), values.at(3));
}

Eigen::Vector3d Vector3FromPython(const py::handle& object, const std::string& what) {
  const auto values = RealArray(object, what, "3 numbers");
  if (values.size() != 3 || values.ndim() != 1) {
    throw py::value_error(what + " must be 3 numbers, got shape " + ShapeText(values));
  }
  return Eigen::Vector3d(values.at(0), values.at(1), values.at(2));
}

py::array_t<double> ToNumpy(const Eigen::Matrix3d& matrix) {
  py::array_t<double> out({3, 3});
  auto view = out.mutable_unchecked<2>();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) view(r, c) = matrix(r, c);
  return out;
}

py::array_t<double> ToNumpy(const Eigen::Vector3d& vector) {
  py::array_t<double> out(3);
  for (int k = 0; k < 3; ++k) out.mutable_at(k) = vector(k);
  return out;
}

py::array ImageToNumpy(const cv::Mat& image, bool as_bool) {
  const int channels = image.channels();
  const std::vector<py::ssize_t> shape = channels == 1 ? std::vector<py::ssize_t>{image.rows, image.cols}
                                                       : std::vector<py::ssize_t>{image.rows, image.cols, channels};
  py::array out = as_bool ? py::array(py::dtype::of<bool>(), shape) : py::array(py::dtype::of<uint8_t>(), shape);
  uint8_t* data = static_cast<uint8_t*>(out.mutable_data());
  const size_t row_bytes = static_cast<size_t>(image.cols) * channels;
  for (int r = 0; r < image.rows; ++r) {
    const uint8_t* row = image.ptr<uint8_t>(r);
    uint8_t* dst = data + r * row_bytes;
    if (as_bool) {
      for (size_t k = 0; k < row_bytes; ++k) dst[k] = row[k] != 0;
    } else {
      std::memcpy(dst, row, row_bytes);
    }
  }
  return out;
}

}  // namespace gigapose::python
