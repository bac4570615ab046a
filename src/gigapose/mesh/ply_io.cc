#include "gigapose/mesh/ply_io.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose {
namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

int TypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8: return 1;
    case PlyType::kInt16:
    case PlyType::kUint16: return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
  }
  return 0;
}

bool ParseType(const std::string& s, PlyType* t) {
  if (s == "char" || s == "int8") *t = PlyType::kInt8;
  else if (s == "uchar" || s == "uint8") *t = PlyType::kUint8;
  else if (s == "short" || s == "int16") *t = PlyType::kInt16;
  else if (s == "ushort" || s == "uint16") *t = PlyType::kUint16;
  else if (s == "int" || s == "int32") *t = PlyType::kInt32;
  else if (s == "uint" || s == "uint32") *t = PlyType::kUint32;
  else if (s == "float" || s == "float32") *t = PlyType::kFloat32;
  else if (s == "double" || s == "float64") *t = PlyType::kFloat64;
  else return false;
  return true;
}

// Scale that maps a colour value of this type to [0, 1].
float ColorScale(PlyType t) {
  switch (t) {
    case PlyType::kUint8:
    case PlyType::kInt8: return 1.0f / 255.0f;
    case PlyType::kUint16:
    case PlyType::kInt16: return 1.0f / 65535.0f;
    case PlyType::kInt32:
    case PlyType::kUint32: return 1.0f / 255.0f;
    default: return 1.0f;
  }
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };

std::vector<std::string> SplitWords(const std::string& line) {
  std::vector<std::string> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    size_t j = i;
    while (j < line.size() && !std::isspace(static_cast<unsigned char>(line[j]))) ++j;
    if (j > i) words.push_back(line.substr(i, j - i));
    i = j;
  }
  return words;
}

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

// Reads values one at a time from the data section, in any of the three formats.
class ValueReader {
 public:
  ValueReader(const char* begin, const char* end, PlyFormat format, const std::string& name)
      : p_(begin), end_(end), format_(format), name_(name) {}

  // `what` names the element and instance for a truncation message.
  double Read(PlyType type, const char* element, size_t instance) {
    if (format_ == PlyFormat::kAscii) return ReadAscii(element, instance);
    const int size = TypeSize(type);
    if (end_ - p_ < size) Truncated(element, instance);
    unsigned char bytes[8];
    std::memcpy(bytes, p_, size);
    p_ += size;
    if (format_ == PlyFormat::kBinaryBig) std::reverse(bytes, bytes + size);
    switch (type) {
      case PlyType::kInt8: { int8_t v; std::memcpy(&v, bytes, 1); return v; }
      case PlyType::kUint8: return bytes[0];
      case PlyType::kInt16: { int16_t v; std::memcpy(&v, bytes, 2); return v; }
      case PlyType::kUint16: { uint16_t v; std::memcpy(&v, bytes, 2); return v; }
      case PlyType::kInt32: { int32_t v; std::memcpy(&v, bytes, 4); return v; }
      case PlyType::kUint32: { uint32_t v; std::memcpy(&v, bytes, 4); return v; }
      case PlyType::kFloat32: { float v; std::memcpy(&v, bytes, 4); return v; }
      case PlyType::kFloat64: { double v; std::memcpy(&v, bytes, 8); return v; }
    }
    return 0;
  }

  // Skips `count` values of `type` (binary: by size).
  void Skip(PlyType type, size_t count, const char* element, size_t instance) {
    if (format_ == PlyFormat::kAscii) {
      for (size_t i = 0; i < count; ++i) ReadAscii(element, instance);
      return;
    }
    const size_t bytes = count * TypeSize(type);
    if (static_cast<size_t>(end_ - p_) < bytes) Truncated(element, instance);
    p_ += bytes;
  }

  size_t Remaining() const { return end_ - p_; }

