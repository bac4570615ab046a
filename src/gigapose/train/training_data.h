#pragma once

// The training mesh corpus (docs/REFERENCE.md §13; torch-free). Source: the Debian package
// sweethome3d-furniture (five .sh3f zip libraries of OBJ+MTL furniture, CC-BY-3.0 / CC0), and optionally KiCad's
// 3D component models (Debian kicad-packages3d, CC-BY-SA-4.0 with the KiCad exception: texture-less,
// material-coloured industrial shapes, the T-LESS analogue; ../shared/docs/training-data.md §4.3). YCB-V and
// T-LESS (../shared) are evaluation objects and are never part of it.
//
// BuildMeshCorpus (one-time, cached):
//   1. unzips every <furniture_dir>/*.sh3f into <cache_dir>/raw/<library>/ (the `unzip` tool);
//   2. reads each PluginFurnitureCatalog.properties (name#N, category#N, model#N) and drops the excluded
//      categories ("Doors and windows", "Staircases", "Characters"); with kicad_dir, adds kicad_per_family
//      models of each <kicad_dir>/<family>.3dshapes folder (evenly spaced in name order; id KiCad_<family>_<k>,
//      category "KiCad <family>");
//   3. loads every remaining model with LoadMesh (mesh/mesh_io.h: Assimp runs in a forked child, so an
//      Assimp abort only fails that model), centres it on its bounding-box centre and scales it so that its
//      bounding-box diagonal is `diameter_mm` (GigaPose normalises its GSO/ShapeNet objects the same way;
//      the metric size is not kept);
//   4. writes it in the project's cache format: <cache_dir>/meshes/<id>/mesh.ply (binary PLY: vertices,
//      normals, texcoords, vertex colours) + materials.json (per-face material indices and materials:
//      diffuse colour and an optional texture PNG beside it), since a PLY holds at most one texture;
//   5. writes <cache_dir>/corpus.json: the options signature, the usable meshes and the skipped ones with
//      the reason. Unloadable meshes are skipped, counted and listed in the log.
// A later call with the same options signature reuses corpus.json without touching Assimp.

#include <string>
#include <vector>

#include "gigapose/mesh/triangle_mesh.h"

namespace gigapose {

struct MeshCorpusOptions {
  std::string furniture_dir = "/usr/share/sweethome3d/furniture";  // sweethome3d-furniture's .sh3f files
  std::string cache_dir;          // empty = $HOME/.cache/gigapose/corpus
  std::vector<std::string> excluded_categories = {"Doors and windows", "Staircases", "Characters"};  // docs/REFERENCE.md §13
  double diameter_mm = 150.0;     // normalised bounding-box diagonal (BOP objects are ~40-300 mm, seen at 400 mm)
  int max_texture_size = 1024;    // longer texture side after downscaling (memory of the renderers)
  int min_vertices = 0;           // skip meshes with fewer vertices (0 = keep all)
  int max_meshes = 0;             // convert at most this many furniture models (0 = all; for tests)
  // KiCad's .wrl models (the folder holding the *.3dshapes folders; scripts/fetch_kicad.sh extracts them from
  // Debian's kicad-packages3d into ~/.cache/gigapose/kicad/3dmodels). Empty = furniture only.
  std::string kicad_dir;
  int kicad_per_family = 4;       // models taken per *.3dshapes folder (90 folders in kicad-packages3d 6.0.10)
  bool force = false;             // rebuild even if corpus.json matches
  void Check() const;
  std::string ResolvedCacheDir() const;
  std::string Signature() const;  // what invalidates the cache
};

struct CorpusEntry {
  std::string id;        // "<library>_<catalog index>"
  std::string name;      // catalogue name
  std::string category;  // catalogue category
  std::string source;    // original model path (inside the unzipped library)
  std::string dir;       // <cache_dir>/meshes/<id>
  int num_vertices = 0, num_faces = 0;
  bool textured = false;
};

struct MeshCorpusReport {
  std::string cache_dir;
  std::vector<CorpusEntry> meshes;                 // usable meshes
  std::vector<std::string> skipped;                // "<source>: <reason>" (unloadable, excluded category, ...)
  int num_excluded_category = 0;
  int num_failed = 0;
  bool from_cache = false;
  double seconds = 0;
  std::string BriefReport() const;
};

// Builds (or reuses) the corpus; throws if the furniture directory has no .sh3f file or nothing loads.
MeshCorpusReport BuildMeshCorpus(const MeshCorpusOptions& options);

// Reads <cache_dir>/corpus.json (throws naming the file if missing or malformed).
MeshCorpusReport ReadMeshCorpus(const std::string& cache_dir);

// The cache format: SaveCorpusMesh writes mesh.ply + materials.json (+ textures) into `dir`;
// LoadCorpusMesh reads them back (own PLY reader, no Assimp).
void SaveCorpusMesh(const std::string& dir, const TriangleMesh& mesh);
TriangleMesh LoadCorpusMesh(const std::string& dir);

// Centres the mesh on its bounding-box centre and scales its bounding-box diagonal to `diameter_mm`.
void NormalizeMesh(TriangleMesh* mesh, double diameter_mm);

// Java .properties parsing of a PluginFurnitureCatalog: key -> value (\uXXXX, \: escapes, continuations).
std::vector<std::pair<std::string, std::string>> ParseJavaProperties(const std::string& text);

}  // namespace gigapose
