#include "gigapose/model_eval/evaluation_objects.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/train/training_data.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"

namespace gigapose {
namespace fs = std::filesystem;

namespace {

std::vector<std::string> SortedEntries(const std::string& dir, const std::string& extension, bool directories) {
  std::vector<std::string> names;
  for (const auto& item : fs::directory_iterator(dir)) {
    if (directories ? item.is_directory() : item.path().extension() == extension) {
      names.push_back(item.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

int ObjId(const std::string& stem) { return std::stoi(stem.substr(stem.find('_') + 1)); }

}  // namespace

void ObjectSetOptions::Check() const {
  GP_CHECK(max_objects >= 0) << "ObjectSetOptions.max_objects must be >= 0, got " << max_objects;
  symmetry_detection.Check();
}

bool HasOneColour(const TriangleMesh& mesh) {
  if (mesh.HasTexture()) return false;
  const auto all_equal = [](const std::vector<Eigen::Vector3f>& colours) {
    for (const Eigen::Vector3f& c : colours) {
      if ((c - colours.front()).cwiseAbs().maxCoeff() > 1e-3f) return false;
    }
    return true;
  };
  if (mesh.HasColors()) return all_equal(mesh.colors);
  std::vector<Eigen::Vector3f> used;
  if (mesh.face_materials.empty()) {
    if (!mesh.materials.empty()) used.push_back(mesh.materials.front().diffuse_color);
  } else {
    for (int m : mesh.face_materials) {
      if (m >= 0 && m < static_cast<int>(mesh.materials.size())) used.push_back(mesh.materials[m].diffuse_color);
    }
  }
  return used.empty() || all_equal(used);
}

ObjectSetSpec ParseObjectSetSpec(const std::string& spec, const std::string& models_root) {
  ObjectSetSpec out;
  const size_t eq = spec.find('=');
  if (eq == std::string::npos) {
    GP_CHECK(spec == "ycbv" || spec == "tless")
        << "object set '" << spec << "' is not ycbv, tless or NAME=DIR (a BOP models folder)";
    out.name = out.kind = spec;
    out.dir = JoinPaths(models_root, spec);
  } else {
    out.name = spec.substr(0, eq);
    out.dir = spec.substr(eq + 1);
    out.kind = "bop";
    GP_CHECK(!out.name.empty() && !out.dir.empty()) << "object set '" << spec << "': expected NAME=DIR";
  }
  return out;
}

std::vector<EvalObject> LoadObjectSet(const ObjectSetSpec& spec, const ObjectSetOptions& options) {
  options.Check();
  const int max_objects = options.max_objects;
  const std::string& dir = spec.dir;
  GP_CHECK(DirExists(dir)) << "evaluation models directory '" << dir << "' does not exist";
  const std::string info_path = JoinPaths(dir, "models_info.json");
  std::map<int, ModelInfo> infos = FileExists(info_path) ? ReadModelsInfo(info_path) : std::map<int, ModelInfo>();
  std::vector<std::pair<std::string, int>> entries;  // (file, obj_id)
  MeshLoadOptions load;
  if (spec.kind == "ycbv") {
    const std::vector<std::string> names = SortedEntries(dir, "", true);
    for (size_t i = 0; i < names.size(); ++i) {
      if (FileExists(JoinPaths(JoinPaths(dir, names[i]), "textured.obj"))) {
        entries.emplace_back(JoinPaths(names[i], "textured.obj"), static_cast<int>(entries.size()) + 1);
      }
    }
    load.units = MeshUnits::kMetres;  // google_16k OBJ files are in metres
  } else {
    GP_CHECK(spec.kind == "tless" || spec.kind == "bop") << "unknown object set kind '" << spec.kind << "'";
    for (const std::string& file : SortedEntries(dir, spec.kind == "tless" ? ".stl" : ".ply", false)) {
      if (file.rfind("obj_", 0) == 0) entries.emplace_back(file, ObjId(fs::path(file).stem().string()));
    }
    load.units = MeshUnits::kMillimetres;
  }
  GP_CHECK(!entries.empty()) << "no model found in '" << dir << "'";
  const auto declares_any = [](const std::map<int, ModelInfo>& all) {
    bool any = false;
    for (const auto& [id, info] : all) any = any || !info.symmetries_discrete.empty() || !info.symmetries_continuous.empty();
    return any;
  };
  if (spec.kind == "bop") {
    const std::string eval_info = JoinPaths(JoinPaths(dir, ".."), "models_eval/models_info.json");
    if (!declares_any(infos) && FileExists(eval_info)) {
      for (const auto& [id, info] : ReadModelsInfo(eval_info)) {
        if (!infos.count(id)) continue;
        infos[id].symmetries_discrete = info.symmetries_discrete;
        infos[id].symmetries_continuous = info.symmetries_continuous;
      }
    }
  }
  const bool declared = declares_any(infos);
  if (max_objects > 0 && static_cast<int>(entries.size()) > max_objects) entries.resize(max_objects);
  std::vector<EvalObject> objects;
  for (const auto& [file, obj_id] : entries) {
    EvalObject object;
    object.set = spec.name;
    object.name = spec.kind == "ycbv" ? fs::path(file).parent_path().string() : fs::path(file).stem().string();
    object.mesh = LoadMesh(JoinPaths(dir, file), load);
    if (spec.kind != "bop") {
      // Centre on the bounding box (as BOP model frames are; T-LESS already is), keep the size.
      NormalizeMesh(&object.mesh, (object.mesh.MaxCorner() - object.mesh.MinCorner()).norm());
    }
    const bool one_colour = HasOneColour(object.mesh);
    if (object.mesh.colors.empty() && object.mesh.materials.empty()) {
      object.mesh.colors.assign(object.mesh.vertices.size(), Eigen::Vector3f(0.6f, 0.6f, 0.6f));  // grey CAD
    }
    object.points = VerticesAsMatrix(object.mesh);
    const auto info = infos.find(obj_id);
    object.diameter_mm = info != infos.end() && info->second.diameter > 0 ? info->second.diameter
                                                                          : MeshDiameter(object.mesh.vertices);
    ModelInfo symmetries;
    if (declared) {
      if (info != infos.end()) symmetries = info->second;
      object.symmetry_source = "declared";
    } else if (options.detect_symmetries && one_colour) {
      symmetries = DetectSymmetries(object.mesh, object.diameter_mm, options.symmetry_detection);
      object.symmetry_source = "detected";
    }
    object.num_discrete_symmetries = static_cast<int>(symmetries.symmetries_discrete.size());
    object.num_continuous_symmetries = static_cast<int>(symmetries.symmetries_continuous.size());
    object.symmetries = GetSymmetryTransformations(symmetries);
    objects.push_back(std::move(object));
  }
  return objects;
}

}  // namespace gigapose