 private:
  double ReadAscii(const char* element, size_t instance) {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\n' || *p_ == '\r' || *p_ == '\t')) ++p_;
    if (p_ >= end_) Truncated(element, instance);
    if (*p_ == '+') ++p_;
    double value = 0;
    const auto [ptr, ec] = std::from_chars(p_, end_, value);
    if (ec != std::errc() || ptr == p_) {
      const char* q = p_;
      while (q < end_ && q - p_ < 20 && !std::isspace(static_cast<unsigned char>(*q))) ++q;
      GP_THROW() << "'" << name_ << "': corrupt ASCII PLY: element '" << element << "' instance " << instance
                 << " has a value that is not a number: '" << std::string(p_, q) << "'";
    }
    p_ = ptr;
    return value;
  }

  [[noreturn]] void Truncated(const char* element, size_t instance) {
    GP_THROW() << "'" << name_ << "': truncated PLY: the data ends inside element '" << element << "' instance "
               << instance;
  }

  const char* p_;
  const char* end_;
  PlyFormat format_;
  const std::string& name_;
};

}  // namespace

namespace {

// The header of a PLY file: format, elements with their properties, the texture named by a "comment TextureFile"
// line, and where the data starts.
struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::string texture_file;
  size_t data_start = 0;
};

PlyHeader ParsePlyHeader(const char* data, size_t size, const std::string& name) {
  GP_CHECK(size >= 4 && std::memcmp(data, "ply", 3) == 0 && (data[3] == '\n' || data[3] == '\r'))
      << "'" << name << "' is not a PLY file (it does not start with 'ply')";
  PlyHeader header;
  PlyFormat& format = header.format;
  std::vector<PlyElement>& elements = header.elements;
  std::string& texture_file = header.texture_file;
  size_t& data_start = header.data_start;
  bool have_format = false;
  size_t pos = 0;
  int line_number = 0;
  while (true) {
    GP_CHECK(pos < size) << "'" << name << "': corrupt PLY header: no 'end_header' line";
    const char* nl = static_cast<const char*>(std::memchr(data + pos, '\n', size - pos));
    GP_CHECK(nl != nullptr) << "'" << name << "': corrupt PLY header: no 'end_header' line";
    const size_t line_end = nl - data;
    std::string line(data + pos, line_end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = line_end + 1;
    ++line_number;
    if (line_number == 1) continue;  // "ply"
    const std::vector<std::string> words = SplitWords(line);
    if (words.empty()) continue;
    const std::string& key = words[0];
    if (key == "end_header") {
      data_start = pos;
      break;
    } else if (key == "format") {
      GP_CHECK(words.size() >= 2) << "'" << name << "': corrupt PLY header line " << line_number << ": '" << line << "'";
      if (words[1] == "ascii") format = PlyFormat::kAscii;
      else if (words[1] == "binary_little_endian") format = PlyFormat::kBinaryLittle;
      else if (words[1] == "binary_big_endian") format = PlyFormat::kBinaryBig;
      else GP_THROW() << "'" << name << "': unsupported PLY format '" << words[1] << "'";
      have_format = true;
    } else if (key == "comment" || key == "obj_info") {
      if (words.size() >= 2 && key == "comment" && words[1] == "TextureFile") {
        const size_t at = line.find("TextureFile");
        texture_file = Trim(line.substr(at + std::strlen("TextureFile")));
      }
    } else if (key == "element") {
      GP_CHECK(words.size() == 3) << "'" << name << "': corrupt PLY header line " << line_number << ": '" << line
                                  << "'";
      PlyElement element;
      element.name = words[1];
      unsigned long long count = 0;
      const auto [ptr, ec] = std::from_chars(words[2].data(), words[2].data() + words[2].size(), count);
      GP_CHECK(ec == std::errc() && ptr == words[2].data() + words[2].size())
          << "'" << name << "': corrupt PLY header: element '" << words[1] << "' has count '" << words[2] << "'";
      element.count = count;
      elements.push_back(element);
    } else if (key == "property") {
      GP_CHECK(!elements.empty()) << "'" << name << "': corrupt PLY header: property before any element (line "
                                  << line_number << ")";
      PlyProperty property;
      if (words.size() == 5 && words[1] == "list") {
        property.is_list = true;
        GP_CHECK(ParseType(words[2], &property.count_type) && ParseType(words[3], &property.type))
            << "'" << name << "': unknown PLY type in '" << line << "'";
        property.name = words[4];
      } else {
        GP_CHECK(words.size() == 3 && ParseType(words[1], &property.type))
            << "'" << name << "': corrupt PLY property line " << line_number << ": '" << line << "'";
        property.name = words[2];
      }
      elements.back().properties.push_back(property);
    } else {
      GP_THROW() << "'" << name << "': corrupt PLY header line " << line_number << ": '" << line << "'";
    }
  }
  GP_CHECK(have_format) << "'" << name << "': corrupt PLY header: no 'format' line";
  return header;
}

// Reads past one list property of instance k of `element` (its count, then the values).
void SkipList(const PlyProperty& p, const PlyElement& element, size_t k, ValueReader& reader, const std::string& name) {
  const char* ename = element.name.c_str();
  const double c = reader.Read(p.count_type, ename, k);
  GP_CHECK(c >= 0 && c < 1e9) << "'" << name << "': corrupt PLY: list count " << c << " in element '" << element.name
                              << "' instance " << k;
  reader.Skip(p.type, static_cast<size_t>(c), ename, k);
}

// The first "vertex" element: positions, and normals, colours (scaled to [0, 1]) and texture coordinates when the
// element has them.
void ReadVertexElement(const PlyElement& element, ValueReader& reader, const std::string& name, TriangleMesh* out) {
  TriangleMesh& mesh = *out;
  const char* ename = element.name.c_str();
  const int n = static_cast<int>(element.properties.size());
  int ix = -1, iy = -1, iz = -1, inx = -1, iny = -1, inz = -1, ir = -1, ig = -1, ib = -1, iu = -1, iv = -1;
  for (int i = 0; i < n; ++i) {
    const PlyProperty& p = element.properties[i];
    if (p.is_list) continue;
    const std::string& s = p.name;
    if (s == "x") ix = i;
    else if (s == "y") iy = i;
    else if (s == "z") iz = i;
    else if (s == "nx") inx = i;
    else if (s == "ny") iny = i;
    else if (s == "nz") inz = i;
    else if (s == "red" || s == "diffuse_red" || s == "r") ir = i;
    else if (s == "green" || s == "diffuse_green" || s == "g") ig = i;
    else if (s == "blue" || s == "diffuse_blue" || s == "b") ib = i;
    else if ((s == "texture_u" || s == "s" || s == "u") && iu < 0) iu = i;
    else if ((s == "texture_v" || s == "t" || s == "v") && iv < 0) iv = i;
  }
  GP_CHECK(ix >= 0 && iy >= 0 && iz >= 0) << "'" << name << "': PLY vertex element lacks x, y or z";
  const bool has_normals = inx >= 0 && iny >= 0 && inz >= 0;
  const bool has_colors = ir >= 0 && ig >= 0 && ib >= 0;
  const bool has_uv = iu >= 0 && iv >= 0;
  mesh.vertices.resize(element.count);
  if (has_normals) mesh.normals.resize(element.count);
  if (has_colors) mesh.colors.resize(element.count);
  if (has_uv) mesh.texcoords.resize(element.count);
  const float color_scale[3] = {has_colors ? ColorScale(element.properties[ir].type) : 1.0f,
                                has_colors ? ColorScale(element.properties[ig].type) : 1.0f,
                                has_colors ? ColorScale(element.properties[ib].type) : 1.0f};
  std::vector<double> row(n, 0.0);
  for (size_t k = 0; k < element.count; ++k) {
    for (int i = 0; i < n; ++i) {
      const PlyProperty& p = element.properties[i];
      if (p.is_list) {
        SkipList(p, element, k, reader, name);
      } else {
        row[i] = reader.Read(p.type, ename, k);
      }
    }
    mesh.vertices[k] = Eigen::Vector3f(static_cast<float>(row[ix]), static_cast<float>(row[iy]),
                                       static_cast<float>(row[iz]));
    if (has_normals) {
      mesh.normals[k] = Eigen::Vector3f(static_cast<float>(row[inx]), static_cast<float>(row[iny]),
                                        static_cast<float>(row[inz]));
    }
    if (has_colors) {
      mesh.colors[k] = Eigen::Vector3f(static_cast<float>(row[ir]) * color_scale[0],
                                       static_cast<float>(row[ig]) * color_scale[1],
                                       static_cast<float>(row[ib]) * color_scale[2]);
    }
    if (has_uv) mesh.texcoords[k] = Eigen::Vector2f(static_cast<float>(row[iu]), static_cast<float>(row[iv]));
  }
}

// A "face" element: polygons fanned into triangles (indices checked against `max_index`), and the per-corner
// texture coordinates of a `list ... texcoord` property appended to `face_uvs`.
void ReadFaceElement(const PlyElement& element, ValueReader& reader, const std::string& name, double max_index,
                     TriangleMesh* out, std::vector<Eigen::Vector2f>* face_uvs_out) {
  TriangleMesh& mesh = *out;
  std::vector<Eigen::Vector2f>& face_uvs = *face_uvs_out;
  const char* ename = element.name.c_str();
  int index_property = -1, uv_property = -1;
  for (int i = 0; i < static_cast<int>(element.properties.size()); ++i) {
    const PlyProperty& p = element.properties[i];
    if (p.is_list && (p.name == "vertex_indices" || p.name == "vertex_index") && index_property < 0) {
      index_property = i;
    }
    if (p.is_list && p.name == "texcoord" && uv_property < 0) uv_property = i;
  }
  GP_CHECK(index_property >= 0 || element.count == 0)
      << "'" << name << "': PLY face element has no 'vertex_indices' list property";
  mesh.faces.reserve(element.count);
  std::vector<int> polygon;
  std::vector<float> polygon_uv;
  for (size_t k = 0; k < element.count; ++k) {
    polygon.clear();
    polygon_uv.clear();
    for (int i = 0; i < static_cast<int>(element.properties.size()); ++i) {
      const PlyProperty& p = element.properties[i];
      if (!p.is_list) {
        reader.Skip(p.type, 1, ename, k);
        continue;
      }
      const double c = reader.Read(p.count_type, ename, k);
      GP_CHECK(c >= 0 && c < 1e6 && c == std::floor(c))
          << "'" << name << "': corrupt PLY: list count " << c << " in face " << k;
      const size_t count = static_cast<size_t>(c);
      if (i == index_property) {
        polygon.resize(count);
        for (size_t j = 0; j < count; ++j) {
          const double v = reader.Read(p.type, ename, k);
          GP_CHECK(v >= 0 && v < max_index)
              << "'" << name << "': corrupt PLY: face " << k << " has vertex index " << v << " outside [0, "
              << static_cast<size_t>(max_index) << ")";
          polygon[j] = static_cast<int>(v);
        }
      } else if (i == uv_property) {
        polygon_uv.resize(count);
        for (size_t j = 0; j < count; ++j) polygon_uv[j] = static_cast<float>(reader.Read(p.type, ename, k));
      } else {
        reader.Skip(p.type, count, ename, k);
      }
    }
    const size_t count = polygon.size();
    const bool with_uv = uv_property >= 0 && polygon_uv.size() == 2 * count;
    for (size_t j = 1; j + 1 < count; ++j) {
      mesh.faces.emplace_back(polygon[0], polygon[j], polygon[j + 1]);
      if (uv_property >= 0) {
        for (size_t corner : {size_t{0}, j, j + 1}) {
          face_uvs.emplace_back(with_uv ? polygon_uv[2 * corner] : 0.0f,
                                with_uv ? polygon_uv[2 * corner + 1] : 0.0f);
        }
      }
    }
  }
}

// Any other element with properties: read past its data.
void SkipElement(const PlyElement& element, ValueReader& reader, const std::string& name) {
  const char* ename = element.name.c_str();
  for (size_t k = 0; k < element.count; ++k) {
    for (const PlyProperty& p : element.properties) {
      if (p.is_list) {
        SkipList(p, element, k, reader, name);
      } else {
        reader.Skip(p.type, 1, ename, k);
      }
    }
  }
}

// Per-corner texture coordinates: gives every face corner its own vertex, with `face_uvs` as its coordinates.
void SplitCornerTexcoords(std::vector<Eigen::Vector2f> face_uvs, TriangleMesh* out) {
  const TriangleMesh& mesh = *out;
  TriangleMesh split;
  split.source_path = mesh.source_path;
  const size_t corners = mesh.faces.size() * 3;
  split.vertices.reserve(corners);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    for (int c = 0; c < 3; ++c) {
      const int v = mesh.faces[f][c];
      split.vertices.push_back(mesh.vertices[v]);
      if (mesh.HasNormals()) split.normals.push_back(mesh.normals[v]);
      if (mesh.HasColors()) split.colors.push_back(mesh.colors[v]);
    }
    const int base = static_cast<int>(3 * f);
    split.faces.emplace_back(base, base + 1, base + 2);
  }
  split.texcoords = std::move(face_uvs);
  *out = std::move(split);
}

