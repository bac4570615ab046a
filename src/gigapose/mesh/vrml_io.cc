#include "gigapose/mesh/vrml_io.h"

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <map>
#include <vector>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace {

// Whitespace, commas (VRML treats them as whitespace) and '#' comments separate tokens; braces and brackets are
// tokens of their own; quoted strings are one token each.
std::vector<std::string> Tokenize(const std::string& text) {
  std::vector<std::string> tokens;
  size_t i = 0;
  const size_t n = text.size();
  while (i < n) {
    const char c = text[i];
    if (std::isspace(static_cast<unsigned char>(c)) || c == ',') {
      ++i;
    } else if (c == '#') {
      while (i < n && text[i] != '\n' && text[i] != '\r') ++i;
    } else if (c == '{' || c == '}' || c == '[' || c == ']') {
      tokens.emplace_back(1, c);
      ++i;
    } else if (c == '"') {
      size_t j = i + 1;
      while (j < n && text[j] != '"') j += text[j] == '\\' ? 2 : 1;
      tokens.push_back(text.substr(i, std::min(j + 1, n) - i));
      i = j + 1;
    } else {
      size_t j = i;
      while (j < n && !std::isspace(static_cast<unsigned char>(text[j])) && text[j] != ',' && text[j] != '#' &&
             text[j] != '{' && text[j] != '}' && text[j] != '[' && text[j] != ']' && text[j] != '"') {
        ++j;
      }
      tokens.push_back(text.substr(i, j - i));
      i = j;
    }
  }
  return tokens;
}

class VrmlParser {
 public:
  VrmlParser(const std::string& text, const std::string& name) : tokens_(Tokenize(text)), name_(name) {}

  TriangleMesh Parse() {
    while (pos_ < tokens_.size()) Step();
    GP_CHECK(stack_.empty()) << "VRML file '" << name_ << "': " << stack_.size() << " unclosed brace(s) at the end";
    return std::move(mesh_);
  }

 private:
  struct Shape {
    std::vector<Eigen::Vector3f> points;
    std::vector<int> indices;
    int material = -1;
    bool faces = false;  // its geometry is an IndexedFaceSet
    bool ccw = true;
  };

  const std::string& Next(const char* what) {
    GP_CHECK(pos_ < tokens_.size()) << "VRML file '" << name_ << "': the file ends inside " << what;
    return tokens_[pos_++];
  }
  void Expect(const std::string& token, const char* what) {
    const std::string& t = Next(what);
    GP_CHECK(t == token) << "VRML file '" << name_ << "': expected '" << token << "' in " << what << ", got '" << t
                         << "' (token " << pos_ << ")";
  }
  double Number(const char* what) {
    const std::string& t = Next(what);
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    GP_CHECK(!t.empty() && end == t.c_str() + t.size() && std::isfinite(v))
        << "VRML file '" << name_ << "': expected a finite number in " << what << ", got '" << t << "' (token "
        << pos_ << ")";
    return v;
  }
  // The numbers of a [ ... ] list (the opening bracket already read).
  std::vector<double> NumberList(const char* what) {
    std::vector<double> values;
    while (pos_ < tokens_.size() && tokens_[pos_] != "]") values.push_back(Number(what));
    Expect("]", what);
    return values;
  }
  bool Inside(const std::string& node) const { return !stack_.empty() && stack_.back() == node; }
  int ShapeDepth() const {
    for (size_t i = stack_.size(); i-- > 0;) {
      if (stack_[i] == "Shape") return static_cast<int>(i);
    }
    return -1;
  }

  // A Material node's body (after its '{'): its diffuse colour becomes a material of the mesh.
  int ParseMaterial(const std::string& def_name) {
    MeshMaterial material;
    material.name = def_name.empty() ? "material_" + std::to_string(mesh_.materials.size()) : def_name;
    int depth = 1;
    while (depth > 0) {
      const std::string& t = Next("a Material node");
      if (t == "{") ++depth;
      else if (t == "}") --depth;
      else if (t == "diffuseColor" && depth == 1) {
        for (int k = 0; k < 3; ++k) material.diffuse_color[k] = static_cast<float>(Number("diffuseColor"));
      }
    }
    mesh_.materials.push_back(material);
    const int index = static_cast<int>(mesh_.materials.size()) - 1;
    if (!def_name.empty()) materials_[def_name] = index;
    return index;
  }

  void UseMaterial(int index) {
    if (ShapeDepth() >= 0) shape_.material = index;
  }

