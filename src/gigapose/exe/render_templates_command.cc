// gigapose render-templates: the 162 GigaPose templates of one mesh (docs/REFERENCE.md §2).

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "gigapose/geometry/template_poses.h"
#include "gigapose/mesh/mesh_io.h"
#include "gigapose/render/template_renderer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/logging.h"
#include "gigapose/util/progress_bar.h"
#include "gigapose/util/timer.h"

namespace gigapose {

namespace {

bool DirIsEmpty(const std::string& dir) {
  std::error_code ec;
  return std::filesystem::is_empty(dir, ec) && !ec;
}

}  // namespace

int RunRenderTemplates(int argc, char** argv) {
  CLI::App app{
      "Render the GigaPose templates of a mesh: the level-1 icosphere views (162) at 400 mm with the reference's "
      "K_T (572.4114, 573.57043, 320, 240; 640x480), flat lighting, black background. Writes {view:06d}.png (RGBA, "
      "alpha = mask), {view:06d}_depth.png (uint16 mm) and poses.json (cam_from_obj R row-major + t mm, K, level) "
      "into --out, atomically (a failed run leaves nothing there).",
      "render-templates"};
  std::string mesh_path, out_dir, units_text = "auto", contact_sheet, lighting_text = "flat";
  int level = 1;
  double distance_mm = 400.0;
  bool crops = false, overwrite = false;
  app.add_option("--mesh", mesh_path, "mesh file (PLY, OBJ+MTL with textures, STL, ...); units see --units")
      ->required();
  app.add_option("--out", out_dir, "output directory (must not exist or be empty, unless --overwrite)")->required();
  app.add_option("--level", level, "template level: 0 = 42, 1 = 162 (GigaPose), 2 = 642 views")
      ->check(CLI::Range(0, 2));
  app.add_option("--units", units_text,
                 "units of the mesh file: auto (= mm; a diameter under 1 mm or over 10 m is then an error), mm, cm, "
                 "m (YCB-V OBJ files are in m)")
      ->check(CLI::IsMember({"auto", "mm", "cm", "m"}));
  app.add_option("--distance-mm", distance_mm, "camera distance to the object origin in mm (reference: 400)")
      ->check(CLI::PositiveNumber);
  app.add_option("--lighting", lighting_text,
                 "flat = unshaded albedo as the reference's templates; shaded = ambient + Lambert headlight")
      ->check(CLI::IsMember({"flat", "shaded"}));
  app.add_option("--contact-sheet", contact_sheet, "also write a PNG grid of all 224x224 template crops with their view indices");
  app.add_flag("--crops", crops, "also write the 224x224 crops (crops/{view:06d}.png) and their M_T (crops.json)");
  app.add_flag("--overwrite", overwrite, "replace a non-empty --out (only after the new templates are complete)");
  CLI11_PARSE(app, argc, argv);

  // Check what can be checked before spending time on rendering.
  GP_CHECK(FileExists(mesh_path)) << "mesh file '" << mesh_path << "' does not exist";
  GP_CHECK(overwrite || !DirExists(out_dir) || DirIsEmpty(out_dir))
      << "output directory '" << out_dir << "' already exists and is not empty (use --overwrite to replace it)";
  GP_CHECK(!FileExists(out_dir) || DirExists(out_dir)) << "--out '" << out_dir << "' exists and is not a directory";

  MeshLoadOptions load_options;
  load_options.units = ParseMeshUnits(units_text);
  MeshLoadReport load_report;
  const TriangleMesh mesh = LoadMesh(mesh_path, load_options, &load_report);
  if (load_options.units == MeshUnits::kAuto) {
    const std::string warning = UnitRuleWarning(mesh_path, load_report.diameter_mm);
    GP_CHECK(warning.empty()) << warning << " -- pass --units mm|cm|m explicitly to render it anyway";
  }
  if (load_report.diameter_mm > 1.6 * distance_mm) {
    GP_LOG(WARNING) << "mesh '" << mesh_path << "' has diameter " << load_report.diameter_mm
                    << " mm: at " << distance_mm << " mm it does not fit in the template camera's view";
  }
  GP_LOG(INFO) << "mesh '" << mesh_path << "': " << mesh.vertices.size() << " vertices, " << mesh.faces.size()
               << " faces, diameter " << load_report.diameter_mm << " mm"
               << (mesh.HasTexture() ? ", textured" : mesh.HasColors() ? ", vertex colours" : ", material colours");

  TemplateRenderOptions options;
  options.level = level;
  options.distance_mm = distance_mm;
  options.lighting = lighting_text == "shaded" ? Lighting::kShaded : Lighting::kFlat;
  Timer timer;
  TemplateSet templates;
  {
    ProgressBar bar("rendering templates", NumTemplateViews(level));
    templates = RenderTemplates(mesh, options, [&](int, int) { bar.Tick(); });
    bar.Finish();
  }
  const double render_seconds = timer.ElapsedSeconds();
  TemplateSaveOptions save_options;
  save_options.crops = crops;
  save_options.overwrite = overwrite;
  SaveTemplates(out_dir, templates, save_options);
  if (!contact_sheet.empty()) {
    std::vector<cv::Mat> crop_images;
    for (const TemplateView& view : templates.views) crop_images.push_back(CropTemplate(view.rgba).rgba);
    WriteContactSheet(contact_sheet, crop_images);
  }
  std::printf("wrote %zu templates (level %d, %.0f mm) of %s to %s; rendering %.2f s, total %.2f s\n",
              templates.views.size(), level, distance_mm, mesh_path.c_str(), out_dir.c_str(), render_seconds,
              timer.ElapsedSeconds());
  if (!contact_sheet.empty()) std::printf("contact sheet: %s\n", contact_sheet.c_str());
  return 0;
}

}  // namespace gigapose