// The texture named by the header (beside the file) as the mesh's material; loaded when options.load_texture.
void AttachTexture(const std::string& texture_file, const std::string& name, const PlyReadOptions& options,
                   TriangleMesh* out) {
  TriangleMesh& mesh = *out;
  const std::filesystem::path dir = std::filesystem::path(name).parent_path();
  const std::string texture_path = (dir / texture_file).string();
  MeshMaterial material;
  material.name = "texture";
  material.texture_path = texture_path;
  if (!mesh.HasTexcoords()) {
    GP_LOG(WARNING) << "'" << name << "' names texture '" << texture_file
                    << "' but has no texture coordinates; texture ignored";
  } else if (options.load_texture) {
    cv::Mat bgr = cv::imread(texture_path, cv::IMREAD_COLOR);
    if (bgr.empty()) {
      GP_LOG(WARNING) << "'" << name << "': texture '" << texture_path
                      << "' is missing or unreadable; using the default colour";
    } else {
      cv::cvtColor(bgr, material.texture, cv::COLOR_BGR2RGB);
    }
  }
  mesh.materials.push_back(material);
}

}  // namespace

TriangleMesh ParsePly(const char* data, size_t size, const std::string& name, const PlyReadOptions& options) {
  options.Check();
  const PlyHeader header = ParsePlyHeader(data, size, name);
  TriangleMesh mesh;
  mesh.source_path = name;
  ValueReader reader(data + header.data_start, data + size, header.format, name);
  bool have_vertices = false;
  size_t num_vertices = 0;
  std::vector<Eigen::Vector2f> face_uvs;  // per face corner (MeshLab-style `list uchar float texcoord`)
  for (const PlyElement& element : header.elements) {
    // Minimal bytes per instance, to reject absurd counts before allocating.
    size_t min_bytes = 0;
    for (const PlyProperty& p : element.properties) {
      min_bytes += header.format == PlyFormat::kAscii ? 2 : TypeSize(p.is_list ? p.count_type : p.type);
    }
    if (element.count > 0 && min_bytes > 0) {
      GP_CHECK(element.count <= reader.Remaining() / min_bytes)
          << "'" << name << "': truncated PLY: element '" << element.name << "' declares " << element.count
          << " instances but only " << reader.Remaining() << " bytes of data remain";
    }
    if (element.name == "vertex" && !have_vertices) {
      have_vertices = true;
      num_vertices = element.count;
      ReadVertexElement(element, reader, name, &mesh);
    } else if (element.name == "face") {
      // Indices of faces that come before the vertices are checked against the vertex count below.
      const double max_index = have_vertices ? static_cast<double>(std::min<size_t>(num_vertices, 2147483647))
                                             : 2147483647.0;
      ReadFaceElement(element, reader, name, max_index, &mesh, &face_uvs);
    } else if (!element.properties.empty()) {  // an element without properties has no data, whatever its count
      SkipElement(element, reader, name);
    }
  }
  GP_CHECK(have_vertices) << "'" << name << "': PLY has no 'vertex' element";
  for (size_t f = 0; f < mesh.faces.size(); ++f) {  // a face element before the vertex element
    for (int c = 0; c < 3; ++c) {
      GP_CHECK(static_cast<size_t>(mesh.faces[f][c]) < num_vertices)
          << "'" << name << "': corrupt PLY: face " << f << " has vertex index " << mesh.faces[f][c]
          << " outside [0, " << num_vertices << ")";
    }
  }
  if (!face_uvs.empty() && !mesh.HasTexcoords()) SplitCornerTexcoords(std::move(face_uvs), &mesh);
  if (!header.texture_file.empty()) AttachTexture(header.texture_file, name, options, &mesh);
  return mesh;
}

