#include "gigapose/mesh/mesh_io.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <sstream>

#include "gigapose/mesh/assimp_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/mesh/ply_io.h"
#include "gigapose/mesh/vrml_io.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"

namespace gigapose {

MeshUnits ParseMeshUnits(const std::string& text) {
  if (text == "auto") return MeshUnits::kAuto;
  if (text == "mm") return MeshUnits::kMillimetres;
  if (text == "cm") return MeshUnits::kCentimetres;
  if (text == "m") return MeshUnits::kMetres;
  GP_THROW() << "unknown mesh units '" << text << "' (expected auto, mm, cm or m)";
}

double MeshUnitsToMillimetres(MeshUnits units) {
  switch (units) {
    case MeshUnits::kMetres: return 1000.0;
    case MeshUnits::kCentimetres: return 10.0;
    default: return 1.0;
  }
}

std::string UnitRuleWarning(const std::string& path, double diameter_mm) {
  if (diameter_mm >= 1.0 && diameter_mm <= 10000.0) return "";
  std::ostringstream out;
  out << "'" << path << "': diameter " << diameter_mm << " mm is " << (diameter_mm < 1.0 ? "under 1 mm" : "over 10 m")
      << ", so the file is probably not in mm. Unit rule: the project works in mm; BOP and T-LESS models are in mm, "
      << "YCB google_16k OBJ files are in metres (load them with units m, e.g. --units m); "
      << (diameter_mm < 1.0 ? "if the file is in metres use units m (or cm for centimetres)"
                            : "a mm file this large is unusual; check the units");
  return out.str();
}

TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options) {
  return LoadMesh(path, options, nullptr);
}

TriangleMesh LoadMesh(const std::string& path, const MeshLoadOptions& options, MeshLoadReport* report) {
  options.Check();
  MeshLoadReport local;
  MeshLoadReport& r = report != nullptr ? *report : local;
  r = MeshLoadReport();
  GP_CHECK(FileExists(path)) << "mesh file '" << path << "' does not exist";
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  TriangleMesh mesh;
  if (ext == ".ply") {
    r.loader = "ply";
    PlyReadOptions ply_options;
    ply_options.load_texture = options.load_textures;
    mesh = ReadPly(path, ply_options);
  } else if (ext == ".wrl") {
    r.loader = "vrml";
    mesh = ReadVrml(path);
  } else {
    r.loader = "assimp";
    AssimpLoadOptions assimp_options;
    assimp_options.load_textures = options.load_textures;
    assimp_options.use_subprocess = options.use_subprocess_for_assimp;
    mesh = LoadMeshWithAssimp(path, assimp_options);
  }
  mesh.source_path = path;
  GP_CHECK(!mesh.vertices.empty()) << "mesh file '" << path << "' has no vertices";
  GP_CHECK(!mesh.faces.empty()) << "mesh file '" << path
                                << "' has no faces (a point cloud cannot be rendered; a mesh with triangles is needed)";
  r.scale = MeshUnitsToMillimetres(options.units);
  if (r.loader == "vrml" && options.units == MeshUnits::kAuto) r.scale = kKicadVrmlUnitMm;
  if (r.scale != 1.0) mesh.Transform(static_cast<float>(r.scale), Eigen::Vector3f::Zero());
  if (options.compute_normals_if_missing && !mesh.HasNormals()) {
    mesh.ComputeVertexNormals();
    r.normals_computed = true;
  }
  mesh.Check();
  r.diameter_mm = MeshDiameter(mesh.vertices);
  if (options.units == MeshUnits::kAuto) {
    const std::string warning = UnitRuleWarning(path, r.diameter_mm);
    if (!warning.empty()) {
      GP_LOG(WARNING) << warning;
      r.warnings.push_back(warning);
    }
  }
  return mesh;
}

void SaveMeshPly(const std::string& path, const TriangleMesh& mesh, bool binary) { WritePly(path, mesh, binary); }

}  // namespace gigapose
