// `gigapose mesh-info --mesh FILE [--units auto|mm|cm|m]`: loads a mesh as the pipeline would and
// prints, as JSON on stdout, its vertex/face counts, bounding box and diameter (mm, BOP
// models_info conventions), its appearance and any unit-rule warning. With --symmetries, also the global
// symmetries found from the geometry (mesh/symmetry_detection.h), in models_info.json's form.

#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "gigapose/mesh/mesh_io.h"
#include "gigapose/mesh/model_info.h"
#include "gigapose/mesh/symmetry_detection.h"
#include "gigapose/util/timer.h"

namespace gigapose {

int RunMeshInfo(int argc, char** argv) {
  CLI::App app{
      "Load a mesh (PLY, OBJ+MTL, STL or another Assimp format) and print, as JSON on stdout, its vertex and face "
      "counts, bounding box (mm), diameter (mm, the largest vertex-to-vertex distance as in BOP models_info.json), "
      "appearance (texture, vertex colours or material colours) and any unit warning. --symmetries adds the "
      "geometric symmetries (symmetries_discrete / symmetries_continuous as in BOP models_info.json)."};
  std::string mesh_path;
  std::string units_text = "auto";
  bool no_textures = false;
  app.add_option("--mesh", mesh_path, "Mesh file to inspect (.ply, .obj, .stl, ...)")->required();
  app.add_option("--units", units_text,
                 "Units of the file: auto (taken as mm, with a warning if the diameter is under 1 mm or over 10 m), "
                 "mm, cm or m (YCB google_16k OBJ files are in metres)")
      ->check(CLI::IsMember({"auto", "mm", "cm", "m"}));
  app.add_flag("--no-textures", no_textures, "Do not read texture images (faster; texture paths are still reported)");
  bool symmetries = false;
  SymmetryDetectionOptions symmetry_options;
  app.add_flag("--symmetries", symmetries,
               "Also find the global symmetries from the geometry: rotations about axes through the surface centroid "
               "whose two-sided Hausdorff distance to the surface is below max(--symmetry-tolerance-mm, "
               "--symmetry-tolerance-fraction x diameter). Geometry only: texture is not considered");
  app.add_option("--symmetry-tolerance-mm", symmetry_options.tolerance_mm, "Absolute part of the tolerance (mm)")
      ->capture_default_str();
  app.add_option("--symmetry-tolerance-fraction", symmetry_options.tolerance_diameter_fraction,
                 "Part of the tolerance relative to the diameter")
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  MeshLoadOptions options;
  options.units = ParseMeshUnits(units_text);
  options.load_textures = !no_textures;
  Timer timer;
  MeshLoadReport report;
  const TriangleMesh mesh = LoadMesh(mesh_path, options, &report);
  const double load_seconds = timer.ElapsedSeconds();
  const Eigen::Vector3d lo = mesh.MinCorner().cast<double>(), hi = mesh.MaxCorner().cast<double>();

  nlohmann::json out;
  out["mesh"] = mesh_path;
  out["units"] = units_text;
  out["scale_to_mm"] = report.scale;
  out["loader"] = report.loader;
  out["vertices"] = mesh.vertices.size();
  out["faces"] = mesh.faces.size();
  out["bbox_min"] = {lo.x(), lo.y(), lo.z()};
  out["bbox_size"] = {hi.x() - lo.x(), hi.y() - lo.y(), hi.z() - lo.z()};
  out["diameter"] = report.diameter_mm;
  out["has_normals"] = mesh.HasNormals();
  out["normals_computed"] = report.normals_computed;
  out["has_texcoords"] = mesh.HasTexcoords();
  out["has_vertex_colors"] = mesh.HasColors();
  out["appearance"] = mesh.HasTexture() ? "texture" : mesh.HasColors() ? "vertex_colors" : "material_colors";
  nlohmann::json materials = nlohmann::json::array();
  for (const MeshMaterial& m : mesh.materials) {
    nlohmann::json entry;
    entry["name"] = m.name;
    entry["diffuse_color"] = {m.diffuse_color.x(), m.diffuse_color.y(), m.diffuse_color.z()};
    entry["texture"] = m.texture_path;
    entry["texture_loaded"] = !m.texture.empty();
    if (!m.texture.empty()) entry["texture_size"] = {m.texture.cols, m.texture.rows};
    materials.push_back(entry);
  }
  out["materials"] = materials;
  out["warnings"] = report.warnings;
  out["load_seconds"] = load_seconds;
  if (symmetries) {
    Timer symmetry_timer;
    SymmetryDetectionReport symmetry_report;
    const ModelInfo found = DetectSymmetries(mesh, report.diameter_mm, symmetry_options, &symmetry_report);
    const nlohmann::json entry = ModelInfoEntry(found);  // models_info.json's form; empty lists printed too
    out["symmetries_discrete"] = entry.value("symmetries_discrete", nlohmann::json::array());
    out["symmetries_continuous"] = entry.value("symmetries_continuous", nlohmann::json::array());
    out["symmetry_tolerance_mm"] = symmetry_report.tolerance_mm;
    out["symmetry_seconds"] = symmetry_timer.ElapsedSeconds();
  }
  std::printf("%s\n", out.dump(2).c_str());
  return 0;
}

}  // namespace gigapose