  void Step() {
    const std::string t = Next("the file");
    if (t == "{") {
      GP_THROW() << "VRML file '" << name_ << "': '{' without a node type (token " << pos_ << ")";
    } else if (t == "}") {
      GP_CHECK(!stack_.empty()) << "VRML file '" << name_ << "': unbalanced '}' (token " << pos_ << ")";
      const std::string node = stack_.back();
      stack_.pop_back();
      if (node == "Shape" && ShapeDepth() < 0) FinishShape();
    } else if (t == "DEF") {
      const std::string def_name = Next("DEF");
      const std::string type = Next("DEF");
      if (type == "Material") {
        Expect("{", "a Material node");
        UseMaterial(ParseMaterial(def_name));
      } else {
        --pos_;  // an other named node: parse it as an anonymous one
      }
    } else if (t == "USE") {
      const std::string use_name = Next("USE");
      auto it = materials_.find(use_name);
      GP_CHECK(it != materials_.end()) << "VRML file '" << name_ << "': USE " << use_name
                                       << " names no Material defined before it (only Material nodes may be reused)";
      UseMaterial(it->second);
    } else if (t == "Material" && pos_ < tokens_.size() && tokens_[pos_] == "{") {
      ++pos_;
      UseMaterial(ParseMaterial(""));
    } else if (t == "Transform" || t == "Inline" || t == "PROTO" || t == "EXTERNPROTO" || t == "Billboard") {
      GP_THROW() << "VRML file '" << name_ << "' has a " << t
                 << " node: only the KiCad subset (Shape / IndexedFaceSet nodes, at the top level or in Groups) is supported";
    } else if (pos_ < tokens_.size() && tokens_[pos_] == "{") {
      ++pos_;
      if (t == "Shape" && ShapeDepth() < 0) shape_ = Shape();
      if (t == "IndexedFaceSet" && ShapeDepth() >= 0) shape_.faces = true;
      stack_.push_back(t);
    } else if (t == "coordIndex" && Inside("IndexedFaceSet")) {
      Expect("[", "coordIndex");
      for (double v : NumberList("coordIndex")) {
        GP_CHECK(v == std::floor(v) && v >= -1 && v < 2147483647.0)
            << "VRML file '" << name_ << "': coordIndex " << v << " is not -1 or a point index";
        shape_.indices.push_back(static_cast<int>(v));
      }
    } else if (t == "ccw" && Inside("IndexedFaceSet")) {
      shape_.ccw = Next("ccw") != "FALSE";
    } else if (t == "point" && Inside("Coordinate") && stack_.size() >= 2 &&
               stack_[stack_.size() - 2] == "IndexedFaceSet") {
      Expect("[", "point");
      const std::vector<double> v = NumberList("point");
      GP_CHECK(v.size() % 3 == 0) << "VRML file '" << name_ << "': a Coordinate point list of " << v.size()
                                  << " numbers (not a multiple of 3)";
      for (size_t i = 0; i < v.size(); i += 3) shape_.points.emplace_back(v[i], v[i + 1], v[i + 2]);
    }
    // Anything else (field names and values this reader does not use, the brackets of node lists such as
    // `children [ ... ]`, whose nodes are parsed as they come) is skipped.
  }

  // Appends the finished top-level shape's polygons (fan-triangulated) with its material.
  void FinishShape() {
    if (!shape_.faces || shape_.indices.empty()) return;
    const int offset = static_cast<int>(mesh_.vertices.size());
    const int count = static_cast<int>(shape_.points.size());
    if (shape_.material < 0) {
      if (default_material_ < 0) {
        MeshMaterial m;
        m.name = "default";
        mesh_.materials.push_back(m);
        default_material_ = static_cast<int>(mesh_.materials.size()) - 1;
      }
      shape_.material = default_material_;
    }
    mesh_.vertices.insert(mesh_.vertices.end(), shape_.points.begin(), shape_.points.end());
    std::vector<int> polygon;
    shape_.indices.push_back(-1);
    for (int index : shape_.indices) {
      if (index >= 0) {
        GP_CHECK(index < count) << "VRML file '" << name_ << "': shape " << shapes_ << " has coordIndex " << index
                                << " but " << count << " points";
        polygon.push_back(index);
        continue;
      }
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        Eigen::Vector3i f(offset + polygon[0], offset + polygon[k], offset + polygon[k + 1]);
        if (!shape_.ccw) std::swap(f[1], f[2]);
        mesh_.faces.push_back(f);
        mesh_.face_materials.push_back(shape_.material);
      }
      polygon.clear();
    }
    ++shapes_;
  }

  std::vector<std::string> tokens_;
  std::string name_;
  size_t pos_ = 0;
  std::vector<std::string> stack_;  // the node types of the open braces
  std::map<std::string, int> materials_;
  Shape shape_;
  int shapes_ = 0;
  int default_material_ = -1;
  TriangleMesh mesh_;
};

}  // namespace

TriangleMesh ParseVrml(const std::string& text, const std::string& name) {
  GP_CHECK(text.rfind("#VRML V2.0", 0) == 0)
      << "'" << name << "' is not a VRML 2.0 file (it does not start with \"#VRML V2.0\")";
  TriangleMesh mesh = VrmlParser(text, name).Parse();
  mesh.source_path = name;
  return mesh;
}

TriangleMesh ReadVrml(const std::string& path) {
  GP_CHECK(FileExists(path)) << "VRML file '" << path << "' does not exist";
  return ParseVrml(ReadTextFile(path), path);
}

}  // namespace gigapose