TriangleMesh ReadPly(const std::string& path, const PlyReadOptions& options) {
  GP_CHECK(FileExists(path)) << "mesh file '" << path << "' does not exist";
  const std::vector<char> bytes = ReadBinaryFile(path);
  return ParsePly(bytes.data(), bytes.size(), path, options);
}

namespace {

void AppendFloat(std::string* out, float value) {
  char buffer[32];
  const auto [ptr, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  out->append(buffer, ptr);
}

template <typename T>
void AppendBinary(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // little endian host (x86-64 / aarch64)
  out->append(bytes, sizeof(T));
}

unsigned char ColorByte(float c) {
  return static_cast<unsigned char>(std::lround(std::clamp(c, 0.0f, 1.0f) * 255.0f));
}

}  // namespace

std::string SerializePly(const TriangleMesh& mesh, bool binary, const std::string& texture_file) {
  const bool normals = mesh.HasNormals(), colors = mesh.HasColors(), uv = mesh.HasTexcoords();
  std::string out = "ply\nformat ";
  out += binary ? "binary_little_endian 1.0\n" : "ascii 1.0\n";
  out += "comment written by gigapose, units mm\n";
  if (!texture_file.empty()) out += "comment TextureFile " + texture_file + "\n";
  out += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (uv) out += "property float texture_u\nproperty float texture_v\n";
  out += "element face " + std::to_string(mesh.faces.size()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  out.reserve(out.size() + mesh.vertices.size() * (binary ? 40 : 120) + mesh.faces.size() * (binary ? 13 : 30));
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    float values[8];
    int n = 0;
    for (int k = 0; k < 3; ++k) values[n++] = mesh.vertices[i][k];
    if (normals)
      for (int k = 0; k < 3; ++k) values[n++] = mesh.normals[i][k];
    if (binary) {
      for (int k = 0; k < 3; ++k) AppendBinary(&out, values[k]);
      for (int k = 3; k < n; ++k) AppendBinary(&out, values[k]);
      if (colors)
        for (int k = 0; k < 3; ++k) AppendBinary(&out, ColorByte(mesh.colors[i][k]));
      if (uv)
        for (int k = 0; k < 2; ++k) AppendBinary(&out, mesh.texcoords[i][k]);
    } else {
      for (int k = 0; k < n; ++k) {
        if (k > 0) out += ' ';
        AppendFloat(&out, values[k]);
      }
      if (colors)
        for (int k = 0; k < 3; ++k) out += " " + std::to_string(ColorByte(mesh.colors[i][k]));
      if (uv)
        for (int k = 0; k < 2; ++k) {
          out += ' ';
          AppendFloat(&out, mesh.texcoords[i][k]);
        }
      out += '\n';
    }
  }
  for (const Eigen::Vector3i& f : mesh.faces) {
    if (binary) {
      AppendBinary<unsigned char>(&out, 3);
      for (int k = 0; k < 3; ++k) AppendBinary<int32_t>(&out, f[k]);
    } else {
      out += "3 " + std::to_string(f[0]) + " " + std::to_string(f[1]) + " " + std::to_string(f[2]) + "\n";
    }
  }
  return out;
}

void WritePly(const std::string& path, const TriangleMesh& mesh, bool binary) {
  std::string texture_file;
  if (mesh.HasTexcoords()) {
    int textured = 0;
    for (const MeshMaterial& material : mesh.materials) {
      if (material.texture.empty()) continue;
      if (++textured > 1) continue;
      const std::filesystem::path p(path);
      texture_file = p.stem().string() + ".png";
      const std::string texture_path = (p.parent_path() / texture_file).string();
      cv::Mat bgr;
      cv::cvtColor(material.texture, bgr, cv::COLOR_RGB2BGR);
      GP_CHECK(cv::imwrite(texture_path, bgr)) << "cannot write texture '" << texture_path << "'";
    }
    if (textured > 1) {
      GP_LOG(WARNING) << "'" << path << "': PLY holds one texture; " << textured - 1 << " more are not written";
    }
  }
  const std::string bytes = SerializePly(mesh, binary, texture_file);
  WriteBinaryFile(path, bytes.data(), bytes.size());
}

}  // namespace gigapose
